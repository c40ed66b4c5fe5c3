"""Moored surge and sway free decay: quadratic damping from decay runs, each decay fitted on its own DOF.

Usage::

    python calibrate/decay_damping.py                       # synthetic surge + sway decays from 300 mm, 8 s each
    python calibrate/decay_damping.py --measured surge.nc sway.nc

The reference study needed 5e-7 N/(mm/s)^2 (0.5 N/(m/s)^2) per float for the moored
surge/sway decay from a 300 mm offset.  Here the synthetic truth has that surge and
sway damping; each fit starts 3x off.  A surge decay fits ``damping.quadratic.surge`` to
every float's surge and the line tensions, a sway decay ``damping.quadratic.sway`` to the
sways and the line tensions (why not the other channels: see ``CHANNELS``).  A decay
run's release offset (and so its DOF) comes from its ``initial_offset`` attribute (or its
first samples).  Besides the time-domain fit, the field's log-decrement analysis of float
1 is reported for comparison (``fpvjax.analysis.decay_analysis``).  Report:
``calibrate/results/decay_damping/`` (``summary.json``, one report folder per DOF).
"""

from __future__ import annotations

import numpy as np

from _common import measured_runs, parser, report, write_json

TRUTH = {"damping.quadratic.surge": 0.5, "damping.quadratic.sway": 0.5}
#: A decay is fitted on its own DOF's motions of every float and the mooring-line tensions.  The rope tensions ring
#: at the rope modes (about 16 Hz) after the release, and their phase after a few seconds is so sensitive to the
#: damping that a time loss over them has local minima 10 % apart (measured: loss 0.0025 at the truth, 0.063 at
#: -20 %, 0.084 at -10 %, 0.060 at +10 %); they carry no information on the slow decay the damping sets.
#: The off-centre floats' motion across the release direction (sway in a surge decay) is likewise a small,
#: rope-coupled signal with a rugged loss (with it, the sway damping came out 0.89 for a truth of 0.5).
CHANNELS = ("body*_{dof}", "line*_tension")
START_FACTOR = 3.0


def decay_dof(run) -> str:
    """The DOF a decay run was released in: its ``initial_offset`` attribute, else float 1's first samples."""
    given = run.attrs.get("initial_offset")
    if given is not None:
        row = np.asarray(given, dtype=float).reshape(-1, 6)[0]
        return "sway" if abs(row[1]) > abs(row[0]) else "surge"
    return "sway" if abs(run.channel("body1_sway")[1][0]) > abs(run.channel("body1_surge")[1][0]) else "surge"


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0], "decay_damping")
    p.add_argument("--offset", type=float, default=0.3, help="synthetic release offset [m] (default 0.3)")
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
    summary = {}
    for run in runs:
        dof = decay_dof(run)
        name = f"damping.quadratic.{dof}"
        initial = {name: START_FACTOR * truth[name]} if truth else None
        # A decay starts at the release: no response lag to fit.  Each decay is fitted on its own DOF.
        result = calibrate([run], [name], initial=initial, fit_time_offset=False, progress=args.progress,
                           channels=[c.format(dof=dof) for c in CHANNELS])
        t, x = run.channel(f"body1_{dof}")
        try:
            d = decay_analysis(t, x)
            classic = {k: (float(v) if np.isscalar(v) else None) for k, v in d.items() if np.isscalar(v)}
        except ValueError as err:
            classic = {"error": str(err)}
        report(result, args.out / dof, truth={name: truth[name]} if truth else None,
               extra={"log_decrement_analysis": classic})
        summary[dof] = {"parameter": name, "value": result.parameters[name], "std_error": result.std_errors[name],
                        "truth": truth[name] if truth else None, "loss_final": result.loss_final,
                        "channels": [c.format(dof=dof) for c in CHANNELS], "log_decrement_analysis": classic}
    write_json(args.out / "summary.json", {"unit": "N/(m/s)^2", "decays": summary})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
