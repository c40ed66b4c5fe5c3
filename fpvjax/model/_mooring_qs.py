r"""Quasi-static mooring lines: massless elastic line over a fixed pulley, in series with a spring.

Each line runs from a fairlead hole on a float to a frictionless pulley at a fixed
point; beyond the pulley a fixed-length wire leads to a linear spring whose far
end is fixed, so only the spring's axial motion is free.  With the line's axial
compliance :math:`L/EA` and the spring's :math:`1/k_s` in series, the tension at the
fairlead is

.. math::
    T = T_0 + \frac{d - d_0}{L/EA + 1/k_s},\qquad d = |p_{pulley} - p_{fairlead}(q)|,

with :math:`T_0` the pretension at rest (the spring preload) and :math:`d_0` the
chord at rest, acting along the chord towards the pulley; the fairlead also
carries half the line's weight in air, :math:`w L / 2`, downwards (the shallow
taut line's share; the catenary's change of direction is neglected at these
tensions: sag/length ~ wL/(8T) = 0.5 % for the reference lines).  A slack line
(T <= 0) carries nothing.  The wire length only sets the spring preload, so it is
represented by ``pretension``.  The lumped-mass line of the mooring issue replaces
this where line dynamics matter.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..array import ArrayDefinition
from ._forces import ForceElement, Param
from ._kinematics import point_kinematics, point_load, safe_norm


class QuasiStaticMooring(ForceElement):
    """Attributes (per line): body (static), fairlead (nl, 3) in the float frame [m],
    pulley (nl, 3) global [m], length [m], ea [N], spring_stiffness [N/m],
    pretension [N], weight_per_length [N/m], rest_chord [m]."""

    line_names: tuple = eqx.field(static=True)
    body: tuple = eqx.field(static=True)
    fairlead: jnp.ndarray
    pulley: jnp.ndarray
    length: jnp.ndarray
    ea: jnp.ndarray
    spring_stiffness: jnp.ndarray
    pretension: jnp.ndarray
    weight_per_length: jnp.ndarray
    rest_chord: jnp.ndarray

    def _geometry(self, q, model):
        ib = jnp.array(self.body)
        pos, _, lever = jax.vmap(point_kinematics)(model.body_position[ib], q[ib], jnp.zeros_like(q[ib]), self.fairlead)
        d = self.pulley - pos
        chord = safe_norm(d)
        return chord, d / jnp.maximum(chord, 1e-12)[:, None], lever

    def _law(self, chord):
        compliance = self.length / self.ea + 1.0 / self.spring_stiffness
        return jnp.maximum(self.pretension + (chord - self.rest_chord) / compliance, 0.0)

    def tension(self, q, model):
        return self._law(self._geometry(q, model)[0])

    def __call__(self, t, q, v, state, model):
        chord, unit, lever = self._geometry(q, model)
        tension = self._law(chord)
        weight = jnp.stack([jnp.zeros_like(tension), jnp.zeros_like(tension), -0.5 * self.weight_per_length * self.length], axis=-1)
        force = tension[:, None] * unit + weight
        load = jax.vmap(point_load)(force, lever)
        return jnp.zeros((model.n_bodies, 6)).at[jnp.array(self.body)].add(load), None

    def outputs(self, t, q, v, state, model):
        tension = self.tension(q, model)
        return {f"{n}_tension": tension[i] for i, n in enumerate(self.line_names)}

    def parameters(self):
        return [
            Param("spring_stiffness", "N/m", "rate of every mooring spring", lambda e: e.spring_stiffness),
            Param("pretension", "N", "tension of every line at rest (spring preload; set by the wire length)", lambda e: e.pretension),
            Param("ea", "N", "axial stiffness of every mooring line", lambda e: e.ea),
        ] + [Param(f"{n}.spring_stiffness", "N/m", f"rate of the spring of {n}", lambda e: e.spring_stiffness, (i,))
             for i, n in enumerate(self.line_names)]


def quasi_static_mooring(array: ArrayDefinition, *, name: str = "mooring") -> QuasiStaticMooring:
    """The quasi-static mooring of every line of an array definition."""
    if not array.mooring_lines:
        raise ValueError("the array defines no mooring lines.")
    lines = array.mooring_lines
    resolved = [array.resolve_hole(m.fairlead) for m in lines]
    f64 = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    rest = [float(jnp.linalg.norm(jnp.asarray(m.pulley) - jnp.asarray(array.hole_global_position(m.fairlead)))) for m in lines]
    return QuasiStaticMooring(
        name=name,
        line_names=tuple(m.name for m in lines),
        body=tuple(r[0] for r in resolved),
        fairlead=f64([r[1] for r in resolved]),
        pulley=f64([m.pulley for m in lines]),
        length=f64([m.length for m in lines]),
        ea=f64([m.ea for m in lines]),
        spring_stiffness=f64([m.spring_stiffness for m in lines]),
        pretension=f64([m.pretension for m in lines]),
        weight_per_length=f64([m.weight_per_length for m in lines]),
        rest_chord=f64(rest),
    )
