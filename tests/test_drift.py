"""Mean wave drift per float (fpvjax.hydro._drift).

Peers and physics: capytaine's far-field (Kochin / momentum) drift is the reference for
the per-float control-surface method (single float, and summed over the 3x2 array);
capytaine's own RAO for the free-floating motions; mirror symmetry of floats 1 and 3;
the short-wave wall limit 1/2 rho g a^2 B of a deep box; Pinkster's pressure
integration on a smooth floating hemisphere.  Meshes are coarse (6-8 mm panels on the
78 mm pontoon) and the periods short (0.2 s, 0.25 s: lambda = 62 mm, 98 mm), where the
drift is a sizeable fraction of 1/2 rho g a^2 B; at tank periods (1 s and longer) it is
below 1e-7 of that and every method is at its noise level.
"""

from __future__ import annotations

import numpy as np
import pytest

from fpvjax.array import Environment, default_array, lattice_array
from fpvjax.hydro._bem import solve_bodies
from fpvjax.hydro._build import rigid_body_inertia
from fpvjax.hydro._drift import free_floating_rao, per_body_mean_drift
from fpvjax.hydro._mesh import float_body

RHO, G = 1000.0, 9.81
DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")


def _float_problem(array, panel, periods, headings_deg):
    env = array.environment
    bodies = [float_body(array, i, panel, lid=False) for i in range(array.n_floats)]
    omegas = 2 * np.pi / np.asarray(periods)
    headings = np.radians(headings_deg)
    raw = solve_bodies(bodies, omegas, headings, water_depth=env.water_depth, rho=env.rho, g=env.g, progress=False, keep_details=True)
    n = 6 * len(bodies)
    inertia, stiffness = np.zeros((n, n)), np.zeros((n, n))
    for i, b in enumerate(bodies):
        s = slice(6 * i, 6 * i + 6)
        inertia[s, s] = rigid_body_inertia(array, i)
        stiffness[s, s] = np.asarray(b.compute_hydrostatic_stiffness(rho=env.rho, g=env.g))
    kw = dict(
        added_mass=raw["added_mass"], radiation_damping=raw["radiation_damping"], froude_krylov=raw["froude_krylov"],
        diffraction=raw["diffraction"], inertia=inertia, stiffness=stiffness, rho=env.rho, g=env.g, water_depth=env.water_depth,
    )
    return dict(raw=raw, bodies=bodies, omegas=omegas, headings=headings, kw=kw)


def _drift(pb, **options):
    return per_body_mean_drift(pb["raw"]["results"], pb["bodies"], pb["omegas"], pb["headings"], **pb["kw"], **options)


@pytest.fixture(scope="module")
def single():
    pb = _float_problem(lattice_array(1, 1), 0.006, (0.2, 0.25), (0.0, 30.0))
    pb["drift"], pb["total"] = _drift(pb)
    return pb


@pytest.fixture(scope="module")
def six():
    pb = _float_problem(default_array(), 0.008, (0.2, 0.25), (0.0,))
    pb["drift"], pb["total"] = _drift(pb)
    return pb


def test_single_float_control_surface_matches_far_field(single):
    # One float alone: the box around it and the far field see the same flow.  Measured
    # on this 6 mm mesh: surge within 0.5 %, sway (30 deg) within 0.3 %, yaw within 1.9 %.
    near, far = single["drift"][:, :, 0], single["total"]
    wall = 0.5 * RHO * G * 0.0483  # 1/2 rho g B: the scale of the drift in short waves
    assert np.all(far[:, :, 0] > 0.1 * wall)  # a sizeable drift, not noise
    np.testing.assert_allclose(near[:, :, 0], far[:, :, 0], rtol=0.01)
    np.testing.assert_allclose(near[:, 1, 1], far[:, 1, 1], rtol=0.01)
    np.testing.assert_allclose(near[:, 1, 2], far[:, 1, 2], rtol=0.03)


def test_array_sum_matches_far_field(six):
    # Sum of the six per-float drifts (each from its own box, clear of its neighbours)
    # against capytaine's far-field drift on the whole array, heading 0.  Measured on
    # the 8 mm mesh: 0.8 % (T = 0.2 s), 0.4 % (T = 0.25 s); 0.4 %, 0.05 % at 4 mm.
    d, far = six["drift"], six["total"]
    np.testing.assert_allclose(d[..., 0].sum(-1), far[..., 0], rtol=0.015)
    scale = np.abs(far[..., 0]).max()
    np.testing.assert_allclose(d[..., 1].sum(-1), 0.0, atol=1e-9 * scale)  # symmetric array


