"""Large arrays: neighbourhood interaction against full interaction, per-float radiation, cost scaling.

BEM solves here are deliberately tiny (12 mm panels, 59 per float, 8 frequencies):
the tests check the interaction model and the structure of the time-domain model,
not mesh convergence; the 4x4 study at 8 mm is ``benchmarks/large_arrays.py``.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.array import ArrayDefinition, Float, default_array, lattice_array
from fpvjax.hydro import (
    HydroSettings,
    body_rao,
    cache_key,
    cluster_array,
    compute_database,
    expand_cluster,
    lattice_of,
    load_database,
    neighbourhood_pieces,
    position_classes,
    shipped_database,
)
from fpvjax.model import PieceRadiation, State, assemble, dof_spring
from fpvjax.model._piece_fit import assembled_transfer, dof_scale, passivity_margin
from fpvjax.sim import SolverSettings, simulate
from fpvjax.waves import RegularWave, wave_load

OMEGAS = tuple(float(w) for w in np.linspace(2 * np.pi / 3.0, 2 * np.pi / 0.3, 8))
SMALL = dict(panel_size=0.012, omegas=OMEGAS, headings_deg=(0.0, 90.0), drift=False)
HOLD_K = np.array([0.5, 0.5, 0.0, 0.0, 0.0, 1e-3])  # weak horizontal spring [N/m, N m/rad]
HOLD_C = np.array([0.05, 0.05, 0.0, 0.0, 0.0, 1e-4])


@pytest.fixture(scope="module")
def bem(tmp_path_factory):
    """Full-interaction databases of a 2x4 lattice and of the 2x3 lattice, and the 2x4's 2x3
    cluster, in the session's test cache (so the neighbourhood build below finds its cluster)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FPVJAX_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
        arr = lattice_array(2, 4, mooring=False)
        out = {
            "array": arr,
            "full": compute_database(arr, HydroSettings(**SMALL), progress=False),
            "cluster": load_database(cluster_array(arr), HydroSettings(**SMALL), progress=False),
            "full_2x3": compute_database(lattice_array(2, 3, mooring=False), HydroSettings(**SMALL), progress=False),
        }
        out["neighbourhood"] = load_database(arr, HydroSettings(**SMALL, interaction="neighbourhood"), progress=False)
        out["none"] = compute_database(arr, HydroSettings(**SMALL, interaction="none"), progress=False)
    return out


def _rows_rel(a, b, rows, scale):
    """Relative Frobenius error of the float rows ``rows`` of (nw, n, n) matrices, DOFs scaled alike."""
    s = scale[:, None] * scale[None, :]
    return float(np.linalg.norm(((a - b) * s)[:, rows]) / np.linalg.norm((b * s)[:, rows]))


def test_existing_cache_keys_unchanged():
    # the new settings fields must not move the keys of other interactions: the shipped database stays a hit
    assert cache_key(default_array(), HydroSettings()) == shipped_database().attrs["cache_key"]


def test_position_classes_and_pieces_of_a_lattice():
    arr = lattice_array(4, 5, mooring=False)
    lat = lattice_of(arr)
    assert (lat.n_rows, lat.n_cols) == (4, 5)
    assert lat.pitch == pytest.approx((0.0783 + 0.0167, 0.0483 + 0.0167))
    classes = position_classes(arr)
    assert [len(classes[k]) for k in ("corner", "edge", "interior")] == [4, 10, 6]
    # the pieces' weights add up to the triangular window t(dr) t(dc), t(d) = 1 - |d|/2, on every pair
    nb = arr.n_floats
    w = np.zeros((nb, nb))
    for p in neighbourhood_pieces(arr, 1):
        w[np.ix_(p.members, p.members)] += p.weight
    dr = np.abs(lat.row[:, None] - lat.row[None, :])
    dc = np.abs(lat.col[:, None] - lat.col[None, :])
    np.testing.assert_allclose(w, np.clip(1 - dr / 2, 0, None) * np.clip(1 - dc / 2, 0, None), atol=1e-15)


