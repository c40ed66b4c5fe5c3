"""Coverage of the calibration's standard errors: how often the truth lies inside the 1- and 2-sigma intervals.

Usage::

    python calibrate/coverage.py                                  # both sets, 20 seeds, 10 s runs
    python calibrate/coverage.py --set wr3 --seeds 20 --duration 30 --json benchmarks/results/calibration_coverage.json

Sets (the truth resimulated with a new noise seed each time, everything else as in the
originals):

* ``demo`` - the shipped set's recipe (``calibrate/make_shipped_set.py``): WR2, WR3 and WR5,
  surge damping 3.2 and straight ropes 160 N/m, fitting those two;
* ``wr3`` - issue 23's case: WR3 with diagonal ropes 100 N/m and surge damping 3.0,
  fitting the surge damping and both rope stiffnesses.

Each seed is fitted from the truth (``tests/test_calibrate.py`` and the slow
``tests/test_calibrate_uncertainty.py`` check that fits from the defaults reach the same
optimum to a tenth of a standard error), the fits reuse one compiled solve (same shapes,
new data), and for every fitted parameter the error in standard errors is recorded.  The
fractions within 1 and 2 standard errors, pooled over parameters and seeds, are compared
with the 95 % binomial bands around 68.3 % and 95.4 %.  The JSON feeds the coverage table
in ``docs/calibration-uncertainty.md`` (the docs build renders it from the JSON).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from _common import ROOT, write_json

SETS = {
    "demo": {"cases": ("WR2", "WR3", "WR5"), "truth": {"damping.quadratic.surge": 3.2, "ropes.straight.stiffness": 160.0},
             "fit": ["damping.quadratic.surge", "ropes.straight.stiffness"]},
    "wr3": {"cases": ("WR3",), "truth": {"ropes.diagonal.stiffness": 100.0, "damping.quadratic.surge": 3.0},
            "fit": ["damping.quadratic.surge", "ropes.diagonal.stiffness", "ropes.straight.stiffness"]},
}
NOMINAL_STRAIGHT = 183.0
DEFAULT_JSON = ROOT / "benchmarks" / "results" / "calibration_coverage.json"


def band(n: int, p: float) -> tuple[float, float]:
    """The central 95 % binomial interval of the fraction of ``n`` trials with probability ``p``."""
    from scipy.stats import binom

    lo, hi = binom.interval(0.95, n, p)
    return float(lo / n), float(hi / n)


def _git_head() -> str | None:
    import subprocess

    done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    return done.stdout.strip() or None


def run_set(name: str, seeds: int, duration: float, first_seed: int = 100) -> dict:
    from fpvjax.calibrate import DEFAULT_TENSION_RESOLUTION, CalibrationProblem, calibrate, synthesize

    spec = SETS[name]
    truth = {"ropes.straight.stiffness": NOMINAL_STRAIGHT, **spec["truth"]} if name == "wr3" else dict(spec["truth"])
    fit_truth = {k: truth[k] for k in spec["fit"]}
    rows, t0 = [], time.perf_counter()
    for s in range(seeds):
        seed = first_seed + s
        runs = [synthesize(case, params=spec["truth"], duration=duration, noise_frac=0.05, seed=seed * 10 + k,
                           tension_resolution=DEFAULT_TENSION_RESOLUTION) for k, case in enumerate(spec["cases"])]
        problem = CalibrationProblem(runs, spec["fit"], initial=fit_truth)
        result = calibrate(runs, spec["fit"], problem=problem, measure_cost=False)
        rows.append({"seed": seed, "converged": result.converged, "criterion": result.criterion, "step_se": result.step_se,
                     "values": result.parameters, "std_errors": result.std_errors,
                     "z": {k: (result.parameters[k] - fit_truth[k]) / result.std_errors[k] for k in spec["fit"]},
                     "effective_samples": result.uncertainty.get("effective_samples")})
        print(f"{name} seed {seed}: " + ", ".join(f"{k.split('.')[-2]} z={v:+.2f}" for k, v in rows[-1]["z"].items()), flush=True)
    z = [abs(v) for r in rows for v in r["z"].values() if math.isfinite(v)]
    n = len(z)
    out = {"set": name, "code": _git_head(), "solver": problem.settings.solver_name,
           "cases": list(spec["cases"]), "duration_s": duration, "seeds": seeds, "fit": spec["fit"],
           "truth": fit_truth, "trials": n, "wall_s": time.perf_counter() - t0,
           "within_1se": sum(v <= 1.0 for v in z) / n, "within_2se": sum(v <= 2.0 for v in z) / n,
           "band_1se": band(n, 0.6827), "band_2se": band(n, 0.9545),
           "per_parameter": {k: {"within_1se": sum(abs(r["z"][k]) <= 1 for r in rows) / len(rows),
                                 "within_2se": sum(abs(r["z"][k]) <= 2 for r in rows) / len(rows),
                                 "rms_z": math.sqrt(sum(r["z"][k] ** 2 for r in rows) / len(rows))} for k in spec["fit"]},
           "rows": rows}
    out["inside_bands"] = bool(out["band_1se"][0] <= out["within_1se"] <= out["band_1se"][1]
                               and out["band_2se"][0] <= out["within_2se"] <= out["band_2se"][1])
    return out


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--set", choices=(*SETS, "all"), default="all")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--duration", type=float, default=10.0, help="record length [s] (default 10)")
    p.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = p.parse_args(argv)
    if args.seeds < 5:
        p.error("--seeds must be >= 5")
    names = list(SETS) if args.set == "all" else [args.set]
    data = json.loads(args.json.read_text()) if args.json.exists() else {"sets": []}
    for name in names:
        result = run_set(name, args.seeds, args.duration)
        # one entry per set and record length: the 10 s and 30 s studies of a set stand side by side
        data["sets"] = [s for s in data["sets"] if (s["set"], s["duration_s"]) != (name, args.duration)] + [result]
        write_json(args.json, data)
        print(f"{name}: within 1 SE {100 * result['within_1se']:.0f} % (band {result['band_1se']}), within 2 SE "
              f"{100 * result['within_2se']:.0f} % (band {result['band_2se']}); {result['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
