"""Nonlinear hydrostatics, Froude-Krylov and splash-zone drag on the instantaneous wetted surface (issue 20).

Every test checks a number: the analytic buoyancy of a clipped box, capytaine's hydrostatics and
Froude-Krylov force, the analytic Wheeler-stretched pressure and drag integrals, Pinkster's
second-order mean force, energy conservation, finite differences, and the linear model.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.array import default_array
from fpvjax.model import (
    Resolution,
    assemble,
    box_surfaces,
    incident_components,
    incident_wave,
    nonlinear_pressure,
    splash_drag,
)
from fpvjax.model._nonlinear_box import (
    float_pressure_load,
    hydrostatic_energy,
    pressure_loads,
    wetting,
)
from fpvjax.waves import RegularWave

RHO, G = 1000.0, 9.81


@pytest.fixture(scope="module")
def box():
    t = default_array().float_types[0]
    return {"L": t.length, "W": t.width, "H": t.height, "d": t.draft, "m": t.mass, "com": np.array(t.center_of_mass)}


def _clip(poly, a, b, c):
    """Sutherland-Hodgman: the part of polygon ``poly`` (n, 2) where a u + b v + c <= 0."""
    out = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        fp, fq = a * p[0] + b * p[1] + c, a * q[0] + b * q[1] + c
        if fp <= 0:
            out.append(p)
        if fp * fq < 0:
            out.append(p + (q - p) * fp / (fp - fq))
    return np.array(out)


def _area_centroid(poly):
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    area = 0.5 * cr.sum()
    return area, np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6 * area)


def _analytic_static(box, heave, angle, axis):
    """Exact buoyancy force and moment of the box heaved by ``heave`` and rotated by ``angle`` about ``axis``
    ('pitch': y, 'roll': x): the body-frame section clipped by the plane z_global = 0, times the other side."""
    span, depth = (box["L"], box["W"]) if axis == "pitch" else (box["W"], box["L"])
    rect = np.array([[-span / 2, -box["d"]], [span / 2, -box["d"]], [span / 2, box["H"] - box["d"]],
                     [-span / 2, box["H"] - box["d"]]])
    c, s = np.cos(angle), np.sin(angle)
    # z_global of body point (u, w): heave - s u + c w (pitch, u = x); heave + s u + c w (roll, u = y)
    su = -s if axis == "pitch" else s
    area, (uc, wc) = _area_centroid(_clip(rect, su, c, heave))
    fz = RHO * G * area * depth - box["m"] * G
    # lever arms in the global frame: the buoyancy centre and the centre of mass
    if axis == "pitch":
        xb = c * uc + s * wc
        xg = c * box["com"][0] + s * box["com"][2]
        return fz, -xb * RHO * G * area * depth + xg * box["m"] * G
    yb = c * uc - s * wc
    yg = c * box["com"][1] - s * box["com"][2]
    return fz, yb * RHO * G * area * depth - yg * box["m"] * G


def _single_surfaces(resolution=None):
    from fpvjax.array import lattice_array

    return box_surfaces(lattice_array(1, 1, mooring=False), resolution or Resolution())


@pytest.mark.parametrize("heave, angle, axis, n_width", [
    (-0.001, np.radians(15.0), "pitch", 4), (0.001, np.radians(-16.0), "pitch", 4),
    (-0.002, np.radians(20.0), "roll", 16), (0.0, np.radians(35.0), "roll", 16)])
def test_static_buoyancy_at_large_offsets_matches_clipped_box(box, heave, angle, axis, n_width):
    """Keel partly out of the water and deck edge under it (|angle| > atan((H - d)/(span/2))): heave force and
    pitch/roll moment within 0.5 % of the exact clipped-box buoyancy (with the weight).

    Pitch is exact to round-off at the default resolution (the keel lines run along x and are cut
    exactly); roll cuts the keel lines across, and its kinks need 16 stations across the width for
    0.5 % (4 give 3 %, 8 give 1.2 % at 20 deg): head seas, the reference cases, do not roll."""
    s = _single_surfaces(Resolution(n_width=n_width))
    q = np.zeros(6)
    q[2] = heave
    q[4 if axis == "pitch" else 3] = angle
    f = np.asarray(float_pressure_load(s, 0, jnp.asarray(q), None, 0.0, RHO, G))
    fz, m = _analytic_static(box, heave, angle, axis)
    deck, keel, _ = (float(x[0]) for x in wetting(s, jnp.asarray(q)[None], None, 0.0))
    assert deck > 0.0 and keel < 1.0  # the case is what it claims: deck edge immersed, keel edge emerged
    assert f[2] == pytest.approx(fz, rel=5e-3)
    assert f[4 if axis == "pitch" else 3] == pytest.approx(m, rel=5e-3)
    # buoyancy in calm water is vertical: no horizontal force
    assert abs(f[0]) + abs(f[1]) < 1e-3 * box["m"] * G  # calm-water buoyancy is vertical (to the quadrature error)


def test_small_offsets_recover_the_database_stiffness(db):
    """C_p = -dF/dq at rest equals capytaine's hydrostatic stiffness (1e-6 of its largest entry), and the
    finite-offset force at 1e-4 m / 1e-3 rad is -C q within 1e-3 relative."""
    element = nonlinear_pressure(default_array())
    cdb = np.asarray(db.hydrostatic_stiffness)[:6, :6]
    cp = np.asarray(element.stiffness[0])
    assert np.max(np.abs(cp - cdb)) < 1e-6 * np.max(np.abs(cdb))
    q = jnp.array([0.0, 0.0, 1e-4, 1e-3, -1e-3, 0.0])
    f = np.asarray(float_pressure_load(element.surfaces, 0, q, None, 0.0, RHO, G) - element.offset[0])
    lin = -cdb @ np.asarray(q)
    for j in (2, 3, 4):
        assert f[j] == pytest.approx(lin[j], rel=1e-3)


def test_linear_froude_krylov_matches_capytaine(db):
    """The quadrature's mean-surface Froude-Krylov force equals capytaine's (the database's) within 1 % in
    surge, heave and pitch at three periods: the nonlinear load's linear limit is the database's."""
    array = default_array()
    for period in (0.9, 1.2, 1.55):
        _, fk = incident_components(RegularWave(0.01, period), db, array)
        mine = (np.asarray(fk.force_re) + 1j * np.asarray(fk.force_im))[0] / 0.005
        ref = db.interp("froude_krylov", np.array([2 * np.pi / period]))[0, db.heading_index(0.0)]
        for j in (0, 2, 4):
            assert abs(mine[j] - ref[j]) < 0.01 * abs(ref[j]), (period, j, mine[j], ref[j])


def test_wheeler_pressure_on_a_wall_matches_analytic():
    """The force on a fixed vertical wall from keel to the instantaneous surface, Wheeler-stretched
    (deep-water limit of the finite-depth profile, z' = h (z - eta)/(h + eta)), equals the closed form
    rho g [eta (1 + eta/h)(1 - e^{k z'(-d)})/k + (d^2 - eta^2)/2] per unit width within 1e-6, in crest and trough;
    the extrapolated pressure gives rho g [eta (1 - e^{-kd})/k + eta^2/2 + d^2/2] (hydrostatic above z = 0)."""
    a, period, d, h = 0.02, 1.2, 0.03, 50.0
    omega = 2 * np.pi / period
    for stretching in ("wheeler", "extrapolation"):
        wave = incident_wave([omega], [a], heading_deg=0.0, water_depth=h, g=G, ramp_duration=0.0, stretching=stretching)
        k = float(wave.wavenumber[0])
        for phase_t in (0.0, 0.5 * period):  # crest, trough at x = 0
            eta = float(wave.elevation(phase_t, jnp.zeros(2)))
            top = max(eta, -d)
            x, w = np.polynomial.legendre.leggauss(40)
            numeric = 0.0
            for lo, hi in ((-d, min(top, 0.0)), (0.0, max(top, 0.0))):  # split at z = 0 (the extrapolation's kink)
                z = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
                pts = jnp.stack([jnp.zeros_like(z), jnp.zeros_like(z), jnp.asarray(z)], axis=-1)
                numeric += 0.5 * (hi - lo) * np.sum(w * (np.asarray(wave.pressure(phase_t, pts)) - z))
            if stretching == "wheeler":
                zk = -h * (d + eta) / (h + eta)  # the keel's stretched depth; dz = (1 + eta/h) dz'
                exact = eta * (1 + eta / h) * (1 - np.exp(k * zk)) / k + (d**2 - eta**2) / 2
            elif eta > 0:  # crest: linear theory below z = 0, hydrostatic from 0 to eta
                exact = eta * (1 - np.exp(-k * d)) / k + d**2 / 2 + eta**2 / 2
            else:  # trough: linear theory below z = 0 up to eta
                exact = eta * (np.exp(k * eta) - np.exp(-k * d)) / k + (d**2 - eta**2) / 2
            assert numeric == pytest.approx(exact, rel=1e-6), (stretching, phase_t)


def _splash_reference(a, period, h, d, freeboard, length, width, cd, n=4000):
    """Mean surge drag on the two walls normal to x of a fixed box, wet from the keel to the surface or
    the deck (closed-form depth integral of the Wheeler-stretched u|u|, numerical mean over one period)."""
    from fpvjax.hydro import wavenumber

    omega = 2 * np.pi / period
    k = float(wavenumber(omega, h, G))
    t = np.arange(n) * period / n
    total = np.zeros(n)
    for xw, sign in ((0.5 * length, 1.0), (-0.5 * length, -1.0)):
        th = omega * t - k * xw
        eta = a * np.cos(th)
        zk = -h * (d + eta) / (h + eta)  # stretched depth of the keel
        ztop = h * (np.minimum(eta, freeboard) - eta) / (h + eta)  # ... and of the wet top (surface or deck edge)
        def prim(zs):
            return (zs + h) / 2 + np.sinh(2 * k * (zs + h)) / (4 * k)
        depth_integral = (1 + eta / h) * (prim(ztop) - prim(zk)) / np.sinh(k * h) ** 2
        uu = (omega * a) ** 2 * np.cos(th) * np.abs(np.cos(th)) * depth_integral
        total += np.where(eta > -d, 0.25 * RHO * cd * width * uu, 0.0)  # a wall with its keel above the trough is dry
    return total.mean()


@pytest.mark.parametrize("height, period", [(0.045, 1.2), (0.08, 1.59)])
def test_splash_zone_drag_mean_matches_analytic(box, height, period):
    """A fixed float in a regular wave: the time-mean surge force of the splash-zone drag (walls wet from
    keel to the local surface, or to the deck where the crest overtops it, Wheeler-stretched velocity) equals
    the analytic trough-to-crest integral of rho/4 C_d u|u| over the two walls within 2 %; the drag on a
    linear mean-position strip (keel to z = 0) would have zero mean."""
    from fpvjax.array import lattice_array
    from fpvjax.model import WaveField

    h, cd = 2.245, 1.3
    arr = lattice_array(1, 1, mooring=False)
    wave = incident_wave([2 * np.pi / period], [0.5 * height], heading_deg=0.0, water_depth=h, g=G, ramp_duration=0.0)
    element = splash_drag(arr, drag_coefficient=cd)
    element = type(element)(**{**{f: getattr(element, f) for f in ("name", "drag_coefficient", "current_speed",
                                                                     "surfaces", "current_heading_deg")},
                               "drive": WaveField(incident=wave, froude_krylov=None)})
    model = type("M", (), {"rho": RHO})()
    ts = jnp.arange(2000) * period / 2000
    zero = jnp.zeros((1, 6))
    fx = jax.vmap(lambda t: element(t, zero, zero, None, model)[0][0, 0])(ts)
    ref = _splash_reference(0.5 * height, period, h, box["d"], box["H"] - box["d"], box["L"], box["W"], cd)
    assert ref > 0  # downwave
    assert float(jnp.mean(fx)) == pytest.approx(ref, rel=0.02)


def _sim(model, wave, db, duration, ts=None, rtol=1e-8):
    """Simulate ``model`` from rest in ``wave`` with the wave field bound (run_case's path without statics)."""
    from fpvjax.model import bind_wave_field
    from fpvjax.sim import SolverSettings, simulate
    from fpvjax.waves import wave_load

    model = bind_wave_field(model, wave, db, default_array(), duration + 1.0)
    sim = simulate(model, wave_load(wave, db), duration=duration, ts=ts,
                   settings=SolverSettings(rtol=rtol, atol=rtol * 1e-3))
    return model, sim


@pytest.mark.slow
def test_small_amplitude_limit_is_the_linear_model(db, array):
    """The 3x2 floats held by soft horizontal springs (no mooring pretension, so both models linearise about
    the same rest state) in H = 1 mm and 0.5 mm waves, T = 1.2 s: the nonlinear model's heave equals the
    linear model's within 1e-3 of its amplitude at 1 mm, and the difference of every motion is second
    order: it halves with the wave height (ratio 2 within 5 %), so the linear model is the exact limit.

    Measured: relative differences at H = 1 mm of 1.0e-2 (surge), 6.3e-4 (heave), 1.6e-3 (pitch).  The
    surge difference is the largest because the first-order surge force on a 3.6 mm draft is small next
    to the second-order waterline force (their ratio is about a/d, not k a).  With the mooring the static
    offsets (the lines' vertical pull) move the nonlinear model's linearisation point off the nominal
    draft, and the two models then differ at first order - physics, not a defect (docs/nonlinear-waves.md).
    """
    from fpvjax.cases import LoadCase
    from fpvjax.model import dof_spring
    from fpvjax.sim import run_case

    base = assemble(array, db, forces=(dof_spring(6, stiffness=[2.0, 2.0, 0.0, 0.0, 0.0, 0.01]),))
    models = {"linear": base, "nonlinear": base.with_forces(nonlinear_pressure(array))}
    rel = {}
    for height in (0.001, 0.0005):
        case = LoadCase("tiny", "regular", wave_height=height, wave_period=1.2, duration=6.0)
        sims = {wl: run_case(case, array, model=m, db=db).simulation for wl, m in models.items()}
        for j in (0, 2, 4):
            lin, nl = sims["linear"].q[:, :, j], sims["nonlinear"].q[:, :, j]
            rel[height, j] = np.max(np.abs(nl - lin)) / np.max(np.abs(lin))
    assert rel[0.001, 2] < 1e-3
    for j in (0, 2, 4):
        assert rel[0.001, j] / rel[0.0005, j] == pytest.approx(2.0, rel=0.05), (j, rel[0.001, j], rel[0.0005, j])


def _single_float(db, forces=(), damping=None):
    """One reference float at the origin without radiation memory: rigid mass + the database's A_inf and C of
    float 1 (a light model for the dynamic checks; the 3x2 runs are in the slow tests and the benchmark).
    A_inf is symmetrised: capytaine's is symmetric to 5e-5 of its largest entry, and with a non-symmetric
    mass matrix 1/2 v^T M v is not the conserved kinetic energy (that alone gives a 3e-5 energy error)."""
    from fpvjax.array import lattice_array
    from fpvjax.model import Model, Radiation

    arr = lattice_array(1, 1, mooring=False)
    t = arr.float_types[0]
    a_inf = np.asarray(db.added_mass_inf)[:6, :6]
    empty = jnp.zeros((0,))
    return arr, Model(body_names=("body1",), body_position=jnp.zeros((1, 3)), body_mass=jnp.array([t.mass]),
                      body_com=jnp.asarray([t.center_of_mass]), body_inertia=jnp.asarray([t.inertia]),
                      added_mass_inf=jnp.asarray(0.5 * (a_inf + a_inf.T)), added_mass_scale=jnp.asarray(1.0),
                      hydrostatic_stiffness=jnp.asarray(np.asarray(db.hydrostatic_stiffness)[:6, :6]),
                      radiation=Radiation(pair_sigma=empty, pair_omega=empty, real_poles=empty, b=jnp.zeros((0, 6)),
                                          c=jnp.zeros((6, 0))),
                      damping_linear=jnp.zeros((1, 6)) if damping is None else jnp.asarray(damping, dtype=float)[None],
                      damping_quadratic=jnp.zeros((1, 6)), forces=tuple(forces), rho=jnp.asarray(RHO), g=jnp.asarray(G))


def _fk_load(arr, db, wave):
    """The single float's linear Froude-Krylov load (its excitation without diffraction) and the wave field."""
    from fpvjax.model import WaveField

    inc, fk = incident_components(wave, db, arr)
    return fk, WaveField(incident=inc, froude_krylov=fk)


def _bind(model, field):
    import equinox as eqx

    for k, e in enumerate(model.forces):
        if hasattr(e, "drive"):
            model = eqx.tree_at(lambda m, k_=k: m.forces[k_].drive, model, field, is_leaf=lambda x: x is None)
    return model


@pytest.mark.slow
@pytest.mark.parametrize("heave, pitch_deg, tolerance", [(0.001, 3.0, 1e-6), (0.002, 6.0, 1e-5)])
def test_energy_is_conserved_by_the_nonlinear_hydrostatics(db, heave, pitch_deg, tolerance):
    """Undamped, no waves, no radiation memory, released from heave and pitch: kinetic + hydrostatic energy
    (linear C q part + the element's potential) is conserved over 10 s within 1e-6 of its initial value
    while the keel stays wet (1 mm, 3 deg: measured 6.0e-7), and within 1e-5 when the keel corners leave
    the water every swing (2 mm, 6 deg: measured 2.6e-6, the same at rtol 1e-12: the force's slope jumps
    each time the waterline crosses a keel edge, and an explicit solver's error there does not shrink
    with the tolerance as it does on smooth stretches).  Pitch-only rotation: the angle rate is the
    angular velocity.  The power balance v^T M a = -dV/dt holds to round-off at any state (the energy's
    gradient is the element's force), so what is left is the solver's error."""
    from fpvjax.sim import SolverSettings, simulate

    arr, model = _single_float(db)
    element = nonlinear_pressure(arr)
    model = model.with_forces(element)
    q0 = np.zeros((1, 6))
    q0[0, 2], q0[0, 4] = heave, np.radians(pitch_deg)
    sim = simulate(model, None, duration=10.0, q0=q0, ts=np.linspace(0, 10, 201),
                   settings=SolverSettings(rtol=1e-11, atol=1e-14))
    c = np.asarray(element.stiffness[0])
    f0 = np.asarray(element.offset[0])
    mt = np.asarray(model.total_mass_matrix())
    cdb = np.asarray(model.hydrostatic_stiffness)

    def energy(q, v):
        qj = jnp.asarray(q[0])
        pot_el = hydrostatic_energy(element.surfaces, 0, qj, RHO, G) - hydrostatic_energy(element.surfaces, 0, jnp.zeros(6),
                                                                                          RHO, G)
        pot_el = float(pot_el) + f0 @ q[0] - 0.5 * q[0] @ c @ q[0]
        return 0.5 * v[0] @ mt @ v[0] + 0.5 * q[0] @ cdb @ q[0] + pot_el

    e = np.array([energy(sim.q[i], sim.v[i]) for i in range(0, 201, 10)])
    assert abs(hydrostatic_energy(element.surfaces, 0, jnp.asarray(q0[0]), RHO, G)) > 0  # the potential is not trivial
    assert np.max(np.abs(sim.q[:, 0, 4])) > np.radians(0.9 * pitch_deg)  # it kept swinging
    assert np.max(np.abs(e - e[0])) < tolerance * abs(e[0])


@pytest.mark.slow
def test_gradients_match_finite_differences_and_vmap_equals_loop(db):
    """d(mean heave^2 + pitch^2)/d(blend, C_d) by reverse and forward mode within 1e-4 of central differences,
    and a vmap over three blends equals the loop (to 1e-12)."""
    from fpvjax.model import set_parameters
    from fpvjax.sim import SolverSettings
    from fpvjax.sim._simulate import solve

    arr, model = _single_float(db, damping=[0.0, 0.0, 0.02, 1e-5, 1e-5, 0.0])
    wave = RegularWave(0.03, 1.2)
    fk, field = _fk_load(arr, db, wave)
    model = _bind(model.with_forces(nonlinear_pressure(arr, blend=0.5), splash_drag(arr, drag_coefficient=1.0)), field)
    ts = jnp.linspace(0.0, 4.0, 81)
    y0 = model.initial_state()

    def loss(x, adjoint="recursive"):
        m = set_parameters(model, {"wave_loads.pressure.blend": x[0], "wave_loads.splash.drag_coefficient": x[1]})
        (ys,), _, _ = solve(m, fk, y0, (ts,), 4.0, SolverSettings(rtol=1e-10, atol=1e-13, adjoint=adjoint), 20000)
        return jnp.mean(ys.q[:, 0, 2] ** 2 + ys.q[:, 0, 4] ** 2)

    x = jnp.array([0.5, 1.0])
    g_rev = np.asarray(jax.grad(loss)(x))
    g_fwd = np.asarray(jax.jacfwd(lambda x: loss(x, "forward"))(x))
    h = 1e-4
    fd = np.array([(float(loss(x + h * e)) - float(loss(x - h * e))) / (2 * h) for e in np.eye(2)])
    for g in (g_rev, g_fwd):
        assert np.allclose(g, fd, rtol=1e-4, atol=1e-4 * np.max(np.abs(fd)))
    blends = jnp.array([0.0, 0.5, 1.0])
    batched = jax.vmap(lambda b: loss(jnp.array([b, 1.0])))(blends)
    looped = np.array([float(loss(jnp.array([b, 1.0]))) for b in blends])
    assert np.allclose(np.asarray(batched), looped, rtol=1e-12, atol=0)


def _pinkster_mean_surge(a, omega, k, h, x1, x3, x5, length, width, draft, n=48):
    """Frequency-domain second-order mean surge force on a box from the incident-wave pressure alone
    (Pinkster 1980's terms with the incident potential only), from complex first-order motions
    (surge x1, heave x3, pitch x5 about the waterplane centre), head seas, the box at the origin:

    * I, relative waterline: -1/2 rho g W sum_walls n_x <zeta_r^2>, zeta_r = eta - x3 + x5 x_w;
    * III, motion through the pressure gradient: -W sum_walls n_x int <dX . grad p_I> dz over the mean wall,
      dX = (x1 + x5 z, 0, x3 - x5 x_w);
    * IV, rotation of the first-order keel force: <x5 F_z1>, F_z1 = W int [p_I - rho g (x3 - x5 x)] dx.

    The quadratic-velocity term vanishes for a box in one regular wave (|grad Phi_I|^2 is the same on the
    two walls) and is not in a linear-pressure model anyway; the hydrostatic second-order terms cancel
    between the walls (symmetric box)."""
    zg, wg = np.polynomial.legendre.leggauss(n)
    z = 0.5 * draft * (zg - 1.0)
    wz = 0.5 * draft * wg
    f = np.cosh(k * (z + h)) / np.cosh(k * h)
    fs = np.sinh(k * (z + h)) / np.cosh(k * h)
    total = 0.0
    for xw in (0.5 * length, -0.5 * length):
        nx = np.sign(xw)
        e = np.exp(-1j * k * xw)
        zeta = a * e - x3 + x5 * xw
        total += -0.5 * RHO * G * width * nx * 0.5 * abs(zeta) ** 2
        px = -1j * k * RHO * G * a * f * e
        pz = RHO * G * a * k * fs * e
        dx, dz = x1 + x5 * z, x3 - x5 * xw
        total += -width * nx * np.sum(wz * 0.5 * np.real(dx * np.conj(px) + dz * np.conj(pz)))
    xg = 0.5 * length * zg
    wx = 0.5 * length * wg
    p1 = RHO * G * a * (np.cosh(k * (h - draft)) / np.cosh(k * h)) * np.exp(-1j * k * xg) - RHO * G * (x3 - x5 * xg)
    fz1 = width * np.sum(wx * p1)
    return total + 0.5 * np.real(x5 * np.conj(fz1))


def _first_harmonic(t, x, omega):
    basis = np.stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)], axis=1)
    c, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return c[0] - 1j * c[1]


@pytest.mark.slow
@pytest.mark.parametrize("period", [0.9, 1.2, 1.55])
def test_second_order_mean_force_matches_pinkster(db, box, period):
    """A float held in surge, sway and yaw by stiff springs, free in heave and pitch (linear damping, no memory),
    in a regular wave (H = 2 mm): the time-domain mean surge force of the nonlinear pressure load equals
    Pinkster's second-order mean force from the incident pressure and the run's own first-order motions
    within 3 %."""
    from fpvjax.model import dof_spring
    from fpvjax.sim import SolverSettings, simulate

    spring = dof_spring(1, stiffness=[50.0, 50.0, 0.0, 0.0, 0.0, 0.05])
    arr, model = _single_float(db, (spring,), damping=[0.0, 0.0, 0.4, 1e-4, 2e-4, 0.0])
    wave = RegularWave(0.002, period)
    fk, field = _fk_load(arr, db, wave)
    model = _bind(model.with_forces(nonlinear_pressure(arr)), field)
    n_per, n_win = 64, 5
    duration = round(12 * period, 6)
    ts = duration - n_win * period + np.arange(n_win * n_per) * period / n_per
    sim = simulate(model, fk, duration=duration, ts=ts, settings=SolverSettings(rtol=1e-10, atol=1e-13))
    element = model.element("wave_loads.pressure")
    fx = jax.vmap(lambda t, q: element(t, q, q * 0, None, model)[0][0, 0])(jnp.asarray(ts), jnp.asarray(sim.q))
    td = float(jnp.mean(fx))
    omega = 2 * np.pi / period
    x1, x3, x5 = (_first_harmonic(ts, sim.q[:, 0, j], omega) for j in (0, 2, 4))
    k = float(field.incident.wavenumber[0])
    fd = _pinkster_mean_surge(0.001, omega, k, db.water_depth, x1, x3, x5, box["L"], box["W"], box["d"])
    assert abs(td - fd) < 0.03 * abs(fd), (period, td, fd)


def _stokes_drift(a, omega, k, h):
    """Surface Stokes drift of a linear wave, omega k a^2 cosh(2kh) / (2 sinh^2 kh) [m/s] (Dean & Dalrymple 1991)."""
    return omega * k * a**2 * np.cosh(2 * k * h) / (2 * np.sinh(k * h) ** 2)


def free_drift(db, array, height=0.1, period=1.55, duration=15.0):
    """Mean surge velocity of each float of the unmoored, unconnected 3x2 array over the last 5 periods, for the
    linear and the nonlinear model, and the wave's surface Stokes drift."""
    from fpvjax.cases import LoadCase
    from fpvjax.hydro import wavenumber
    from fpvjax.sim import run_case

    base = assemble(array, db, forces=())  # the floats alone: no ropes, no mooring
    case = LoadCase("drift", "regular", wave_height=height, wave_period=period, duration=duration)
    out = {}
    for wl, m in (("linear", base), ("nonlinear", base.with_forces(nonlinear_pressure(array)))):
        sim = run_case(case, array, model=m, db=db, from_rest=False).simulation
        window = sim.t >= duration - 5 * period - 1e-9
        t, x = sim.t[window], sim.q[window][:, :, 0]
        out[wl] = (x[-1] - x[0]) / (t[-1] - t[0])
    omega = 2 * np.pi / period
    out["stokes"] = _stokes_drift(0.5 * height, omega, float(wavenumber(omega, db.water_depth, db.g)), db.water_depth)
    return out


@pytest.mark.slow
def test_free_floats_drift_downwave_at_or_above_the_stokes_drift(db, array):
    """Unmoored floats in a steep long wave (H = 0.1 m, T = 1.55 s, H/lambda = 0.027) drift downwave.

    The analysis: a float much smaller than the wavelength and as heavy as the water it displaces is
    loaded by the pressure gradient at its instantaneous position (nonlinear Froude-Krylov) plus an
    added-mass reaction, so to leading order it moves with the water particles around it and drifts at
    least at their Lagrangian mean velocity, the Stokes drift u_s; finite-size floaters drift at or above
    it (the wave-slope and waterline forces grow with size and steepness).  Nothing in this inviscid
    model damps a steady drift (radiation damping vanishes at zero frequency; viscous drag is a library
    effect, off here), so the second-order mean force keeps pushing: the floats surf well above u_s
    (measured 67-127 u_s over the last five periods of 15 s) but cannot outrun the wave, whose phase
    speed c bounds a drift driven by the wave alone.  The linear model has no mean horizontal load (its
    Newman drift is about 1 uN here): measured 0.11-0.32 u_s, what the start-up ramp leaves.
    Asserted: u_s < U_nonlinear < c for every float; |U_linear| < 0.5 u_s."""
    d = free_drift(db, array)
    us = d["stokes"]
    c = 1.55 * 9.81 / (2 * np.pi) * 1.001  # deep-water phase speed g T / 2 pi (kh = 3.3; tanh kh = 0.997)
    assert np.all(d["nonlinear"] > us) and np.all(d["nonlinear"] < c), (d, us, c)
    assert np.all(np.abs(d["linear"]) < 0.5 * us), (d, us)


def test_quadrature_convergence_in_a_steep_wave():
    """WR10's wave (H = 0.255 m, T = 1.55 s) at 16 phases, the float heaved 20 mm and pitched 10 deg off the
    wave-following attitude (keel partly dry, deck partly wet at some phases): the default resolution's
    surge and heave force and pitch moment are within 1e-3 of a 32 x 16 x 6 reference (scaled by the largest
    value over the phases; measured 2e-8, 2e-7, 2.2e-4: in head seas the keel lines are cut exactly and the
    two points along each line carry the error), and one point per line is worse.  (Stations across the
    width matter in roll only: test_static_buoyancy_at_large_offsets_matches_clipped_box.)"""
    omega = 2 * np.pi / 1.55
    wave = incident_wave([omega], [0.1275], heading_deg=0.0, water_depth=2.245, g=G, ramp_duration=0.0)
    fine = _single_surfaces(Resolution(32, 16, 6))
    default = _single_surfaces()
    coarse = _single_surfaces(Resolution(8, 4, 1))
    k = float(wave.wavenumber[0])

    def loads(s):
        out = []
        for ph in np.linspace(0, 2 * np.pi, 16, endpoint=False):
            t = ph / omega
            eta = 0.1275 * np.cos(ph)
            slope = 0.1275 * k * np.sin(ph)  # d eta / dx at x = 0
            q = jnp.array([0.0, 0.0, eta + 0.02 * np.cos(2 * ph), 0.0, -np.arctan(slope) + np.radians(10.0) * np.sin(ph), 0.0])
            out.append(np.asarray(pressure_loads(s, q[None], wave, t, RHO, G)[0]))
        return np.array(out)

    ref, got, bad = loads(fine), loads(default), loads(coarse)
    def err(x, j):
        return np.max(np.abs(x[:, j] - ref[:, j])) / np.max(np.abs(ref[:, j]))
    assert max(err(got, 0), err(got, 2), err(got, 4)) < 1e-3, (err(got, 0), err(got, 2), err(got, 4))
    assert err(bad, 0) + err(bad, 2) + err(bad, 4) > err(got, 0) + err(got, 2) + err(got, 4)


def test_wave_loads_switch_and_bad_input(array, db):
    """One switch: 'linear' adds nothing, 'nonlinear' the pressure element (blend 1, a named parameter); an
    unknown setting is refused with a suggested solution; the CLI's --wave-loads gives the same elements."""
    import argparse

    from fpvjax.cli._common import wave_load_elements_from
    from fpvjax.model import model_parameters, wave_load_elements

    assert wave_load_elements(array, "linear") == ()
    (element,) = wave_load_elements(array, "nonlinear")
    assert element.name == "wave_loads.pressure" and float(element.blend) == 1.0
    with pytest.raises(ValueError, match="Suggested solution: use one of"):
        wave_load_elements(array, "second-order")
    (cli_element,) = wave_load_elements_from(argparse.Namespace(wave_loads="nonlinear"), array)
    assert cli_element.name == "wave_loads.pressure"
    model = assemble(array, db, forces=(element,))
    assert "wave_loads.pressure.blend" in model_parameters(model)
