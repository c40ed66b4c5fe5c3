"""Mooring-line benchmark: the 3x2 array with lumped-mass and quasi-static lines, and one line vs MoorDyn.

Usage::

    python benchmarks/mooring_line.py            # full run (~30-40 min on 2 cores), JSON to benchmarks/results/
    python benchmarks/mooring_line.py --quick    # smoke run (short durations), JSON to /tmp

What is measured (compile time apart from run time: the first call compiles and runs,
the median of ``--repeats`` later calls is the run time; the 1-minute load average is
recorded around each timing, since the machine may be shared):

1. forward, 60 s of WR3 (H 0.045 m, T 1.20 s, heading 0, reference surge damping
   4.5 N/(m/s)^2) on the reference 3x2 array from its static equilibrium, ropes plus
   - lumped-mass lines (19 segments, physical EA = 83.4 N), with several solvers:
     Tsit5 + PID (the library default), Dopri8 + PID, Bosh3 at a constant step just below
     its imaginary-axis stability bound (h omega_max = 1.5 of sqrt 3), and implicit
     Kvaerno5 + PID (timed over a short stretch only, then scaled: it is far slower);
     each against the Tsit5 run for accuracy;
   - quasi-static lines with their elastic-catenary sag, Tsit5 + PID and Dopri8 + PID (the
     ropes' float-yaw modes near 376 rad/s bound Tsit5's step by stability, not accuracy;
     the largest |eigenvalue| of the model at rest is recorded).
   Targets: >= 10x real time (lumped), >= 100x (quasi-static).
2. the difference between lumped and quasi-static lines in WR3 and WR10 (H 0.255 m,
   T 1.55 s): mean and first-harmonic amplitude of the fairlead tension of lines 1 and 3
   and of the surge of float 1 in the steady window (the last 10 periods);
3. one line on its own vs MoorDyn-C (``moordyn``, via ``benchmarks/_moordyn_peer.py``): the
   reference line 1 between its fairlead (prescribed sinusoidal motion, 3/2/4 mm at 1.2 s)
   and a fixed anchor at its pulley (MoorDyn has no pulley-and-spring end), 19 segments,
   dt = 1e-4 s in both (MoorDyn RK4; fpvjax Tsit5 and Bosh3 at that constant step): wall
   time of one line, agreement of the tension, and the throughput of a ``jax.vmap`` batch of
   256 line variants (EA, diameter, mass per length, internal damping spread +-20 %)
   against 256 sequential MoorDyn runs (``--peer-runs`` of them timed, scaled to 256).
   MoorDyn is stepped from Python, one ``Step`` call per dt: its time includes that call
   overhead and its initial-condition solve, both reported.

Prints a table and writes ``benchmarks/results/mooring_line.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import fpvjax  # noqa: E402,F401
from _machine import loadavg, machine_info  # noqa: E402
from fpvjax.analysis import first_harmonic  # noqa: E402
from fpvjax.array import default_array  # noqa: E402
from fpvjax.cases import load_case  # noqa: E402
from fpvjax.hydro import load_database  # noqa: E402
from fpvjax.model import assemble, make_line, mooring_from_array, ropes_from_array, set_parameters  # noqa: E402
from fpvjax.sim import SinusoidalMotion, SolverSettings, line_solve, solve, static_equilibrium  # noqa: E402
from fpvjax.sim._simulate import element_outputs  # noqa: E402
from fpvjax.waves import wave_load  # noqa: E402

TARGETS = {"lumped_realtime_min": 10.0, "quasi_static_realtime_min": 100.0}


def omega_max(element) -> float:
    """Highest axial frequency of the element's lines, 2 (N / l) sqrt(EA / mu) [rad/s]."""
    line = element.line
    w = 2.0 * line.segments / np.asarray(line.unstretched_length) * np.sqrt(np.asarray(line.ea) / np.asarray(line.mass_per_length))
    return float(w.max())


