"""The Rosenbrock-W solver (``solver="rosw"``): its order and damping against theory, the structured linear
solve against a dense one, and the solver settings that take diffrax objects."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from jax.flatten_util import ravel_pytree

from fpvjax.sim import SolverSettings
from fpvjax.sim._linearise import ModelLinearisation
from fpvjax.sim._rosenbrock import DenseLinearisation, RosenbrockW, stability_function
from fpvjax.sim._simulate import _explain, _first_bad_time, _vector_field


def _two_floats(omega_slow=1.0, omega_fast=1.0e4, m1=1.0, m2=2.0):
    """Two masses on soft springs to ground joined by a stiff spring: y = (x1, x2, v1, v2), y' = A y."""
    k = omega_slow ** 2 * m1  # ground springs scaled so that the in-phase mode is at ~omega_slow
    mass = np.diag([m1, m2])
    stiff = np.array([[k, 0.0], [0.0, k * m2 / m1]])
    lam = np.linalg.eigvalsh(np.linalg.inv(mass) @ stiff)[0]
    # coupling K: the out-of-phase mode's frequency is omega_fast
    kc = (omega_fast ** 2 - lam) / (1.0 / m1 + 1.0 / m2)
    kmat = stiff + kc * np.array([[1.0, -1.0], [-1.0, 1.0]])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(mass, kmat), np.zeros((2, 2))]])
    w2, vec = np.linalg.eig(np.linalg.solve(mass, kmat))
    order = np.argsort(w2.real)
    return a, np.sqrt(w2.real[order]), vec[:, order].real


@pytest.mark.parametrize("periods, rtol", [(10, 1e-8), pytest.param(100, 3e-9, marks=pytest.mark.slow)])
def test_two_floats_joined_by_a_stiff_spring_match_the_matrix_exponential(periods, rtol):
    """Error 1.8e-6 at rtol 1e-8 over 100 periods, proportional to rtol (order 3: ~150 steps per slow period)."""
    a, omega, modes = _two_floats()
    assert omega[1] == pytest.approx(1.0e4, rel=1e-12) and omega[0] == pytest.approx(1.0, rel=1e-6)
    y0 = np.concatenate([modes[:, 0] / np.max(np.abs(modes[:, 0])), [0.0, 0.0]])  # the slow mode only
    t1 = periods * 2 * np.pi / omega[0]
    ts = np.linspace(0.0, t1, 20 * periods + 1)
    exact = np.stack([scipy.linalg.expm(a * t) @ y0 for t in ts])
    am = jnp.asarray(a)
    sol = diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, args: am @ y), RosenbrockW(DenseLinearisation()), 0.0, t1,
                              1e-3, jnp.asarray(y0), saveat=diffrax.SaveAt(ts=jnp.asarray(ts)),
                              stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2), max_steps=400_000)
    err = np.max(np.abs(np.asarray(sol.ys) - exact)) / np.max(np.abs(exact))
    assert err < 1e-6
    # the steps are far beyond any explicit method's stability limit on the stiff mode (|h omega| <= s - 1 <= 6)
    mean_step = t1 / int(sol.stats["num_steps"])
    assert mean_step * omega[1] > 20.0


@pytest.mark.parametrize("h_omega", [0.5, 2.0, 20.0, 1000.0])
def test_stiff_mode_damping_per_step_is_the_stability_function(h_omega):
    omega, n = 377.0, 3  # the ropes' float-yaw mode
    h = h_omega / omega
    am = jnp.array([[0.0, 1.0], [-omega ** 2, 0.0]])
    sol = diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, args: am @ y), RosenbrockW(DenseLinearisation()), 0.0,
                              n * h, h, jnp.array([1.0, 0.0]), stepsize_controller=diffrax.ConstantStepSize())
    x, v = np.asarray(sol.ys[-1])
    measured = np.hypot(x, v / omega) ** (1.0 / n)  # the modal norm: both eigenvalues +-i omega decay alike
    theory = abs(stability_function(1j * h_omega))
    assert measured == pytest.approx(theory, rel=1e-9)
    # L-stability: a mode far above 1/h is removed, not resolved; at omega h = 0.5 it keeps 99.85 % per step
    if h_omega >= 1000:
        assert theory < 3e-3
    if h_omega <= 0.5:
        assert theory > 0.998


