"""One naming scheme for model leaves, shared by ``fpvjax params``, ``--param``,
calibration, sweeps and discovery.

Names are dotted, lower case, SI-valued:

* ``damping.linear.<dof>`` / ``damping.quadratic.<dof>``: that DOF of every float;
  ``damping.quadratic.<dof>.<float>`` (e.g. ``damping.quadratic.surge.body3``): one float;
* ``body.mass`` (every float) and ``<float>.mass``;
* ``added_mass.scale``: multiplier on the infinite-frequency added mass;
* ``<element>.<leaf>``: leaves of force elements (``ropes.straight.stiffness``,
  ``mooring.spring_stiffness``, ``effect.<name>.<param>``), as each element declares.

A name sets every entry it covers to one value; reading returns their mean.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from ..array import DOF_NAMES
from ._forces import Param

_LIN_UNITS = ("N/(m/s)", "N/(m/s)", "N/(m/s)", "N m/(rad/s)", "N m/(rad/s)", "N m/(rad/s)")
_QUAD_UNITS = ("N/(m/s)^2", "N/(m/s)^2", "N/(m/s)^2", "N m/(rad/s)^2", "N m/(rad/s)^2", "N m/(rad/s)^2")


class ParameterError(KeyError):
    """An unknown parameter name."""

    def __str__(self):
        return str(self.args[0])


def model_parameters(model) -> dict[str, Param]:
    """Every named leaf of ``model``, by name."""
    out: list[Param] = []
    for kind, units, attr in (("linear", _LIN_UNITS, "damping_linear"), ("quadratic", _QUAD_UNITS, "damping_quadratic")):
        where = (lambda a: lambda m: getattr(m, a))(attr)
        law = "F = -b1 v" if kind == "linear" else "F = -b2 v|v|"
        for j, dof in enumerate(DOF_NAMES):
            out.append(Param(f"damping.{kind}.{dof}", units[j], f"{kind} other damping in {dof}, every float ({law})",
                             where, (slice(None), j), positive=False))
            for i, b in enumerate(model.body_names):
                out.append(Param(f"damping.{kind}.{dof}.{b}", units[j], f"{kind} other damping in {dof} of {b}",
                                 where, (i, j), positive=False))
    out.append(Param("body.mass", "kg", "mass of every float", lambda m: m.body_mass))
    for i, b in enumerate(model.body_names):
        out.append(Param(f"{b}.mass", "kg", f"mass of {b}", lambda m: m.body_mass, (i,)))
    out.append(Param("added_mass.scale", "-", "multiplier on the infinite-frequency added mass", lambda m: m.added_mass_scale))
    for k, e in enumerate(model.forces):
        for p in e.parameters():
            where = (lambda k_, w: lambda m: w(m.forces[k_]))(k, p.where)
            out.append(dataclasses.replace(p, name=f"{e.name}.{p.name}", where=where))
    return {p.name: p for p in out}


def resolve(model, name: str) -> Param:
    params = model_parameters(model)
    if name not in params:
        close = [n for n in params if n.split(".")[0] == name.split(".")[0]][:8]
        raise ParameterError(
            f"unknown parameter {name!r}. Suggested solution: run `fpvjax params` for the list"
            + (f"; similar names: {close}" if close else "") + "."
        )
    return params[name]


def get_parameter(model, name: str):
    return resolve(model, name).get(model)


def set_parameters(model, values: dict):
    """A new model with the named leaves set (differentiable in the values)."""
    params = model_parameters(model)
    for name, value in values.items():
        if name not in params:
            resolve(model, name)
        model = params[name].set(model, value)
    return model


def parameter_table(model) -> dict[str, dict]:
    """``{name: {"value", "unit", "description"}}`` for ``fpvjax params --json``."""
    return {
        n: {"value": float(jnp.asarray(p.get(model))), "unit": p.unit, "description": p.description}
        for n, p in model_parameters(model).items()
    }