def test_neighbourhood_equals_full_when_the_cluster_covers_the_array(bem):
    cluster = bem["cluster"]
    fields = ("added_mass", "radiation_damping", "added_mass_inf", "excitation", "froude_krylov", "diffraction")
    # the array made of the cluster's own floats: its full-interaction database, to round-off
    ref = lattice_array(2, 3, mooring=False)
    same = dataclasses.replace(ref, floats=tuple(dataclasses.replace(f, x=float(x), y=float(y))
                                                 for f, (x, y) in zip(ref.floats, cluster.body_positions)))
    nbh = expand_cluster(same, cluster, 1)
    for name in fields:
        a, b = getattr(nbh, name), getattr(cluster, name)
        assert np.abs(a - b).max() <= 1e-14 * np.abs(b).max(), name
    # the centred 2x3 lattice is the same floats moved by half a pitch in y: the expansion moves the
    # excitation by phase and matches that array's own full solve to the BEM's translation invariance
    nbh = expand_cluster(ref, cluster, 1)
    full = bem["full_2x3"]
    assert np.abs(cluster.body_positions[:, 1] - full.body_positions[:, 1]).max() == pytest.approx(0.0325)
    for name in fields:
        a, b = getattr(nbh, name), getattr(full, name)
        assert np.abs(a - b).max() <= 1e-5 * np.abs(b).max(), name


def test_neighbourhood_reproduces_full_interaction_on_2x4(bem):
    arr, full, nbh, none = bem["array"], bem["full"], bem["neighbourhood"], bem["none"]
    assert nbh.attrs["interaction"] == "neighbourhood" and nbh.n_bodies == 8
    # periods from 3 s down to 0.45 s; shorter waves (lambda < 2.5 pitches along y) interact far beyond
    # one neighbour and no cluster this small stands for them (benchmarks/large_arrays.py has the numbers)
    band = 2 * np.pi / nbh.omega >= 0.45
    sc = dof_scale(full.radiation_damping)
    fmax = np.abs(full.excitation).max(axis=(0, 1))
    errors = {}
    for name, db in (("neighbourhood", nbh), ("none", none)):
        for cls, floats in position_classes(arr).items():
            if not floats:
                continue
            rows = np.concatenate([np.arange(6 * i, 6 * i + 6) for i in floats])
            e_a = _rows_rel(db.added_mass[band], full.added_mass[band], rows, sc)
            e_b = _rows_rel(db.radiation_damping[band], full.radiation_damping[band], rows, sc)
            e_f = float(np.linalg.norm(((db.excitation - full.excitation) / fmax)[band][:, :, rows])
                        / np.linalg.norm((full.excitation / fmax)[band][:, :, rows]))
            errors[name, cls] = (e_a, e_b, e_f)
    # stated tolerances for this coarse 2x4 (rows: a float's self and coupling blocks; the coupling beyond
    # one float is cut off and the nearer one weighted by the triangular window, so B's rows miss most)
    for cls in ("corner", "edge"):
        e_a, e_b, e_f = errors["neighbourhood", cls]
        assert e_a < 0.10 and e_b < 0.75 and e_f < 0.30, (cls, errors["neighbourhood", cls])
        # and every coefficient is closer to full interaction than with no interaction at all
        assert e_a < errors["none", cls][0] and e_b < errors["none", cls][1] and e_f < errors["none", cls][2]
    # reciprocity and positive damping (passivity) survive the expansion, to the cluster BEM's own level
    cl = bem["cluster"]
    asym = np.abs(nbh.added_mass - np.swapaxes(nbh.added_mass, 1, 2)).max() / np.abs(nbh.added_mass).max()
    asym_cl = np.abs(cl.added_mass - np.swapaxes(cl.added_mass, 1, 2)).max() / np.abs(cl.added_mass).max()
    assert asym <= 1.01 * asym_cl + 1e-12
    margin = passivity_margin(nbh.radiation_damping.astype(complex), dof_scale(nbh.radiation_damping))
    margin_cl = passivity_margin(cl.radiation_damping.astype(complex), dof_scale(cl.radiation_damping))
    assert margin >= 1.5 * margin_cl - 1e-6  # margins are <= 0; the cluster's is the BEM's own
    cut = expand_cluster(arr, cl, 1, memory="cutoff")
    assert passivity_margin(cut.radiation_damping.astype(complex), dof_scale(cut.radiation_damping)) < 10 * margin_cl
    # motions on the same band: RAO of a corner (body1) and an inner-column float (body2), heading 0.
    # Measured: 5.7/8.1 % surge, 18.7/17.3 % heave, 8.8/12.7 % pitch.  (interaction="none" is within
    # 1.5 % here: for this tight array a cut-off interaction is less consistent than none; see README.)
    periods = 2 * np.pi / nbh.omega[band]
    ks, cs = np.diag(np.tile(HOLD_K, 8)), np.diag(np.tile(HOLD_C, 8))
    for body in (1, 2):
        ref = body_rao(full, body, 0.0, periods, extra_stiffness=ks, extra_damping=cs)
        got = body_rao(nbh, body, 0.0, periods, extra_stiffness=ks, extra_damping=cs)
        for dof, tol in (("surge", 0.10), ("heave", 0.22), ("pitch", 0.15)):
            err = np.abs(got[dof] - ref[dof]).max() / np.abs(ref[dof]).max()
            assert err < tol, (body, dof, err)


