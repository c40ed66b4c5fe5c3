"""Lumped-mass mooring lines: analytic catenary and string, MoorDyn run in the test, rest, gradients, errors."""

import sys
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.array import default_array
from fpvjax.model import make_line, mooring_from_array, solve_catenary, static_shape
from fpvjax.model._line import line_dynamics as _line_dynamics
from fpvjax.sim import SinusoidalMotion, line_solve, simulate_line

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

G = 9.81
line_dynamics = jax.jit(_line_dynamics)


@pytest.fixture(scope="module")
def reference():
    """The reference line 1 (fairlead hole of body1, pulley) and its lumped element."""
    arr = default_array()
    (element,) = mooring_from_array(arr, model="lumped")
    m = arr.mooring_lines[0]
    fair = jnp.asarray(arr.hole_global_position(m.fairlead))
    line = jax.tree_util.tree_map(lambda x: x[0], element.line)
    return arr, m, element, line, fair, jnp.asarray(m.pulley)


def _hanging(segments):
    # 100 m line, 80 m span, 10 m rise, 50 N/m, well above the water (no buoyancy, no drag)
    return make_line(segments=segments, unstretched_length=100.0, ea=1e6, mass_per_length=50.0 / G,
                     weight_per_length=50.0, diameter=0.05, far_end="anchor")


def test_hanging_line_converges_to_moorpy_catenary():
    from moorpy.Catenary import catenary

    fair, anchor = jnp.array([0.0, 0.0, 200.0]), jnp.array([80.0, 0.0, 210.0])
    h_ref = catenary(80.0, 10.0, 100.0, 1e6, 50.0, CB=-1e3, Tol=1e-12, MaxIter=200)[0]
    errors = {}
    for n in (5, 10, 20, 40):
        line = _hanging(n)
        nodes, length = static_shape(line, fair, anchor)
        # horizontal tension: constant along a line loaded only vertically; read from the first segment
        acc, _, force, tension = line_dynamics(line, nodes, jnp.zeros_like(nodes), length, 0.0, fair, jnp.zeros(3), anchor)
        d = nodes[0] - fair
        h = float(tension[0] * jnp.linalg.norm(d[:2]) / jnp.linalg.norm(d))
        errors[n] = abs(h - h_ref) / h_ref
        # the shape is the equilibrium of the dynamic model: no node accelerates
        assert float(jnp.abs(acc).max()) < 1e-8
    e = [errors[n] for n in (5, 10, 20, 40)]
    assert e[0] > e[1] > e[2] > e[3], errors
    assert e[2] < 5e-3, errors  # within 0.5 % from 20 segments on
    assert 3.0 < e[1] / e[2] < 5.0, errors  # second-order convergence in 1/N


def test_catenary_solver_matches_moorpy():
    from moorpy.Catenary import catenary

    for x, z, length, ea, w in ((80.0, 10.0, 100.0, 1e6, 50.0), (90.0, -20.0, 100.0, 1e8, 100.0),
                                (1.9278, 0.1352, 1.92694, 83.36, 4.9e-3), (1.0, 0.2, 1.2, 100.0, -0.01)):
        h, va = solve_catenary(x, z, length, ea, w)
        fah, fav = catenary(x, z, length, ea, w, CB=-1e3, Tol=1e-12, MaxIter=200)[:2]
        assert float(h) == pytest.approx(fah, rel=1e-8)
        assert float(va) == pytest.approx(fav, rel=1e-8, abs=1e-12)


