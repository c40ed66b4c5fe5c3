"""Time-domain core against frequency-domain physics, energy, gradients and batching."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.analysis import first_harmonic
from fpvjax.hydro import response_amplitude_operator
from fpvjax.model import assemble, dof_spring, radiation_fit, set_parameters
from fpvjax.sim import SimulationError, SolverSettings, simulate, solve
from fpvjax.waves import RegularWave, wave_load


def _holding_spring(model, period=5.0, zeta=0.3):
    """Weak horizontal spring + damper (surge, sway, yaw) with the given natural period and damping ratio."""
    m = np.diag(np.asarray(model.total_mass_matrix())).reshape(model.n_bodies, 6)
    k = np.zeros_like(m)
    c = np.zeros_like(m)
    for j in (0, 1, 5):
        k[:, j] = m[:, j] * (2 * np.pi / period) ** 2
        c[:, j] = 2 * zeta * np.sqrt(k[:, j] * m[:, j])
    return dof_spring(model.n_bodies, name="holding", stiffness=k, damping=c)


def test_radiation_fit_reproduces_database(db):
    fit = radiation_fit(db)
    assert fit.error_damping < 0.05
    assert fit.error_added_mass < 0.05
    assert fit.max_real_pole < 0.0
    # and independently of the reported figures: recompute B at a database frequency
    k = fit.transfer(db.omega[20:21])[0]
    b = 0.5 * (db.radiation_damping[20] + db.radiation_damping[20].T)
    assert np.linalg.norm(k.real - b) / np.linalg.norm(b) < 0.1


def test_regular_wave_matches_frequency_domain_rao(db, array):
    model = assemble(array, db, forces=())
    spring = _holding_spring(model)
    model = model.with_forces(spring)
    iw = int(np.argmin(np.abs(db.period - 1.2)))
    omega = float(db.omega[iw])
    period = 2 * np.pi / omega
    wave = RegularWave(height=0.02, period=period)
    sim = simulate(model, wave_load(wave, db), duration=40.0, motion_rate=100.0,
                   settings=SolverSettings(rtol=1e-8, atol=1e-11))
    # Frequency domain with exactly the time-domain model's radiation (the fit) ...
    fit = radiation_fit(db)
    k = fit.transfer([omega])[0]
    a_fit = db.added_mass_inf + k.imag / omega
    z = (-(omega**2) * (np.asarray(model.rigid_body_mass_matrix()) + a_fit) + 1j * omega * (k.real + np.asarray(spring.damping_matrix()))
         + db.hydrostatic_stiffness + np.asarray(spring.stiffness_matrix()))
    x_fd = np.linalg.solve(z, 0.5 * wave.height * db.excitation[iw, 0])
    # ... and with the database's own A(omega), B(omega).
    x_db = 0.5 * wave.height * response_amplitude_operator(
        db, omega, 0.0, extra_damping=np.asarray(spring.damping_matrix()), extra_stiffness=np.asarray(spring.stiffness_matrix()))[0]
    x_td = np.array([
        complex(*(lambda a, p: (a * np.cos(p), a * np.sin(p)))(*first_harmonic(sim.t, sim.q[:, b, d], period, window=(25.0, 40.0))))
        for b in range(6) for d in range(6)
    ])
    scale_t = np.abs(x_fd.reshape(6, 6)[:, :3]).max()
    scale_r = np.abs(x_fd.reshape(6, 6)[:, 3:]).max()
    scale = np.tile(np.r_[[scale_t] * 3, [scale_r] * 3], 6)
    big = np.abs(x_fd) > 0.05 * scale
    # Every significant DOF of every float within 1 % (complex error), the rest within 1 % of the scale.
    assert np.all(np.abs(x_td - x_fd)[big] < 0.01 * np.abs(x_fd)[big])
    assert np.all(np.abs(x_td - x_fd)[~big] < 0.01 * scale[~big])
    # Against the raw database coefficients the difference is the fit error only (a few %).
    heave_pitch = np.array([[6 * b + 2, 6 * b + 4] for b in range(6)]).ravel()
    assert np.all(np.abs(x_td - x_db)[heave_pitch] < 0.05 * np.abs(x_db)[heave_pitch])


def _released_heave_from_database(db, mass, t, x0):
    """Exact linear free decay from rest at x0, from the database alone (no state-space fit):
    a float held by F = C x0 and released at t = 0 moves as x(t) = x0 (1 - C g(t)), with the
    step response g(t) = (2/pi) int_0^inf Re H(w) sin(w t) / w dw of H = 1 / (C - w^2 (m + A) + i w B)."""
    from scipy.interpolate import CubicSpline

    c = db.hydrostatic_stiffness[2, 2]
    a_s, b_s = CubicSpline(db.omega, db.added_mass[:, 2, 2]), CubicSpline(db.omega, db.radiation_damping[:, 2, 2])
    lo, hi = db.omega[0], db.omega[-1]
    w = np.arange(1e-4, 40 * hi, 2e-3)
    a = np.where(w < lo, a_s(lo), np.where(w > hi, db.added_mass_inf[2, 2] + (a_s(hi) - db.added_mass_inf[2, 2]) * (hi / w) ** 2, a_s(np.clip(w, lo, hi))))
    b = np.where(w < lo, b_s(lo) * (w / lo) ** 2, np.where(w > hi, b_s(hi) * (hi / w) ** 3, b_s(np.clip(w, lo, hi))))
    h = 1.0 / (c - w**2 * (mass + a) + 1j * w * b)
    g = (2 / np.pi) * np.array([np.trapezoid(h.real * np.sin(w * ti) / w, w) for ti in t])
    return x0 * (1.0 - c * g)


def test_heave_free_decay_of_single_float(single_db):
    arr, sdb = single_db
    model = assemble(arr, sdb, forces=())
    x0 = 0.002
    q0 = np.zeros((1, 6))
    q0[0, 2] = x0
    sim = simulate(model, None, duration=1.0, q0=q0, motion_rate=2000.0, settings=SolverSettings(rtol=1e-10, atol=1e-13))
    z = sim.q[:, 0, 2]
    # first full cycle between zero up-crossings
    up = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
    tz = sim.t[up] - z[up] * (sim.t[up + 1] - sim.t[up]) / (z[up + 1] - z[up])
    t_meas = float(tz[1] - tz[0])
    # engineering estimate at the decay frequency: T = 2 pi sqrt((m + A33(w)) / C33)
    c33 = sdb.hydrostatic_stiffness[2, 2]
    m = arr.float_types[0].mass
    w = 2 * np.pi / t_meas
    t_formula = 2 * np.pi * np.sqrt((m + np.interp(w, sdb.omega, sdb.added_mass[:, 2, 2])) / c33)
    assert abs(t_meas - t_formula) / t_formula < 0.02
    # the whole decay (period and frequency-dependent radiation damping) against the exact
    # linear solution computed from the database's A(w), B(w) alone
    ts = np.linspace(0.0, 0.6, 61)
    exact = _released_heave_from_database(sdb, m, ts, x0)
    np.testing.assert_allclose(np.interp(ts, sim.t, z), exact, atol=0.02 * x0)
    assert exact.min() < -0.1 * x0  # it does overshoot: the check covers the decay, not just the release


def test_energy_never_grows_without_excitation(db, array):
    model = assemble(array, db, forces=())
    rng = np.random.default_rng(1)
    q0 = np.zeros((6, 6))
    q0[:, 2] = rng.uniform(-2e-3, 2e-3, 6)
    q0[:, 3] = rng.uniform(-0.02, 0.02, 6)
    q0[:, 4] = rng.uniform(-0.02, 0.02, 6)
    sim = simulate(model, None, duration=3.0, q0=q0, motion_rate=500.0, settings=SolverSettings(rtol=1e-9, atol=1e-12))
    state = type(model.initial_state())
    energy = jax.jit(jax.vmap(lambda q, v: model.mechanical_energy(
        state(q=q, v=v, z=jnp.zeros(model.radiation.order), elements=None))))  # every sample in one program
    e = np.asarray(energy(jnp.asarray(sim.q), jnp.asarray(sim.v)))
    assert e.max() <= e[0] * (1 + 1e-6)
    assert e[-1] < 0.05 * e[0]  # and radiation does take it away


def _loss_fn(model, load, duration=3.0):
    ts = jnp.linspace(0.0, duration, 61)
    settings = SolverSettings(rtol=1e-10, atol=1e-13)
    y0 = model.initial_state()

    def loss(values):
        m = set_parameters(model, values)
        ys, _, _ = solve(m, load, y0, (ts,), duration, settings, 20000)
        q = ys[0].q
        return jnp.mean(q[:, :, 0] ** 2 + q[:, :, 2] ** 2 + 1e-2 * q[:, :, 4] ** 2)

    return loss


def test_gradients_match_finite_differences(db, array):
    base = assemble(array, db, forces=()).with_forces(dof_spring(6, name="spring", stiffness=[0.05, 0.05, 0, 0, 0, 1e-4]))
    load = wave_load(RegularWave(0.03, 1.2, ramp_duration=1.0), db)
    loss = _loss_fn(base, load)
    values = {"damping.quadratic.surge": 4.5, "body.mass": 0.0135, "spring.stiffness.surge": 0.05}
    grad = jax.grad(loss)({k: jnp.asarray(v) for k, v in values.items()})
    for name, v in values.items():
        h = 1e-4 * abs(v)
        up = dict(values, **{name: v + h})
        dn = dict(values, **{name: v - h})
        fd = (float(loss(up)) - float(loss(dn))) / (2 * h)
        assert abs(float(grad[name]) - fd) <= 1e-4 * abs(fd), name


def test_vmap_over_damping_equals_loop(db, array):
    base = assemble(array, db, forces=())
    load = wave_load(RegularWave(0.03, 1.2, ramp_duration=1.0), db)
    loss = _loss_fn(base, load, duration=2.0)
    batch = jnp.array([0.5, 2.0, 8.0])
    batched = jax.vmap(lambda b: loss({"damping.quadratic.surge": b}))(batch)
    looped = np.array([float(loss({"damping.quadratic.surge": b})) for b in batch])
    np.testing.assert_allclose(np.asarray(batched), looped, rtol=1e-10)
    assert np.ptp(looped) > 0  # the damping does change the result


def test_failed_solve_raises_with_advice(db, array):
    model = assemble(array, db, forces=())
    load = wave_load(RegularWave(0.03, 1.2), db)
    with pytest.raises(SimulationError, match="max_steps"):
        simulate(model, load, duration=5.0, settings=SolverSettings(max_steps=10))
    with pytest.raises(ValueError, match="not positive definite"):
        simulate(set_parameters(model, {"body.mass": -0.5}), load, duration=5.0)
    # a NaN that appears during the solve is reported, not returned
    with pytest.raises(SimulationError, match="(non-finite|step size|max_steps)"):
        simulate(set_parameters(model, {"damping.quadratic.heave": float("nan")}), load, duration=2.0)


def test_bad_simulation_input(db, array):
    model = assemble(array, db, forces=())
    with pytest.raises(ValueError, match="duration must be a positive"):
        simulate(model, None, duration=-1.0)
    with pytest.raises(ValueError, match="output times"):
        simulate(model, None, duration=1.0, ts=np.array([0.5, 0.2]))


def test_modal_radiation_has_the_fitted_transfer_function(db, array):
    model = assemble(array, db, forces=())
    fit = radiation_fit(db)
    rad = model.radiation
    a, b, c = (np.asarray(x) for x in (rad.a, rad.b, rad.c))
    w = db.omega[::6]
    k_model = np.stack([c @ np.linalg.solve(1j * wi * np.eye(a.shape[0]) - a, b) for wi in w])
    np.testing.assert_allclose(k_model, fit.transfer(w), rtol=1e-8, atol=1e-10 * np.abs(fit.transfer(w)).max())
    z = jnp.asarray(np.random.default_rng(0).normal(size=rad.order))
    v = jnp.asarray(np.random.default_rng(1).normal(size=model.n_dofs))
    np.testing.assert_allclose(np.asarray(rad.state_derivative(z, v)), a @ np.asarray(z) + b @ np.asarray(v), rtol=1e-12, atol=1e-12)
