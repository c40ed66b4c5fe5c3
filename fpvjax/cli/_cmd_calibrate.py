"""``fpvjax calibrate``: fit named parameters to measured runs; values, standard errors, loss, cost."""

from __future__ import annotations

import math
from pathlib import Path

from ..model import DEFAULT_MOORING, MOORING_MODELS
from ._common import (CliError, add_solver_arguments, add_wave_loads_argument, array_from, emit, parse_params,
                      solver_settings, split_assignment, wave_load_elements_from)


def register(sub):
    from ..calibrate import LOSSES, METHODS

    p = sub.add_parser("calibrate", help="fit model parameters to measured runs (gradient-based, with standard errors)")
    p.add_argument("--measured", nargs="+", required=True, metavar="RUN", help="measured-run files (.nc or .csv); one parameter set for all")
    p.add_argument("--fit", action="append", required=True, metavar="NAME", help="parameter to fit (`fpvjax params` lists them); repeatable")
    p.add_argument("--initial", action="append", default=[], metavar="NAME=VALUE", help="start value of a fitted parameter (unit allowed)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="fixed value of another parameter")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI", help="bounds of a fitted parameter (units allowed)")
    p.add_argument("--channels", help="comma-separated channel names or glob patterns to fit (default: all the model produces)")
    p.add_argument("--weight", action="append", default=[], metavar="PATTERN=W", help="channel weight (glob pattern), default 1")
    p.add_argument("--loss", choices=LOSSES, default="time", help="time (default), spectral or statistics")
    p.add_argument("--method", choices=METHODS, default="lm", help="optimiser (default lm: Levenberg-Marquardt)")
    p.add_argument("--max-iterations", type=int, help="iteration limit")
    p.add_argument("--step-tolerance", type=float, metavar="SE",
                   help="converged when the Gauss-Newton step is below this many standard errors in every parameter "
                        "(lm, gauss-newton; default 0.1)")
    p.add_argument("--t-start", type=float, help="start of the fitted window [s] (default: the case's steady window)")
    p.add_argument("--no-time-offset", action="store_true", help="do not fit a time offset per run")
    p.add_argument("--no-rounding-model", action="store_true",
                   help="fit channels recorded in coarse steps (a load cell's resolution) by plain least squares on the "
                        "recorded values instead of against their expected recorded values")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--cases", help="TOML file with extra [[case]] definitions")
    p.add_argument("--mooring", choices=MOORING_MODELS, default=DEFAULT_MOORING)
    add_solver_arguments(p, default="dopri8 for regular waves and decays, tsit5 for irregular and measured waves")
    p.add_argument("--report", metavar="DIR", help="write calibration.json and plots (overlays, loss history) into DIR")
    p.add_argument("--json", action="store_true")
    add_wave_loads_argument(p)
    p.set_defaults(func=run)


def _bounds(model, assignments) -> dict:
    from ..model import model_parameters, parse_quantity

    table = model_parameters(model)
    out = {}
    for text in assignments:
        name, value = split_assignment(text, "--bounds")
        if name not in table:
            raise CliError(f"--bounds: unknown parameter {name!r}. Suggested solution: run `fpvjax params` for the list.")
        if value.count(":") != 1:
            raise CliError(f"--bounds {text!r}: write NAME=LOWER:UPPER, e.g. {name}=1:10.")
        lo, hi = value.split(":")
        out[name] = (parse_quantity(lo, table[name].unit, f"--bounds {name}"), parse_quantity(hi, table[name].unit, f"--bounds {name}"))
    return out


def _weights(assignments) -> dict:
    out = {}
    for text in assignments:
        pattern, value = split_assignment(text, "--weight")
        try:
            out[pattern] = float(value)
        except ValueError:
            raise CliError(f"--weight {text!r}: the weight must be a number.") from None
    return out


def run(args):
    from ..calibrate import CALIBRATION_SETTINGS, calibrate
    from ..calibrate._report import write_report
    from ..sim import case_model

    paths = [Path(m) for m in args.measured]
    for path in paths:
        if not path.is_file():
            raise CliError(f"--measured {str(path)!r} does not exist (or is not a file).")
    if args.max_iterations is not None and args.max_iterations < 1:
        raise CliError(f"--max-iterations must be >= 1, got {args.max_iterations}.")
    if args.t_start is not None and not (math.isfinite(args.t_start) and args.t_start >= 0):
        raise CliError(f"--t-start must be a number of seconds >= 0, got {args.t_start}.")
    report = Path(args.report) if args.report else None
    if report is not None and ((report.exists() and not report.is_dir()) or not report.parent.exists()):
        raise CliError(f"--report {args.report!r}: give a folder (new or existing) whose parent exists.")
    array = array_from(args.array)
    model, db = case_model(array, None, mooring=args.mooring)
    model = model.with_forces(*wave_load_elements_from(args, array))
    initial = parse_params(model, args.initial, "--initial")
    fixed = parse_params(model, args.param)
    bounds = _bounds(model, args.bounds)
    if args.step_tolerance is not None:
        if not (math.isfinite(args.step_tolerance) and args.step_tolerance > 0):
            raise CliError(f"--step-tolerance must be a number of standard errors > 0, got {args.step_tolerance}.")
        if args.method not in ("lm", "gauss-newton"):
            raise CliError(f"--step-tolerance applies to --method lm or gauss-newton, not {args.method}.")
    options = {"max_iterations": args.max_iterations} if args.max_iterations else {}
    if args.step_tolerance is not None:
        options["step_tolerance"] = args.step_tolerance
    channels = [c.strip() for c in args.channels.split(",") if c.strip()] if args.channels else None
    settings = solver_settings(args, args.mooring, base=CALIBRATION_SETTINGS)  # checks the flags
    result = calibrate(paths, args.fit, method=args.method, progress=not args.json, model=model, db=db, params=fixed,
                       initial=initial, bounds=bounds, channels=channels, weights=_weights(args.weight), loss=args.loss,
                       t_start=args.t_start, fit_time_offset=not args.no_time_offset, cases_file=args.cases,
                       rounding=not args.no_rounding_model,
                       settings=settings if args.solver else None,
                       max_steps=args.solver_max_steps, **options)
    out = result.to_dict()
    out["wave_loads"] = args.wave_loads
    if report is not None:
        written = write_report(result, report)
        out["report"] = {"json": str(written["json"]), "plots": [str(p) for p in written["plots"]]}
    emit(out, args.json, result.table())
