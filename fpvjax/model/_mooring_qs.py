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
(T <= 0) carries nothing.  The wire length only sets the spring preload: a wire
longer by :math:`\delta` than at rest acts as a chord shorter by :math:`\delta`.

With ``catenary=True`` the line's sag is solved instead of estimated: the line
between fairlead and pulley is an elastic catenary (:mod:`fpvjax.model._catenary`)
of unstretched length :math:`\ell`, paid out over the pulley until the tension at
the pulley equals the spring's, :math:`T_B = P + k_s(\ell - \ell_0 - \delta)`, with
:math:`\ell_0` the length at rest (where the spring carries :math:`P`); the fairlead
gets the catenary's end force :math:`(H\hat h, V_A)`, weight share and direction
included.  The three equations are solved by a few Newton steps per evaluation,
started from the straight line at the preload, with derivatives by the implicit
function theorem.  The lumped-mass line (:mod:`fpvjax.model._mooring_lm`) replaces
this where line dynamics matter.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..array import ArrayDefinition
from ._forces import ForceElement, Param, self_coupled_jacobian
from ._catenary import solve_catenary_spring
from ._kinematics import float_loads, float_points, safe_norm
from ._smooth import spring_tension, submerged_fraction


class QuasiStaticMooring(ForceElement):
    """Attributes (per line): body (static), fairlead (nl, 3) in the float frame [m],
    pulley (nl, 3) global [m], length [m], ea [N], spring_stiffness [N/m],
    pretension [N], weight_per_length [N/m], rest_chord [m]; wire_length, wire_rest_length [m];
    catenary (static): solve the sag; then buoyancy_per_length [N/m], diameter [m] (a line under
    water weighs w - b) and unstretched_length: the catenary's length at rest [m];
    newton_iterations (static): Newton steps per evaluation."""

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
    wire_length: jnp.ndarray
    wire_rest_length: jnp.ndarray
    buoyancy_per_length: jnp.ndarray
    diameter: jnp.ndarray
    unstretched_length: jnp.ndarray
    catenary: bool = eqx.field(static=True, default=False)
    newton_iterations: int = eqx.field(static=True, default=1)

    def _geometry(self, q, model):
        pos, _, lever = float_points(model.body_position, q, jnp.zeros_like(q), self.body, self.fairlead)
        d = self.pulley - pos
        chord = safe_norm(d)
        return chord, d / jnp.maximum(chord, 1e-12)[:, None], lever, d

    def _law(self, chord):
        compliance = self.length / self.ea + 1.0 / self.spring_stiffness
        stretch = chord - self.rest_chord - (self.wire_length - self.wire_rest_length)
        return jnp.maximum(self.pretension + stretch / compliance, 0.0)

    def _catenary_force(self, d, chord):
        """Force of each catenary line on its fairlead (nl, 3) [N], and the line's unstretched length [m]."""
        span_x = safe_norm(d[:, :2])
        horizontal = d[:, :2] / jnp.maximum(span_x, 1e-12)[:, None]
        sigma = submerged_fraction(self.pulley[:, 2] - 0.5 * d[:, 2], self.diameter)
        w = self.weight_per_length - self.buoyancy_per_length * sigma
        offset = self.wire_length - self.wire_rest_length
        spring = (self.spring_stiffness, self.pretension, self.unstretched_length, offset)
        # Guess: the soft spring takes up the chord's change; the tension is the spring's there.
        guess = self.unstretched_length + offset + chord - self.rest_chord
        h, va, length = solve_catenary_spring(span_x, d[:, 2], self.ea, w, spring, spring_tension(guess, *spring), guess,
                                              iterations=self.newton_iterations)
        return jnp.concatenate([h[:, None] * horizontal, va[:, None]], axis=1), length

    def _forces(self, q, model):
        chord, unit, lever, d = self._geometry(q, model)
        if self.catenary:
            force, _ = self._catenary_force(d, chord)
            return force, lever
        tension = self._law(chord)
        weight = jnp.stack([jnp.zeros_like(tension), jnp.zeros_like(tension), -0.5 * self.weight_per_length * self.length], axis=-1)
        return tension[:, None] * unit + weight, lever

    def tension(self, q, model):
        """Fairlead tension of every line (nl,) [N] (with ``catenary``: the magnitude of the end force;
        without: the chord tension of the series law)."""
        if self.catenary:
            return jnp.linalg.norm(self._forces(q, model)[0], axis=-1)
        return self._law(self._geometry(q, model)[0])

    def __call__(self, t, q, v, state, model):
        force, lever = self._forces(q, model)
        return float_loads(model.n_bodies, self.body, force, lever), None

    def jacobian(self, t, q, v, state, model):
        # each line pulls on its own float only, and not through its velocity
        return self_coupled_jacobian(lambda q_, v_: self(t, q_, v_, state, model)[0], q, v, velocity=False)

    def outputs(self, t, q, v, state, model):
        tension = self.tension(q, model)
        return {f"{n}_tension": tension[i] for i, n in enumerate(self.line_names)}

    def parameters(self):
        return [
            Param("spring_stiffness", "N/m", "rate of every mooring spring", lambda e: e.spring_stiffness),
            Param("pretension", "N", "tension of every line at rest (spring preload; set by the wire length)", lambda e: e.pretension),
            Param("ea", "N", "axial stiffness of every mooring line", lambda e: e.ea),
            Param("wire_length", "m", "length of every pulley-to-spring wire (longer: less preload)", lambda e: e.wire_length),
        ] + [Param(f"{n}.spring_stiffness", "N/m", f"rate of the spring of {n}", lambda e: e.spring_stiffness, (i,))
             for i, n in enumerate(self.line_names)] + [
            p for i, n in enumerate(self.line_names) for p in (
                Param(f"{n}.ea", "N", f"axial stiffness of {n}", lambda e: e.ea, (i,)),
                Param(f"{n}.pretension", "N", f"spring preload of {n}", lambda e: e.pretension, (i,)),
                Param(f"{n}.wire_length", "m", f"wire length of {n}", lambda e: e.wire_length, (i,)))]


