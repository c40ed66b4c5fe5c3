"""Hide an effect in synthetic tank runs, then let the discrepancy workflow find, name and add it.

Usage::

    python calibrate/discover_hidden_effect.py                                  # hidden pulley friction, 2 mN
    python calibrate/discover_hidden_effect.py --effect cubic_mooring:cubic_stiffness=1e4
    python calibrate/discover_hidden_effect.py --effect drag_surge:drag_coefficient=2 --effect wave_height:gain=0.1
    python calibrate/discover_hidden_effect.py --measured WR2.nc WR5.nc --holdout-measured WR3.nc

End to end: (1) synthetic runs of the training and held-out cases are made with the
hidden effects in their truth (``fpvjax.discover.synthetic_run``: 5 % noise, the load
cell's rounding, a random time offset); the workflow is only given the runs.  (2)
**Compare**: the base model (its quadratic surge damping and each run's time offset) is
fitted to the training runs.  (3) **Locate**: the residual's signature (bands around
f, 2f, 3f, offsets, slack spikes, scaling across cases, whiteness).  (4) **Name**: every
library candidate is fitted jointly with the base model in one Gauss-Newton step and
ranked by its predicted held-out error.  (5) **Add**: the leading ones are fitted fully and
the best is kept if it cuts the held-out error by 5 % and lowers the BIC; then (backward
elimination) the base damping is pinned at zero and dropped if the held-out error does not
rise without it; repeat.  (6) The report
(``summary.md``, ``result.json``, overlays, residual spectra, per-channel errors) goes to
``calibrate/results/discover_hidden_effect/``, and the table below compares what was
found with what was hidden.
"""

from __future__ import annotations

from _common import ROOT, measured_runs, parser, write_json

CANDIDATES = "drag_surge,absorption,pulley_friction,cubic_mooring,rope_slack,wave_height"


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0], "discover_hidden_effect")
    p.set_defaults(duration=6.0, out=ROOT / "calibrate" / "results" / "discover_hidden_effect")
    p.add_argument("--effect", action="append", metavar="NAME[:PARAM=VALUE,...]",
                   help="effect hidden in the truth (repeatable; default pulley_friction:friction_force=2mN)")
    p.add_argument("--train", nargs="+", default=["WR2", "WR5"], help="training cases (default WR2 WR5)")
    p.add_argument("--holdout", nargs="+", default=["WR3"], help="held-out cases (default WR3)")
    p.add_argument("--holdout-measured", nargs="+", default=[], metavar="RUN", help="held-out run files (with --measured)")
    p.add_argument("--candidates", default=CANDIDATES, help=f"library effects to consider (default {CANDIDATES})")
    p.add_argument("--learned", action="store_true", help="train the learned correction if the library does not explain it")
    args = p.parse_args(argv)

    from fpvjax.discover import discover, parse_effect, synthetic_run, write_report
    from fpvjax.hydro import load_database
    from fpvjax.array import default_array

    candidates = [c.strip() for c in args.candidates.split(",") if c.strip()]
    hidden = {}
    if args.measured:
        train, holdout = measured_runs(args.measured), measured_runs(args.holdout_measured)
    else:
        array = default_array()
        for text in args.effect or ["pulley_friction:friction_force=2mN"]:
            e = parse_effect(text, array)
            hidden[e.name.split(".", 1)[1]] = {q.name: float(q.get(e)) for q in e.parameters()}
        db = load_database(array)
        make = lambda case, seed: synthetic_run(case, hidden, candidates=candidates, db=db, duration=args.duration,  # noqa: E731
                                                seed=seed, noise_frac=args.noise_frac,
                                                params={"damping.quadratic.surge": 4.5})
        train = [make(c, k) for k, c in enumerate(args.train)]
        holdout = [make(c, 100 + k) for k, c in enumerate(args.holdout)]
    result = discover(train, holdout, candidates=candidates, progress=args.progress, learned=args.learned)
    paths = write_report(result, args.out)
    d = result.to_dict()
    print(f"base: held-out error {d['base']['heldout_error']:.4g}; residual {d['base']['signature']}")
    print(f"\n{'step':4s} {'effect':16s} {'parameter':44s} {'found':>12s} {'std error':>10s} {'hidden':>12s} "
          f"{'held-out before -> after':>26s}")
    for i, s in enumerate(d["steps"], 1):
        for name, v in s["parameters"].items():
            param = name.rsplit(".", 1)[1]
            truth = hidden.get(s["effect"], {}).get(param)
            print(f"{i:<4d} {s['effect']:16s} {name:44s} {v['value']:12.5g} {v['std_error']:10.2g} "
                  f"{truth if truth is not None else '-':>12} {s['heldout_error_before']:12.4g} -> {s['heldout_error_after']:.4g}")
    for e in d["eliminations"]:
        print(f"backward elimination after {e['after_effect']}: {e['parameter']} (was {e['value_before']:.4g}) "
              f"{'dropped' if e['dropped'] else 'kept'}; held-out {e['heldout_error_before']:.4g} with it, "
              f"{e['heldout_error_after']:.4g} without")
    f = d["final"]
    print(f"\nfinal: {', '.join(f['effects']) or 'nothing earned its parameters'}; held-out error {f['heldout_error']:.4g}; "
          f"residuals {'white' if f['residual_white'] else 'not white'}; hidden: {', '.join(hidden) or 'unknown (measured)'}")
    write_json(args.out / "hidden.json", {"hidden": hidden, "found": f["effects"]})
    print(f"report: {len(paths)} files in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