def test_neighbourhood_refuses_irregular_layouts_and_bad_reach():
    arr = lattice_array(2, 2, mooring=False)
    moved = dataclasses.replace(arr, floats=arr.floats[:-1] + (dataclasses.replace(arr.floats[-1], x=0.3),))
    with pytest.raises(ValueError, match="do not form lattice lines|not uniform|do not fill"):
        cluster_array(moved)
    with pytest.raises(ValueError, match="cluster_reach must be an integer >= 1"):
        HydroSettings(interaction="neighbourhood", cluster_reach=0)
    with pytest.raises(ValueError, match="use 'full', 'none' or 'neighbourhood'"):
        HydroSettings(interaction="nearest")
    three = ArrayDefinition(name="l", float_types=arr.float_types, environment=arr.environment,
                            floats=tuple(Float(f"body{i + 1}", arr.float_types[0].name, 0.0, 0.065 * i) for i in range(3)))
    assert lattice_of(three).n_cols == 3


@pytest.fixture(scope="module")
def none_2x2(tmp_path_factory):
    arr = lattice_array(2, 2, mooring=False)
    settings = HydroSettings(panel_size=0.012, omegas=tuple(np.linspace(2 * np.pi / 3.0, 2 * np.pi / 0.25, 16)),
                             headings_deg=(0.0,), drift=False, interaction="none")
    return arr, compute_database(arr, settings, progress=False)


