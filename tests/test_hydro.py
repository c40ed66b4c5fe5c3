"""Hydrodynamic database against analytic results, symmetry, reciprocity and its cache."""

import logging

import numpy as np
import pytest

from fpvjax.array import default_array, lattice_array
from fpvjax.hydro import (
    HydroDatabase,
    HydroDatabaseError,
    HydroSettings,
    body_rao,
    cache_dir,
    compute_database,
    first_irregular_frequency,
    float_body,
    load_database,
    solve_bodies,
    wavenumber,
)

# Hulme (1982), J. Fluid Mech. 121, 443-463, heave of a floating hemisphere (deep water):
# K = omega^2 a / g, added mass / (rho 2/3 pi a^3), damping / (rho 2/3 pi a^3 omega).
HULME = {0.2: (0.7938, 0.2793), 0.5: (0.5861, 0.3391), 1.0: (0.4284, 0.2484)}


def test_hulme_heaving_hemisphere():
    import capytaine as cpt

    a, g, rho = 1.0, 9.81, 1000.0
    mesh = cpt.mesh_sphere(radius=a, center=(0, 0, 0), resolution=(30, 30)).immersed_part()
    body = cpt.FloatingBody(mesh=mesh, dofs=cpt.rigid_body_dofs(), name="hemisphere")
    ks = np.array(sorted(HULME))
    res = solve_bodies([body], np.sqrt(ks * g / a), [0.0], water_depth=np.inf, rho=rho, g=g, progress=False)
    norm = rho * 2.0 / 3.0 * np.pi * a**3
    for i, k in enumerate(ks):
        am, bb = HULME[k]
        omega = np.sqrt(k * g / a)
        assert res["added_mass"][i, 2, 2] / norm == pytest.approx(am, rel=0.03)
        assert res["radiation_damping"][i, 2, 2] / (norm * omega) == pytest.approx(bb, rel=0.03)


def test_long_wave_limit_of_free_floating_raos():
    arr = lattice_array(1, 1, mooring=False)
    periods = np.array([8.0, 6.0, 5.0])  # kh >= 0.3: capytaine's finite-depth Green function range
    db = compute_database(arr, HydroSettings(panel_size=0.008, omegas=tuple(np.sort(2 * np.pi / periods)),
                                             headings_deg=(0.0,), drift=False), progress=False)
    rao = body_rao(db, 1, 0.0, periods)
    k = wavenumber(2 * np.pi / periods, db.water_depth, db.g)
    np.testing.assert_allclose(np.abs(rao["heave"]), 1.0, rtol=0.01)
    np.testing.assert_allclose(np.abs(rao["pitch"]) / k, 1.0, rtol=0.02)
    # finite depth: horizontal particle excursion / elevation = 1 / tanh(kh)
    np.testing.assert_allclose(np.abs(rao["surge"]) * np.tanh(k * db.water_depth), 1.0, rtol=0.02)


def test_floats_1_and_3_are_mirror_images(db):
    s = np.array([1, -1, 1, -1, 1, -1])  # reflection y -> -y: sway, roll, yaw change sign
    b1, b3 = slice(0, 6), slice(12, 18)
    a1, a3 = db.added_mass[:, b1, b1], db.added_mass[:, b3, b3]
    tol = 1e-6 * np.abs(a1).max()
    np.testing.assert_allclose(a1, a3 * np.outer(s, s)[None], atol=tol)
    np.testing.assert_allclose(db.radiation_damping[:, b1, b1], db.radiation_damping[:, b3, b3] * np.outer(s, s)[None],
                               atol=1e-6 * np.abs(db.radiation_damping[:, b1, b1]).max())
    ih = db.heading_index(0.0)
    f1, f3 = db.excitation[:, ih, b1], db.excitation[:, ih, b3]
    np.testing.assert_allclose(f1, f3 * s[None], atol=1e-6 * np.abs(f1).max())
    assert np.abs(f1[:, 1]).max() > 1e-3 * np.abs(f1[:, 0]).max()  # sway is not trivially zero off the axis


