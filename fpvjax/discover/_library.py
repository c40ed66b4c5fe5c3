"""The effect library: every candidate the discrepancy workflow may name, by name.

An entry says how to build the effect for an array, what it means physically (one
line) and the typical size of each parameter (the step the fits take in it).  Built
elements are named ``effect.<name>`` and their parameters join the model's naming
scheme as ``effect.<name>.<param>`` (``effect.drag_surge.drag_coefficient``).  Every
effect is exactly neutral at its default (all parameters 0).

``NAME[:PARAM=VALUE,...]`` (:func:`parse_effect`) is the text form ``fpvjax synth
--effect`` takes; values are SI or carry a unit (``pulley_friction:friction_force=2mN``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..array import DOF_NAMES
from ..model import DEFAULT_MOORING
from . import _effects_flow as flow
from . import _effects_lines as lines


class EffectError(ValueError):
    """An unknown effect, parameter or value; the message says how to fix it."""


@dataclass(frozen=True)
class EffectSpec:
    """One library entry.

    Attributes:
        name: library name (``drag_surge``); the element is ``effect.<name>``.
        build: ``build(array, **values)`` -> the force element (values SI, default neutral).
        description: one line of physics.
        scales: typical size of each parameter [SI] (the fits' step).
        regressor: the state function the effect's force follows (for the locate step).
    """

    name: str
    build: Callable
    description: str
    scales: dict = field(default_factory=dict)
    regressor: str = ""


def _drag(dof):
    def build(array, drag_coefficient=0.0):
        return flow.viscous_drag(array, dof, drag_coefficient)

    rel = "velocity relative to the water" if DOF_NAMES.index(dof) < 3 else "angular rate"
    return EffectSpec(f"drag_{dof}", build, f"viscous quadratic (Morison) drag in {dof} on the {rel}: "
                      f"F = -rho/2 C_d A |v_r| v_r per float", {"drag_coefficient": 1.0}, f"v|v| ({dof})")


_SPECS = [_drag(d) for d in DOF_NAMES] + [
    EffectSpec("drift", flow.mean_drift, "mean wave drift force from the database's drift coefficients (Newman), "
               "times a scale", {"scale": 1.0}, "a^2 (constant per case)"),
    EffectSpec("current", flow.steady_current, "steady uniform current: drag on the floats' frontal areas "
               "(mean load and the damping cross-term)", {"speed": 0.05}, "constant + |U| v"),
    EffectSpec("absorption", lines.water_absorption, "water absorbed by the foam: mass, inertia, draft and "
               "roll/pitch restoring change", {"mass_fraction": 0.1}, "acceleration (mass)"),
    EffectSpec("pulley_friction", lines.pulley_friction, "Coulomb friction of the mooring lines on their pulleys "
               "(tanh-regularised)", {"friction_force": 1.0e-3}, "sign(v) (line chord rate)"),
    EffectSpec("cubic_mooring", lines.cubic_mooring, "hardening mooring lines: tension grows with the cube of the "
               "chord stretch", {"cubic_stiffness": 1.0e4}, "x^3 (line chord stretch)"),
    EffectSpec("rope_slack", lines.rope_slack, "connecting ropes that push when compressed (0 tension-only, "
               "1 linear two-sided)", {"compression_fraction": 1.0}, "slack indicator"),
    EffectSpec("wave_height", flow.wave_height_scaling, "wave height at the model position differs from the "
               "nominal: first-order load x (1 + g)", {"gain": 0.1}, "first-order wave load"),
]
EFFECTS: dict[str, EffectSpec] = {s.name: s for s in _SPECS}


def effect_spec(name: str) -> EffectSpec:
    key = name[len("effect."):] if name.startswith("effect.") else name
    if key not in EFFECTS:
        raise EffectError(f"unknown effect {name!r}. Suggested solution: use one of {', '.join(EFFECTS)} "
                          "(`fpvjax effects` lists them).")
    return EFFECTS[key]


def make_effect(name: str, array=None, **values):
    """The element of library effect ``name`` for ``array`` (default the reference 3x2), parameters SI."""
    from ..array import default_array

    spec = effect_spec(name)
    unknown = sorted(set(values) - set(spec.scales))
    if unknown:
        raise EffectError(f"effect {spec.name}: unknown parameter(s) {unknown}; it has {sorted(spec.scales)}.")
    return spec.build(array or default_array(), **{k: float(v) for k, v in values.items()})


def effect_table(array=None) -> dict:
    """``{name: {"element", "description", "regressor", "parameters": {param: {"name", "unit", "description",
    "neutral", "typical"}}}}`` for ``fpvjax effects --json``."""
    from ..array import default_array

    array = array or default_array()
    out = {}
    for spec in _SPECS:
        try:
            element = spec.build(array)
        except ValueError:
            continue  # the array lacks what the effect acts on (no ropes, no lines)
        params = {p.name: {"name": f"{element.name}.{p.name}", "unit": p.unit, "description": p.description,
                           "neutral": 0.0, "typical": spec.scales[p.name]} for p in element.parameters()}
        out[spec.name] = {"element": element.name, "description": spec.description, "regressor": spec.regressor,
                          "parameters": params}
    return out


def parse_effect(text: str, array=None):
    """``NAME[:PARAM=VALUE,...]`` -> the element (values SI or with units)."""
    from ..model import parse_quantity

    name, _, rest = text.partition(":")
    spec = effect_spec(name.strip())
    element = spec.build(array) if array is not None else make_effect(spec.name)
    units = {p.name: p.unit for p in element.parameters()}
    values = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        if "=" not in item:
            raise EffectError(f"--effect {text!r}: write NAME:PARAM=VALUE[,PARAM=VALUE] (e.g. drag_surge:drag_coefficient=2); "
                              f"{spec.name} has parameters {sorted(units)}.")
        key, value = (s.strip() for s in item.split("=", 1))
        if key not in units:
            raise EffectError(f"--effect {text!r}: {spec.name} has no parameter {key!r}; it has {sorted(units)}.")
        values[key] = parse_quantity(value, units[key], f"--effect {spec.name}.{key}")
    return make_effect(spec.name, array, **values)


def apply_model_changes(model):
    """The model with every effect's model change applied (water absorption's mass); apply once."""
    for e in model.forces:
        if hasattr(e, "modify_model"):
            model = e.modify_model(model)
    return model


def truth_model(case, effects=(), *, array=None, db=None, params=None, mooring: str = DEFAULT_MOORING,
                duration: float | None = None):
    """(model, db) of ``case`` with hidden ``effects``: model changes applied and the case's wave bound in.

    This is the truth of a synthetic experiment (``synthesize(case, model=..., effects=...)``).
    """
    from ..array import default_array
    from ..cases import load_case
    from ..hydro import load_database
    from ..sim import case_model
    from ._drive import bind_drive, case_drive

    case = load_case(case)
    array = array or default_array()
    db = db if db is not None else load_database(array)
    model, db = case_model(array, case, params=params, db=db, mooring=mooring, extra_forces=tuple(effects))
    model = apply_model_changes(model)
    span = float(case.duration if duration is None else duration) + 2.0
    return bind_drive(model, case_drive(case, db, array, span)), db


def synthetic_run(case, hidden=None, *, candidates=(), array=None, db=None, duration: float | None = None, seed: int = 0,
                  noise_frac: float = 0.05, time_offset: float | None = None, **synth_kwargs):
    """A synthetic tank run of ``case`` with ``hidden`` effects ``{name: {param: SI value}}`` in its truth.

    The truth holds every effect of ``candidates`` too (at its neutral value, so without
    any force): a truth with the same elements as the discovery's candidate model shares its
    compiled solve.  Degradation as :func:`fpvjax.calibrate.synthesize` does it (noise, load-cell
    resolution, rates, time offset); its ``truth`` attribute records the hidden values.
    """
    from ..array import default_array
    from ..calibrate import synthesize

    array = array or default_array()
    hidden = dict(hidden or {})
    names = list(dict.fromkeys([effect_spec(n).name for n in candidates] + [effect_spec(n).name for n in hidden]))
    elements = [make_effect(n, array, **hidden.get(n, {})) for n in names]
    model, db = truth_model(case, elements, array=array, db=db, duration=duration)
    bound = tuple(model.element(f"effect.{n}") for n in names)
    run = synthesize(case, model=model, effects=bound, db=db, duration=duration, seed=seed, noise_frac=noise_frac,
                     time_offset=time_offset, array=array, **synth_kwargs)
    from ..io import Run

    truth = {**run.attrs["truth"], "hidden_effects": {n: {k: float(v) for k, v in hidden[n].items()} for n in hidden}}
    return Run(dict(run.channels), {**run.attrs, "truth": truth}, {k: dict(v) for k, v in run.channel_attrs.items()})