def test_taut_string_first_transverse_mode():
    n, tension, chord, mu = 20, 10.0, 10.0, 0.1
    ea = 1e4
    line = make_line(segments=n, unstretched_length=chord / (1.0 + tension / ea), ea=ea, mass_per_length=mu,
                     weight_per_length=0.0, diameter=0.01, far_end="anchor")
    a, b = jnp.array([0.0, 0.0, 5.0]), jnp.array([chord, 0.0, 5.0])
    nodes, length = static_shape(line, a, b)

    def acc(x):
        return _line_dynamics(line, x.reshape(n - 1, 3), jnp.zeros((n - 1, 3)), length, 0.0, a, jnp.zeros(3), b)[0].reshape(-1)

    stiffness = -np.asarray(jax.jacfwd(acc)(nodes.reshape(-1)))
    omega2, modes = np.linalg.eig(stiffness)
    # transverse modes (y): eigenvectors with no x component
    transverse = [i for i in range(len(omega2)) if np.abs(modes[0::3, i]).max() < 1e-6 * np.abs(modes[:, i]).max()]
    f1 = np.sqrt(np.min(omega2[transverse].real)) / (2 * np.pi)
    mu_stretched = mu * float(length) / chord
    f_string = np.sqrt(tension / mu_stretched) / (2.0 * chord)
    assert f1 == pytest.approx(f_string, rel=0.02)
    assert abs(f1 / f_string - 1.0) < 2e-3  # the discrete string: sin(pi/2N)/(pi/2N) = 0.9990


def _moordyn_case(case, line_ref, fair, pulley):
    offset = np.zeros(3) if case == "air" else np.array([0.0, 0.0, -1.0])
    a, b = np.asarray(fair) + offset, np.asarray(pulley) + offset
    h = (b - a)[:2] / np.linalg.norm((b - a)[:2])
    if case == "air":  # the reference line above the water: axial and vertical motion
        amp = np.array([0.003, 0.002, 0.004])
    else:  # submerged: transverse motion, so drag and added mass matter
        amp = 0.03 * np.array([-h[1], h[0], 0.0]) + np.array([0.002 * h[0], 0.002 * h[1], 0.01])
    line = make_line(segments=19, unstretched_length=float(line_ref.unstretched_length), ea=float(line_ref.ea),
                     mass_per_length=float(line_ref.mass_per_length), weight_per_length=float(line_ref.mass_per_length) * G,
                     diameter=float(line_ref.diameter), far_end="anchor")
    return line, SinusoidalMotion(a, amp, 1.2), b


@pytest.mark.parametrize("case", ["air", pytest.param("submerged", marks=pytest.mark.slow)])
def test_single_line_matches_moordyn(case, reference, tmp_path):
    """MoorDyn-C (the ``moordyn`` package) run here with the same line, 19 segments and dt = 1e-4 s.

    MoorDyn has no pulley-and-spring end: the far end is a fixed anchor at the pulley in both codes."""
    from _moordyn_peer import run_moordyn

    _, _, _, line_ref, fair, pulley = reference
    line, motion, anchor = _moordyn_case(case, line_ref, fair, pulley)
    dt, duration = 1e-4, 1.2
    t = np.arange(0.0, duration + 1e-12, dt)
    p = np.asarray(jax.vmap(motion)(jnp.asarray(t)))
    v = np.asarray(jax.vmap(lambda s: jax.jvp(motion, (s,), (jnp.ones_like(s),))[1])(jnp.asarray(t)))
    peer = run_moordyn(tmp_path, line, anchor, p, v, dt)
    sim = simulate_line(line, motion, duration, far_end=anchor, ts=t, dt=dt)
    rms = np.sqrt(np.mean((sim.fairlead_tension - peer) ** 2)) / np.sqrt(np.mean(peer**2))
    assert rms < 0.02
    assert rms < (2e-3 if case == "air" else 1e-5)  # what the two codes actually reach
    assert np.ptp(peer) > 0.02 * np.mean(peer)  # the motion loads the line (not a trivial comparison)


def test_line_at_rest_stays_at_rest_and_carries_the_preload(reference):
    arr, m, element, line, fair, pulley = reference
    nodes, length = static_shape(line, fair, pulley)
    acc, length_acc, force, tension = line_dynamics(line, nodes, jnp.zeros_like(nodes), length, 0.0, fair, jnp.zeros(3), pulley)
    assert float(jnp.abs(acc).max()) < 1e-6  # m/s^2 (round-off of 0.25 N over 5e-5 kg nodes)
    assert abs(float(length_acc)) < 1e-6
    # pretension at rest = spring preload: the spring carries P, the last segment pulls the wire with P
    assert float(line.spring_force(length)) == pytest.approx(m.pretension, rel=1e-12)
    assert float(tension[-1]) == pytest.approx(m.pretension, rel=1e-9)
    # the fairlead carries P less the weight of line it holds up: T_B - T_A = w (z_B - z_A)
    rise = float(pulley[2] - fair[2])
    assert float(jnp.linalg.norm(force)) == pytest.approx(m.pretension - m.weight_per_length * rise, rel=2e-4)
    # and a simulation from rest stays there (no ringing): 0.3 s with the fairlead held still
    still = SinusoidalMotion(fair, jnp.zeros(3), 1.0)
    sim = simulate_line(line, still, 0.3, far_end=pulley, rate=100.0, dt=1e-4)
    assert np.ptp(sim.fairlead_tension) < 1e-9 * m.pretension
    assert np.ptp(sim.length) < 1e-12


