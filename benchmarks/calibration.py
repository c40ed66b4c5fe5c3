"""Calibration benchmark: simulations to reach the optimum (gradient vs Nelder-Mead) and the joint WR1-WR9 fit.

Usage::

    python benchmarks/calibration.py            # full run (about 20-40 min on a shared 2-core CPU)
    python benchmarks/calibration.py --quick    # smoke run: 2 parameters, short runs, JSON to /tmp

The problems
------------
1. **Gradient vs Nelder-Mead.**  A degraded synthetic WR3 run (6 s, 5 % noise, 0.1 mN
   load-cell steps, response lag 13 ms) of the reference 3x2 with quasi-static lines;
   truth surge damping 3.2 N/(m/s)^2, straight / diagonal rope stiffness 160 / 115 N/m,
   mooring spring 1.1 N/m; fit all four and the run's time offset (5 unknowns) from
   8, 400, 250, 2.5 (2.2-2.5x off) and offset 0.  fpvjax: ``calibrate``'s default
   Levenberg-Marquardt on forward-mode Jacobians (offsets profiled out, step extension,
   Broyden updates: ``fpvjax/calibrate/_optimise.py``), and for the record the plain method
   (those three off).  Peers: ``scipy.optimize.minimize(method="Nelder-Mead",
   adaptive=True)`` (a) on the same loss, the same unconstrained vector (log-parameters,
   offset / 10 ms) and the same start, initial simplex steps 0.5 (a factor 1.65 per
   parameter, 5 ms); (b) on the profiled problem fpvjax's LM solves (the four
   log-parameters; each evaluation at the run's best offset, found without a solve);
   at most ``--nm-maxfev`` evaluations each.
   *Reached* means a loss within :math:`\\Delta\\chi^2 = 1` of the lower of the two LM
   fits' final losses :math:`L^*`, i.e. :math:`L \\le L^*(1 + 1/(n - p))` with :math:`n` residuals: the
   parameters are then within about one standard error of the optimum.  Simulations
   are forward-equivalents: a forward counts 1, a Jacobian its measured cost (median
   wall time of the Jacobians over the median of the forwards, same run).
2. **Joint WR1-WR9 damping fit.**  Nine synthetic regular runs of ``--joint-duration``
   (default 15 s; equal lengths, so one batched solve) with one truth (linear surge
   damping 0.02 N/(m/s), quadratic 3.2 N/(m/s)^2); fit both, shared by all runs, plus
   nine offsets, from 0.05 and 9.0.  Wall time of ``calibrate`` including compilation
   (target < 5 min), and without (the same fit again on the warm cache).

3. **Long records** (issue 23; ``--long``, problem 3 only, merged into the JSON under
   ``long_records``): the 30 s WR3 run of the issue (truth diagonal ropes 100 N/m, surge damping
   3.0; fit the damping and both rope stiffnesses), an irregular-wave run (WIRR2, 20 s, four
   parameters) and a steep regular run whose ropes snatch (WR10, 20 s, three parameters), each
   fitted from the model's defaults and from the truth: wall time, simulation-equivalents,
   iterations, the stopping criterion, the final loss against the truth-started fit's and the
   parameter gaps in standard errors.  ``--label before --root DIR`` runs the same with the
   fpvjax of another checkout (the code before the change), ``--cases`` picks some.

4. **The issue's command line** (``--cli``, merged under ``cli``): ``fpvjax synth`` of the 30 s WR3
   run, then ``fpvjax calibrate`` of it (the three parameters from the defaults) twice in fresh
   processes on one new compilation-cache directory: the first run compiles everything (a
   newcomer's), the second reads the compiled programs back (every later calibration of runs of
   that shape).

5. **The calibration's integrator** (``--solvers``, merged under ``solvers``): one forward of the calibration
   problem at the default start, for the 30 s WR3 run, the WR10 snatching run, the WIRR2 run (20 s each) and
   a 3 s WR3 run with lumped-mass lines, with Tsit5 and Dopri8 at the calibration's rtol 1e-9: wall time
   (best of two after the compile) and the residual's relative error against Dopri8 at rtol 1e-11 (on the
   lumped-mass lines that reference exceeds its step budget, and a 1e6 budget ran for over 8 minutes): the
   measurements behind :func:`fpvjax.calibrate.calibration_settings`.

Prints a table and writes ``benchmarks/results/calibration.json`` (``--quick``:
``/tmp/calibration_quick.json``).  Load averages are recorded (the CPU may be shared).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import code_info, loadavg, machine_info as _machine_info  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_CODE = Path(sys.argv[sys.argv.index("--root") + 1]).resolve() if "--root" in sys.argv[:-1] else ROOT
sys.path.insert(0, str(_CODE))

import fpvjax  # noqa: E402,F401  (float64)
from fpvjax.calibrate import CalibrationProblem, calibrate, synthesize  # noqa: E402

FOUR = ["damping.quadratic.surge", "ropes.straight.stiffness", "ropes.diagonal.stiffness", "mooring.spring_stiffness"]
TRUTH = {"damping.quadratic.surge": 3.2, "ropes.straight.stiffness": 160.0, "ropes.diagonal.stiffness": 115.0,
         "mooring.spring_stiffness": 1.1}
START = {"damping.quadratic.surge": 8.0, "ropes.straight.stiffness": 400.0, "ropes.diagonal.stiffness": 250.0,
         "mooring.spring_stiffness": 2.5}
JOINT_FIT = ["damping.quadratic.surge", "damping.linear.surge"]
JOINT_TRUTH = {"damping.quadratic.surge": 3.2, "damping.linear.surge": 0.02}
JOINT_START = {"damping.quadratic.surge": 9.0, "damping.linear.surge": 0.05}
TARGETS = {"nelder_mead_over_gradient_min": 10.0, "joint_fit_wall_s_max": 300.0, "long_wr3_30s_wall_s_max": 90.0}
LONG = {
    "wr3-30s": {"case": "WR3", "duration": 30.0, "seed": 3, "truth": {"ropes.diagonal.stiffness": 100.0, "damping.quadratic.surge": 3.0},
                "fit": ["damping.quadratic.surge", "ropes.diagonal.stiffness", "ropes.straight.stiffness"],
                "nominal": {"ropes.straight.stiffness": 183.0}},
    "irregular-20s": {"case": "WIRR2", "duration": 20.0, "seed": 4, "truth": {**TRUTH, "damping.quadratic.surge": 3.5},
                      "fit": FOUR, "nominal": {}},
    "snatch-20s": {"case": "WR10", "duration": 20.0, "seed": 5,
                   "truth": {"damping.quadratic.surge": 0.1, "ropes.straight.stiffness": 160.0, "ropes.diagonal.stiffness": 115.0},
                   "fit": FOUR[:3], "nominal": {}},
}


def machine() -> dict:
    import diffrax
    import equinox
    import jax
    import optax
    import scipy

    return _machine_info({"jax": jax.__version__, "diffrax": diffrax.__version__, "equinox": equinox.__version__,
                          "optax": optax.__version__, "scipy": scipy.__version__, "numpy": np.__version__})


def nelder_mead(problem, threshold: float, maxfev: int, log, profiled: bool = False) -> dict:
    """scipy's adaptive Nelder-Mead from the problem's start; ``profiled``: over the physical parameters
    alone, each evaluation at its runs' best time offsets (the reduced problem fpvjax's LM solves)."""
    from scipy.optimize import minimize

    p = len(problem.names)
    x0 = problem.x0[:p] if profiled else problem.x0
    simplex = np.vstack([x0] + [x0 + 0.5 * np.eye(x0.size)[k] for k in range(x0.size)])
    trace, best = [], [math.inf]
    t0 = time.perf_counter()

    def f(x):
        if profiled:
            _, r, _, ok = problem.profiled_forward(np.concatenate([x, problem.x0[p:]]), count=False)
            value = float(r @ r) if ok else math.inf
        else:
            value = problem.loss(x, count=False)
        best[0] = min(best[0], value)
        trace.append(best[0])
        if len(trace) % 50 == 0:
            log(f"    Nelder-Mead{' (profiled)' if profiled else ''}: {len(trace)} evaluations, best loss {best[0]:.8g} "
                f"(target {threshold:.8g})")
        return value

    res = minimize(f, x0, method="Nelder-Mead", options={"initial_simplex": simplex, "maxfev": maxfev, "adaptive": True,
                                                        "xatol": 1e-6, "fatol": 1e-12})
    reached = next((k + 1 for k, v in enumerate(trace) if v <= threshold), None)
    values = problem.values(np.concatenate([res.x, problem.x0[p:]]) if profiled else res.x)
    return {"unknowns": int(x0.size), "evaluations": len(trace), "evaluations_to_reach": reached, "best_loss": float(min(trace)),
            "final_values": values, "message": str(res.message), "wall_s": time.perf_counter() - t0,
            "trace_every_10": trace[::10]}


def _lm_entry(result, cost, threshold, wall) -> dict:
    sims = [h["counts"]["forward"] + cost * h["counts"]["jacobian"] for h in result.history]
    reached = next((s for s, h in zip(sims, result.history) if h["loss"] <= threshold), None)
    return {"loss_initial": result.loss_initial, "loss_final": result.loss_final, "iterations": result.iterations,
            "n_jacobian": result.n_jacobian, "n_forward": result.n_forward, "simulations_to_reach": reached,
            "simulations_total": result.n_simulations, "wall_s_with_compile": wall, "fitted": result.parameters,
            "std_errors": result.std_errors, "time_offsets": result.time_offsets, "stop_reason": result.stop_reason,
            "loss_path": [h["loss"] for h in result.history], "simulations_path": sims}


def _ratio(nm: dict, reached) -> tuple:
    if reached is None:
        return None, None
    if nm["evaluations_to_reach"] is None:
        return None, nm["evaluations"] / reached
    return nm["evaluations_to_reach"] / reached, None


def bench_peer(args, log) -> dict:
    log("1. gradient (Levenberg-Marquardt) vs Nelder-Mead on the four-parameter WR3 problem")
    names = FOUR[:2] if args.quick else FOUR
    run = synthesize("WR3", params=TRUTH, duration=args.duration, noise_frac=0.05, seed=7, time_offset=0.013)
    problem = CalibrationProblem(run, names, initial={k: START[k] for k in names})
    t0 = time.perf_counter()
    result = calibrate(run, names, problem=problem)
    wall = time.perf_counter() - t0
    # The plain method (no accelerations), for the record: what the accelerations buy.
    t0 = time.perf_counter()
    plain = calibrate(run, names, problem=problem, profile_offsets=False, extend=False, broyden=False)
    wall_plain = time.perf_counter() - t0
    for _ in range(args.repeats):  # more timings of both kinds for the cost ratio
        problem.measure_costs(result.problem.x0)
        problem.counters.forward.append(_timed(lambda: problem.forward(problem.x0, count=False)))
        problem.counters.jacobian.append(_timed(lambda: problem.jacobian(problem.x0, count=False)))
    cost = problem.counters.cost("jacobian")
    n_rows = int(np.sum(problem.block_id >= 0))
    p = problem.x0.size
    best = min(result.loss_final, plain.loss_final)
    threshold = best * (1.0 + 1.0 / (n_rows - p))
    lm, lm_plain = _lm_entry(result, cost, threshold, wall), _lm_entry(plain, cost, threshold, wall_plain)
    for label, entry in (("LM", lm), ("LM, plain", lm_plain)):
        log(f"  {label}: loss {entry['loss_initial']:.6g} -> {entry['loss_final']:.8g} in {entry['iterations']} iterations, "
            f"{entry['n_jacobian']} Jacobians + {entry['n_forward']} forwards; Jacobian = {cost:.2f} forwards; "
            f"{entry['simulations_to_reach']} forward-equivalents to reach the target; {entry['wall_s_with_compile']:.1f} s "
            "with compilation")
    out = {
        "problem": {"case": "WR3", "duration_s": args.duration, "truth": {k: TRUTH[k] for k in names},
                    "start": {k: START[k] for k in names}, "fitted": names + ["time offset"], "n_residuals": n_rows,
                    "noise_frac": 0.05, "time_offset_s": 0.013},
        "jacobian_cost_forwards": cost, "forward_median_s": statistics.median(problem.counters.forward[1:]),
        "jacobian_median_s": statistics.median(problem.counters.jacobian[1:]),
        "gradient": {"method": "lm (profile_offsets, extend, broyden: the defaults)", **lm},
        "gradient_plain": {"method": "lm (profile_offsets=False, extend=False, broyden=False)", **lm_plain},
        "threshold_loss": threshold,
    }
    for key, profiled in (("nelder_mead", False), ("nelder_mead_profiled", True)):
        log(f"  Nelder-Mead{' on the profiled problem' if profiled else ''} from the same start "
            f"(at most {args.nm_maxfev} evaluations) ...")
        nm = nelder_mead(problem, threshold, args.nm_maxfev, log, profiled=profiled)
        ratio, lower = _ratio(nm, lm["simulations_to_reach"])
        log(f"  Nelder-Mead: {nm['evaluations']} evaluations, best loss {nm['best_loss']:.8g}, reached the target after "
            f"{nm['evaluations_to_reach']} -> ratio {f'{ratio:.2f}' if ratio is not None else f'> {lower}'}")
        out[key] = nm
        out[f"ratio_{key}_over_gradient"] = ratio
        out[f"ratio_{key}_lower_bound"] = lower
    out["ratio_nelder_mead_over_gradient_plain"] = _ratio(out["nelder_mead"], lm_plain["simulations_to_reach"])[0]
    return out


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench_joint(args, log) -> dict:
    cases = ["WR1", "WR3", "WR5"] if args.quick else [f"WR{k}" for k in range(1, 10)]
    log(f"2. joint damping fit over {', '.join(cases)} ({args.joint_duration:g} s each)")
    t0 = time.perf_counter()
    runs = [synthesize(c, params=JOINT_TRUTH, duration=args.joint_duration, seed=k) for k, c in enumerate(cases)]
    synth = time.perf_counter() - t0
    out = {"cases": cases, "duration_s": args.joint_duration, "truth": JOINT_TRUTH, "start": JOINT_START,
           "synthesis_wall_s": synth, "loadavg_before": loadavg()}
    for label in ("with_compile", "warm"):
        t0 = time.perf_counter()
        result = calibrate(runs, JOINT_FIT, initial=JOINT_START)
        wall = time.perf_counter() - t0
        out[label] = {"wall_s": wall, "iterations": result.iterations, "simulations": result.n_simulations,
                      "n_jacobian": result.n_jacobian, "n_forward": result.n_forward, "loss_final": result.loss_final,
                      "groups": [g.n_runs for g in result.problem.groups], "fitted": result.parameters,
                      "std_errors": result.std_errors, "loadavg_after": loadavg()}
        log(f"  {label}: {wall:.1f} s, {result.iterations} iterations, {result.n_simulations:.1f} simulation-equivalents; "
            + ", ".join(f"{n} = {result.parameters[n]:.5g} +- {result.std_errors[n]:.2g}" for n in JOINT_FIT))
    return out


def bench_long(names, log) -> dict:
    """Problem 3 (module doc): per case the fits from the defaults and from the truth."""
    from fpvjax.calibrate import DEFAULT_TENSION_RESOLUTION

    out = {}
    for name in names:
        spec = LONG[name]
        run = synthesize(spec["case"], params=spec["truth"], duration=spec["duration"], seed=spec["seed"],
                         tension_resolution=DEFAULT_TENSION_RESOLUTION)
        truth = {**spec["nominal"], **spec["truth"]}
        entry = {"case": spec["case"], "duration_s": spec["duration"], "fit": spec["fit"], "truth": truth}
        for label, initial in (("from_defaults", None), ("from_truth", {k: truth[k] for k in spec["fit"]})):
            t0, load = time.perf_counter(), loadavg()
            result = calibrate(run, spec["fit"], initial=initial)
            entry[label] = {"wall_s": time.perf_counter() - t0, "loadavg_before": load, "iterations": result.iterations,
                            "simulations": result.n_simulations, "n_jacobian": result.n_jacobian, "n_forward": result.n_forward,
                            "loss_final": result.loss_final, "converged": result.converged, "stop_reason": result.stop_reason,
                            "criterion": getattr(result, "criterion", None), "step_se": getattr(result, "step_se", None),
                            "parameters": result.parameters, "std_errors": result.std_errors,
                            "restart": getattr(result, "restart", None)}
            log(f"  {name} {label}: {entry[label]['wall_s']:.1f} s, {result.iterations} iterations, "
                f"{result.n_simulations:.1f} simulation-equivalents, loss {result.loss_final:.8g} ({result.stop_reason})")
        d, t = entry["from_defaults"], entry["from_truth"]
        entry["loss_excess_relative"] = (d["loss_final"] - t["loss_final"]) / t["loss_final"]
        entry["gap_in_std_errors"] = {k: abs(d["parameters"][k] - t["parameters"][k]) / t["std_errors"][k] for k in spec["fit"]}
        entry["max_gap_in_std_errors"] = max(entry["gap_in_std_errors"].values())
        entry["truth_error_in_std_errors"] = {k: abs(d["parameters"][k] - truth[k]) / d["std_errors"][k] for k in spec["fit"]}
        out[name] = entry
    return out


def main_long(args, log) -> int:
    out_path = args.out or ROOT / "benchmarks" / "results" / "calibration.json"
    res = json.loads(out_path.read_text()) if out_path.exists() else {}
    names = args.cases.split(",") if args.cases else list(LONG)
    log(f"3. long records ({args.label}: fpvjax from {_CODE}), load average {loadavg()}")
    block = res.setdefault("long_records", {})
    block[args.label] = {"code": code_info(), "machine": machine(), "cases": {**block.get(args.label, {}).get("cases", {}),
                                                                             **bench_long(names, log)}}
    log("\n| case | run | from defaults: wall / simulations / iterations | loss over truth-started | largest gap [SE] |")
    log("| --- | --- | --- | --- | --- |")
    for name, e in block[args.label]["cases"].items():
        d = e["from_defaults"]
        log(f"| {name} | {args.label} | {d['wall_s']:.0f} s / {d['simulations']:.0f} / {d['iterations']} | "
            f"{e['loss_excess_relative']:+.2e} | {max(e['gap_in_std_errors'].values()):.2f} |")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(res, indent=1, default=float) + "\n")
    log(f"wrote {out_path}")
    return 0


def main_cli(args, log) -> int:
    """Problem 4 (module doc): the issue's commands, cold and warm compilation cache."""
    import os
    import subprocess
    import tempfile

    out_path = args.out or ROOT / "benchmarks" / "results" / "calibration.json"
    spec = LONG["wr3-30s"]
    with tempfile.TemporaryDirectory(prefix="fpvjax-bench-cli-") as tmp:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "FPVJAX_COMPILATION"))}
        env.update(FPVJAX_CACHE=str(Path(tmp) / "cache"), PYTHONPATH=str(_CODE))
        run = Path(tmp) / "wr3_30s.nc"
        cli = [sys.executable, "-c", "import sys; from fpvjax.cli import main; sys.exit(main(sys.argv[1:]))"]
        synth = cli + ["synth", "--case", spec["case"], "--duration", str(spec["duration"]),
                 "--seed", str(spec["seed"]), "--out", str(run)]
        for name, value in spec["truth"].items():
            synth += ["--param", f"{name}={value}"]
        subprocess.run(synth, env=env, check=True, capture_output=True)
        command = cli + ["calibrate", "--measured", str(run), "--json"]
        for name in spec["fit"]:
            command += ["--fit", name]
        entry = {"command": "fpvjax calibrate --measured RUN " + " ".join(f"--fit {n}" for n in spec["fit"]),
                 "synth": " ".join(["fpvjax"] + synth[len(cli):-2])}
        for label in ("cold_cache", "warm_cache"):
            load, t0 = loadavg(), time.perf_counter()
            done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            out = json.loads(done.stdout)
            entry[label] = {"wall_s": wall, "loadavg_before": load, "fit_wall_s": out["wall_s"],
                            "iterations": out["iterations"], "loss_final": out["loss"]["final"],
                            "jacobian_s": out["timings_s"]["jacobian"], "forward_s": out["timings_s"]["forward"]}
            log(f"  {label}: {wall:.1f} s (the fit {out['wall_s']:.1f} s), {out['iterations']} iterations, "
                f"Jacobians {[round(v, 1) for v in out['timings_s']['jacobian']]} s, load {load}")
    res = json.loads(out_path.read_text()) if out_path.exists() else {}
    res["cli"] = {"code": code_info(), "machine": machine(), **entry}
    out_path.write_text(json.dumps(res, indent=1, default=float) + "\n")
    log(f"wrote {out_path}")
    return 0


