"""Run a load case on an array and return it as a measured-run-format :class:`~fpvjax.io.Run`.

This is the path behind ``fpvjax simulate``, the synthetic-experiment generator,
calibration and sweeps: an array definition and a load case become a model (ropes
and mooring from the array, the case's reference damping, user parameters on top),
the model is simulated from its static equilibrium, and the result is written with
the channel names of ``shared/spec/measured-data.md`` (motions relative to the
static position, tensions at the float ends), so simulated and measured runs are
interchangeable everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis._design import CONNECTOR_SUFFIXES
from ..array import DOF_NAMES, ArrayDefinition, default_array
from ..cases import LoadCase, load_case
from ..hydro import load_database
from ..io import Run
from ..model import DEFAULT_MOORING, assemble, set_parameters
from ._simulate import Simulation, SolverSettings, simulate
from ._statics import static_equilibrium


def case_model(array: ArrayDefinition | None = None, case: LoadCase | str | None = None, *, params: dict | None = None,
               db=None, mooring: str = DEFAULT_MOORING, forces: tuple | None = None, extra_forces: tuple = (),
               wave_loads: str = "linear"):
    """(model, database) for ``case`` on ``array``: the assembled model (:func:`~fpvjax.model.assemble`)
    with the case's reference parameters, then ``params`` (SI).

    ``forces`` replaces the array's ropes and mooring; ``extra_forces`` (e.g. a discovered effect) are added;
    ``wave_loads`` (``"linear"`` or ``"nonlinear"``) adds the elements of :func:`fpvjax.model.wave_load_elements`.
    """
    from ..model import wave_load_elements

    array = array or default_array()
    db = db if db is not None else load_database(array)
    extra = tuple(extra_forces) + wave_load_elements(array, wave_loads)
    if case is not None:  # the case's wind on the panels and current
        extra = extra + environment_elements(array, load_case(case))
    model = assemble(array, db, forces=forces, extra_forces=extra, mooring=mooring)
    values = {}
    if case is not None:
        values.update(load_case(case).parameters())
    values.update(params or {})
    return set_parameters(model, values), db


def environment_elements(array: ArrayDefinition, case: LoadCase, *, duration: float | None = None) -> tuple:
    """The wind-on-panels and current elements of ``case`` on ``array`` (empty without wind and current)."""
    from ..model import current_drag, panel_wind

    out = []
    if case.wind() is not None:
        out.append(panel_wind(array, case.wind(), duration=float(duration or case.duration)))
    if case.current() is not None:
        out.append(current_drag(array, case.current()))
    return tuple(out)


@dataclass(frozen=True)
class CaseRun:
    """A simulated case: the run (measured-run format), the raw simulation, the model and its static position."""

    run: Run
    simulation: Simulation
    model: object
    q_static: np.ndarray
    case: LoadCase


def _natural(name: str):
    """Sort key: line channels before rope channels, then by number (rope2 before rope10)."""
    import re

    m = re.fullmatch(r"([a-z_]+?)(\d+)(_.*)?", name)
    return (name, 0, "") if m is None else ({"line": "0", "rope": "1"}.get(m.group(1), m.group(1)), int(m.group(2)), m.group(3) or "")


def simulation_to_run(sim: Simulation, q_static, *, case: LoadCase | None = None, attrs: dict | None = None) -> Run:
    """The channels of ``sim`` with the names of the measured-run spec (motions relative to ``q_static``)."""
    channels = {}
    q = np.asarray(sim.q) - (0.0 if q_static is None else np.asarray(q_static)[None])
    for i in range(q.shape[1]):
        for j, dof in enumerate(DOF_NAMES):
            channels[f"body{i + 1}_{dof}"] = (sim.t, q[:, i, j])
    for name, x in sorted(sim.outputs.items(), key=lambda kv: _natural(kv[0])):
        if name.endswith(CONNECTOR_SUFFIXES):  # tensions, joint reactions, fender forces and gaps
            channels[name] = (sim.t_tension, np.asarray(x))
    channel_attrs = {}
    if case is not None and case.is_wave:
        channels["wave_elevation"] = (sim.t, np.asarray(sim.elevation))
        channel_attrs["wave_elevation"] = {"x": 0.0, "y": 0.0}
    run_attrs = {"kind": "decay", "scale": 1.0, "source": "synthetic: fpvjax simulation"}
    if case is not None:
        run_attrs.update(case=case.name, kind=case.kind)
        if case.is_wave:
            run_attrs.update(wave_height=case.wave_height, wave_period=case.wave_period, heading=case.heading_deg)
    run_attrs.update(attrs or {})
    return Run(channels=channels, attrs=run_attrs, channel_attrs=channel_attrs)


def run_case(case: LoadCase | str, array: ArrayDefinition | None = None, *, duration: float | None = None,
             params: dict | None = None, model=None, db=None, mooring: str = DEFAULT_MOORING,
             settings: SolverSettings | None = None, q0=None, v0=None, attrs: dict | None = None,
             from_rest: bool = True) -> CaseRun:
    """Simulate ``case`` (name or :class:`LoadCase`) on ``array`` (default: the reference 3x2).

    The floats start at their static equilibrium (``from_rest``) plus ``q0``/``v0``;
    ``model`` (with ``db``) skips the assembly (used by calibration and sweeps).
    """
    from ..waves import wave_load

    case = load_case(case)
    array = array or default_array()
    if model is None:
        model, db = case_model(array, case, params=params, db=db, mooring=mooring)
    elif params:
        model = set_parameters(model, params)
    if db is None and case.is_wave:
        db = load_database(array)
    duration = float(case.duration if duration is None else duration)
    load = wave_load(case.wave(), db, duration=duration) if case.is_wave else None
    from ..model import bind_wave_field, warn_wetting

    model = bind_wave_field(model, case.wave() if case.is_wave else None, db, array, duration + 1.0)
    q_static, elements = np.zeros((model.n_bodies, 6)), None
    if from_rest and model.forces:
        q_static, elements = static_equilibrium(model, with_elements=True)
        q_static = np.asarray(q_static)
    q_start = q_static + (0.0 if q0 is None else np.asarray(q0))
    sim = simulate(model, load, duration=duration, q0=q_start, v0=v0, settings=settings, elements0=elements)
    warn_wetting(model, sim.t, sim.q)
    names = {"array": array.name, "duration_s": duration}
    run = simulation_to_run(sim, q_static, case=case, attrs={**names, **(attrs or {})})
    return CaseRun(run=run, simulation=sim, model=model, q_static=q_static, case=case)