def test_quasi_static_catenary_matches_lumped_at_rest(reference):
    arr, m, element, line, fair, pulley = reference
    (qs,) = mooring_from_array(arr, model="quasi-static")
    from fpvjax.hydro import shipped_database
    from fpvjax.model import assemble

    model = assemble(arr, shipped_database(), forces=(element,))
    q = jnp.zeros((6, 6))

    @eqx.filter_jit
    def forces(element, qs, model):
        state = element.initial_state(model)
        return (element(0.0, q, q, state, model)[0], qs(0.0, q, q, None, model)[0],
                element.tension(q, q, state, model), qs.tension(q, model))

    f_lumped, f_qs, t_lumped, t_qs = forces(element, qs, model)
    # the continuous catenary and the 19-segment line agree to O(1/N^2)
    assert np.allclose(np.asarray(f_qs), np.asarray(f_lumped), rtol=0, atol=2e-4 * m.pretension)
    assert np.allclose(np.asarray(t_qs), np.asarray(t_lumped), rtol=1e-4)


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_gradient_of_line_tension_matches_finite_differences(reference):
    """d(mean squared fairlead tension)/d(EA, spring rate) through the solve (forward mode) vs central differences."""
    _, _, _, line, fair, pulley = reference
    motion = SinusoidalMotion(fair, jnp.array([0.004, 0.004, 0.003]), 0.2)
    ts = jnp.linspace(0.0, 0.1, 11)

    def loss(p, adjoint="forward"):
        ln = eqx.tree_at(lambda x: (x.ea, x.spring_stiffness), line, (p[0], p[1]))
        ys, _, _ = line_solve(ln, motion, pulley, ts, 0.1, dt=jnp.asarray(2e-4), solver="bosh3", adjoint=adjoint)
        return jnp.mean(ys["fairlead_tension"] ** 2)

    p0 = jnp.stack([line.ea, line.spring_stiffness])
    g = np.asarray(jax.jit(jax.jacfwd(loss))(p0))
    f = jax.jit(loss)
    for i in range(2):
        h = 1e-4 * p0[i]
        e = jnp.zeros(2).at[i].set(h)
        fd = float((f(p0 + e) - f(p0 - e)) / (2 * h))
        assert g[i] == pytest.approx(fd, rel=1e-4)
        assert abs(g[i]) > 1e-3 * abs(float(f(p0))) / float(p0[i])  # a real sensitivity, not a zero


def test_bad_input_is_refused(reference):
    arr = reference[0]
    with pytest.raises(ValueError, match="segments must be an integer >= 2"):
        make_line(segments=1, unstretched_length=1.0, ea=1.0, mass_per_length=1.0, weight_per_length=1.0, diameter=0.01)
    with pytest.raises(ValueError, match="far_end = 'bollard' is unknown"):
        make_line(segments=4, unstretched_length=1.0, ea=1.0, mass_per_length=1.0, weight_per_length=1.0,
                  diameter=0.01, far_end="bollard")
    with pytest.raises(ValueError, match="ea must be positive"):
        make_line(segments=4, unstretched_length=1.0, ea=-1.0, mass_per_length=1.0, weight_per_length=1.0, diameter=0.01)
    with pytest.raises(ValueError, match="model = 'elastic' is unknown"):
        mooring_from_array(arr, model="elastic")
    with pytest.raises(ValueError, match="duration must be a positive"):
        simulate_line(reference[3], SinusoidalMotion(reference[4], jnp.zeros(3), 1.0), -1.0, far_end=reference[5])