SOLVER_RUNS = {
    "wr3-30s": {"case": "WR3", "duration": 30.0, "seed": 3, "truth": LONG["wr3-30s"]["truth"], "mooring": "quasi-static"},
    "snatch-20s": {"case": "WR10", "duration": 20.0, "seed": 5, "truth": LONG["snatch-20s"]["truth"], "mooring": "quasi-static"},
    "irregular-20s": {"case": "WIRR2", "duration": 20.0, "seed": 4, "truth": LONG["irregular-20s"]["truth"],
                      "mooring": "quasi-static"},
    "lumped-3s": {"case": "WR3", "duration": 3.0, "seed": 5, "truth": {}, "mooring": "lumped"},
}


def main_solvers(args, log) -> int:
    """Problem 5 (module doc): Tsit5 and Dopri8 at the calibration's tolerances, one forward each."""
    from fpvjax.sim import SolverSettings

    out_path = args.out or ROOT / "benchmarks" / "results" / "calibration.json"
    settings = {"reference": SolverSettings(solver="dopri8", rtol=1e-11, atol=1e-14),
                "tsit5": SolverSettings(rtol=1e-9, atol=1e-12), "dopri8": SolverSettings(solver="dopri8", rtol=1e-9, atol=1e-12)}
    res = json.loads(out_path.read_text()) if out_path.exists() else {}
    runs = dict(res.get("solvers", {}).get("runs", {})) if args.cases else {}
    for name, spec in SOLVER_RUNS.items():
        if args.cases and name not in args.cases.split(","):
            continue
        run = synthesize(spec["case"], params=spec["truth"], duration=spec["duration"], seed=spec["seed"], mooring=spec["mooring"])
        default = CalibrationProblem(run, FOUR[:2], mooring=spec["mooring"]).settings.solver_name  # calibration_settings
        entry, ref = {"case": spec["case"], "duration_s": spec["duration"], "mooring": spec["mooring"], "default": default}, None
        for label, st in settings.items():
            problem = CalibrationProblem(run, FOUR[:2], settings=st, mooring=spec["mooring"])
            problem.forward(problem.x0, count=False)  # compile
            walls, r, ok = [], None, True
            for _ in range(2):
                t0 = time.perf_counter()
                r, _, ok = problem.forward(problem.x0, count=False)
                walls.append(time.perf_counter() - t0)
            if label == "reference":
                ref = r if ok else None
                continue
            err = float(np.linalg.norm(r - ref) / np.linalg.norm(ref)) if ok and ref is not None else math.nan
            entry[label] = {"ok": bool(ok), "wall_s": min(walls), "relative_error": err, "loadavg": loadavg()}
            log(f"  {name} {label}: {'ok' if ok else 'FAILED'}, {min(walls):.2f} s, relative error {err:.2e}")
        runs[name] = entry
    res["solvers"] = {"code": code_info(), "machine": machine(), "rtol": 1e-9, "atol": 1e-12,
                      "reference": "dopri8 at rtol 1e-11, atol 1e-14", "runs": runs}
    out_path.write_text(json.dumps(res, indent=1, default=float) + "\n")
    log(f"wrote {out_path}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke run: two parameters, three joint cases, JSON to /tmp")
    ap.add_argument("--duration", type=float, default=6.0, help="WR3 run length for problem 1 [s] (default 6)")
    ap.add_argument("--joint-duration", type=float, default=None, help="run length of the joint fit [s] (default 15; quick 6)")
    ap.add_argument("--nm-maxfev", type=int, default=None, help="Nelder-Mead evaluation limit (default 1500; quick 300)")
    ap.add_argument("--repeats", type=int, default=3, help="extra timings of forward and Jacobian for the cost ratio")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--long", action="store_true", help="problem 3 only (long records), merged into the JSON")
    ap.add_argument("--cases", help=f"with --long: comma-separated cases of {sorted(LONG)}; with --solvers: of "
                    f"{sorted(SOLVER_RUNS)}, merged into the entry (default all)")
    ap.add_argument("--label", default="after", help="with --long: the entry to write (after, before)")
    ap.add_argument("--root", type=Path, default=None, help="with --long: import fpvjax from this checkout")
    ap.add_argument("--cli", action="store_true", help="problem 4 only (the issue's commands, cold and warm cache)")
    ap.add_argument("--solvers", action="store_true", help="problem 5 only (Tsit5 and Dopri8 at the calibration's rtol)")
    args = ap.parse_args(argv)
    if args.solvers:
        return main_solvers(args, lambda msg: print(msg, flush=True))
    if args.cli:
        return main_cli(args, lambda msg: print(msg, flush=True))
    if args.long:
        return main_long(args, lambda msg: print(msg, flush=True))
    args.joint_duration = args.joint_duration or (6.0 if args.quick else 15.0)
    args.nm_maxfev = args.nm_maxfev or (300 if args.quick else 1500)
    out_path = args.out or (Path("/tmp/calibration_quick.json") if args.quick else ROOT / "benchmarks" / "results" / "calibration.json")

    def log(msg):
        print(msg, flush=True)

    code = code_info()
    log(f"fpvjax calibration benchmark, load average {loadavg()}; code {str(code['git_head'])[:10]}"
        f"{' + uncommitted fpvjax changes' if code['fpvjax_dirty'] else ''}")
    res = {"machine": machine(), "code": code, "quick": bool(args.quick), "targets": TARGETS, "loadavg_start": loadavg()}
    res["gradient_vs_nelder_mead"] = bench_peer(args, log)
    res["joint_fit"] = bench_joint(args, log)
    res["loadavg_end"] = loadavg()
    peer, joint = res["gradient_vs_nelder_mead"], res["joint_fit"]

    def ratio_text(key):
        r, lower = peer[f"ratio_{key}_over_gradient"], peer[f"ratio_{key}_lower_bound"]
        return f"{r:.1f}x" if r is not None else (f"> {lower:.1f}x (Nelder-Mead did not reach it)" if lower else "n/a")

    def sims(entry):
        return f"{entry['simulations_to_reach']:.1f}" if entry["simulations_to_reach"] is not None else "not reached"

    target = f">= {TARGETS['nelder_mead_over_gradient_min']:g}x"
    rows = [
        ("gradient (LM, defaults): simulations to reach the optimum", sims(peer["gradient"]), ""),
        ("  plain LM (accelerations off)", sims(peer["gradient_plain"]), ""),
        ("  Jacobian cost (4 tangents; offsets analytic)", f"{peer['jacobian_cost_forwards']:.2f} forwards", ""),
        ("Nelder-Mead, 5 unknowns (parameters + offset): evaluations to reach it",
         str(peer["nelder_mead"]["evaluations_to_reach"]), ""),
        ("Nelder-Mead / gradient", ratio_text("nelder_mead"), target),
        ("Nelder-Mead on the profiled problem (4 unknowns): evaluations to reach it",
         str(peer["nelder_mead_profiled"]["evaluations_to_reach"]), ""),
        ("Nelder-Mead (profiled) / gradient", ratio_text("nelder_mead_profiled"), target),
        (f"joint {joint['cases'][0]}-{joint['cases'][-1]} damping fit, wall (with compile)", f"{joint['with_compile']['wall_s']:.1f} s",
         f"< {TARGETS['joint_fit_wall_s_max']:g} s"),
        ("  warm (compiled)", f"{joint['warm']['wall_s']:.1f} s", ""),
    ]
    log("\n| quantity | measured | target |\n| --- | --- | --- |")
    for r in rows:
        log(f"| {r[0]} | {r[1]} | {r[2]} |")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(res, indent=1, default=float) + "\n")
    log(f"wrote {out_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
