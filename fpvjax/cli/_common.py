"""Helpers shared by the subcommands: ``--param`` values with units, common arguments, JSON output."""

from __future__ import annotations

import json
import math
import sys

from ..array import default_array, load_array
from .._json import strict as _strict
from ..model import DEFAULT_MOORING, MOORING_MODELS


class CliError(ValueError):
    """Bad command-line input: reported on stderr with exit code 2."""


def array_from(path):
    return load_array(path) if path else default_array()


def emit(obj, as_json: bool, text: str):
    """Print ``obj`` as one strict-JSON line (NaN/inf become null) or ``text``."""
    if as_json:
        sys.stdout.write(json.dumps(_strict(obj)) + "\n")
    else:
        sys.stdout.write(text + "\n")


def split_assignment(text: str, option: str = "--param") -> tuple[str, str]:
    if "=" not in text:
        raise CliError(f"{option} {text!r}: write NAME=VALUE (e.g. ropes.straight.stiffness=0.183N/mm); "
                       "`fpvjax params` lists the names and units.")
    name, value = text.split("=", 1)
    name, value = name.strip(), value.strip()
    if not name or not value:
        raise CliError(f"{option} {text!r}: both NAME and VALUE are needed.")
    return name, value


def parse_params(model, assignments, option: str = "--param") -> dict:
    """``["NAME=VALUE[unit]", ...]`` -> {NAME: SI value}, checked against the model's parameter names and units."""
    from ..model import model_parameters, parse_quantity

    table = model_parameters(model)
    out = {}
    for text in assignments or ():
        name, value = split_assignment(text, option)
        if name not in table:
            close = [n for n in table if n.split(".")[0] == name.split(".")[0]][:6]
            raise CliError(f"{option}: unknown parameter {name!r}. Suggested solution: run `fpvjax params` for the list"
                           + (f"; similar names: {', '.join(close)}" if close else "") + ".")
        si = parse_quantity(value, table[name].unit, f"{option} {name}")
        if not math.isfinite(si):
            raise CliError(f"{option} {name}: the value must be finite, got {value!r}.")
        if table[name].positive and si <= 0:
            raise CliError(f"{option} {name}: must be > 0 [{table[name].unit}], got {value!r}.")
        out[name] = si
    return out


def add_model_arguments(p, *, case_required: bool = True):
    """--case, --cases, --array, --param, --mooring: the arguments that pick a model and a load case."""
    p.add_argument("--case", required=case_required, help="load case: WR1-WR10, WIRR1-WIRR3, or one from --cases")
    p.add_argument("--cases", help="TOML file with extra [[case]] definitions")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="set a model leaf, value in its SI unit or with a unit (0.183N/mm); repeatable")
    p.add_argument("--mooring", choices=MOORING_MODELS, default=DEFAULT_MOORING,
                   help=f"mooring line model (default {DEFAULT_MOORING}; auto = as the array definition says)")


def add_wave_loads_argument(p, *, phase: bool = True):
    """--wave-loads linear|nonlinear|nonlinear-phase (``fpvjax.model.WAVE_LOADS``); ``phase=False`` for a command that
    binds the incident field but not the diffraction components (discovery's wave drives: ``nonlinear-phase`` is then
    not offered)."""
    from ..model import WAVE_LOADS

    p.add_argument("--wave-loads", choices=WAVE_LOADS if phase else WAVE_LOADS[:2], default="linear",
                   help="wave-load model: linear (mean position, default), nonlinear (hydrostatics and Froude-Krylov on "
                        "the floats' instantaneous wetted surface)" + (", or nonlinear-phase (the same with the diffraction "
                                                                        "load at each float's instantaneous position)" if phase else ""))


def wave_load_elements_from(args, array) -> tuple:
    """The force elements of ``--wave-loads`` for ``array`` (empty for linear)."""
    from ..model import wave_load_elements

    return wave_load_elements(array, getattr(args, "wave_loads", "linear"))


def add_solver_arguments(p, *, max_steps_flag: str = "--max-steps", default: str = "tsit5"):
    """--solver and the step budget (``max_steps_flag``; discover's own --max-steps counts effects, so it
    passes ``--solver-max-steps``): one definition for every command that runs simulations; ``default``
    says in the help which integrator the command uses without the flag."""
    from ..sim._simulate import SOLVERS

    p.add_argument("--solver", choices=SOLVERS, default=None,
                   help=f"time integrator (default {default}); rosw is the linearly implicit Rosenbrock-W method for "
                        "stiff ropes and lines")
    p.add_argument(max_steps_flag, dest="solver_max_steps", type=int, default=None, metavar="N",
                   help="solver step budget (default 2000 per simulated second at rtol 1e-6, more for tighter "
                        "tolerances, at least 4096)")


def solver_settings(args, mooring: str | None = None, base=None, **kwargs):
    """The :class:`~fpvjax.sim.SolverSettings` of ``--solver`` and the step budget (see :func:`add_solver_arguments`);
    without ``--solver``, the default for the mooring model (:func:`fpvjax.sim.default_solver`).

    ``base``: the settings the command's library function defaults to (e.g. the calibration's
    tolerances), which the flags and ``kwargs`` then change; default ``SolverSettings()``.
    """
    import dataclasses

    from ..sim import SolverSettings
    from ..sim._simulate import default_solver

    steps = getattr(args, "solver_max_steps", None)
    if steps is not None and steps < 1:
        raise CliError(f"the step budget must be a positive number of steps, got {steps}.")
    solver = getattr(args, "solver", None) or default_solver(mooring)
    return dataclasses.replace(base or SolverSettings(), solver=solver, max_steps=steps, **kwargs)
