"""Moored surge and sway free decay: quadratic (and optionally linear) damping from decay runs.

Usage::

    python calibrate/decay_damping.py                       # synthetic surge + sway decays from 300 mm, 8 s each
    python calibrate/decay_damping.py --measured surge.nc sway.nc --fit damping.quadratic.surge damping.quadratic.sway

The reference study needed 5e-7 N/(mm/s)^2 (0.5 N/(m/s)^2) per float for the moored
surge/sway decay from a 300 mm offset.  Here the synthetic truth has that surge and
sway damping; the fit starts 3x off and uses the horizontal motions and the line tensions
(``--channels``; why not the rope tensions: see ``CHANNELS``).  A decay run's release offset comes from its
``initial_offset`` attribute (or its first samples).  Besides the time-domain fit, the
field's log-decrement analysis of float 1's surge is reported for comparison
(``fpvjax.analysis.decay_analysis``).  Report: ``calibrate/results/decay_damping/``.
"""

from __future__ import annotations

import numpy as np

from _common import measured_runs, parser, report

TRUTH = {"damping.quadratic.surge": 0.5, "damping.quadratic.sway": 0.5}
#: A decay is fitted on the floats' horizontal motions and the mooring-line tensions.  The rope tensions ring
#: at the rope modes (about 16 Hz) after the release, and their phase after a few seconds is so sensitive to the
#: damping that a time loss over them has local minima 10 % apart (measured: loss 0.0025 at the truth, 0.063 at
#: -20 %, 0.084 at -10 %, 0.060 at +10 %); they carry no information on the slow decay the damping sets.
CHANNELS = ("body*_surge", "body*_sway", "line*_tension")
START_FACTOR = 3.0


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0], "decay_damping")
    p.add_argument("--offset", type=float, default=0.3, help="synthetic release offset [m] (default 0.3)")
    p.add_argument("--fit", nargs="+", default=list(TRUTH), help="parameters to fit")
    p.add_argument("--channels", nargs="+", default=list(CHANNELS),
                   help=f"channels fitted (names or glob patterns; default {' '.join(CHANNELS)})")
    args = p.parse_args(argv)

    from fpvjax.analysis import decay_analysis
    from fpvjax.calibrate import calibrate, decay_case, synthesize

    if args.measured:
        runs, truth = measured_runs(args.measured), None
    else:
        case = decay_case(duration=args.duration)
        runs = [synthesize(case, params=TRUTH, initial_offset={dof: args.offset}, noise_frac=args.noise_frac, seed=k,
                           time_offset=0.0) for k, dof in enumerate(("surge", "sway"))]
        truth = TRUTH
    initial = {n: START_FACTOR * truth[n] for n in args.fit if truth and n in truth} or None
    # A decay starts at the release: no response lag to fit.
    result = calibrate(runs, args.fit, initial=initial, fit_time_offset=False, progress=args.progress,
                       channels=args.channels)
    classic = {}
    for run in runs:
        dof = "sway" if abs(run.channel("body1_sway")[1][0]) > abs(run.channel("body1_surge")[1][0]) else "surge"
        t, x = run.channel(f"body1_{dof}")
        try:
            d = decay_analysis(t, x)
            classic[f"{run.attrs.get('case', 'decay')}_{dof}"] = {k: (float(v) if np.isscalar(v) else None)
                                                                 for k, v in d.items() if np.isscalar(v)}
        except ValueError as err:
            classic[f"{run.attrs.get('case', 'decay')}_{dof}"] = {"error": str(err)}
    report(result, args.out, truth=truth, extra={"log_decrement_analysis": classic})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