def test_mirror_symmetry_of_floats_1_and_3(six):
    # Floats 1, 3 (and 4, 6) are mirror images about y = 0 at heading 0: equal surge,
    # opposite sway and yaw.  The meshes are exact mirrors, so only round-off remains.
    d = six["drift"]
    scale = np.abs(d).max()
    for a, b in ((0, 2), (3, 5)):
        np.testing.assert_allclose(d[:, :, a, 0], d[:, :, b, 0], rtol=1e-8, atol=1e-10 * scale)
        np.testing.assert_allclose(d[:, :, a, 1:], -d[:, :, b, 1:], rtol=1e-8, atol=1e-10 * scale)
    assert np.all(np.abs(d[:, :, 0, 1]) > 1e-3 * scale)  # and the sway is not trivially zero
    np.testing.assert_allclose(d[:, :, [1, 4], 1:], 0.0, atol=1e-10 * scale)  # centre floats


def test_finite_depth_far_field_against_control_surface():
    # A held float in 15 mm of water at T = 0.4 s (kh = 0.66, finite-depth Green function).
    # The control surface is exact there; capytaine 3.0.0's far-field formula alone is
    # 25 % low (tanh kh = 0.58), the 1 / tanh(kh) Kochin scaling in _far_field restores
    # it: measured within 0.1 % in surge, sway and yaw.  If capytaine fixes its formula,
    # this test fails and the scaling must go.
    pb = _float_problem(lattice_array(1, 1, environment=Environment(water_depth=0.015)), 0.004, (0.4,), (0.0, 30.0))
    pb["kw"]["inertia"] = 1e6 * pb["kw"]["inertia"]  # held still: a large, robust drift
    assert np.isfinite(pb["raw"]["depth_used"]).all()
    d, far = _drift(pb)
    np.testing.assert_allclose(d[:, :, 0, :2], far[..., :2], rtol=0.01, atol=1e-9 * far[..., 0].max())
    np.testing.assert_allclose(d[:, 1, 0, 2], far[:, 1, 2], rtol=0.03)


def test_free_floating_rao_matches_capytaine():
    import capytaine as cpt

    pb = _float_problem(lattice_array(1, 2), 0.008, (0.3, 0.6), (0.0, 45.0))
    kw, raw = pb["kw"], pb["raw"]
    x = free_floating_rao(pb["omegas"], kw["added_mass"], kw["radiation_damping"], kw["froude_krylov"] + kw["diffraction"], kw["inertia"], kw["stiffness"])
    ds = cpt.assemble_dataset([r for r in raw["results"] if np.isfinite(float(r.omega))])
    names = [b.name for b in pb["bodies"]]
    order = [6 * names.index(d.split("__")[0]) + DOFS.index(d.split("__")[1]) for d in ds.radiating_dof.values]
    ds["inertia_matrix"] = (("influenced_dof", "radiating_dof"), kw["inertia"][np.ix_(order, order)])
    ds["hydrostatic_stiffness"] = (("influenced_dof", "radiating_dof"), kw["stiffness"][np.ix_(order, order)])
    ref = cpt.post_pro.rao(ds).transpose("omega", "wave_direction", "radiating_dof").sel(omega=pb["omegas"], wave_direction=pb["headings"])
    # capytaine's e^{-i omega t} RAO is the complex conjugate of fpvjax's
    np.testing.assert_allclose(np.conj(x[:, :, order]), ref.values, rtol=1e-10, atol=1e-12 * np.abs(ref.values).max())


