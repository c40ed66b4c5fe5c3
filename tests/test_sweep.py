"""Sweeps: batch == loop, chunking and memory, Monte Carlo seeds, gradients vs finite differences,
sharding over devices, a Dask cluster, the CLI, and the rope-stiffness finding.

Runs are 2 s of WR10 (or WIRR1) so that a compile (10-20 s on the 2-core CI machine)
dominates; the tests share compiled programs by using the same duration, swept names
and chunk shapes (JAX's in-process cache).
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

from fpvjax.cases import load_case
from fpvjax.model import set_parameters
from fpvjax.sim import SolverSettings, case_model, channels, run_case
from fpvjax.sweep import dataset_runs, sensitivity, sweep
from fpvjax.waves import wave_load

ROOT = Path(__file__).resolve().parents[1]
DURATION = 2.0
DIAG = "ropes.diagonal.stiffness"
#: Tight tolerances: a batched and a single run then agree to ~1e-11 of each quantity's scale
#: (at the default rtol 1e-6 they differ by ~1e-9: round-off in a different evaluation order is
#: amplified to the solver's tolerance level, and rope tensions are k x a 10 um pre-stretch).
TIGHT = SolverSettings(rtol=1e-10, atol=1e-13)
K = [90.0, 130.0, 180.0]  # N/m (reference 0.130 N/mm)


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


_GROUPS = (("_surge", "_sway", "_heave", "wave_elevation"), ("_roll", "_pitch", "_yaw"), ("_tension",), ("_length",))


def _group_rel(a: dict, b: dict) -> float:
    """Largest difference of any channel relative to the largest value of its quantity
    (translations, rotations, tensions, lengths): a tiny channel (the yaw of the middle
    float, zero by symmetry) is judged on the scale of its kind, not on its own."""
    worst = 0.0
    for suffixes in _GROUPS:
        names = [n for n in b if n.endswith(suffixes)]
        if names:
            scale = max(np.max(np.abs(np.asarray(b[n]))) for n in names)
            worst = max(worst, max(np.max(np.abs(np.asarray(a[n]) - np.asarray(b[n]))) for n in names) / scale)
    return float(worst)


def _members(ds, i):
    out = {str(c): ds["motion_series"].values[i, k] for k, c in enumerate(ds["motion_channel"].values)}
    out.update({str(c): ds["tension_series"].values[i, k] for k, c in enumerate(ds["tension_channel"].values)})
    return out


def _stats_rel(a, b) -> float:
    """Statistics of two sweeps (all but phase), each difference relative to its quantity's largest value."""
    keep = [s for s in b["statistic"].values if s != "phase_deg"]
    sa, sb = a["statistics"].sel(statistic=keep).values, b["statistics"].sel(statistic=keep).values
    assert np.array_equal(np.isfinite(sa), np.isfinite(sb))
    chans = [str(c) for c in b["channel"].values]
    worst = 0.0
    for suffixes in _GROUPS:
        idx = [k for k, c in enumerate(chans) if c.endswith(suffixes)]
        if idx:
            x, y = sa[:, idx], sb[:, idx]
            scale = np.nanmax(np.abs(y))
            worst = max(worst, float(np.nanmax(np.abs(x - y)) / scale))
    return worst


@pytest.fixture(scope="module")
def wr10():
    model, db = case_model(None, "WR10")
    return model, db, load_case("WR10")


@pytest.fixture(scope="module")
def base(wr10):
    """The reference sweep: 3 diagonal stiffnesses, one chunk of 3, with series."""
    return sweep("WR10", {DIAG: K}, duration=DURATION, keep_series=True, progress=False, db=wr10[1], settings=TIGHT)


@pytest.fixture(scope="module")
def chunked(wr10):
    """The same sweep in chunks of 2 (the last one padded)."""
    return sweep("WR10", {DIAG: K}, duration=DURATION, chunk_size=2, keep_series=True, progress=False, db=wr10[1],
                 settings=TIGHT)


def _single(model, load, duration, max_steps=None):
    tm = jnp.asarray(np.arange(0.0, duration + 1e-12, 1 / 120))
    tt = jnp.asarray(np.arange(0.0, duration + 1e-12, 1 / 50))

    @eqx.filter_jit
    def one(model, load, values):
        return channels(set_parameters(model, values), load, tm, tt, duration=duration, settings=TIGHT,
                        max_steps=max_steps)

    return one


def _run_case_channels(cr):
    out = {name: np.asarray(x) for name, (_, x) in cr.run.channels.items()}
    return out


