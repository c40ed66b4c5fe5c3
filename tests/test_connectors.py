"""Ropes, quasi-static mooring lines and the static equilibrium they set."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.model import assemble, quasi_static_mooring, ropes_from_array, set_parameters
from fpvjax.model._ropes import smooth_ramp
from fpvjax.sim import static_equilibrium


@pytest.fixture(scope="module")
def moored(db, array):
    return assemble(array, db, forces=(ropes_from_array(array), quasi_static_mooring(array)))


def test_rope_law_is_exactly_zero_when_slack_and_linear_when_taut(moored):
    ropes = moored.element("ropes")
    eps = float(ropes.smoothing)
    x = jnp.array([-1e-3, -1e-9, 0.0, 0.5 * eps, eps, 1e-3])
    s = np.asarray(smooth_ramp(x, eps))
    assert np.all(s[:3] == 0.0)
    assert s[3] == pytest.approx(eps / 8)
    np.testing.assert_allclose(s[4:], np.asarray(x[4:]) - eps / 2, rtol=1e-12)
    # pull float 4 away from float 1 by 1 mm: rope1 (1.se - 4.sw) stretches by 1 mm + its 0.01 mm slack offset
    q = jnp.zeros((6, 6)).at[3, 0].set(1e-3)
    t = ropes.tension(q, jnp.zeros_like(q), moored)
    assert float(t[0]) == pytest.approx(183.0 * (1e-3 + 1e-5 - eps / 2), rel=1e-9)
    # push them together: slack, exactly nothing (no push)
    q = jnp.zeros((6, 6)).at[3, 0].set(-1e-3)
    assert float(ropes.tension(q, jnp.zeros_like(q), moored)[0]) == 0.0


def test_the_taut_gate_is_the_derivative_of_the_rope_law():
    """The rope damping gate s'_eps and the line kernels' damping gate are one function, the derivative of s_eps."""
    from fpvjax.model import _line, _ropes
    from fpvjax.model._smooth import smooth_step

    assert _ropes.smooth_step is smooth_step and _line.smooth_step is smooth_step
    eps = 2e-6
    x = jnp.linspace(-eps, 2 * eps, 61)[1:]  # off x = 0, where s_eps has a kink in its derivative's slope only
    np.testing.assert_allclose(np.asarray(jax.vmap(jax.grad(smooth_ramp), (0, None))(x, eps)),
                               np.asarray(smooth_step(x, eps)), rtol=1e-12, atol=1e-12)


def test_static_equilibrium_is_symmetric_and_balanced(moored):
    q = np.asarray(static_equilibrium(moored))
    s = np.array([1, -1, 1, -1, 1, -1])
    np.testing.assert_allclose(q[0], q[2] * s, atol=1e-12)  # floats 1 and 3 mirror images
    lines = np.asarray(moored.element("mooring").tension(jnp.asarray(q), moored))
    np.testing.assert_allclose(lines, lines[0], rtol=1e-9)
    # the springs are soft (0.95 N/m): the lines keep their preload to within the array's mm-scale shift
    assert lines[0] == pytest.approx(0.245, rel=0.01)
    from fpvjax.sim import static_residual

    assert np.abs(np.asarray(static_residual(jnp.asarray(q.reshape(-1)), moored))).max() < 1e-9


def test_static_gradient_matches_finite_difference(moored):
    def surge_of_float1(pretension):
        m = set_parameters(moored, {"mooring.pretension": pretension})
        return static_equilibrium(m)[0, 0]

    g = float(jax.grad(surge_of_float1)(0.245))
    h = 1e-4
    fd = (float(surge_of_float1(0.245 + h)) - float(surge_of_float1(0.245 - h))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-5)
    assert g < 0  # more pretension pulls the upwave float further upwave


@pytest.mark.parametrize("one_hot", [True, False])
def test_float_points_and_loads_match_per_point_kinematics(monkeypatch, one_hot):
    """The many-point kinematics (each float's rotation once; one-hot matmuls up to 16 floats, indexed
    gathers / scatter-adds above) equal point_kinematics / point_load point by point, at large angles."""
    import fpvjax.model._kinematics as K

    monkeypatch.setattr(K, "ONE_HOT_MAX_BODIES", 16 if one_hot else 0)
    rng = np.random.default_rng(3)
    nb, npt = 4, 11
    rest = jnp.asarray(rng.normal(size=(nb, 3)))
    q = jnp.asarray(rng.normal(size=(nb, 6)) * np.array([0.1, 0.1, 0.1, 0.8, 0.6, 2.5]))  # yaw up to ~2.5 rad
    v = jnp.asarray(rng.normal(size=(nb, 6)))
    body = tuple(int(b) for b in rng.integers(0, nb, size=npt))
    local = jnp.asarray(rng.normal(size=(npt, 3)))
    force = jnp.asarray(rng.normal(size=(npt, 3)))
    pos, vel, lever = K.float_points(rest, q, v, body, local)
    loads = K.float_loads(nb, body, force, lever)
    want_loads = np.zeros((nb, 6))
    for p, b in enumerate(body):
        pp, vp, rp = K.point_kinematics(rest[b], q[b], v[b], local[p])
        np.testing.assert_allclose(pos[p], pp, rtol=0, atol=1e-14)
        np.testing.assert_allclose(vel[p], vp, rtol=0, atol=1e-14)
        np.testing.assert_allclose(lever[p], rp, rtol=0, atol=1e-14)
        want_loads[b] += np.asarray(K.point_load(force[p], rp))
    np.testing.assert_allclose(loads, want_loads, rtol=0, atol=1e-13)
    for b in range(nb):  # a float without points carries nothing, every other one something
        assert (float(np.abs(np.asarray(loads[b])).sum()) > 0) == (b in body)