def test_rosenbrock_w_is_third_order_for_any_jacobian():
    class Fixed(DenseLinearisation):
        jac: jnp.ndarray

        def linearise(self, fun, t, y, args):
            return self.jac

    def f(t, y, args):
        return jnp.array([y[1], (1 - y[0] ** 2) * y[1] - y[0] + jnp.sin(t)])

    y0 = jnp.array([2.0, 0.0])
    ref = diffrax.diffeqsolve(diffrax.ODETerm(f), diffrax.Dopri8(), 0.0, 2.0, 1e-3, y0, max_steps=100_000,
                              stepsize_controller=diffrax.PIDController(rtol=1e-13, atol=1e-13)).ys[-1]
    for lin in (DenseLinearisation(), Fixed(jnp.zeros((2, 2))), Fixed(jnp.array([[0.3, 1.0], [-2.0, -1.0]]))):
        errs = [float(jnp.linalg.norm(diffrax.diffeqsolve(diffrax.ODETerm(f), RosenbrockW(lin), 0.0, 2.0, 2.0 / n, y0,
                                                          max_steps=10_000).ys[-1] - ref)) for n in (40, 80, 160)]
        orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all(orders > 2.85), (lin, orders)


def _linear_system_errors(model, rng):
    """max |u - u_dense| / max |u_dense| of (I - gJ) u = r, structured vs dense (exact jacfwd, LU)."""
    q0 = 1e-3 * rng.standard_normal((model.n_bodies, 6))
    y0 = model.initial_state(q0, 1e-2 * rng.standard_normal(q0.shape))
    flat, unravel = ravel_pytree(y0)
    flat = flat + 1e-5 * jnp.asarray(rng.standard_normal(flat.shape))
    args = (model, None, model.inverse_mass_matrix(), unravel)

    def fun(y):
        return _vector_field(0.3, y, args)

    lin = ModelLinearisation()

    @jax.jit  # one program for every g (op by op, the structured factorisation dispatches thousands of small ones)
    def both(flat, g, r):
        u = lin.solve(lin.factor(lin.linearise(fun, 0.3, flat, args), g, args), r, args)
        dense = jnp.linalg.solve(jnp.eye(flat.size) - g * jax.jacfwd(fun)(flat), r)
        return u, dense

    errors = []
    for g in (1e-3, 1e-2, 1e-1):
        u, dense = both(flat, g, jnp.asarray(rng.standard_normal(flat.shape)))
        errors.append(float(jnp.max(jnp.abs(u - dense)) / jnp.max(jnp.abs(dense))))
    return errors


@pytest.mark.parametrize("kind", ["quasi-static", pytest.param("lumped", marks=pytest.mark.slow)])  # lumped: ~50 s
def test_structured_solve_equals_the_dense_solve_on_the_moored_3x2(db, array, kind):
    from fpvjax.model import assemble, mooring_from_array, ropes_from_array

    model = assemble(array, db, forces=(ropes_from_array(array),) + mooring_from_array(array, model=kind))
    errors = _linear_system_errors(model, np.random.default_rng(1))
    assert max(errors) < 1e-10, errors