def test_sweep_equals_loop_of_simulate(wr10, base):
    """Each member equals `fpvjax simulate`'s run of the same parameters (run_case: host statics,
    one jitted solve per member in a Python loop), and reports the same summary."""
    from fpvjax.cli._cmd_simulate import simulate_summary

    model, db, case = wr10
    summaries = dataset_runs(base)["runs"]
    for i, k in enumerate(K):
        cr = run_case(case, duration=DURATION, model=set_parameters(model, {DIAG: k}), db=db, settings=TIGHT)
        assert _group_rel(_members(base, i), _run_case_channels(cr)) < 1e-10
        ref, mine = simulate_summary(cr, cr_array()), summaries[i]
        assert list(mine["channels"]) == list(ref["channels"]) and list(mine["snatch"]) == list(ref["snatch"])
        for element, sn in ref["snatch"].items():
            assert mine["snatch"][element]["events"] == sn["events"], element
        group = lambda n: next(g for g in _GROUPS if n.endswith(g))  # noqa: E731
        scales = {}
        for name, stats in ref["channels"].items():
            scales[group(name)] = max(scales.get(group(name), 0.0), abs(stats["max"]), abs(stats["min"]))
        for name, stats in ref["channels"].items():
            assert list(mine["channels"][name]) == list(stats)
            scale = scales[group(name)]
            for key, v in stats.items():
                if v is not None and key != "phase_deg":
                    assert abs(mine["channels"][name][key] - v) <= 1e-10 * scale, (name, key)
    # the stiffness matters: rope15's peak tension changes by more than 5 % over the sweep
    peak = base["statistics"].sel(channel="rope15_tension", statistic="max").values
    assert np.ptp(peak) > 0.05 * peak.max()


def cr_array():
    from fpvjax import default_array

    return default_array()


def test_shared_steps_members_agree_with_their_own_solves(wr10, base):
    """steps='shared': a chunk is one ensemble ODE with one step size accepted only when every member
    meets the tolerances.  Each member then agrees with its own adaptive solve (the base sweep) to the
    tolerance level (rtol 1e-10 here; members of different stiffness, so a mix-up of members would
    show at the percent level), statistics included; chunks of 2 (the last padded) as well."""
    shared = sweep("WR10", {DIAG: K}, duration=DURATION, chunk_size=2, keep_series=True, progress=False, db=wr10[1],
                   settings=TIGHT, steps="shared")
    assert json.loads(shared.attrs["solver"])["steps"] == "shared"
    for i in range(len(K)):
        assert _group_rel(_members(shared, i), _members(base, i)) < 2e-8
    assert _stats_rel(shared, base) < 2e-8
    np.testing.assert_array_equal(shared["snatch_events"].values, base["snatch_events"].values)


def test_shared_steps_failure_says_the_chunk_shares_steps(wr10):
    """A failed ensemble fails every member of its chunk: the error says so and how to find the member."""
    from fpvjax.sim import SimulationError

    with pytest.raises(SimulationError, match=r"max_steps = 50.*share one step size.*steps='independent'"):
        sweep("WR10", {DIAG: K[:2]}, duration=DURATION, progress=False, db=wr10[1], steps="shared", max_steps=50)


def test_ensemble_norm_is_the_worst_members_rms():
    from fpvjax.sim._simulate import member_rms_max_norm

    e = np.array([[3.0, 4.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 6.0]])
    rms = np.sqrt(np.mean(e ** 2, axis=1))  # 2.5, 1, 3
    assert float(member_rms_max_norm(jnp.asarray(e))) == pytest.approx(rms.max(), rel=1e-15)
    assert float(member_rms_max_norm(jnp.asarray(e[:2]))) == pytest.approx(2.5, rel=1e-15)


def test_chunking_does_not_change_results(base, chunked):
    assert chunked.attrs["chunk_size"] == 2 and chunked.attrs["n_chunks"] == 2
    assert _stats_rel(chunked, base) < 1e-10
    for i in range(len(K)):
        assert _group_rel(_members(chunked, i), _members(base, i)) < 1e-10
    np.testing.assert_array_equal(chunked["snatch_events"].values, base["snatch_events"].values)


