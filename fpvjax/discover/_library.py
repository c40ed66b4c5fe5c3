"""The effect library: every candidate the discrepancy workflow may name, by name.

An entry says how to build the effect for an array, what it means physically (one
line), the typical size of each parameter (the step the fits take in it) and its
*physical range* (``bounds``: a drag coefficient is >= 0, a compression fraction lies
in [0, 1], a foam cannot take up more water than sinks its float).  The fits enforce
the range through calibration's bounded transform (:mod:`._admissible`); a fit that
ends at the edge of its range is "not supported by the data".  Built
elements are named ``effect.<name>`` and their parameters join the model's naming
scheme as ``effect.<name>.<param>`` (``effect.drag_surge.drag_coefficient``).  Every
effect is exactly neutral at its default (all parameters 0).

``NAME[:PARAM=VALUE,...]`` (:func:`parse_effect`) is the text form ``fpvjax synth
--effect`` takes; values are SI or carry a unit (``pulley_friction:friction_force=2mN``).

A new family joins with one line: ``register(EffectSpec(...))`` (or a module's list of
specs through :func:`register`); the measurement artifacts (``sensor.<channel>.<kind>``,
:mod:`._effects_sensor`) are built per channel on demand.
"""

from __future__ import annotations


from ..array import DOF_NAMES
from ..model import DEFAULT_MOORING
from . import _effects_flow as flow
from . import _effects_lines as lines
from . import _effects_nonlinear
from ._spec import EffectError as EffectError, EffectSpec as EffectSpec


#: Largest drag coefficient a fit may reach (bluff plates in oscillatory flow stay below ~10 at these
#: Keulegan-Carpenter numbers; beyond it a fit is absorbing something else).
CD_MAX = 20.0


def _sink_limit(array) -> tuple[float, float]:
    """0 <= f <= rho V / m0 - 1: more absorbed water than that and the float's weight exceeds its buoyancy."""
    limits = [array.environment.rho * t.length * t.width * t.height / t.mass - 1.0 for t in (array.type_of(i) for i in range(array.n_floats))]
    return 0.0, max(min(limits), 0.0)


def _friction_limit(array) -> tuple[float, float]:
    """0 <= F_c <= the smallest line pretension: a pulley cannot hold more than the tension that pulls the line."""
    lines = array.mooring_lines
    return 0.0, (min(m.pretension for m in lines) if lines else 1.0)


def _drag(dof):
    def build(array, drag_coefficient=0.0):
        return flow.viscous_drag(array, dof, drag_coefficient)

    rel = "velocity relative to the water" if DOF_NAMES.index(dof) < 3 else "angular rate"
    return EffectSpec(f"drag_{dof}", build, f"viscous quadratic (Morison) drag in {dof} on the {rel}: "
                      f"F = -rho/2 C_d A |v_r| v_r per float", {"drag_coefficient": 1.0}, f"v|v| ({dof})",
                      {"drag_coefficient": (0.0, CD_MAX)})


_SPECS = [_drag(d) for d in DOF_NAMES] + [
    EffectSpec("drift", flow.mean_drift, "mean wave drift force from the database's drift coefficients (Newman), "
               "times a scale", {"scale": 1.0}, "a^2 (constant per case)", {"scale": (0.0, 3.0)}),
    EffectSpec("current", flow.steady_current, "steady uniform current: drag on the floats' frontal areas "
               "(mean load and the damping cross-term)", {"speed": 0.05}, "constant + |U| v", {"speed": (-0.3, 0.3)}),
    EffectSpec("absorption", lines.water_absorption, "water absorbed by the foam: mass, inertia, draft and "
               "roll/pitch restoring change", {"mass_fraction": 0.1}, "acceleration (mass)",
               {"mass_fraction": _sink_limit}),
    EffectSpec("pulley_friction", lines.pulley_friction, "Coulomb friction of the mooring lines on their pulleys "
               "(tanh-regularised)", {"friction_force": 1.0e-3}, "sign(v) (line chord rate)",
               {"friction_force": _friction_limit}),
    EffectSpec("cubic_mooring", lines.cubic_mooring, "hardening mooring lines: tension grows with the cube of the "
               "chord stretch", {"cubic_stiffness": 1.0e4}, "x^3 (line chord stretch)",
               {"cubic_stiffness": (0.0, 1.0e8)}),
    EffectSpec("rope_slack", lines.rope_slack, "connecting ropes that push when compressed (0 tension-only, "
               "1 linear two-sided)", {"compression_fraction": 1.0}, "slack indicator",
               {"compression_fraction": (0.0, 1.0)}),
    EffectSpec("wave_height", flow.wave_height_scaling, "wave height at the model position differs from the "
               "nominal: first-order load x (1 + g)", {"gain": 0.1}, "first-order wave load", {"gain": (-0.5, 0.5)}),
]
EFFECTS: dict[str, EffectSpec] = {}


def register(*specs: EffectSpec) -> None:
    """Add effects to the library (a new family joins with one call); every parameter needs a range."""
    for spec in specs:
        missing = sorted(set(spec.scales) - set(spec.bounds))
        if missing:
            raise EffectError(f"effect {spec.name}: parameters {missing} have no physical range. Suggested solution: "
                              "declare bounds={param: (lower, upper)} in its EffectSpec.")
        if spec.name in EFFECTS:
            raise EffectError(f"effect {spec.name!r} is registered twice. Suggested solution: give it another name.")
        EFFECTS[spec.name] = spec
        if spec not in _SPECS:
            _SPECS.append(spec)


register(*list(_SPECS))
register(*_effects_nonlinear.specs(EffectSpec))