@pytest.mark.slow  # ~35 s of compilation for 216 float DOFs
def test_structured_solve_equals_the_dense_solve_on_a_6x6_lattice(db):
    """Per-float radiation pieces and 6 nb = 216 float DOFs: the structured J is the exact Jacobian there too."""
    import dataclasses

    from fpvjax.array import lattice_array
    from fpvjax.hydro import HydroDatabase
    from fpvjax.model import assemble, ropes_from_array

    arr = lattice_array(6, 6, mooring=False)
    nb, n = arr.n_floats, 6 * arr.n_floats
    s = slice(0, 6)
    am, bb = np.zeros((db.omega.size, n, n)), np.zeros((db.omega.size, n, n))
    ainf, c, m = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for i in range(nb):
        t = slice(6 * i, 6 * i + 6)
        am[:, t, t], bb[:, t, t], ainf[t, t] = db.added_mass[:, s, s], db.radiation_damping[:, s, s], db.added_mass_inf[s, s]
        c[t, t], m[t, t] = db.hydrostatic_stiffness[s, s], db.inertia[s, s]
    exc = np.tile(db.excitation[:, :, s], (1, 1, nb))
    lat = HydroDatabase(omega=db.omega, heading=db.heading, body_names=arr.float_names,
                        body_positions=np.array([[f.x, f.y] for f in arr.floats]), added_mass=am, radiation_damping=bb,
                        added_mass_inf=ainf, excitation=exc, froude_krylov=exc, diffraction=0 * exc,
                        hydrostatic_stiffness=c, inertia=m, wavenumber=db.wavenumber, water_depth=db.water_depth,
                        rho=db.rho, g=db.g)
    del dataclasses
    model = assemble(arr, lat, radiation="per-float", forces=(ropes_from_array(arr),))
    assert model.block_mass and model.n_bodies == 36
    errors = _linear_system_errors(model, np.random.default_rng(2))
    assert max(errors) < 1e-10, errors


def test_solver_settings_take_diffrax_objects():
    pid = diffrax.PIDController(rtol=1e-5, atol=1e-8)
    st = SolverSettings(solver=diffrax.Dopri5(), controller=pid, adjoint=diffrax.ForwardMode())
    assert isinstance(st.make_solver(), diffrax.Dopri5) and st.make_controller() is pid
    assert isinstance(st.make_adjoint(), diffrax.ForwardMode) and st.solver_name == "Dopri5"
    assert isinstance(SolverSettings(solver="rosw").make_solver(), RosenbrockW)
    assert isinstance(SolverSettings(solver="rosw").make_solver().linearisation, ModelLinearisation)
    with pytest.raises(ValueError, match="solver 'rk4' is unknown. Suggested solution: use one of"):
        SolverSettings(solver="rk4")
    with pytest.raises(TypeError, match="solver must be a name or a diffrax solver object, got int"):
        SolverSettings(solver=3)
    with pytest.raises(TypeError, match="controller must be a diffrax step-size controller, got str"):
        SolverSettings(controller="pid")
    with pytest.raises(TypeError, match="adjoint must be a name or a diffrax adjoint object, got float"):
        SolverSettings(adjoint=1.0)
    with pytest.raises(ValueError, match="max_steps must be a positive integer, got 0"):
        SolverSettings(max_steps=0)


def test_failure_explanations_keep_the_real_code():
    st = SolverSettings()
    singular = _explain(diffrax.RESULTS.singular, st, 100)
    assert "singular" in singular and "step size collapsed" not in singular
    other = _explain(diffrax.RESULTS.max_steps_rejected, st, 100)
    assert "max_steps_rejected" in other and "singular" not in other
    steps = _explain(diffrax.RESULTS.max_steps_reached, st, 100, " near t = 3 s")
    assert "max_steps = 100" in steps and "near t = 3 s" in steps and "solver='bosh3'" in steps
    assert "kvaerno5" not in steps  # 0.04x real time on the moored model: not a usable suggestion


def test_non_finite_time_comes_from_every_saved_state():
    t = np.linspace(0.0, 1.0, 11)
    q, v, line = np.zeros((11, 2)), np.zeros((11, 2)), np.zeros((11, 3))
    v[4, 1] = np.nan  # the velocity goes first; the coordinates only a sample later
    q[5:] = np.nan
    line[3, 0] = np.inf
    assert _first_bad_time(t, [q]) == pytest.approx(0.5)
    assert _first_bad_time(t, [q, v]) == pytest.approx(0.4)
    assert _first_bad_time(t, [q, v, line]) == pytest.approx(0.3)
    assert _first_bad_time(t, [np.zeros((11, 2))]) is None