def test_memory_budget_is_respected(wr10, chunked):
    # a budget of 2.5 members' estimate gives chunks of 2; the compiled chunk's measured peak
    # (XLA buffer assignment: arguments + outputs + temporaries) must fit it
    estimate = chunked.attrs["member_bytes_estimate"]
    budget = 2.5 * estimate
    ds = sweep("WR10", {DIAG: K}, duration=DURATION, memory_budget_bytes=budget, progress=False, db=wr10[1],
               settings=TIGHT)
    assert ds.attrs["chunk_size"] == 2
    assert 0 < ds.attrs["chunk_peak_bytes"] <= budget
    # the estimate is conservative but not wildly so (measured per member within 50-100 % of it)
    per_member = chunked.attrs["chunk_peak_bytes"] / 2
    assert 0.5 * estimate < per_member <= estimate
    np.testing.assert_allclose(ds["statistics"].values, chunked["statistics"].values, rtol=1e-12)
    with pytest.raises(ValueError, match="more than memory_budget_bytes"):
        sweep("WR10", {DIAG: K}, duration=DURATION, memory_budget_bytes=0.5 * estimate, progress=False, db=wr10[1],
              settings=TIGHT)


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_seed_monte_carlo_equals_single_runs():
    model, db = case_model(None, "WIRR1")
    case = load_case("WIRR1")
    # an interpolated irregular load has a kink every 5 ms: at rtol 1e-10 that takes ~2500 steps/s
    ds = sweep("WIRR1", {"case.seed": [3, 4]}, duration=1.0, keep_series=True, progress=False, db=db,
               settings=TIGHT, max_steps=20000)
    assert ds.attrs["chunk_size"] == 2
    one = _single(model, None, 1.0, max_steps=20000)
    import dataclasses

    h = []
    for i, seed in enumerate((3, 4)):
        load = wave_load(dataclasses.replace(case, seed=seed).wave(), db, duration=1.0)
        out, _ = one(model, load, {})
        out = {n: np.asarray(v) for n, v in out.items()}
        # measured 1e-9 to 3e-8 (not the 1e-11 of a regular wave): the irregular load is interpolated
        # linearly, with a kink every 5 ms, and the solver's step rejections at the kinks amplify the
        # round-off of a different evaluation order; a wrong load or seed would differ by O(1)
        assert _group_rel(_members(ds, i), out) < 1e-7
        h.append(ds["statistics"].sel(channel="body1_heave", statistic="std").values[i])
    assert abs(h[0] - h[1]) > 1e-3 * max(h)  # different seeds, different seas


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_sensitivities_match_finite_differences_of_a_sweep(wr10, chunked):
    stats = ["rope15_tension.std", "rope15_tension.rms", "body1_surge.amplitude", "rope16_tension.std"]
    sens = sensitivity("WR10", stats, [DIAG, "damping.quadratic.surge"], duration=DURATION, settings=TIGHT, db=wr10[1])
    k = sens[stats[0]].at[DIAG]
    assert k == pytest.approx(130.0)
    h = 1e-3 * k
    # the finite difference is a sweep of two members (the chunk-of-2 program of `chunked`, compiled once)
    ds = sweep("WR10", {DIAG: [k - h, k + h]}, duration=DURATION, settings=TIGHT, progress=False, db=wr10[1])
    checked = 0
    for stat in stats:
        channel, s = stat.rsplit(".", 1)
        v = ds["statistics"].sel(channel=channel, statistic=s).values
        assert sens[stat].value == pytest.approx(0.5 * (v[0] + v[1]), rel=1e-5)
        # a central difference is a reference only where the change over the step stands well
        # above the solver's noise (rtol 1e-10): at least 1e-6 of the value
        if abs(v[1] - v[0]) < 1e-6 * abs(v[0]):
            continue
        checked += 1
        fd = (v[1] - v[0]) / (2 * h)
        assert abs(sens[stat].gradient[DIAG] - fd) <= 1e-4 * abs(fd), (stat, sens[stat].gradient[DIAG], fd)
    assert checked >= 3
    # the damping derivative exists and has the physical sign: more surge damping, less surge
    assert sens["body1_surge.amplitude"].gradient["damping.quadratic.surge"] < 0


def test_softmax_statistic_bounds_and_bad_statistics(base):
    from fpvjax.sweep import parse_statistic, window_statistic

    x = base["tension_series"].sel(tension_channel="rope15_tension").values[1]
    mask = np.ones_like(x, bool)
    tau = 1e-4
    sm = float(window_statistic(jnp.asarray(x), mask, "softmax", temperature=tau))
    assert x.max() <= sm <= x.max() + tau * np.log(x.size)
    assert float(window_statistic(jnp.asarray(x), mask, "std")) == pytest.approx(np.std(x), rel=1e-12)
    with pytest.raises(ValueError, match="unknown STAT"):
        parse_statistic("rope15_tension.median")
    with pytest.raises(ValueError, match="temperature"):
        sensitivity("WR10", "rope15_tension.softmax", [DIAG], duration=DURATION)


