"""Wind on the panels (mean force, shielding, gust spectra) and a uniform current, as load-case fields."""

import dataclasses
import itertools
import math

import jax.numpy as jnp
import numpy as np
import pytest
from fpv_pairs import pair, pair_db
from scipy.signal import welch

from fpvjax.array import (
    ArrayDefinitionError,
    Panels,
    array_from_dict,
    array_to_dict,
    lattice_array,
)
from fpvjax.cases import case_from_dict
from fpvjax.model import current_drag, model_parameters, panel_wind
from fpvjax.waves import Current, Wind, kaimal_spectrum, npd_spectrum

PANELS = Panels(area=0.003, tilt_deg=15.0, height=0.02, shielding=0.6)


def _pair_with_panels(db, **wind):
    arr, model = pair(db)
    arr = dataclasses.replace(arr, panels=PANELS)
    return arr, model.with_forces(panel_wind(arr, Wind(**wind), duration=100.0))


@pytest.mark.parametrize("heading", [0.0, 180.0])
def test_mean_wind_force_is_half_rho_c_a_u_squared_and_shielded_downwind(db, heading):
    _arr, model = _pair_with_panels(db, speed=8.0, heading_deg=heading)
    wind = model.element("wind")
    loads = np.asarray(wind(0.0, jnp.zeros((2, 6)), jnp.zeros((2, 6)), None, model)[0])
    cn = 1.2 * math.sin(math.radians(15.0))
    cd, cl = cn * math.sin(math.radians(15.0)), -cn * math.cos(math.radians(15.0))
    q = 0.5 * 1.225 * 0.003 * 8.0**2
    front, back = (0, 1) if heading == 0.0 else (1, 0)  # body1 is upwind for heading 0
    sign = math.cos(math.radians(heading))
    np.testing.assert_allclose(loads[front, [0, 2]], [sign * cd * q, cl * q], rtol=1e-6)
    np.testing.assert_allclose(loads[back, [0, 2]], [0.6 * sign * cd * q, 0.6 * cl * q], rtol=1e-6)
    # applied at the panel centre 0.02 m above the waterplane: pitch moment r x F = h F_x
    assert loads[front, 4] == pytest.approx(0.02 * loads[front, 0], rel=1e-12)
    # the float's own motion downwind lowers the relative wind (aerodynamic damping)
    v = jnp.zeros((2, 6)).at[front, 0].set(sign * 1.0)
    moving = np.asarray(wind(0.0, jnp.zeros((2, 6)), v, None, model)[0])
    assert moving[front, 0] == pytest.approx(sign * cd * 0.5 * 1.225 * 0.003 * 7.0**2, rel=1e-6)
    assert {"wind.speed", "wind.drag_coefficient", "wind.lift_coefficient", "wind.shielding"} <= set(model_parameters(model))


def _band_powers(f, s, edges):
    return np.array([np.trapezoid(s[(f >= a) & (f < b)], f[(f >= a) & (f < b)]) for a, b in itertools.pairwise(edges)])


@pytest.mark.parametrize("spectrum", ["kaimal", "npd"])
def test_gust_realisation_has_the_target_spectrum(spectrum):
    """Three hours of gusts at 4 Hz: Welch's estimate (2048 s Hann segments) integrated over four bands from
    0.02 Hz to 0.5 Hz matches the target spectrum within 5 % in every band.  (Below 0.02 Hz three hours hold too
    few Welch segments for 5 %; the realisation's own component powers match the target there too.)"""
    duration, dt = 10800.0, 0.25
    wind = Wind(12.0, spectrum=spectrum, turbulence_intensity=0.12, seed=7, n_components=600, f_min=1e-3, f_max=1.0)
    f, a, ph = wind.components(duration)
    t = np.arange(0.0, duration, dt)
    u = np.zeros_like(t)
    for fk, ak, pk in zip(f, a, ph):
        u += ak * np.cos(2 * np.pi * fk * t + pk)
    fw, sw = welch(u, fs=1 / dt, nperseg=8192)
    edges = np.geomspace(0.02, 0.5, 5)
    fine = np.geomspace(edges[0], edges[-1], 4000)
    target = _band_powers(fine, wind.spectral_density(fine), edges)
    np.testing.assert_allclose(_band_powers(fw, sw, edges), target, rtol=0.05)
    low = np.geomspace(1e-3, 0.02, 4)
    exact = np.array([np.sum(a[(f >= lo) & (f < hi)] ** 2 / 2) for lo, hi in itertools.pairwise(low)])
    np.testing.assert_allclose(exact, _band_powers(np.geomspace(1e-3, 0.02, 4000),
                                                   wind.spectral_density(np.geomspace(1e-3, 0.02, 4000)), low), rtol=0.05)


