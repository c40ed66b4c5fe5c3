"""``fpvjax demo``: the main job - calibrate the default array to the shipped synthetic measurement set."""

from __future__ import annotations

from ._common import array_from, emit


def register(sub):
    p = sub.add_parser("demo", help="the main job: calibrate the default array to the shipped synthetic measurement set")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2, which the shipped set was measured on)")
    p.add_argument("--report", metavar="DIR", help="also write calibration.json and plots into DIR")
    p.add_argument("--measure-cost", action="store_true",
                   help="also time a forward against a Jacobian (one more compilation) to count simulations")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args):
    from ..calibrate import calibrate
    from ..calibrate._report import write_report
    from ..calibrate._shipped import shipped_manifest, shipped_runs
    from ..sim import case_model

    array = array_from(args.array)
    manifest = shipped_manifest()
    runs = shipped_runs()
    model, db = case_model(array, None)
    result = calibrate([r for _, r in runs], manifest["fit"], model=model, db=db, initial=manifest.get("initial"),
                       progress=not args.json, measure_cost=args.measure_cost)
    truth = manifest["truth"]
    out = result.to_dict()
    out["truth"] = truth
    out["shipped_set"] = {"runs": manifest["runs"], "description": manifest["description"]}
    out["errors_vs_truth"] = {n: {"relative": (result.parameters[n] - truth[n]) / truth[n],
                                  "in_std_errors": abs(result.parameters[n] - truth[n]) / result.std_errors[n]
                                  if result.std_errors[n] > 0 else None} for n in result.names}
    if args.report:
        written = write_report(result, args.report, truth=truth)
        out["report"] = {"json": str(written["json"]), "plots": [str(p) for p in written["plots"]]}
    head = (f"fpvjax demo: calibrating {array.name} to the shipped synthetic set ({', '.join(manifest['runs'])}): "
            f"{manifest['description']}")
    emit(out, args.json, head + "\n" + result.table(truth))
