"""Per-case quadratic surge damping, one fit per regular case, like the reference study's table.

Usage::

    python calibrate/per_case_damping.py                    # synthetic WR1, WR3, WR5 (8 s each)
    python calibrate/per_case_damping.py --cases WR1 WR2 WR3 WR4 WR5 WR6 WR7 WR8 WR9
    python calibrate/per_case_damping.py --measured WR1.nc WR2.nc ...

The reference study found each case's damping by trial and error (its table, in
N/(mm/s)^2: WR1 2.5e-6, WR2-WR4 4.5e-6, WR5 5e-6, ...).  Here each synthetic run is made
with its case's reference value as the truth, and ``damping.quadratic.surge`` is fitted
to that run alone by gradient (start: twice the truth), with its standard error; the
table compares fitted, reference and truth.  Report: ``calibrate/results/per_case_damping/``
(one sub-folder per case, and ``summary.json``).
"""

from __future__ import annotations

from _common import measured_runs, parser, report, write_json

NAME = "damping.quadratic.surge"


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0], "per_case_damping")
    p.add_argument("--cases", nargs="+", default=["WR1", "WR3", "WR5"], help="regular cases (default WR1 WR3 WR5)")
    args = p.parse_args(argv)

    from fpvjax.calibrate import calibrate, synthesize
    from fpvjax.cases import load_case

    if args.measured:
        runs = measured_runs(args.measured)
    else:
        runs = [synthesize(c, duration=args.duration, noise_frac=args.noise_frac, seed=k) for k, c in enumerate(args.cases)]
    rows = {}
    for run in runs:
        case = load_case(run.attrs["case"])
        reference = case.quadratic_surge_damping
        truth = run.attrs.get("truth", {}).get("parameters", {}).get(NAME)
        result = calibrate(run, [NAME], initial={NAME: 2.0 * (truth or reference)}, progress=args.progress)
        report(result, args.out / case.name, truth={NAME: truth} if truth else None)
        rows[case.name] = {"reference": reference, "truth": truth, "fitted": result.parameters[NAME],
                           "std_error": result.std_errors[NAME], "loss_final": result.loss_final,
                           "simulations": result.n_simulations}
    print(f"\n{'case':6s} {'reference':>12s} {'truth':>12s} {'fitted':>12s} {'std error':>10s}   [N/(m/s)^2; x1e-6 for N/(mm/s)^2]")
    for name, r in rows.items():
        truth = f"{r['truth']:12.5g}" if r["truth"] is not None else f"{'-':>12s}"
        print(f"{name:6s} {r['reference']:12.5g} {truth} {r['fitted']:12.5g} {r['std_error']:10.3g}")
    write_json(args.out / "summary.json", {"parameter": NAME, "unit": "N/(m/s)^2", "cases": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