def test_bad_sweep_input(wr10):
    with pytest.raises(ValueError, match="unknown parameter 'ropes.diagonal.stifness'"):
        sweep("WR10", {"ropes.diagonal.stifness": [1.0]}, duration=DURATION)
    with pytest.raises(ValueError, match="must be > 0"):
        sweep("WR10", {DIAG: [-1.0, 2.0]}, duration=DURATION)
    with pytest.raises(ValueError, match="equally long"):
        sweep("WR10", {DIAG: [1.0, 2.0], "damping.quadratic.surge": [1.0]}, mode="zip", duration=DURATION)
    with pytest.raises(ValueError, match="irregular"):
        sweep("WR10", {"case.seed": [1, 2]}, duration=DURATION)
    with pytest.raises(ValueError, match=r"body.mass must be > 0 \[kg\]"):
        sweep("WR10", {"body.mass": [0.0135, -0.01]}, duration=DURATION)
    with pytest.raises(ValueError, match="at least one wave period"):
        sweep("WR10", {DIAG: [1.0]}, duration=1.0)
    with pytest.raises(ValueError, match="steps must be one of"):
        sweep("WR10", {DIAG: [1.0]}, duration=DURATION, steps="lockstep")


_SHARDED = textwrap.dedent("""
    import json, os, sys
    import jax
    from fpvjax.sim import SolverSettings
    from fpvjax.sweep import sweep
    assert len(jax.devices()) == 2, jax.devices()
    kw = dict(duration=2.0, progress=False, keep_series=True, settings=SolverSettings(rtol=1e-10, atol=1e-13))
    two = sweep("WR10", {"ropes.diagonal.stiffness": [90.0, 180.0]}, **kw)
    one = sweep("WR10", {"ropes.diagonal.stiffness": [90.0, 180.0]}, devices=jax.devices()[:1], **kw)
    shared = sweep("WR10", {"ropes.diagonal.stiffness": [90.0, 180.0]}, steps="shared", **kw)
    two.to_netcdf(sys.argv[1] + "/two.nc")
    one.to_netcdf(sys.argv[1] + "/one.nc")
    shared.to_netcdf(sys.argv[1] + "/shared.nc")
""")