def effect_spec(name: str) -> EffectSpec:
    if name.startswith("sensor."):
        from ._effects_sensor import sensor_spec

        return sensor_spec(name)
    key = name[len("effect."):] if name.startswith("effect.") else name
    if key not in EFFECTS:
        raise EffectError(f"unknown effect {name!r}. Suggested solution: use one of {', '.join(EFFECTS)} "
                          "or sensor.<channel>.gain|offset|lag (`fpvjax effects` lists them).")
    return EFFECTS[key]


def make_effect(name: str, array=None, **values):
    """The element of library effect ``name`` for ``array`` (default the reference 3x2), parameters SI."""
    from ..array import default_array

    spec = effect_spec(name)
    unknown = sorted(set(values) - set(spec.scales))
    if unknown:
        raise EffectError(f"effect {spec.name}: unknown parameter(s) {unknown}; it has {sorted(spec.scales)}.")
    return spec.build(array or default_array(), **{k: float(v) for k, v in values.items()})


def candidate_elements(names, array) -> tuple[list[str], list, dict]:
    """The candidate model's elements for library names ``names`` (physics and ``sensor.*``).

    Returns (kept names, elements, {name: [(full parameter name, typical size), ...]}): effects the array
    cannot carry (no ropes, no lines) are left out (logged); every sensor candidate shares one ``sensor`` element.
    """
    import logging

    from ._effects_sensor import parse_sensor, sensor_model

    kept, elements, owned, sensors = [], [], {}, []
    for name in names:
        spec = effect_spec(name)
        if spec.family == "sensor":
            sensors.append(parse_sensor(spec.name))
            owned[spec.name] = [(spec.name, next(iter(spec.scales.values())))]
            kept.append(spec.name)
            continue
        try:
            e = make_effect(spec.name, array)
        except ValueError as err:
            logging.getLogger("fpvjax.discover").info("candidate %s left out: %s", spec.name, err)
            continue
        kept.append(spec.name)
        elements.append(e)
        owned[spec.name] = [(f"{e.name}.{p.name}", float(spec.scales[p.name])) for p in e.parameters()]
    if sensors:
        elements.append(sensor_model(sensors))
    return kept, elements, owned


def admissible_range(parameter: str, array=None) -> tuple[float, float]:
    """Physical range [SI] of a candidate's full parameter name (``effect.drag_surge.drag_coefficient``,
    ``sensor.line1_tension.gain``)."""
    if parameter.startswith("sensor."):
        return effect_spec(parameter).admissible_range(parameter.rsplit(".", 1)[1], array)
    _, effect, param = parameter.split(".", 2)
    return effect_spec(effect).admissible_range(param, array)


def effect_table(array=None) -> dict:
    """``{name: {"element", "description", "regressor", "parameters": {param: {"name", "unit", "description",
    "neutral", "typical", "range"}}}}`` for ``fpvjax effects --json`` (the physics library; sensor artifacts
    ``sensor.<channel>.gain|offset|lag`` are made per channel)."""
    from ..array import default_array

    array = array or default_array()
    out = {}
    for spec in _SPECS:
        try:
            element = spec.build(array)
        except ValueError:
            continue  # the array lacks what the effect acts on (no ropes, no lines)
        params = {p.name: {"name": f"{element.name}.{p.name}", "unit": p.unit, "description": p.description,
                           "neutral": 0.0, "typical": spec.scales[p.name],
                           "range": list(spec.admissible_range(p.name, array))} for p in element.parameters()}
        out[spec.name] = {"element": element.name, "description": spec.description, "regressor": spec.regressor,
                          "parameters": params}
    return out


def parse_effect(text: str, array=None):
    """``NAME[:PARAM=VALUE,...]`` -> the element (values SI or with units)."""
    from ..model import parse_quantity

    name, _, rest = text.partition(":")
    spec = effect_spec(name.strip())
    element = spec.build(array) if array is not None else make_effect(spec.name)
    units = {p.name.rsplit(".", 1)[-1]: p.unit for p in element.parameters()}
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


def _valued_elements(names, values: dict, array) -> list:
    """Elements of library effects ``names`` with ``values`` {name: {param: SI}} (the rest neutral); the sensor
    effects in one ``sensor`` element."""
    from ._effects_sensor import parse_sensor, sensor_model

    out, sensors, sensor_values = [], [], []
    for n in names:
        spec = effect_spec(n)
        if spec.family == "sensor":
            channel, kind = parse_sensor(spec.name)
            unknown = sorted(set(values.get(n, {})) - {kind})
            if unknown:
                raise EffectError(f"effect {n}: unknown parameter(s) {unknown}; it has [{kind!r}].")
            sensors.append((channel, kind))
            sensor_values.append(float(values.get(n, {}).get(kind, 0.0)))
        else:
            out.append(make_effect(n, array, **values.get(n, {})))
    if sensors:
        out.append(sensor_model(sensors, sensor_values))
    return out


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
    hidden = {effect_spec(n).name: v for n, v in hidden.items()}
    names = list(dict.fromkeys([effect_spec(n).name for n in candidates] + list(hidden)))
    elements = _valued_elements(names, hidden, array)
    model, db = truth_model(case, elements, array=array, db=db, duration=duration)
    bound = tuple(model.element(e.name) for e in elements)
    run = synthesize(case, model=model, effects=bound, db=db, duration=duration, seed=seed, noise_frac=noise_frac,
                     time_offset=time_offset, array=array, **synth_kwargs)
    from ..io import Run

    truth = {**run.attrs["truth"], "hidden_effects": {n: {k: float(v) for k, v in hidden[n].items()} for n in hidden}}
    return Run(dict(run.channels), {**run.attrs, "truth": truth}, {k: dict(v) for k, v in run.channel_attrs.items()})
