"""One damping model for all regular cases: linear + quadratic surge damping fitted to every run at once.

Usage::

    python calibrate/joint_damping.py                       # synthetic WR1, WR3, WR5, WR7, WR9 (8 s each)
    python calibrate/joint_damping.py --cases WR1 WR2 WR3 WR4 WR5 WR6 WR7 WR8 WR9
    python calibrate/joint_damping.py --measured WR*.nc

The synthetic runs carry each case's reference damping (the reference study's per-case
fudge) as their truth; one parameter set - ``damping.linear.surge`` B1 [N/(m/s)] and
``damping.quadratic.surge`` B2 [N/(m/s)^2], shared by all runs - is fitted to all of
them together (runs of one length are simulated in one batched solve).  The report
gives the shared values with standard errors and each run's misfit before and after,
which says how far one physical damping law goes towards replacing the per-case values.
Report: ``calibrate/results/joint_damping/``.
"""

from __future__ import annotations

import numpy as np

from _common import measured_runs, parser, report

FIT = ["damping.quadratic.surge", "damping.linear.surge"]
INITIAL = {"damping.quadratic.surge": 9.0, "damping.linear.surge": 0.05}


def per_run_loss(result, predictions) -> dict:
    """Weighted mean normalised squared error of each run's fitted channels (the time loss of that run alone)."""
    out = {}
    for info in result.runs:
        run = result.measured[info["label"]]
        t0, t1 = info["window_s"]
        errs = []
        for c in info["channels"]:
            t, y = run.channel(c)
            keep = (t >= t0) & (t <= t1) & np.isfinite(y)
            x = predictions[info["label"]][c][1]
            errs.append(np.mean((x[keep] - y[keep]) ** 2) / np.var(y[keep]))
        out[info["label"]] = float(np.mean(errs))
    return out


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0], "joint_damping")
    p.add_argument("--cases", nargs="+", default=["WR1", "WR3", "WR5", "WR7", "WR9"], help="regular cases")
    p.add_argument("--fit", nargs="+", default=FIT, help="shared parameters to fit")
    args = p.parse_args(argv)

    from fpvjax.calibrate import calibrate, synthesize

    if args.measured:
        runs = measured_runs(args.measured)
    else:
        runs = [synthesize(c, duration=args.duration, noise_frac=args.noise_frac, seed=k) for k, c in enumerate(args.cases)]
    result = calibrate(runs, args.fit, initial={k: v for k, v in INITIAL.items() if k in args.fit}, progress=args.progress)
    if not result.predictions_initial:
        result.predictions_initial = result.problem.forward(result.problem.x0, count=False)[1]
    before, after = per_run_loss(result, result.predictions_initial), per_run_loss(result, result.predictions_final)
    lines = [result.table(), "", f"{'run':10s} {'misfit before':>14s} {'after':>10s}   (mean normalised squared error)"]
    lines += [f"{k:10s} {before[k]:14.4g} {after[k]:10.4g}" for k in after]
    report(result, args.out, extra={"per_run_misfit": {"before": before, "after": after}}, text="\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