def timed(fn, repeats, log, label):
    """(output, timing): first call (compile + run), then the median of ``repeats`` calls, in wall time and
    in this process's CPU time (on a shared machine the CPU time is the better estimate of the uncontended
    run: XLA runs these small kernels on one thread)."""
    la0 = loadavg()
    t0, c0 = time.perf_counter(), time.process_time()
    out = jax.block_until_ready(fn())
    first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
    runs, cpus, loads = [], [], []
    for _ in range(repeats):
        la = loadavg()
        t0, c0 = time.perf_counter(), time.process_time()
        out = jax.block_until_ready(fn())
        runs.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        loads.append([la, loadavg()])
    med = statistics.median(runs) if runs else first
    cpu = statistics.median(cpus) if cpus else first_cpu
    res = {"first_call_s": first, "compile_s_est": max(first - med, 0.0), "compile_cpu_s_est": max(first_cpu - cpu, 0.0),
           "runs_s": runs, "median_s": med, "cpu_s": cpu, "loadavg_before_after": [[la0, loadavg()]] + loads}
    log(f"  {label}: compile ~{res['compile_s_est']:.1f} s wall ({res['compile_cpu_s_est']:.1f} s CPU), run {med:.3f} s wall, "
        f"{cpu:.3f} s CPU (median of {len(runs)}), load {loadavg()}")
    return out, res


def rates(tm, duration, steps):
    """Real-time factors from wall and CPU time, and the cost per step."""
    return {"realtime_factor": duration / tm["median_s"], "realtime_factor_cpu": duration / tm["cpu_s"],
            "us_per_step": 1e6 * tm["median_s"] / max(int(steps), 1), "us_per_step_cpu": 1e6 * tm["cpu_s"] / max(int(steps), 1)}


def build(array, db, kind, case, segments=None):
    model = assemble(array, db, forces=(ropes_from_array(array),) + mooring_from_array(array, model=kind, segments=segments))
    model = set_parameters(model, load_case(case).parameters())
    return model, static_equilibrium(model)


def run_array(model, load, q0, duration, settings, *, max_steps=3_000_000):
    t_m = jnp.arange(0.0, duration + 1e-12, 1.0 / 120.0)
    t_t = jnp.arange(0.0, duration + 1e-12, 1.0 / 50.0)
    y0 = model.initial_state(q0)
    return lambda: solve(model, load, y0, (t_m, t_t), float(duration), settings, max_steps)


def summarise(model, ys, duration, q0):
    motion, tension = ys
    t_t = np.arange(0.0, duration + 1e-12, 1.0 / 50.0)
    out = element_outputs(model, jnp.asarray(t_t), tension)
    return {"surge1": np.asarray(motion.q[:, 0, 0]) - float(q0[0, 0]), "line1": out["line1_tension"],
            "line3": out["line3_tension"], "t_tension": t_t}


