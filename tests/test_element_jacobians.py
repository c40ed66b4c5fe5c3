"""The force elements' own Jacobians (``ForceElement.jacobian``), which the Rosenbrock-W linearisation uses in place
of ``jax.jacfwd`` over every float coordinate: each must equal ``jax.jacfwd`` of the element's force to round-off,
in every regime of its law (slack, inside the smoothing width, taut; with damping; large rotations)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.model import assemble, mooring_from_array, ropes_from_array
from fpvjax.sim._linearise import float_jacobian


@jax.jit  # one compiled program: op by op, the Jacobians dispatch thousands of small kernels
def _jacfwd(element, model, t, q, v, state):
    nb = model.n_bodies

    def force(x):
        return element(t, x[: 6 * nb].reshape(nb, 6), x[6 * nb:].reshape(nb, 6), state, model)[0].reshape(-1)

    return jax.jacfwd(force)(jnp.concatenate([q.reshape(-1), v.reshape(-1)]))


@jax.jit
def _own(element, model, t, q, v, state):
    nb = model.n_bodies
    dq, dv = element.jacobian(t, q, v, state, model)
    return jnp.concatenate([dq.reshape(6 * nb, 6 * nb), dv.reshape(6 * nb, 6 * nb)], axis=1)


def _relative(a, b):
    return float(jnp.max(jnp.abs(a - b)) / jnp.max(jnp.abs(b)))


@pytest.fixture(scope="module")
def moored(db, array):
    from fpvjax.sim import static_equilibrium

    model = assemble(array, db, forces=(ropes_from_array(array),) + mooring_from_array(array, model="quasi-static"))
    return model, jnp.asarray(static_equilibrium(model))


def test_rope_jacobian_is_jacfwd_in_every_regime(moored):
    """Ropes with axial damping, floats displaced and turned so that some ropes are slack, some inside the C1
    switch and some taut (unstretched lengths set for that), and with 0.3 rad of yaw on one float (the full rotation, not small angles)."""
    import equinox as eqx

    model, q_static = moored
    ropes = model.forces[0]
    ropes = eqx.tree_at(lambda e: e.damping, ropes, jnp.linspace(0.05, 0.4, ropes.damping.size))
    ropes = eqx.tree_at(lambda e: e.smoothing, ropes, jnp.asarray(1e-3))  # wide: some ropes land inside it
    rng = np.random.default_rng(3)
    nb = model.n_bodies
    q = q_static + jnp.asarray(rng.normal(0.0, [4e-3, 4e-3, 2e-3, 0.03, 0.03, 0.05], (nb, 6)))
    q = q.at[2, 5].add(0.3)
    v = jnp.asarray(rng.normal(0.0, 0.05, (nb, 6)))
    length, *_ = ropes._geometry(q, v, model)
    x = jnp.resize(jnp.asarray([-1e-3, 4e-4, 3e-3]), length.shape)  # slack, inside the switch, taut
    ropes = eqx.tree_at(lambda e: e.unstretched_length, ropes, length - x)
    assert float(jnp.max(ropes.tension(q, v, model))) > 0.1 and float(jnp.min(ropes.tension(q, v, model))) == 0.0
    err = _relative(_own(ropes, model, 0.3, q, v, None), _jacfwd(ropes, model, 0.3, q, v, None))
    assert err < 1e-12, err


def _displaced(model, q_static, seed):
    rng = np.random.default_rng(seed)
    nb = model.n_bodies
    q = q_static + jnp.asarray(rng.normal(0.0, [5e-3, 5e-3, 2e-3, 0.03, 0.03, 0.1], (nb, 6)))
    return q, jnp.asarray(rng.normal(0.0, 0.05, (nb, 6)))


def test_quasi_static_mooring_jacobians_are_jacfwd(array, moored):
    """Straight and catenary quasi-static lines: each line pulls on its own float only, so the block-diagonal
    Jacobian from 6 tangents is the whole one."""
    from fpvjax.model._mooring_qs import quasi_static_mooring

    model, q_static = moored
    q, v = _displaced(model, q_static, 4)
    for element in (model.forces[1], quasi_static_mooring(array, catenary=True, newton_iterations=3)):
        err = _relative(_own(element, model, 0.2, q, v, None), _jacfwd(element, model, 0.2, q, v, None))
        assert err < 1e-12, (element.catenary, err)


@pytest.mark.slow  # ~60 s of compilation for the line kernel's Jacobians
def test_lumped_mooring_jacobian_is_jacfwd(db, array, moored):
    """Lumped-mass lines at a fixed node state: 12 tangents (fairlead position and velocity) give the float block."""
    _, q_static = moored
    lumped = assemble(array, db, forces=mooring_from_array(array, model="lumped"))
    (line,) = lumped.forces
    q, v = _displaced(lumped, q_static, 4)
    state = line.initial_state(lumped, q)
    dq, _ = line.jacobian(0.2, q, v, state, lumped)
    assert float(jnp.max(jnp.abs(dq))) > 1.0  # the fairlead's position moves the first segment
    err = _relative(_own(line, lumped, 0.2, q, v, state), _jacfwd(line, lumped, 0.2, q, v, state))
    assert err < 1e-12, err


def test_float_block_is_the_jacobian_of_the_vector_field(moored):
    """The linearisation's float block (hydrostatics, linear and quadratic damping, the elements) against
    ``jax.jacfwd`` of the model's own vector field, radiation and element states fixed."""
    import equinox as eqx

    from fpvjax.model._model import State

    model, q_static = moored
    model = eqx.tree_at(lambda m: m.damping_quadratic, model, jnp.full((model.n_bodies, 6), 0.7))
    rng = np.random.default_rng(5)
    nb = model.n_bodies
    y = model.initial_state(q_static + jnp.asarray(rng.normal(0.0, 2e-3, (nb, 6))))
    y = State(q=y.q, v=jnp.asarray(rng.normal(0.0, 0.05, (nb, 6))), z=y.z, elements=y.elements)
    minv = model.inverse_mass_matrix()

    def acc(x):
        s = State(q=x[: 6 * nb].reshape(nb, 6), v=x[6 * nb:].reshape(nb, 6), z=y.z, elements=y.elements)
        return model.vector_field(0.1, s, (None, minv)).v.reshape(-1)

    reference = jax.jit(jax.jacfwd(acc))(jnp.concatenate([y.q.reshape(-1), y.v.reshape(-1)]))
    assert minv.ndim == 2  # the coupled 3x2: one dense inverse mass matrix
    ours = minv @ jax.jit(float_jacobian)(model, 0.1, y)
    err = _relative(ours, reference)
    assert err < 1e-12, err