def test_reciprocity_positivity_and_hydrostatics(db, array):
    # Reciprocity to BEM accuracy: measured on the shipped 4 mm database, asymmetry
    # (max |X_ij - X_ji| / max |X|) is < 0.3 % for T >= 0.5 s and < 1.3 % at the shortest periods.
    long = db.period >= 0.5
    for name in ("added_mass", "radiation_damping"):
        x = getattr(db, name)
        asym = np.abs(x - np.transpose(x, (0, 2, 1))).max(axis=(1, 2)) / np.abs(x).max()
        assert asym[long].max() < 0.005, name
        assert asym.max() < 0.02, name
    assert np.all(np.diagonal(db.radiation_damping, axis1=1, axis2=2) >= -1e-6 * db.radiation_damping.max())
    asym_inf = np.abs(db.added_mass_inf - db.added_mass_inf.T).max() / np.abs(db.added_mass_inf).max()
    assert asym_inf < 0.01
    t = array.float_types[0]
    env = array.environment
    assert db.hydrostatic_stiffness[2, 2] == pytest.approx(env.rho * env.g * t.length * t.width, rel=1e-12)
    # the mesh's displaced volume equals the float's mass (to the 1 % the definition allows)
    body = float_body(array, 0, 0.004, lid=False)
    assert env.rho * body.disp_volume == pytest.approx(t.mass, rel=0.01)
    # the exact box hydrostatics agree with capytaine's panel quadrature to its O(h^2) error
    c_cpt = np.asarray(body.compute_hydrostatic_stiffness(rho=env.rho, g=env.g))
    np.testing.assert_allclose(np.diag(c_cpt)[2:5], np.diag(db.hydrostatic_stiffness)[2:5], rtol=0.01)


def test_irregular_frequency_estimate_and_lid_rule(array):
    t = array.float_types[0]
    w = first_irregular_frequency(t)
    assert w == pytest.approx(53.06, rel=1e-3)  # capytaine's estimate for the same box
    assert HydroSettings().omegas[-1] < 0.8 * w  # so the default database needs no lid


TINY = dict(panel_size=0.012, omegas=(5.0, 10.0), headings_deg=(0.0,), drift=False)


def test_cache_hits_misses_and_detects_corruption(monkeypatch, caplog, tmp_path):
    monkeypatch.setenv("FPVJAX_CACHE", str(tmp_path / "cache"))  # empty whatever ran before on this worker
    arr = lattice_array(1, 1, mooring=False)
    settings = HydroSettings(**TINY)
    first = load_database(arr, settings, progress=False)
    files = list(cache_dir().glob("*.nc"))
    assert len(files) == 1
    import fpvjax.hydro._build as build

    calls = []
    real = build.compute_database
    monkeypatch.setattr(build, "compute_database", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = load_database(arr, settings, progress=False)
    assert calls == [] and again.checksum() == first.checksum()  # hit
    load_database(arr, HydroSettings(**dict(TINY, omegas=(5.0, 11.0))), progress=False)
    assert calls == [1]  # changed input: miss
    files[0].write_bytes(files[0].read_bytes()[:200])  # truncate: corrupted
    with caplog.at_level(logging.WARNING):
        rebuilt = load_database(arr, settings, progress=False)
    assert calls == [1, 1] and "rebuilding" in caplog.text
    assert rebuilt.checksum() == first.checksum()
    with pytest.raises(HydroDatabaseError, match="cannot read"):
        HydroDatabase.from_netcdf(files[0].with_suffix(".missing"))


def test_interaction_none_versus_full():
    arr = lattice_array(1, 2, mooring=False)
    base = dict(panel_size=0.008, omegas=(2 * np.pi / 3.0, 2 * np.pi / 0.3), headings_deg=(0.0,), drift=False)
    full = compute_database(arr, HydroSettings(**base), progress=False)
    none = compute_database(arr, HydroSettings(**base, interaction="none"), progress=False)
    # no cross-body terms without interaction, and identical self terms for identical floats
    assert np.all(none.added_mass[:, :6, 6:] == 0.0)
    np.testing.assert_allclose(none.added_mass[:, :6, :6], none.added_mass[:, 6:, 6:])
    heave = np.array([2, 8])
    rel = np.abs(full.excitation[:, 0, heave] - none.excitation[:, 0, heave]) / np.abs(full.excitation[:, 0, heave])
    assert rel[0].max() < 0.05  # long waves (T = 3 s): interaction is weak
    assert rel[1].max() > 0.05  # short waves (T = 0.3 s): the neighbour matters


def test_out_of_range_periods_and_headings_are_refused(db):
    with pytest.raises(HydroDatabaseError, match=r"lie outside the hydrodynamic database's range"):
        body_rao(db, 1, 0.0, [5.0])
    with pytest.raises(HydroDatabaseError, match=r"heading 10\.0 deg is not in the hydrodynamic database"):
        body_rao(db, 1, 10.0, [1.0])
    assert default_array().float_names == db.body_names