def test_per_float_radiation_equals_the_dense_model_of_the_same_database(none_2x2):
    arr, db = none_2x2
    spring = dof_spring(4, stiffness=HOLD_K, damping=HOLD_C)
    per_float = assemble(arr, db, radiation="per-float", forces=(spring,))
    assert isinstance(per_float.radiation, PieceRadiation)
    assert per_float.block_mass and per_float.block_stiffness and per_float.radiation.order % 4 == 0
    # the same fit as one dense Radiation: the equations the dense path integrates
    dense = dataclasses.replace(per_float, radiation=per_float.radiation.to_dense(), block_mass=False, block_stiffness=False)
    rng = np.random.default_rng(1)
    y = dataclasses.replace(per_float.initial_state(rng.normal(size=(4, 6)) * 1e-3, rng.normal(size=(4, 6)) * 1e-2),
                            z=jnp.asarray(rng.normal(size=per_float.radiation.order) * 1e-4))
    load = wave_load(RegularWave(height=0.02, period=0.8, heading_deg=0.0), db, duration=6.0)
    a = per_float.vector_field(0.3, y, (load, per_float.inverse_mass_matrix()))
    perm = _dense_state_order(per_float.radiation)
    yd = dataclasses.replace(y, z=jnp.zeros_like(y.z).at[perm].set(y.z))
    b = dense.vector_field(0.3, yd, (load, dense.inverse_mass_matrix()))
    np.testing.assert_allclose(np.asarray(a.v), np.asarray(b.v), rtol=1e-11, atol=1e-12 * float(jnp.abs(b.v).max()))
    np.testing.assert_allclose(np.asarray(a.z), np.asarray(b.z)[perm], rtol=1e-11, atol=1e-14)
    # and the whole simulation, to solver tolerance
    st = SolverSettings(rtol=1e-9, atol=1e-12)
    sa = simulate(per_float, load, duration=6.0, motion_rate=50.0, settings=st)
    sb = simulate(dense, load, duration=6.0, motion_rate=50.0, settings=st)
    for j in (0, 2, 4):  # surge, heave, pitch (heading 0)
        scale = np.abs(sb.q[:, :, j]).max()
        assert np.abs(sa.q[:, :, j] - sb.q[:, :, j]).max() <= 1e-6 * scale


def _dense_state_order(rad: PieceRadiation) -> np.ndarray:
    """Index of each per-piece state in :meth:`PieceRadiation.to_dense`'s state vector."""
    npiece, r = rad.b.shape[:2]
    npair = rad.pair_sigma.shape[1]
    nx = r - 2 * npair
    local = np.arange(r)
    return np.concatenate([np.where(local < npair, p * npair + local,
                                    np.where(local < 2 * npair, npiece * npair + p * npair + (local - npair),
                                             2 * npiece * npair + p * nx + (local - 2 * npair))) for p in range(npiece)])


