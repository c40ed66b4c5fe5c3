"""``fpvjax decay``: simulate and analyse a free decay (moored array, or one float unmoored)."""

from __future__ import annotations

import numpy as np

from ..array import DOF_NAMES
from ._common import CliError, array_from, emit, parse_params

#: Default offsets: the reference study's 300 mm for moored surge/sway; small ones where hydrostatics restore.
DEFAULT_OFFSET = {"surge": "0.3", "sway": "0.3", "heave": "0.005", "roll": "5deg", "pitch": "5deg", "yaw": "5deg"}
_UNIT = {"surge": "m", "sway": "m", "heave": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}


def register(sub):
    p = sub.add_parser("decay", help="free decay of the moored array (or --single float unmoored) and its analysis")
    p.add_argument("--dof", choices=DOF_NAMES, required=True)
    p.add_argument("--offset", help="initial offset, m or rad or with a unit (default: 0.3 m for surge/sway, "
                                    "5 mm heave, 5 deg rotations)")
    p.add_argument("--single", action="store_true", help="one float, unmoored (heave, roll, pitch decays)")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default 30 moored, 5 single)")
    p.add_argument("--out", help="write the decay run (.nc or .csv)")
    p.add_argument("--plot", metavar="PNG", help="draw the decay with its peaks and the damping fit")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args):
    from ..io import write_run
    from ..model import parse_quantity
    from ..sim import case_model
    from ..sim._decay import decay_array, free_decay

    offset = parse_quantity(args.offset or DEFAULT_OFFSET[args.dof], _UNIT[args.dof], "--offset")
    if offset == 0 or not np.isfinite(offset):
        raise CliError("--offset must be a non-zero finite value.")
    duration = args.duration or (5.0 if args.single else 30.0)
    if not duration > 0:
        raise CliError(f"--duration must be > 0, got {duration}.")
    arr = decay_array(array_from(args.array), single=args.single)
    model, db = case_model(arr, None)
    params = parse_params(model, args.param)
    try:
        res = free_decay(args.dof, offset, array=arr, duration=duration, params=params, model=model, db=db,
                         single=args.single)
    except ValueError as err:
        raise CliError(f"the decay could not be analysed ({err}). Suggested solution: raise --duration or lower "
                       "the damping.") from None
    decay, fit, n = res["decay"], res["fit"], res["n_floats"]
    out = {"dof": args.dof, "offset": offset, "moored": not args.single, "floats": n, "duration_s": duration,
           "parameters": res["parameters"], "natural_period_s": decay["period"],
           "undamped_period_s": decay["undamped_period"], "damping_ratio": decay["mean_damping_ratio"],
           "n_cycles": int(decay["periods"].size),
           "peaks": {"time_s": decay["peak_time"].tolist(), "value": decay["peak_value"].tolist()}}
    if fit is not None:
        out["damping_fit"] = {**{k: fit[k] for k in ("linear_damping", "quadratic_damping", "mass", "stiffness",
                                                      "residual_rms")},
                              "per_float": {"linear_damping": fit["linear_damping"] / n,
                                            "quadratic_damping": fit["quadratic_damping"] / n},
                              "note": "totals for the floats moving together; mass includes A_inf"}
    else:
        out["damping_fit"] = {"error": "fewer than two cycles of different amplitude: linear and quadratic damping "
                                       "cannot be separated"}
    if args.out:
        write_run(res["run"], args.out)
        out["out"] = args.out
    if args.plot:
        from ..plots import plot_decay

        t, x = res["run"].channel(f"body1_{args.dof}")
        plot_decay(t, x, decay=decay, fit=fit, channel=f"body1_{args.dof}",
                   quantity="angle" if DOF_NAMES.index(args.dof) >= 3 else "length", path=args.plot)
        out["plot"] = args.plot
    f = out["damping_fit"]
    text = [f"{'single float' if args.single else 'moored array'} {args.dof} decay from {offset:g}: period "
            f"{out['natural_period_s']:.4f} s (undamped {out['undamped_period_s']:.4f} s), damping ratio "
            f"{out['damping_ratio']:.4f} over {out['n_cycles']} cycles"]
    if "linear_damping" in f:
        text.append(f"  B1 = {f['linear_damping']:.4g} N/(m/s), B2 = {f['quadratic_damping']:.4g} N/(m/s)^2 (totals)")
    emit(out, args.json, "\n".join(text))
