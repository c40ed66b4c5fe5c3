"""Rope stiffness from rope tensions: straight and diagonal spring rates fitted to the rope tension channels.

Usage::

    python calibrate/rope_stiffness.py                      # synthetic WR3, 8 s
    python calibrate/rope_stiffness.py --measured WR3.nc --case-channels 'rope*_tension'

The synthetic truth has softer ropes than the nominal 0.183 / 0.130 N/mm: straight
0.160 N/mm and diagonal 0.110 N/mm (160 and 110 N/m); the fit starts from the nominal
values and uses only the ``rope*_tension`` channels (the load cells on the ropes),
with the response lag fitted.  Report: ``calibrate/results/rope_stiffness/``.
"""

from __future__ import annotations

from _common import measured_runs, parser, report

TRUTH = {"ropes.straight.stiffness": 160.0, "ropes.diagonal.stiffness": 110.0}
START = {"ropes.straight.stiffness": 183.0, "ropes.diagonal.stiffness": 130.0}


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0], "rope_stiffness")
    p.add_argument("--case", default="WR3", help="regular case of the synthetic run (default WR3)")
    p.add_argument("--case-channels", default="rope*_tension", help="channels fitted (glob, default rope*_tension)")
    args = p.parse_args(argv)

    from fpvjax.calibrate import calibrate, synthesize

    if args.measured:
        runs, truth = measured_runs(args.measured), None
    else:
        runs = [synthesize(args.case, params=TRUTH, duration=args.duration, noise_frac=args.noise_frac, seed=1)]
        truth = TRUTH
    result = calibrate(runs, list(START), initial=START, channels=[args.case_channels], progress=args.progress)
    report(result, args.out, truth=truth)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