def quasi_static_mooring(array: ArrayDefinition, *, name: str = "mooring", lines: tuple[str, ...] | None = None,
                         catenary: bool = False, newton_iterations: int = 1) -> QuasiStaticMooring:
    """The quasi-static mooring of the lines of an array definition (``lines``: names; default all).

    ``catenary=True`` solves each line's elastic catenary (its sag) in series with its spring.
    """
    lines_ = [m for m in array.mooring_lines if lines is None or m.name in lines]
    if not lines_:
        raise ValueError("the array defines no mooring lines (or none of those named). "
                         "Suggested solution: add [[mooring_lines]] to the array or check the names.")
    resolved = [array.resolve_hole(m.fairlead) for m in lines_]
    f64 = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    fair = [jnp.asarray(array.hole_global_position(m.fairlead), dtype=float) for m in lines_]
    rest = [float(jnp.linalg.norm(jnp.asarray(m.pulley) - p)) for m, p in zip(lines_, fair)]
    env = array.environment
    rest_length = [_rest_length(m, p, env) if catenary else m.length for m, p in zip(lines_, fair)]
    return QuasiStaticMooring(
        name=name,
        line_names=tuple(m.name for m in lines_),
        body=tuple(r[0] for r in resolved),
        fairlead=f64([r[1] for r in resolved]),
        pulley=f64([m.pulley for m in lines_]),
        length=f64([m.length for m in lines_]),
        ea=f64([m.ea for m in lines_]),
        spring_stiffness=f64([m.spring_stiffness for m in lines_]),
        pretension=f64([m.pretension for m in lines_]),
        weight_per_length=f64([m.weight_per_length for m in lines_]),
        rest_chord=f64(rest),
        wire_length=f64([m.wire_length for m in lines_]),
        wire_rest_length=f64([m.wire_length for m in lines_]),
        buoyancy_per_length=f64([m.buoyancy_per_length for m in lines_]),
        diameter=f64([m.diameter for m in lines_]),
        unstretched_length=f64(rest_length),
        catenary=catenary,
        newton_iterations=newton_iterations,
    )


def _rest_length(m, fairlead, env) -> float:
    """Unstretched length of the catenary between fairlead and pulley that carries the preload at the pulley."""
    f = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    return float(_catenary_length(f(m.pulley), f(fairlead), f(m.diameter), f(m.weight_per_length),
                                  f(m.buoyancy_per_length), f(m.ea), f(m.pretension)))


@jax.jit
def _catenary_length(pulley, fairlead, diameter, weight, buoyancy, ea, pretension):
    d = pulley - fairlead
    w = weight - buoyancy * submerged_fraction(pulley[2] - 0.5 * d[2], diameter)
    chord = jnp.linalg.norm(d)
    # A spring of (almost) zero rate holds the preload whatever the length: T_B = P solves for it.
    spring = (jnp.asarray(1e-12), pretension, chord, jnp.asarray(0.0))
    _, _, length = solve_catenary_spring(jnp.linalg.norm(d[:2]), d[2], ea, w, spring, pretension,
                                         chord / (1.0 + pretension / ea), iterations=30)
    return length
