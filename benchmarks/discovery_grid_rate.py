"""Discovery's simulation grid rate: the interpolation misfit on discovery's own channels at 200, 400 and 800 Hz.

    PYTHONPATH=$PWD python benchmarks/discovery_grid_rate.py [--cases WR3,WIRR1,WR1+reference,WR4+reference] [--duration 6]

A noise-free synthetic run (motions at 120 Hz, tensions at 50 Hz, a 7.3 ms lag, no load-cell
rounding) of the base model is the record; the discovery problem at each grid rate evaluates its
residual at the truth's own parameters, so what remains is the grid's interpolation error
(Catmull-Rom from the grid to the measured times) plus the solver's tolerance.  Reported per channel
as the normalised RMS misfit (RMS / channel spread: the units of the held-out error, where 5 % sensor
noise is 0.05), and per family.  Writes ``benchmarks/results/discovery_grid_rate.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
RESULTS = ROOT / "benchmarks" / "results" / "discovery_grid_rate.json"
RATES = (200.0, 400.0, 800.0)
#: The record's lag [s] behind the wave (given to the residual, not fitted).  Not a multiple of any grid step: at
#: zero lag the 50 Hz tension samples fall on every grid point of a 200 Hz grid and the interpolation is exact
#: there, which hides its error on exactly the channels that ring.
LAG = -0.0073
#: ``CASE+reference``: the reference study's truth (viscous surge drag and pulley friction, no fudge damping), whose
#: undamped ropes ring near 15 Hz on the short waves.
REFERENCE_TRUTH = {"drag_surge": {"drag_coefficient": 2.0}, "pulley_friction": {"friction_force": 1.5e-3}}


def main(argv=None) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import loadavg, machine_info

    from fpvjax.discover import DiscoveryProblem, synthetic_run
    from fpvjax.discover._eliminate import neutral_value
    from fpvjax.discover._locate import channel_residuals, family
    from fpvjax.fit import TIME_OFFSET_SCALE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="WR3,WIRR1,WR1+reference,WR4+reference")
    ap.add_argument("--duration", type=float, default=6.0)
    args = ap.parse_args(argv)
    out = {"cases": {}, "rates_hz": list(RATES)}
    for label in args.cases.split(","):
        case, _, truth = label.partition("+")
        if truth not in ("", "reference"):
            ap.error(f"--cases: {label!r}: write CASE or CASE+reference")
        hidden = REFERENCE_TRUTH if truth else {}
        candidates = tuple(hidden)
        run = synthetic_run(case, hidden, candidates=candidates, duration=args.duration, seed=0, noise_frac=0.0,
                            time_offset=LAG, tension_resolution=0.0,
                            params={"damping.quadratic.surge": 0.0 if truth else 4.5})
        per_rate = {}
        for rate in RATES:
            t0 = time.perf_counter()
            p = DiscoveryProblem([run], candidates=candidates, grid_rate=rate)
            x = p.x0()
            x[p.offset_index(0)] = LAG / TIME_OFFSET_SCALE  # the record's own lag: no offset fit
            if truth:  # the truth's own parameters: the effects at their values, the fudge damping off
                i = p.names.index("damping.quadratic.surge")
                x[i] = neutral_value(p.params[i])
                for effect, values in hidden.items():
                    for name, value in values.items():
                        j = p.names.index(f"effect.{effect}.{name}")
                        x[j] = p.params[j].unconstrained(value)
            r, _, ok = p.forward(x, 0)
            series = channel_residuals(p, 0, r)
            chans = {c: float(np.sqrt(np.mean(e**2)) / p.preps[0].scale[c]) for c, (_, e, _) in series.items()}
            fams: dict = {}
            for c, v in chans.items():
                fams.setdefault(family(c), []).append(v)
            per_rate[f"{rate:g}"] = {"ok": bool(ok), "total": float(np.sqrt(r @ r)), "worst_channel": max(chans, key=chans.get),
                                     "worst": max(chans.values()), "per_family_max": {f: max(v) for f, v in fams.items()},
                                     "channels": chans, "seconds": round(time.perf_counter() - t0, 1)}
            print(case, rate, per_rate[f"{rate:g}"]["total"], per_rate[f"{rate:g}"]["worst_channel"],
                  per_rate[f"{rate:g}"]["worst"], flush=True)
        out["cases"][label] = per_rate
    out["machine"] = machine_info({"jax": jax.__version__})
    out["load_average"] = loadavg()
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1))
    for case, per_rate in out["cases"].items():
        print(f"| {case} | " + " | ".join(f"{k} Hz: total {v['total']:.2e}, worst {v['worst_channel']} {v['worst']:.2e}"
                                          for k, v in per_rate.items()) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
