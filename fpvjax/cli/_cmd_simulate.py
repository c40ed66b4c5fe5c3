"""``fpvjax simulate``: run a load case and write it in the measured-run format."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from ._common import (CliError, add_model_arguments, add_solver_arguments, add_wave_loads_argument, array_from,
                      emit, parse_params, solver_settings, wave_load_elements_from)

LOG = logging.getLogger("fpvjax")


def register(sub):
    p = sub.add_parser("simulate", help="simulate a load case (WR1-WR10, WIRR1-WIRR3, ...) and write/summarise the run")
    add_model_arguments(p)
    add_wave_loads_argument(p)
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the case's, 30 periods for a regular wave)")
    p.add_argument("--out", help="write the run here (.nc or .csv, measured-run format)")
    p.add_argument("--plots", metavar="DIR", help="write PNGs of the main channels into DIR")
    p.add_argument("--full-scale", type=float, metavar="ALPHA",
                   help="write --out at full scale by Froude's law with this scale (e.g. 60)")
    p.add_argument("--density-ratio", type=float, default=1.0,
                   help="rho_full / rho_model for --full-scale forces (1.025 for sea water)")
    add_solver_arguments(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def _check_out(path: str | None, suffixes: tuple[str, ...], option: str):
    if path is None:
        return None
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise CliError(f"{option} {str(path)!r}: use a file name ending in {' or '.join(suffixes)}.")
    if not path.parent.exists():
        raise CliError(f"{option} {str(path)!r}: the folder {str(path.parent)!r} does not exist.")
    return path


def simulate_summary(cr, array) -> dict:
    """The JSON summary of a :class:`fpvjax.sim.CaseRun` (channels, snatch, rope kinds)."""
    from ..analysis import run_summary

    sim = cr.simulation
    static = {name[: -len("_tension")]: float(x[0]) for name, x in sim.outputs.items() if name.endswith("_tension")}
    summary = run_summary(cr.run, window=cr.case.steady_window(float(sim.t[-1])),
                          period=cr.case.wave_period if cr.case.kind == "regular" else None, static_tensions=static)
    return {
        "case": cr.case.name,
        "kind": cr.case.kind,
        "duration_s": float(sim.t[-1]),
        "steady_window_s": list(cr.case.steady_window(float(sim.t[-1]))),
        "num_steps": int(sim.num_steps),
        **summary,
        "ropes": {r.name: r.kind for r in array.ropes},
    }


def run(args):
    from ..cases import load_case, scale_run
    from ..io import write_run
    from ..sim import case_model, run_case

    out = _check_out(args.out, (".nc", ".csv"), "--out")
    if args.plots and Path(args.plots).exists() and not Path(args.plots).is_dir():
        raise CliError(f"--plots {args.plots!r} is a file; give a folder.")
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration must be > 0 seconds, got {args.duration}.")
    if args.full_scale is not None and not args.full_scale >= 1:
        raise CliError(f"--full-scale ALPHA must be >= 1 (60 for the reference model), got {args.full_scale}.")
    array = array_from(args.array)
    case = load_case(args.case, args.cases)
    model, db = case_model(array, case, mooring=args.mooring)
    model = model.with_forces(*wave_load_elements_from(args, array))
    params = parse_params(model, args.param)
    settings = solver_settings(args, args.mooring, progress=not args.json and (args.duration or case.duration) >= 20.0)
    t0 = time.perf_counter()
    cr = run_case(case, array, duration=args.duration, params=params, model=model, db=db, settings=settings,
                  attrs={"parameters": {k: float(v) for k, v in {**case.parameters(), **params}.items()}})
    wall = time.perf_counter() - t0
    summary = simulate_summary(cr, array)
    summary["wall_s_including_compile"] = wall
    summary["solver"] = settings.solver_name
    summary["wave_loads"] = args.wave_loads
    summary["parameters"] = {k: float(v) for k, v in {**case.parameters(), **params}.items()}
    if out is not None:
        run_out = scale_run(cr.run, args.full_scale, density_ratio=args.density_ratio) if args.full_scale else cr.run
        write_run(run_out, out)
        summary["out"] = str(out)
    if args.plots:
        from ..plots import plot_run

        summary["plots"] = [str(p) for p in plot_run(cr.run, args.plots, array=array)]
    text = [f"{case.name} ({case.kind}) on {array.name}: {summary['duration_s']:.4g} s simulated in {wall:.1f} s "
            f"(including compilation), {summary['num_steps']} steps of {settings.solver_name}; steady window {summary['steady_window_s']}"]
    for name, c in summary["channels"].items():
        if name.endswith(("_surge", "_heave", "_pitch")) and not name.startswith("body1"):
            continue
        amp = f" amplitude {c['amplitude']:.4g}" if c.get("amplitude") is not None else ""
        text.append(f"  {name:16s} mean {c['mean']:.4g} std {c['std']:.4g} max {c['max']:.4g}{amp}")
    events = {k: v["events"] for k, v in summary["snatch"].items() if v["events"]}
    text.append(f"  snatch events: {events or 'none'}")
    emit(summary, args.json, "\n".join(text))
