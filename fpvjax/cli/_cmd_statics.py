"""``fpvjax statics`` and ``fpvjax modal``: the moored array at rest and its natural modes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..array import DOF_NAMES
from ..model import DEFAULT_MOORING, MOORING_MODELS
from ._common import CliError, array_from, emit, parse_params


def register(sub):
    p = sub.add_parser("statics", help="static equilibrium: float positions and all rope and line tensions at rest")
    _common_args(p)
    p.set_defaults(func=run_statics)
    m = sub.add_parser("modal", help="natural modes of the moored array about its static equilibrium")
    _common_args(m)
    m.add_argument("--n", type=int, default=12, help="number of modes, longest period first (default 12)")
    m.add_argument("--added-mass", choices=("infinite", "frequency"), default="infinite",
                   help="added mass of the eigenproblem: A_inf, or A(omega) at each mode's own frequency (iterated)")
    m.add_argument("--plot", metavar="PNG", help="draw the mode shape of --plot-mode into this file")
    m.add_argument("--plot-mode", type=int, default=1, help="which mode --plot draws (1-based, default 1)")
    m.set_defaults(func=run_modal)


def _common_args(p):
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="set a model leaf; repeatable")
    p.add_argument("--mooring", choices=MOORING_MODELS, default=DEFAULT_MOORING)
    p.add_argument("--json", action="store_true")


def _model(args):
    from ..model import set_parameters
    from ..sim import case_model

    array = array_from(args.array)
    model, db = case_model(array, None, mooring=args.mooring)
    return array, set_parameters(model, parse_params(model, args.param)), db


def run_statics(args):
    from ..sim import static_equilibrium
    from ..model._model import with_element_states

    array, model, _ = _model(args)
    if not model.forces:
        raise CliError(f"array {array.name!r} has no ropes or mooring lines: nothing holds the floats in the plane.")
    q, elements = static_equilibrium(model, with_elements=True)
    y = with_element_states(model.initial_state(q), elements)
    tensions = {}
    for e, s in zip(model.forces, y.elements):
        tensions.update({k[: -len("_tension")]: float(v) for k, v in e.outputs(0.0, y.q, y.v, s, model).items()
                         if k.endswith("_tension")})
    rest = np.asarray(model.body_position)
    q = np.asarray(q)
    floats = {b: {"position_m": (rest[i] + q[i, :3]).tolist(), "offset": dict(zip(DOF_NAMES, q[i].tolist()))}
              for i, b in enumerate(model.body_names)}
    out = {"array": array.name, "floats": floats,
           "ropes": {r.name: tensions[r.name] for r in array.ropes},
           "lines": {m.name: tensions[m.name] for m in array.mooring_lines},
           "rope_kinds": {r.name: r.kind for r in array.ropes}}
    text = [f"static equilibrium of {array.name}:"]
    for b, f in floats.items():
        o = f["offset"]
        text.append(f"  {b}: surge {o['surge'] * 1e3:+.4f} mm sway {o['sway'] * 1e3:+.4f} mm heave {o['heave'] * 1e3:+.4f} mm "
                    f"yaw {np.degrees(o['yaw']):+.4f} deg")
    text += [f"  {n:8s} {t:.5g} N" for n, t in {**out["lines"], **out["ropes"]}.items()]
    emit(out, args.json, "\n".join(text))


def run_modal(args):
    from ..sim import modal_analysis

    if args.n < 1:
        raise CliError(f"--n must be >= 1, got {args.n}.")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise CliError(f"--plot {args.plot!r}: give a file name ending in .png.")
    if args.plot and not Path(args.plot).resolve().parent.exists():
        raise CliError(f"--plot {args.plot!r}: the folder does not exist.")
    array, model, db = _model(args)
    modes = modal_analysis(model, db=db, added_mass=args.added_mass, n=args.n)
    out = {"array": array.name, "added_mass": args.added_mass, "modes": [m.to_dict() for m in modes]}
    for d, m in zip(out["modes"], modes):
        d["participation"] = {k: round(v, 6) for k, v in m.participation.get("dof", {}).items()}
        d["participation_by_float"] = {k: round(v, 6) for k, v in m.participation.get("float", {}).items()}
        d.update(m.extra)
    if args.plot:
        if not 1 <= args.plot_mode <= len(modes):
            raise CliError(f"--plot-mode {args.plot_mode}: choose 1 to {len(modes)}.")
        from ..plots import plot_mode_shape

        plot_mode_shape(array, modes[args.plot_mode - 1], path=args.plot)
        out["plot"] = args.plot
    text = [f"{'mode':>4s} {'period [s]':>10s} {'f [Hz]':>8s}  description"]
    text += [f"{m.index:4d} {m.period_s:10.4f} {m.frequency_hz:8.4f}  {m.description}" for m in modes]
    emit(out, args.json, "\n".join(text))
