"""The ``fpvjax`` command line.

Every subcommand that produces numbers takes ``--json`` and then prints exactly
one JSON object on stdout (logs and progress go to stderr).  Bad input exits
with code 2 and a message that says what to change.
"""

from __future__ import annotations

import argparse
import logging
import sys

import numpy as np

from ..array import DOF_NAMES, ArrayDefinitionError
from ..hydro import HydroDatabaseError
from ..model import DEFAULT_MOORING, MOORING_MODELS, ParameterError
from ..sim import SimulationError
from ._common import CliError, array_from as _array, emit as _emit

LOG = logging.getLogger("fpvjax")


def _cmd_hydro_build(args):
    from ..hydro import HydroSettings, load_database

    array = _array(args.array)
    settings = HydroSettings(panel_size=args.panel_size) if args.panel_size else HydroSettings()
    db = load_database(array, settings, progress=not args.json)
    if args.out:
        db.to_netcdf(args.out)
    info = {
        "array": array.name,
        "bodies": list(db.body_names),
        "n_periods": int(db.omega.size),
        "period_range_s": [float(db.period.min()), float(db.period.max())],
        "headings_deg": [float(h) for h in db.heading_deg],
        "panels_per_float": int(db.attrs.get("panels_per_float", 0)),
        "cache_key": db.attrs.get("cache_key"),
        "out": args.out,
    }
    _emit(info, args.json, "\n".join(f"{k}: {v}" for k, v in info.items()))


def _parse_floats(text: str, what: str):
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise CliError(f"{what} must be a comma-separated list of numbers, got {text!r}.") from None


def _cmd_hydro_rao(args):
    from ..hydro import body_rao, load_database

    array = _array(args.array)
    db = load_database(array, progress=not args.json)
    periods = _parse_floats(args.periods, "--periods") if args.periods else list(np.sort(db.period))
    if not 1 <= args.body <= db.n_bodies:
        raise CliError(f"--body {args.body} does not exist: the array has floats 1 to {db.n_bodies}.")
    rao = body_rao(db, args.body, args.heading, periods)
    out = {
        "period_s": [float(p) for p in periods],
        "heading_deg": float(args.heading),
        "body": args.body,
        "rao": {d: {"amplitude": np.abs(rao[d]).tolist(), "phase_deg": np.degrees(np.angle(rao[d])).tolist()} for d in DOF_NAMES},
    }
    lines = ["period_s " + " ".join(f"{d:>16s}" for d in DOF_NAMES)]
    for i, p in enumerate(periods):
        lines.append(f"{p:8.4f} " + " ".join(f"{abs(rao[d][i]):8.4g}/{np.degrees(np.angle(rao[d][i])):6.1f}" for d in DOF_NAMES))
    _emit(out, args.json, "\n".join(lines))


def _cmd_params(args):
    from ..model import parameter_table
    from ..sim import case_model

    table = parameter_table(case_model(_array(args.array), None, mooring=args.mooring)[0])
    text = "\n".join(f"{n:45s} {v['value']:12.6g} {v['unit']:14s} {v['description']}" for n, v in table.items())
    _emit(table, args.json, text)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fpvjax", description="Differentiable simulator of moored floating-PV arrays.")
    p.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = p.add_subparsers(dest="command", required=True)

    hydro = sub.add_parser("hydro", help="hydrodynamic database").add_subparsers(dest="hydro_command", required=True)
    build = hydro.add_parser("build", help="build (or load from cache) the database of an array")
    build.add_argument("--array")
    build.add_argument("--out", help="also write the database to this netCDF file")
    build.add_argument("--panel-size", type=float, help="largest panel edge [m] (default 0.004)")
    build.add_argument("--json", action="store_true")
    build.set_defaults(func=_cmd_hydro_build)
    rao = hydro.add_parser("rao", help="free-floating RAOs of one float")
    rao.add_argument("--array")
    rao.add_argument("--body", type=int, required=True, help="float number, 1-based")
    rao.add_argument("--heading", type=float, default=0.0, help="wave heading [deg]")
    rao.add_argument("--periods", help="comma-separated periods [s] (default: the database's)")
    rao.add_argument("--json", action="store_true")
    rao.set_defaults(func=_cmd_hydro_rao)

    params = sub.add_parser("params", help="list the model's named parameters (names, units, defaults)")
    params.add_argument("--array")
    params.add_argument("--mooring", choices=MOORING_MODELS, default=DEFAULT_MOORING,
                        help="list the leaves of this mooring model")
    params.add_argument("--json", action="store_true")
    params.set_defaults(func=_cmd_params)
    for module in _command_modules():
        module.register(sub)
    return p


def _command_modules():
    """The subcommand modules ``fpvjax/cli/_cmd_*.py``; each has ``register(subparsers)``."""
    import importlib
    import pkgutil

    from . import __path__ as here

    names = sorted(m.name for m in pkgutil.iter_modules(here) if m.name.startswith("_cmd_"))
    return [importlib.import_module(f"{__package__}.{n}") for n in names]


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    from .._compile_cache import enable_compilation_cache

    enable_compilation_cache()
    try:
        args.func(args)
    except (CliError, ArrayDefinitionError, HydroDatabaseError, ParameterError, ValueError, FileNotFoundError) as err:
        sys.stderr.write(f"fpvjax: error: {err}\n")
        return 2
    except SimulationError as err:
        sys.stderr.write(f"fpvjax: simulation failed: {err}\n")
        return 3
    return 0