def _moored(db, array, kind, case="WR3"):
    from fpvjax.cases import load_case
    from fpvjax.model import (
        assemble,
        mooring_from_array,
        ropes_from_array,
        set_parameters,
    )
    from fpvjax.sim import static_equilibrium
    from fpvjax.waves import wave_load

    model = assemble(array, db, forces=(ropes_from_array(array),) + mooring_from_array(array, model=kind))
    model = set_parameters(model, load_case(case).parameters())
    return model, static_equilibrium(model), wave_load(load_case(case).wave(), db)


def _rms_errors(model, ref, run, q0):
    """Largest relative RMS error of the wave-driven motions (surge, heave, pitch of every float, about the
    reference's mean) and of the rope and line tensions (about their mean: the dynamic part)."""
    from fpvjax.sim._simulate import element_outputs

    (m_ref, t_ref), (m_run, t_run) = ref, run
    q_ref, q_run = np.asarray(m_ref.q)[..., [0, 2, 4]], np.asarray(m_run.q)[..., [0, 2, 4]]
    motion = np.sqrt(np.mean((q_run - q_ref) ** 2, axis=0)) / np.std(q_ref, axis=0)
    ts = jnp.arange(t_ref.q.shape[0]) / 50.0
    o_ref, o_run = element_outputs(model, ts, t_ref), element_outputs(model, ts, t_run)
    tension = {k: np.sqrt(np.mean((o_run[k] - o_ref[k]) ** 2)) / max(np.std(o_ref[k]), 1e-3 * np.mean(np.abs(o_ref[k])))
               for k in o_ref if k.endswith("_tension") and np.std(o_ref[k]) > 0}
    return float(motion.max()), max(tension.values())


# The tests below compile ROS34PW2 on the whole moored model: minutes on the shared 2-core machine, so slow.
@pytest.mark.slow
@pytest.mark.parametrize("kind, duration", [("quasi-static", 3.0), ("lumped", 3.0)])
def test_moored_wr3_matches_the_explicit_reference(db, array, kind, duration):
    from fpvjax.sim import solve

    model, q0, load = _moored(db, array, kind)
    y0 = model.initial_state(q0)
    t_save = (jnp.arange(0.0, duration + 1e-12, 1 / 120), jnp.arange(0.0, duration + 1e-12, 1 / 50))
    ref, ok_ref, _ = solve(model, load, y0, t_save, duration, SolverSettings(rtol=1e-9, atol=1e-12), 10 ** 7)
    run, ok, steps = solve(model, load, y0, t_save, duration, SolverSettings(solver="rosw", rtol=1e-4, atol=1e-7), 10 ** 6)
    assert ok_ref == diffrax.RESULTS.successful and ok == diffrax.RESULTS.successful
    motion, tension = _rms_errors(model, ref, run, q0)
    assert motion < 5e-3 and tension < 1e-2, (motion, tension, int(steps))


@pytest.mark.slow
def test_gradients_through_the_implicit_solver_match_central_differences(db, array):
    """Reverse mode (checkpointed) and forward mode through ROS34PW2 on constant steps (the discrete map is then
    smooth in the parameters): d loss / d (damping scale, rope stiffness, line EA) against central differences."""
    from fpvjax.sim import solve

    model, q0, load = _moored(db, array, "quasi-static")
    duration, step = 0.5, 2e-3
    t_save = (jnp.arange(0.0, duration + 1e-12, 1 / 120), jnp.arange(0.0, duration + 1e-12, 1 / 50))
    y0 = model.initial_state(q0)

    def loss(x, adjoint="recursive"):
        m = eqx_tree_scale(model, x)
        st = SolverSettings(solver="rosw", step=step, adjoint=adjoint)
        (motion, _), _, _ = solve(m, load, y0, t_save, duration, st, 1000)
        return jnp.sum((motion.q[:, :, 0] - q0[None, :, 0]) ** 2) + 1e-6 * jnp.sum(motion.v[:, :, 5] ** 2)

    x0 = jnp.ones(3)
    grad = np.asarray(jax.grad(loss)(x0))
    forward = np.asarray(jax.jacfwd(lambda x: loss(x, "forward"))(x0))
    fd = []
    for i in range(3):
        d = 1e-4 * np.eye(3)[i]
        fd.append((float(loss(x0 + d)) - float(loss(x0 - d))) / 2e-4)
    fd = np.array(fd)
    assert np.all(np.abs(fd) > 0)
    np.testing.assert_allclose(grad, fd, rtol=1e-4)
    np.testing.assert_allclose(forward, grad, rtol=1e-8)