@pytest.fixture(scope="module")
def line(tmp_path_factory):
    """A 1x4 line of floats with neighbourhood interaction (its 1x3 cluster at 12 mm, 16 frequencies)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FPVJAX_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
        arr = lattice_array(1, 4, mooring=False)
        settings = HydroSettings(panel_size=0.012, omegas=tuple(np.linspace(2 * np.pi / 3.0, 2 * np.pi / 0.25, 16)),
                                 headings_deg=(0.0,), drift=False, interaction="neighbourhood")
        nbh = load_database(arr, settings, progress=False)
        return arr, nbh, load_database(cluster_array(arr), dataclasses.replace(settings, interaction="full"), progress=False)


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_per_float_radiation_on_neighbourhood_is_passive_and_fits_the_database(line):
    from fpvjax.hydro import radiation_pieces
    from fpvjax.model import piece_fits

    arr, nbh, _ = line
    spring = dof_spring(4, stiffness=HOLD_K, damping=HOLD_C)
    model = assemble(arr, nbh, radiation="per-float", forces=(spring,))
    assert not model.block_mass and model.block_stiffness  # A_inf couples neighbours; C never does
    assert len(model.radiation.members) == len(neighbourhood_pieces(arr, 1)) == 5
    data = radiation_pieces(arr, nbh)
    fits = piece_fits(nbh.omega, data)
    members = [m for m, _, _ in data]
    kf = assembled_transfer(members, fits, nbh.omega, 4)
    sc = dof_scale(nbh.radiation_damping)
    s = sc[:, None] * sc[None, :]

    def sym(x):
        return 0.5 * (x + np.swapaxes(x, 1, 2))  # the fits fit the reciprocal part (the BEM's B is not exactly symmetric)

    b, memory = sym(nbh.radiation_damping), sym(nbh.added_mass - nbh.added_mass_inf[None])
    assert np.linalg.norm((kf.real - b) * s) / np.linalg.norm(b * s) < 0.03
    assert np.linalg.norm((kf.imag / nbh.omega[:, None, None] - memory) * s) / np.linalg.norm(memory * s) < 0.03
    # every piece is passive, so the sum is (to the pieces' margin between their check frequencies)
    check = np.linspace(0.01 * nbh.omega[0], 3 * nbh.omega[-1], 300)
    assert passivity_margin(assembled_transfer(members, fits, check, 4), sc) > -1e-3
    # free decay from random velocities: the energy never exceeds its start (with the cut-off B of the
    # plain pair rule, a 5x5 lattice's energy grew 10^10-fold in 20 s)
    rng = np.random.default_rng(0)
    v0 = rng.normal(size=(4, 6)) * np.array([0.01, 0.01, 0.01, 0.1, 0.1, 0.05])
    sim = simulate(model, None, duration=4.0, v0=v0, motion_rate=25.0)
    energy = np.asarray(jax.jit(jax.vmap(lambda q, v: model.mechanical_energy(
        State(q=q, v=v, z=jnp.zeros(model.radiation.order), elements=None))))(jnp.asarray(sim.q), jnp.asarray(sim.v)))
    assert energy.max() <= energy[0] * (1 + 1e-9) and energy[-1] < 0.01 * energy[0]
    # and its regular-wave response is the frequency-domain response of its own database
    from fpvjax.analysis import first_harmonic

    period = 0.8
    load = wave_load(RegularWave(height=0.01, period=period, heading_deg=0.0), nbh, duration=12 * period)
    sim = simulate(model, load, duration=12 * period, motion_rate=100.0)
    a_w, p_w = first_harmonic(sim.t, sim.elevation, period, window=(7 * period, 12 * period))
    ks, cs = np.diag(np.tile(HOLD_K, 4)), np.diag(np.tile(HOLD_C, 4))
    for body in (1, 2):
        ref = body_rao(nbh, body, 0.0, [period], extra_stiffness=ks, extra_damping=cs)
        for j, dof in ((0, "surge"), (2, "heave"), (4, "pitch")):
            a, p = first_harmonic(sim.t, sim.q[:, body - 1, j], period, window=(7 * period, 12 * period))
            assert abs(a / a_w * np.exp(1j * (p - p_w)) - ref[dof][0]) < 0.03 * abs(ref[dof][0]), (body, dof)


def test_per_float_radiation_refuses_fully_coupled_databases(db, array):
    with pytest.raises(ValueError, match="per-float radiation needs a database whose floats couple only to their neighbours"):
        assemble(array, db, radiation="per-float")
    with pytest.raises(ValueError, match="radiation = 'sparse' is unknown"):
        assemble(array, db, radiation="sparse")
    with pytest.raises(ValueError, match="fit= is a fit of the whole kernel"):
        assemble(array, db, radiation="per-float", fit=object())


def _none_database(single, array):
    """The interaction='none' database of ``array`` from a single float's (what compute_database does)."""
    from fpvjax.hydro import HydroDatabase

    nb, n = array.n_floats, 6 * array.n_floats
    am, bb = np.zeros((single.omega.size, n, n)), np.zeros((single.omega.size, n, n))
    ainf, c, m = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for i in range(nb):
        s = slice(6 * i, 6 * i + 6)
        am[:, s, s], bb[:, s, s], ainf[s, s] = single.added_mass, single.radiation_damping, single.added_mass_inf
        c[s, s], m[s, s] = single.hydrostatic_stiffness, single.inertia
    exc = np.tile(single.excitation, (1, 1, nb))
    return HydroDatabase(omega=single.omega, heading=single.heading, body_names=array.float_names,
                         body_positions=np.array([[f.x, f.y] for f in array.floats]), added_mass=am,
                         radiation_damping=bb, added_mass_inf=ainf, excitation=exc, froude_krylov=exc,
                         diffraction=0 * exc, hydrostatic_stiffness=c, inertia=m, wavenumber=single.wavenumber,
                         water_depth=single.water_depth, rho=single.rho, g=single.g)