@pytest.mark.slow  # a subprocess with its own JAX and compiles (about 1-2 min on 2 cores): kept out of the CI budget
def test_sharded_over_two_devices_equals_one_device(tmp_path):
    # XLA_FLAGS must be set before JAX starts: a fresh interpreter with two host devices
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    res = subprocess.run([sys.executable, "-c", _SHARDED, str(tmp_path)], env=env, capture_output=True, text=True,
                         timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    with xr.open_dataset(tmp_path / "two.nc") as two, xr.open_dataset(tmp_path / "one.nc") as one:
        assert len(json.loads(two.attrs["devices"])) == 2 and len(json.loads(one.attrs["devices"])) == 1
        assert two.attrs["chunk_size"] == 2
        for i in range(2):
            assert _group_rel(_members(two, i), _members(one, i)) < 1e-10
        assert _stats_rel(two, one) < 1e-10
        peak = two["statistics"].sel(channel="rope15_tension", statistic="max").values
        assert abs(peak[1] - peak[0]) > 0.01 * peak.max()  # the two members do differ
        with xr.open_dataset(tmp_path / "shared.nc") as shared:  # one ensemble per device (shard_map)
            assert len(json.loads(shared.attrs["devices"])) == 2
            for i in range(2):
                assert _group_rel(_members(shared, i), _members(one, i)) < 2e-8


@pytest.mark.slow  # two worker processes compiling their own programs (about 1-2.5 min on 2 cores)
def test_dask_two_workers_equals_single_process(chunked):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        ds = sweep("WR10", {DIAG: K}, duration=DURATION, chunk_size=2, keep_series=True, progress=False,
                   executor="dask", client=client, settings=TIGHT)
    assert ds.attrs["n_chunks"] == 2 and ds.attrs["executor"] == "dask"
    assert len({d.split()[0] for d in json.loads(ds.attrs["devices"])}) >= 1
    # the same program on the same kind of device: identical to the last bit
    np.testing.assert_array_equal(ds["tension_series"].values, chunked["tension_series"].values)
    np.testing.assert_array_equal(ds["motion_series"].values, chunked["motion_series"].values)
    np.testing.assert_array_equal(ds["statistics"].values, chunked["statistics"].values)


def test_cli_sweep_json_and_netcdf(tmp_path, capsys, chunked):
    from fpvjax.cli._main import main

    out = tmp_path / "s.nc"
    rc = main(["sweep", "--case", "WR10", "--param", f"{DIAG}=0.09N/mm:0.13N/mm:2", "--duration", str(DURATION),
               "--rtol", "1e-10", "--atol", "1e-13", "--out", str(out), "--plots", str(tmp_path / "plots"), "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["parameters"] == {DIAG: pytest.approx([90.0, 130.0], rel=1e-12)}
    assert [r[DIAG] for r in data["runs"]] == pytest.approx([90.0, 130.0])
    ref = dataset_runs(chunked)["runs"]
    for got, want in zip(data["runs"], ref[:2]):
        assert got["channels"]["rope15_tension"]["max"] == pytest.approx(want["channels"]["rope15_tension"]["max"], rel=1e-10)
        assert got["snatch"]["rope15"]["events"] == want["snatch"]["rope15"]["events"]
    assert sorted(Path(p).name for p in data["plots"]) == ["snatch_events.png", "statistics.png"]
    assert all(Path(p).stat().st_size > 10_000 for p in data["plots"])
    with xr.open_dataset(out) as ds:
        np.testing.assert_allclose(ds["statistics"].sel(channel="rope15_tension", statistic="max").values,
                                   [r["channels"]["rope15_tension"]["max"] for r in data["runs"]], rtol=1e-12)


@pytest.mark.parametrize("args, message", [
    (["--param", "ropes.diagonal.stifness=1:2:2"], "unknown parameter"),
    (["--param", f"{DIAG}=1:2"], "START:STOP:COUNT"),
    (["--param", f"{DIAG}=1:2:0"], "COUNT must be >= 1"),
    (["--param", f"{DIAG}=1:2:x"], "COUNT must be a whole number"),
    (["--param", f"{DIAG}=0.1kg:0.2N/mm:2"], "dimension"),
    (["--param", f"{DIAG}=-1:2:2"], "must be > 0"),
    (["--param", f"{DIAG}=1:2:2", "--out", "{tmp}/missing/s.nc"], "does not exist"),
    (["--param", f"{DIAG}=1:2:2", "--out", "{tmp}/s.csv"], "netCDF"),
    (["--param", f"{DIAG}=1:2:2", "--host-devices", "0"], "--host-devices must be >= 1"),
])
def test_cli_sweep_bad_input(tmp_path, capsys, args, message):
    from fpvjax.cli._main import main

    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    rc = main(["sweep", "--case", "WR10", "--duration", "2", "--json", *args])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.rglob("*.nc"))


def test_cli_host_devices_after_jax_started(capsys):
    """--host-devices can only split the CPU before JAX starts its backend: in a process where it has
    started, the command says so and how to do it instead (the flag is not silently ignored)."""
    import jax

    from fpvjax.cli._main import main

    jax.devices()  # the backend is running
    rc = main(["sweep", "--case", "WR10", "--duration", "2", "--json", "--param", f"{DIAG}=1:2:2", "--host-devices", "2"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "already started" in err and "XLA_FLAGS=--xla_force_host_platform_device_count" in err


@pytest.mark.slow
def test_rope_stiffness_study_diagonal_snatching():
    """The diagonal ropes' snatch events against their stiffness (WIRR1, seed 0, 30 s).

    The reference study found that diagonal snatch events fall as the diagonal stiffness
    falls.  This model says otherwise for the operational sea: softer diagonals slacken
    more often (see the README's rope-stiffness section); asserted as measured.
    """
    import importlib.util

    spec = importlib.util.spec_from_file_location("rope_stiffness", ROOT / "calibrate" / "studies" / "rope_stiffness.py")
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    _, rec = study.study_sweep("WIRR1", "diagonal", [20.0, 90.0, 260.0], duration=30.0, progress=False)
    total = rec["snatch_events_diagonal_total"]
    # softest diagonals snatch most; from 90 N/m (0.09 N/mm) on the X's second diagonal (rope16, rope17) no longer snatches
    assert total[0] > total[1] and total[0] > total[2]
    assert rec["snatch_events"]["rope16"][1:] == [0, 0] and rec["snatch_events"]["rope16"][0] > 0
    assert rec["snatching_stops_at_N_per_m"]["rope16"] == 90.0
    # and the diagonal rope's peak tension rises with its stiffness
    peak = rec["ropes"]["diagonal"]["tension_max_N"]
    assert peak[0] < peak[1] < peak[2]