def eqx_tree_scale(model, x):
    """The model with the linear damping, the rope stiffness and the lines' EA scaled by x[0], x[1], x[2]."""
    import equinox as eqx

    m = eqx.tree_at(lambda m: m.damping_linear, model, model.damping_linear * x[0])
    ropes = m.element("ropes")
    moor = m.element("mooring")
    return m.with_forces(eqx.tree_at(lambda e: e.stiffness, ropes, ropes.stiffness * x[1]),
                         eqx.tree_at(lambda e: e.ea, moor, moor.ea * x[2]))


@pytest.mark.slow
def test_vmap_of_the_implicit_solve_equals_a_loop(db, array):
    from fpvjax.sim import solve

    model, q0, load = _moored(db, array, "quasi-static")
    duration = 0.3
    t_save = (jnp.arange(0.0, duration + 1e-12, 1 / 120), jnp.arange(0.0, duration + 1e-12, 1 / 50))
    y0 = model.initial_state(q0)
    st = SolverSettings(solver="rosw", rtol=1e-5, atol=1e-8)

    def run(x):
        (motion, _), _, steps = solve(eqx_tree_scale(model, x), load, y0, t_save, duration, st, 10_000)
        return motion.q, steps

    xs = jnp.array([[1.0, 1.0, 1.0], [2.0, 0.5, 1.5]])
    batched, steps = jax.vmap(run)(xs)
    for i in range(2):
        single, n = run(xs[i])
        np.testing.assert_allclose(np.asarray(batched[i]), np.asarray(single), rtol=0, atol=1e-12)
        assert int(steps[i]) == int(n)


@pytest.mark.parametrize("command, flag", [("simulate", "--max-steps"), ("sweep", "--max-steps"), ("synth", "--max-steps"),
                                           ("calibrate", "--max-steps"), ("discover", "--solver-max-steps")])
def test_cli_takes_the_solver_and_the_step_budget(command, flag):
    from fpvjax.cli._common import CliError, solver_settings
    from fpvjax.cli._main import build_parser

    required = {"simulate": ["--case", "WR3"], "sweep": ["--case", "WR3"], "synth": ["--case", "WR3", "--out", "x.nc"],
                "calibrate": ["--measured", "a.nc", "--fit", "ropes.straight.stiffness"], "discover": ["--measured", "a.nc"]}
    args = build_parser().parse_args([command, *required[command], "--solver", "rosw", flag, "123"])
    st = solver_settings(args, getattr(args, "mooring", None))
    assert st.solver == "rosw" and st.max_steps == 123
    default = build_parser().parse_args([command, *required[command]])
    assert solver_settings(default, "lumped").solver == "tsit5" and solver_settings(default, "quasi-static").solver == "tsit5"
    bad = build_parser().parse_args([command, *required[command], flag, "0"])
    with pytest.raises(CliError, match="the step budget must be a positive number of steps, got 0"):
        solver_settings(bad)


def test_check_result_reports_the_real_failure_code():
    from fpvjax.sim import SimulationError, check_result

    for item, words in ((diffrax.RESULTS.dt_min_reached, "step size collapsed"),
                        (diffrax.RESULTS.max_steps_rejected, "max_steps_rejected"),
                        (diffrax.RESULTS.singular, "singular")):
        with pytest.raises(SimulationError, match=words):
            check_result(item)
    with pytest.raises(SimulationError) as info:
        check_result(diffrax.RESULTS.dt_min_reached)
    assert "singular" not in str(info.value)