def _exponent(sizes, values):
    return float(np.polyfit(np.log(sizes), np.log(values), 1)[0])


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_right_hand_side_cost_grows_linearly_with_floats(none_2x2, line):
    # deterministic counts: the radiation model's multiply-adds, and XLA's flop count of the whole
    # right-hand side (radiation, per-float mass and stiffness blocks, damping, wave load)
    _, db2 = none_2x2
    single = dataclasses.replace(db2, added_mass=db2.added_mass[:, :6, :6], radiation_damping=db2.radiation_damping[:, :6, :6],
                                 added_mass_inf=db2.added_mass_inf[:6, :6], excitation=db2.excitation[:, :, :6],
                                 froude_krylov=db2.froude_krylov[:, :, :6], diffraction=db2.diffraction[:, :, :6],
                                 hydrostatic_stiffness=db2.hydrostatic_stiffness[:6, :6], inertia=db2.inertia[:6, :6],
                                 body_names=db2.body_names[:1], body_positions=db2.body_positions[:1])
    sizes, rad_cost, dense_cost, xla = [], [], [], []
    for shape in ((3, 2), (6, 6), (10, 10)):
        arr = lattice_array(*shape, mooring=False)
        db = _none_database(single, arr)
        model = assemble(arr, db, radiation="per-float", forces=())
        nb = arr.n_floats
        sizes.append(nb)
        rad_cost.append(model.radiation.multiply_adds()["total"])
        dense = model.radiation.to_dense()
        dense_cost.append(dense.b.size + dense.c.size)  # the dense form of the same states: O(nb^2)
        y = model.initial_state()
        load = wave_load(RegularWave(height=0.02, period=1.2, heading_deg=0.0), db, duration=5.0)
        minv = model.inverse_mass_matrix()
        compiled = jax.jit(lambda t, y: model.vector_field(t, y, (load, minv))).lower(0.1, y).compile()
        xla.append(compiled.cost_analysis()["flops"] if isinstance(compiled.cost_analysis(), dict)
                   else compiled.cost_analysis()[0]["flops"])
    per_float = np.array(rad_cost) / np.array(sizes)
    assert np.all(per_float == per_float[0])  # identical floats, identical cost: exactly linear
    assert _exponent(sizes, rad_cost) == pytest.approx(1.0, abs=1e-9)
    assert _exponent(sizes, dense_cost) == pytest.approx(2.0, abs=1e-9)
    assert 0.95 < _exponent(sizes, xla) < 1.1
    # neighbourhood pieces of 1 x M lines: linear in the floats as well (5 distinct pieces, one interior kind)
    costs, floats = [], []
    for m in (4, 12, 36):
        arr = lattice_array(1, m, mooring=False)
        nbh = expand_cluster(arr, line[2], 1)
        model = assemble(arr, nbh, radiation="per-float", forces=())
        costs.append(model.radiation.multiply_adds()["total"])
        floats.append(arr.n_floats)
    increments = np.diff(costs) / np.diff(floats)
    assert increments[0] == pytest.approx(increments[1], rel=1e-12)  # each added column of floats costs the same
    assert 0.9 < _exponent(floats, costs) < 1.05


def test_neighbourhood_attrs_let_a_reloaded_database_find_its_cluster(bem, tmp_path, monkeypatch):
    from fpvjax.hydro import HydroDatabase, radiation_pieces

    path = tmp_path / "nbh.nc"
    bem["neighbourhood"].to_netcdf(path)
    again = HydroDatabase.from_netcdf(path)  # a new object: not in this process's cluster registry
    import fpvjax.hydro._build as build

    def no_bem(*a, **k):
        raise AssertionError("the cluster should come from the cache")

    monkeypatch.setattr(build, "compute_database", no_bem)
    pieces = radiation_pieces(bem["array"], again)
    direct = radiation_pieces(bem["array"], bem["neighbourhood"])
    assert len(pieces) == len(direct) == 5
    for (m1, b1, a1), (m2, b2, a2) in zip(pieces, direct):
        assert m1 == m2
        np.testing.assert_array_equal(b1, b2)
        np.testing.assert_array_equal(a1, a2)