def test_spectra_formulas():
    # Kaimal integrates to sigma^2 over 0..inf: 4 r int (1 + 6 f r)^(-5/3) df = (4/6) * (3/2) = 1
    f = np.geomspace(1e-7, 1e4, 200001)
    assert np.trapezoid(kaimal_spectrum(f, 10.0, 1.5, 340.2), f) == pytest.approx(1.5**2, rel=2e-3)
    # NPD at f -> 0 is 320 (U0/10)^2 (z/10)^0.45 m^2/s^2/Hz (DNV-RP-C205 eq. 2.3.4)
    assert float(npd_spectrum(1e-30, 20.0, 10.0)) == pytest.approx(320.0 * 4.0, rel=1e-4)


def test_current_mean_force(db):
    arr, model = pair(db)
    cur = current_drag(arr, Current(0.3, heading_deg=30.0), drag_coefficient=1.1)
    loads = np.asarray(cur(0.0, jnp.zeros((2, 6)), jnp.zeros((2, 6)), None, model)[0])
    t = arr.type_of(0)
    ux, uy = 0.3 * math.cos(math.radians(30)), 0.3 * math.sin(math.radians(30))
    np.testing.assert_allclose(loads[0, :2], [0.5 * 1000 * 1.1 * t.width * t.draft * ux**2,
                                              0.5 * 1000 * 1.1 * t.length * t.draft * uy**2], rtol=1e-12)


def test_load_cases_combine_waves_wind_and_current_with_their_own_headings(db):
    case = case_from_dict({"name": "storm", "kind": "irregular", "wave_height": 2.4, "wave_period": 8.0,
                           "heading_deg": 0.0, "wind_speed": 20.0, "wind_heading_deg": 30.0, "wind_spectrum": "npd",
                           "current_speed": 0.6, "current_heading_deg": 60.0, "scale": 25.0})
    assert case.wind_speed == pytest.approx(20.0 / 5.0)  # Froude: velocities scale with sqrt(scale)
    assert case.current().speed == pytest.approx(0.6 / 5.0)
    assert case.wind().heading_deg == 30.0 and case.wind().spectrum == "npd"
    from fpvjax.sim import case_model

    arr = dataclasses.replace(pair(db)[0], panels=PANELS)
    model, _ = case_model(arr, case, db=pair_db(db))
    assert model.element("wind").heading_deg == 30.0 and model.element("current").heading_deg == 60.0
    assert model.element("wind").gust_frequency.shape == (200,)
    calm = case_from_dict({"name": "breeze", "kind": "calm", "wind_speed": 5.0})
    assert not calm.is_wave and calm.wave() is None


def test_panels_round_trip_and_bad_input():
    arr = dataclasses.replace(lattice_array(2, 2, mooring=False), panels=PANELS)
    assert array_from_dict(array_to_dict(arr)) == arr
    with pytest.raises(ArrayDefinitionError, match=r"panels\.shielding must lie in \[0, 1\].*Suggested solution"):
        dataclasses.replace(arr, panels=dataclasses.replace(PANELS, shielding=1.5))
    with pytest.raises(ArrayDefinitionError, match=r"panels\.area must be a positive number"):
        dataclasses.replace(arr, panels=dataclasses.replace(PANELS, area=-1.0))
    with pytest.raises(ValueError, match=r"no \[panels\] table.*Suggested solution"):
        panel_wind(lattice_array(2, 2, mooring=False), Wind(5.0), duration=10.0)