def forward_section(array, db, duration, repeats, log, quick):
    wr3 = load_case("WR3")
    load = wave_load(wr3.wave(), db)
    res = {}
    model, q0 = build(array, db, "lumped", "WR3")
    (el,) = [e for e in model.forces if e.name == "mooring"]
    wmax = omega_max(el)
    step = 1.5 / wmax
    variants = {
        "tsit5_pid": SolverSettings(max_steps=3_000_000),
        "dopri8_pid": SolverSettings(solver="dopri8", max_steps=3_000_000),
        "bosh3_constant": SolverSettings(solver="bosh3", step=step),
    }
    ref, bosh = None, None
    for name, st in variants.items():
        (ys, result, steps), tm = timed(run_array(model, load, q0, duration, st), 1 if name != "bosh3_constant" else repeats,
                                        log, f"lumped {name}")
        s = summarise(model, ys, duration, q0)
        entry = {**tm, "steps": int(steps), "ok": bool(result == diffrax.RESULTS.successful), **rates(tm, duration, steps)}
        if ref is None:
            ref = s
        else:
            entry["vs_tsit5"] = {"surge1_max_abs_diff_m": float(np.abs(s["surge1"] - ref["surge1"]).max()),
                                 "line1_max_abs_diff_N": float(np.abs(s["line1"] - ref["line1"]).max())}
        res[f"lumped_{name}"] = entry
        bosh = s if name == "bosh3_constant" else bosh
        log(f"    {int(steps)} steps, {entry['us_per_step_cpu']:.1f} us/step CPU, real time x{entry['realtime_factor']:.2f} wall, "
            f"x{entry['realtime_factor_cpu']:.2f} CPU")
    # fewer segments: the axial modes drop as N, so does the stable step (a user's trade-off)
    for n in (10, 5):
        model_n, q0n = build(array, db, "lumped", "WR3", segments=n)
        (el_n,) = [e for e in model_n.forces if e.name == "mooring"]
        st = SolverSettings(solver="bosh3", step=1.5 / omega_max(el_n))
        (ys, result, steps), tm = timed(run_array(model_n, load, q0n, duration, st), 1, log, f"lumped {n} segments bosh3")
        sn = summarise(model_n, ys, duration, q0n)
        res[f"lumped_bosh3_constant_{n}_segments"] = {
            **tm, "steps": int(steps), "ok": bool(result == diffrax.RESULTS.successful), **rates(tm, duration, steps),
            "vs_19_segments": {"surge1_max_abs_diff_m": float(np.abs(sn["surge1"] - bosh["surge1"]).max()),
                               "line1_max_abs_diff_N": float(np.abs(sn["line1"] - bosh["line1"]).max()),
                               "line1_amplitude_19": float(0.5 * np.ptp(bosh["line1"][len(bosh["line1"]) // 2:]))}}
    # implicit: a short stretch only (it is orders of magnitude slower), scaled to the duration
    short = 0.05 if quick else 0.5
    (ys, result, steps), tm = timed(run_array(model, load, q0, short, SolverSettings(solver="kvaerno5")), 1, log, "lumped kvaerno5 (short)")
    res["lumped_kvaerno5_pid"] = {**tm, "simulated_s": short, "steps": int(steps), "ok": bool(result == diffrax.RESULTS.successful),
                                  **rates(tm, short, steps)}
    res["omega_max_rad_s"] = wmax
    res["bosh3_step_s"] = step
    model_qs, q0s = build(array, db, "quasi-static", "WR3")
    (ys, result, steps), tm = timed(run_array(model_qs, load, q0s, duration, SolverSettings()), repeats, log, "quasi-static catenary tsit5")
    res["quasi_static_tsit5_pid"] = {**tm, "steps": int(steps), "ok": bool(result == diffrax.RESULTS.successful),
                                     **rates(tm, duration, steps)}
    # Tsit5's stability region leaves the imaginary axis at |h w| = 0.48 and grows slowly beyond (|R(1.05i)| =
    # 1.0002): the ropes' lightly damped float-yaw modes (~376 rad/s) hold it at h ~ 2.8 ms whatever the
    # tolerance, with a fifth of the steps rejected.  Dopri8 is stable on the imaginary axis to |h w| ~ 3.8.
    (ys8, result8, steps8), tm8 = timed(run_array(model_qs, load, q0s, duration, SolverSettings(solver="dopri8")), repeats, log,
                                        "quasi-static catenary dopri8")
    res["quasi_static_dopri8_pid"] = {**tm8, "steps": int(steps8), "ok": bool(result8 == diffrax.RESULTS.successful),
                                      **rates(tm8, duration, steps8)}
    a, b = summarise(model_qs, ys, duration, q0s), summarise(model_qs, ys8, duration, q0s)
    res["quasi_static_dopri8_pid"]["vs_tsit5"] = {"surge1_max_abs_diff_m": float(np.max(np.abs(a["surge1"] - b["surge1"]))),
                                                  "line1_max_abs_diff_N": float(np.max(np.abs(a["line1"] - b["line1"])))}
    res["rope_mode_max_rad_s"] = fastest_mode(model_qs, q0s)
    return res


def linearised_eigenvalues(model, q0) -> np.ndarray:
    """Eigenvalues of the linearised model (calm water) at rest at ``q0``, largest |lambda| first [1/s]."""
    from jax.flatten_util import ravel_pytree

    from fpvjax.sim._simulate import _vector_field

    flat, unravel = ravel_pytree(model.initial_state(q0))
    jac = jax.jacfwd(lambda y: _vector_field(0.0, y, (model, None, model.inverse_mass_matrix(), unravel)))(flat)
    lam = np.linalg.eigvals(np.asarray(jac))
    return lam[np.argsort(-np.abs(lam))]


def fastest_mode(model, q0) -> float:
    """Largest |eigenvalue| of the linearised model at rest [rad/s] (the explicit step's stability bound)."""
    return float(np.abs(linearised_eigenvalues(model, q0)[0]))


def comparison_section(array, db, duration, log):
    out = {}
    for case_name in ("WR3", "WR10"):
        case = load_case(case_name)
        load = wave_load(case.wave(), db)
        window = case.steady_window(duration)
        row = {}
        for kind, settings in (("lumped", None), ("quasi-static", SolverSettings())):
            model, q0 = build(array, db, kind, case_name)
            if settings is None:
                (el,) = [e for e in model.forces if e.name == "mooring"]
                settings = SolverSettings(solver="bosh3", step=1.5 / omega_max(el))
            t0 = time.perf_counter()
            ys, result, _ = run_array(model, load, q0, duration, settings)()
            s = summarise(model, ys, duration, q0)
            t_m = np.arange(0.0, duration + 1e-12, 1.0 / 120.0)
            stats = {}
            for ch, t, x in (("surge1", t_m, s["surge1"]), ("line1_tension", s["t_tension"], s["line1"]),
                             ("line3_tension", s["t_tension"], s["line3"])):
                sel = (t >= window[0]) & (t <= window[1])
                amp, _ = first_harmonic(t, x, case.wave_period, window=window)
                stats[ch] = {"mean": float(np.mean(x[sel])), "amplitude": float(amp), "min": float(x[sel].min()),
                             "max": float(x[sel].max())}
            row[kind] = {**stats, "ok": bool(result == diffrax.RESULTS.successful), "wall_s": time.perf_counter() - t0}
            log(f"  {case_name} {kind}: " + ", ".join(f"{k} mean {v['mean']:.5g} amp {v['amplitude']:.4g}" for k, v in stats.items()))
        row["difference_qs_minus_lumped"] = {
            ch: {"mean": row["quasi-static"][ch]["mean"] - row["lumped"][ch]["mean"],
                 "amplitude_rel": row["quasi-static"][ch]["amplitude"] / row["lumped"][ch]["amplitude"] - 1.0}
            for ch in ("surge1", "line1_tension", "line3_tension")}
        out[case_name] = {"duration_s": duration, "window_s": list(window), **row}
    return out


def single_line_section(array, duration, batch, peer_runs, repeats, log):
    from _moordyn_peer import run_moordyn

    m = array.mooring_lines[0]
    fair = np.asarray(array.hole_global_position(m.fairlead))
    anchor = np.asarray(m.pulley)
    (el,) = mooring_from_array(array, model="lumped")
    length = float(el.line.unstretched_length[0])
    line = make_line(segments=19, unstretched_length=length, ea=m.ea, mass_per_length=m.mass_per_length,
                     weight_per_length=m.mass_per_length * 9.81, diameter=m.diameter, far_end="anchor")
    motion = SinusoidalMotion(fair, np.array([0.003, 0.002, 0.004]), 1.2)
    dt = 1e-4
    t = np.arange(0.0, duration + 1e-12, dt)
    ts_out = jnp.asarray(t[::100])  # 100 Hz output
    p = np.asarray(jax.vmap(motion)(jnp.asarray(t)))
    v = np.asarray(jax.vmap(lambda s: jax.jvp(motion, (s,), (jnp.ones_like(s),))[1])(jnp.asarray(t)))
    res = {"duration_s": duration, "dt_s": dt, "segments": 19, "far_end": "fixed anchor at the pulley (MoorDyn has no pulley+spring)"}
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        peer, tmd = run_moordyn(Path(tmp), line, anchor, p, v, dt, timing=True)
        res["moordyn_one_line_s"] = time.perf_counter() - t0
        res["moordyn_one_line_cpu_s"] = time.process_time() - c0
        res["moordyn_init_s"], res["moordyn_steps_s"] = tmd["init_s"], tmd["steps_s"]
    log(f"  MoorDyn one line: {res['moordyn_one_line_s']:.2f} s (initial condition {res['moordyn_init_s']:.2f} s, "
        f"{len(t) - 1} steps {res['moordyn_steps_s']:.2f} s)")
    for solver in ("tsit5", "bosh3"):
        f = eqx.filter_jit(lambda ln, s=solver: line_solve(ln, motion, anchor, ts_out, duration, dt=dt, solver=s)[0]["fairlead_tension"])
        ten, tm = timed(lambda: f(line), max(repeats, 3), log, f"fpvjax one line {solver}")
        diff = np.asarray(ten) - peer[::100]
        res[f"fpvjax_{solver}"] = {**tm, "peer_over_fpvjax": res["moordyn_one_line_s"] / tm["median_s"],
                                   "peer_over_fpvjax_cpu": res["moordyn_one_line_cpu_s"] / tm["cpu_s"],
                                   "peer_steps_only_over_fpvjax": res["moordyn_steps_s"] / tm["median_s"],
                                   "rms_rel_diff_vs_moordyn": float(np.sqrt(np.mean(diff**2)) / np.sqrt(np.mean(peer**2)))}
    rng = np.random.default_rng(0)
    scale = lambda: jnp.asarray(rng.uniform(0.8, 1.2, batch))  # noqa: E731
    s_mu = scale()  # mass and weight together (MoorDyn derives the weight from the mass)
    lines = eqx.tree_at(lambda x: (x.ea, x.diameter, x.mass_per_length, x.internal_damping, x.weight_per_length),
                        jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (batch,) + jnp.shape(a)), line),
                        (line.ea * scale(), line.diameter * scale(), line.mass_per_length * s_mu,
                         jnp.asarray(rng.uniform(0.0, 0.02, batch)), line.weight_per_length * s_mu))
    fb = eqx.filter_jit(jax.vmap(lambda ln: line_solve(ln, motion, anchor, ts_out, duration, dt=dt, solver="bosh3")[0]["fairlead_tension"]))
    _, tmb = timed(lambda: fb(lines), max(1, repeats // 2), log, f"fpvjax vmap batch of {batch} (bosh3)")
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        steps_only = 0.0
        for k in range(peer_runs):
            lk = jax.tree_util.tree_map(lambda a: a[k], lines)
            steps_only += run_moordyn(Path(tmp), lk, anchor, p, v, dt, timing=True)[1]["steps_s"]
        per_run = (time.perf_counter() - t0) / peer_runs
        per_run_cpu = (time.process_time() - c0) / peer_runs
        per_run_steps = steps_only / peer_runs
    res["batch"] = {"size": batch, **tmb, "per_line_s": tmb["median_s"] / batch, "moordyn_runs_timed": peer_runs,
                    "moordyn_per_run_s": per_run, "moordyn_per_run_steps_only_s": per_run_steps,
                    "moordyn_sequential_s_scaled": per_run * batch, "speedup_vs_moordyn": per_run * batch / tmb["median_s"],
                    "speedup_vs_moordyn_steps_only": per_run_steps * batch / tmb["median_s"],
                    "moordyn_per_run_cpu_s": per_run_cpu, "speedup_vs_moordyn_cpu": per_run_cpu * batch / tmb["cpu_s"]}
    log(f"  batch: {tmb['median_s']:.2f} s for {batch} lines vs MoorDyn {per_run * batch:.1f} s "
        f"({peer_runs} runs timed; stepping alone {per_run_steps * batch:.1f} s): x{res['batch']['speedup_vs_moordyn']:.2f} "
        f"(x{res['batch']['speedup_vs_moordyn_steps_only']:.2f} against stepping alone)")
    return res


def print_table(res):
    f, c, s = res["forward"], res["comparison"], res["single_line"]
    rows = []
    for k in ("lumped_tsit5_pid", "lumped_dopri8_pid", "lumped_bosh3_constant", "lumped_bosh3_constant_10_segments",
              "lumped_bosh3_constant_5_segments", "lumped_kvaerno5_pid", "quasi_static_tsit5_pid", "quasi_static_dopri8_pid"):
        e = f[k]
        extra = f", vs tsit5: surge {e['vs_tsit5']['surge1_max_abs_diff_m']:.1e} m, T1 {e['vs_tsit5']['line1_max_abs_diff_N']:.1e} N" if "vs_tsit5" in e else ""
        if "vs_19_segments" in e:
            v = e["vs_19_segments"]
            extra = f", vs 19 segments: surge {v['surge1_max_abs_diff_m']:.1e} m, T1 {v['line1_max_abs_diff_N']:.1e} N (T1 amplitude {v['line1_amplitude_19']:.1e} N)"
        rows.append((k, f"x{e['realtime_factor']:.2f} real time wall, x{e['realtime_factor_cpu']:.2f} CPU ({e['median_s']:.2f} s wall run, "
                        f"compile ~{e['compile_cpu_s_est']:.1f} s CPU), {e['steps']} steps, {e['us_per_step_cpu']:.1f} us/step CPU{extra}"))
    for case, row in c.items():
        d = row["difference_qs_minus_lumped"]
        rows.append((f"{case} qs - lumped", ", ".join(f"{ch}: mean {v['mean']:+.3g}, amp {100 * v['amplitude_rel']:+.2f} %" for ch, v in d.items())))
    for solver in ("tsit5", "bosh3"):
        e = s[f"fpvjax_{solver}"]
        rows.append((f"one line {solver}", f"{e['median_s']:.3f} s vs MoorDyn {s['moordyn_one_line_s']:.2f} s "
                                         f"(stepping alone {s['moordyn_steps_s']:.2f} s): MoorDyn/fpvjax x{e['peer_over_fpvjax']:.2f} "
                                         f"(x{e['peer_steps_only_over_fpvjax']:.2f}); RMS diff {100 * e['rms_rel_diff_vs_moordyn']:.4f} %"))
    b = s["batch"]
    rows.append((f"vmap batch {b['size']}", f"{b['median_s']:.2f} s ({1e3 * b['per_line_s']:.1f} ms/line) vs MoorDyn "
                                         f"{b['moordyn_sequential_s_scaled']:.1f} s (stepping alone {b['moordyn_per_run_steps_only_s'] * b['size']:.1f} s): "
                                         f"x{b['speedup_vs_moordyn']:.2f} (x{b['speedup_vs_moordyn_steps_only']:.2f})"))
    w = max(len(a) for a, _ in rows)
    print("\n" + "-" * 110)
    for a, b_ in rows:
        print(f"{a:<{w}}  {b_}")
    print(f"{'machine':<{w}}  nproc {res['machine']['nproc']}, {res['machine']['cpu']}, load {loadavg()}")
    print("-" * 110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--peer-runs", type=int, default=None, help="MoorDyn runs timed for the batch comparison (default 16)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    quick = args.quick
    repeats = args.repeats or (1 if quick else 3)
    out = args.out or (Path("/tmp/mooring_line_quick.json") if quick else ROOT / "benchmarks" / "results" / "mooring_line.json")
    log = lambda m: print(m, flush=True)  # noqa: E731
    array = default_array()
    db = load_database(array)
    res = {"machine": machine_info({"jax": jax.__version__, "diffrax": diffrax.__version__, "equinox": eqx.__version__}),
           "targets": TARGETS, "quick": quick}
    log(f"mooring-line benchmark ({'quick' if quick else 'full'}), load {loadavg()}")
    log("forward, WR3 on the 3x2:")
    res["forward"] = forward_section(array, db, 4.0 if quick else 60.0, repeats, log, quick)
    log("lumped vs quasi-static:")
    res["comparison"] = comparison_section(array, db, 8.0 if quick else 46.5, log)
    log("one line vs MoorDyn:")
    res["single_line"] = single_line_section(array, 0.3 if quick else 2.4, 16 if quick else 256,
                                             args.peer_runs or (2 if quick else 16), repeats, log)
    f = res["forward"]
    lumped19 = ("lumped_tsit5_pid", "lumped_dopri8_pid", "lumped_bosh3_constant")
    res["targets_met"] = {"lumped_19_segments_cpu": max(f[k]["realtime_factor_cpu"] for k in lumped19) >= TARGETS["lumped_realtime_min"],
                          "quasi_static_cpu": max(f[k]["realtime_factor_cpu"] for k in ("quasi_static_tsit5_pid", "quasi_static_dopri8_pid"))
                          >= TARGETS["quasi_static_realtime_min"],
                          "batch_ahead_of_moordyn": res["single_line"]["batch"]["speedup_vs_moordyn"] > 1.0}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1, default=float))
    print_table(res)
    log(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
