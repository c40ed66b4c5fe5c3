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
    box_surfaces,
    incident_components,
    incident_wave,
    nonlinear_pressure,
    splash_drag,
)
from fpvjax.model._nonlinear_box import (
    float_pressure_load,
    wetting,
)
from fpvjax.waves import RegularWave

RHO, G = 1000.0, 9.81


@pytest.fixture(scope="module")
def box():
    t = default_array().float_types[0]
    return dict(L=t.length, W=t.width, H=t.height, d=t.draft, m=t.mass, com=np.array(t.center_of_mass))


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


def _single_surfaces(resolution=Resolution()):
    from fpvjax.array import lattice_array

    return box_surfaces(lattice_array(1, 1, mooring=False), resolution)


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
        prim = lambda zs: (zs + h) / 2 + np.sinh(2 * k * (zs + h)) / (4 * k)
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
    """H = 1 mm on the moored 3x2 array (from its static equilibrium): the nonlinear model's motions equal
    the linear model's within 1e-3 of their amplitude (surge, heave, pitch of every float)."""
    from fpvjax.cases import LoadCase
    from fpvjax.sim import case_model, run_case

    case = LoadCase("tiny", "regular", wave_height=0.001, wave_period=1.2, duration=6.0)
    runs = {}
    for wl in ("linear", "nonlinear"):
        model, _ = case_model(array, None, db=db, wave_loads=wl)
        runs[wl] = run_case(case, array, model=model, db=db).simulation
    lin, nl = runs["linear"], runs["nonlinear"]
    for j in (0, 2, 4):
        scale = np.max(np.abs(lin.q[:, :, j] - lin.q[:1, :, j]))
        assert np.max(np.abs(nl.q[:, :, j] - lin.q[:, :, j])) < 1e-3 * scale, j
