"""``fpvjax synth``: a synthetic tank run (truth simulated, then sampled and degraded) in the measured-run format."""

from __future__ import annotations

import math
from pathlib import Path

from ._common import (CliError, add_model_arguments, add_solver_arguments, add_wave_loads_argument, array_from,
                      emit, parse_params, solver_settings, split_assignment, wave_load_elements_from)


def register(sub):
    p = sub.add_parser("synth", help="make a synthetic measured run: simulate a case with true parameters, add tank noise")
    add_model_arguments(p)
    add_wave_loads_argument(p)
    add_solver_arguments(p)
    p.add_argument("--out", required=True, help="write the run here (.nc or .csv)")
    p.add_argument("--noise-frac", type=float, default=0.05, help="sensor noise std as a fraction of each channel's spread (default 0.05)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--duration", type=float, help="record length [s] (default: the case's)")
    p.add_argument("--time-offset", type=float, metavar="S",
                   help="lag of the response channels behind the wave [s] (default: random within +-20 ms from the seed)")
    p.add_argument("--tension-resolution", type=float, metavar="N",
                   help="load-cell step [N] (default 1e-4; 0 = no quantisation)")
    p.add_argument("--initial-offset", action="append", default=[], metavar="DOF=VALUE",
                   help="decay runs: release offset of every float, e.g. surge=300mm (repeatable)")
    p.add_argument("--motion-rate", type=float, default=120.0, help="motion and wave sampling rate [Hz] (default 120)")
    p.add_argument("--tension-rate", type=float, default=50.0, help="tension sampling rate [Hz] (default 50)")
    p.add_argument("--effect", action="append", default=[], metavar="NAME[:PARAM=VALUE,...]",
                   help="hide a library effect in the truth, e.g. pulley_friction:friction_force=2mN "
                        "(`fpvjax effects` lists them); repeatable")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def _offsets(assignments) -> dict:
    from ..array import DOF_NAMES
    from ..model import parse_quantity

    out = {}
    for text in assignments:
        dof, value = split_assignment(text, "--initial-offset")
        if dof not in DOF_NAMES:
            raise CliError(f"--initial-offset {text!r}: the DOF must be one of {', '.join(DOF_NAMES)}.")
        unit = "m" if DOF_NAMES.index(dof) < 3 else "rad"
        out[dof] = parse_quantity(value, unit, f"--initial-offset {dof}")
    return out


def run(args):
    from ..calibrate import DEFAULT_TENSION_RESOLUTION, TRUTH_SETTINGS, decay_case, synthesize
    from ..cases import load_case
    from ..io import write_run
    from ..sim import case_model

    out = Path(args.out)
    if out.suffix.lower() not in (".nc", ".csv"):
        raise CliError(f"--out {str(out)!r}: use a file name ending in .nc or .csv.")
    if not out.parent.exists():
        raise CliError(f"--out {str(out)!r}: the folder {str(out.parent)!r} does not exist.")
    for option, value in (("--noise-frac", args.noise_frac), ("--tension-resolution", args.tension_resolution)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise CliError(f"{option} must be a finite number >= 0, got {value}.")
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration must be > 0 seconds, got {args.duration}.")
    offsets = _offsets(args.initial_offset)
    array = array_from(args.array)
    if args.case.lower() == "decay":
        case = decay_case(duration=args.duration or 20.0)
        if not offsets:
            raise CliError("--case decay needs the release offset: add --initial-offset surge=300mm (or sway=..., yaw=...).")
    else:
        case = load_case(args.case, args.cases)
    model, db = case_model(array, case, mooring=args.mooring)
    params = parse_params(model, args.param)
    truth, hidden = None, ()
    from ..discover import parse_effect, truth_model

    effects = [parse_effect(text, array) for text in args.effect] + list(wave_load_elements_from(args, array))
    if effects:
        truth, db = truth_model(case, effects, array=array, db=db, params=params, mooring=args.mooring, duration=args.duration)
        hidden = tuple(truth.element(e.name) for e in effects)
    run_ = synthesize(case, params=params, model=truth, effects=hidden, noise_frac=args.noise_frac, seed=args.seed,
                      tension_resolution=DEFAULT_TENSION_RESOLUTION if args.tension_resolution is None else args.tension_resolution,
                      time_offset=args.time_offset, motion_rate=args.motion_rate, tension_rate=args.tension_rate,
                      array=array, duration=args.duration, initial_offset=offsets or None, db=db, mooring=args.mooring,
                      settings=solver_settings(args, args.mooring, base=TRUTH_SETTINGS))
    write_run(run_, out)
    truth = dict(run_.attrs["truth"])
    summary = {"out": str(out), "case": case.name, "kind": case.kind, "array": array.name,
               "duration_s": float(run_.attrs["duration_s"]), "channels": list(run_.names),
               "truth": {k: v for k, v in truth.items() if k != "parameters"}, "source": run_.attrs["source"]}
    text = [f"wrote {out}: {case.name} ({case.kind}) on {array.name}, {summary['duration_s']:.4g} s, {len(run_.names)} channels",
            f"  {run_.attrs['source']}"]
    emit(summary, args.json, "\n".join(text))