def test_short_wave_limit_of_a_deep_wall_sided_box():
    # A fixed (heavy) 40 x 40 x 40 mm box with a lid, at k B = k d = 10.2: the drift of a
    # wall-sided body in short waves tends to 1/2 rho g a^2 B (total reflection from the
    # upwave face; Faltinsen 1990, eq. 5.38).  At this k B edge diffraction and the
    # 2.5 mm mesh (lambda / 10) leave a few per cent: measured 0.975 (0.962 at 3 mm,
    # 1.012 at 2 mm), so 6 % is the tolerance.
    import capytaine as cpt

    b_, n = 0.04, 16
    hull = cpt.mesh_parallelepiped(size=(b_, b_, b_), center=(0, 0, -b_ / 2), resolution=(n, n, n), missing_sides={"top"}, name="box")
    lid = cpt.mesh_rectangle(size=(b_, b_), resolution=(n, n), center=(0, 0, -1e-5), normal=(0, 0, -1), name="lid")
    body = cpt.FloatingBody(mesh=hull, lid_mesh=lid, dofs=cpt.rigid_body_dofs(rotation_center=(0, 0, 0)), center_of_mass=(0, 0, -b_ / 2), name="box")
    inertia = 1e6 * np.asarray(body.compute_rigid_body_inertia(rho=RHO))  # held still
    stiffness = np.asarray(body.compute_hydrostatic_stiffness(rho=RHO, g=G))
    omegas, headings = np.array([50.0]), np.array([0.0])
    raw = solve_bodies([body], omegas, headings, water_depth=np.inf, rho=RHO, g=G, progress=False, keep_details=True)
    d, far = per_body_mean_drift(
        raw["results"], [body], omegas, headings, added_mass=raw["added_mass"], radiation_damping=raw["radiation_damping"],
        froude_krylov=raw["froude_krylov"], diffraction=raw["diffraction"], inertia=inertia, stiffness=stiffness, rho=RHO, g=G, water_depth=np.inf,
    )
    wall = 0.5 * RHO * G * b_
    assert abs(d[0, 0, 0, 0] / wall - 1.0) < 0.06
    np.testing.assert_allclose(d[0, 0, 0, 0], far[0, 0, 0], rtol=0.005)  # box vs far field


def test_pressure_integration_on_a_floating_hemisphere():
    # Pinkster's near-field pressure integration needs a smooth hull: on a free-floating
    # hemisphere (R = 1 m, 20 x 40 panels) it is 4.7 % (k R = 0.92) and 0.8 % (k R = 1.5)
    # above the far field.  The waterline points' offset into the fluid does not matter
    # (the potential of a source layer is continuous): 0 vs 1 cm changes it by < 0.5 %.
    # (On the box pontoon, with its singular edge velocities, it is 17-25 % high when the
    # float is held and 70 % high when free at T = 0.2 s: hence the control surface.)
    import capytaine as cpt

    mesh = cpt.mesh_sphere(radius=1.0, resolution=(20, 40)).immersed_part()
    body = cpt.FloatingBody(mesh=mesh, dofs=cpt.rigid_body_dofs(rotation_center=(0, 0, 0)), center_of_mass=(0, 0, 0), name="sphere")
    inertia = np.asarray(body.compute_rigid_body_inertia(rho=RHO))
    stiffness = np.asarray(body.compute_hydrostatic_stiffness(rho=RHO, g=G))
    omegas, headings = np.sqrt(G * np.array([0.92, 1.5])), np.array([0.0])
    raw = solve_bodies([body], omegas, headings, water_depth=np.inf, rho=RHO, g=G, progress=False, keep_details=True)
    kw = dict(added_mass=raw["added_mass"], radiation_damping=raw["radiation_damping"], froude_krylov=raw["froude_krylov"],
              diffraction=raw["diffraction"], inertia=inertia, stiffness=stiffness, rho=RHO, g=G, water_depth=np.inf, method="pressure")
    d, far = per_body_mean_drift(raw["results"], [body], omegas, headings, **kw)
    d0, _ = per_body_mean_drift(raw["results"], [body], omegas, headings, waterline_offset=0.0, **kw)
    d1, _ = per_body_mean_drift(raw["results"], [body], omegas, headings, waterline_offset=0.01, **kw)
    np.testing.assert_allclose(d[:, 0, 0, 0], far[:, 0, 0], rtol=0.08)
    np.testing.assert_allclose(d1[:, 0, 0, 0], d0[:, 0, 0, 0], rtol=0.005)


def test_bad_input_is_reported(single):
    import copy

    results, rest = single["raw"]["results"], (single["bodies"], single["omegas"], single["headings"])
    with pytest.raises(ValueError, match="method = 'wamit'"):
        per_body_mean_drift(results, *rest, **single["kw"], method="wamit")
    with pytest.raises(ValueError, match="omegas must be finite and > 0"):
        per_body_mean_drift(results, rest[0], -rest[1], rest[2], **single["kw"])
    with pytest.raises(ValueError, match="Suggested solution: pass every result"):
        per_body_mean_drift([r for r in results if float(r.omega) != rest[1][0]], *rest, **single["kw"])
    stripped = [copy.copy(r) for r in results]
    for r in stripped:
        r.sources = None
    with pytest.raises(ValueError, match="Suggested solution: solve with keep_details=True"):
        per_body_mean_drift(stripped, *rest, **single["kw"])
