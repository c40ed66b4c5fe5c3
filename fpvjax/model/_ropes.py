r"""Tension-only connecting ropes between holes of two floats (stateless force element).

Tension of rope r with current length :math:`l` (true rigid-body geometry of the holes)

.. math::
    T = \max\bigl(k\, s_\epsilon(l - l_0) + c\,\dot l\, s'_\epsilon(l - l_0),\ 0\bigr),
    \qquad s_\epsilon(x) = \begin{cases}0 & x \le 0\\ x^2/(2\epsilon) & 0 < x < \epsilon\\
    x - \epsilon/2 & x \ge \epsilon\end{cases}

so a slack rope (:math:`l \le l_0`) carries exactly nothing and never pushes, the
taut law is :math:`T = k (l - l_0 - \epsilon/2)`, and the switch is C1-smooth over
the width :math:`\epsilon` (``smoothing``, default 2 um), which keeps gradients for
calibration and lets the step-size controller resolve snatch events.  The tension
error against the sharp law is at most :math:`k\epsilon/2` (0.18 mN for the
reference straight ropes).  The damping :math:`c` acts only while taut.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..array import ArrayDefinition
from ._forces import ForceElement, Param
from ._kinematics import float_loads, float_points, safe_norm


def smooth_ramp(x, eps):
    """:math:`s_\\epsilon(x)` above; exactly 0 for x <= 0."""
    xc = jnp.clip(x, 0.0, eps)
    return jnp.where(x >= eps, x - 0.5 * eps, 0.5 * xc * xc / eps)


def smooth_step(x, eps):
    """:math:`s'_\\epsilon(x)`: 0 for x <= 0, 1 for x >= eps, linear between."""
    return jnp.clip(x / eps, 0.0, 1.0)


class Ropes(ForceElement):
    """All connecting ropes of an array.

    Attributes:
        rope_names, rope_kind: per rope (static).
        body_a, body_b: float indices at each end (static).
        hole_a, hole_b: (nr, 3) hole positions in the float frames [m].
        stiffness: (nr,) spring rates [N/m]; unstretched_length: (nr,) [m];
        damping: (nr,) axial damping while taut [N s/m]; smoothing: slack/taut width [m].
    """

    rope_names: tuple = eqx.field(static=True)
    rope_kind: tuple = eqx.field(static=True)
    body_a: tuple = eqx.field(static=True)
    body_b: tuple = eqx.field(static=True)
    hole_a: jnp.ndarray
    hole_b: jnp.ndarray
    stiffness: jnp.ndarray
    unstretched_length: jnp.ndarray
    damping: jnp.ndarray
    smoothing: jnp.ndarray

    def _geometry(self, q, v, model):
        # both ends of every rope in one pass: each float's rotation is computed once
        ends = self.body_a + self.body_b
        p, vel, r = float_points(model.body_position, q, v, ends, jnp.concatenate([self.hole_a, self.hole_b]))
        nr = len(self.body_a)
        pa, pb, va, vb, ra, rb = p[:nr], p[nr:], vel[:nr], vel[nr:], r[:nr], r[nr:]
        d = pb - pa
        length = safe_norm(d)
        unit = d / jnp.maximum(length, 1e-12)[:, None]
        rate = jnp.sum(unit * (vb - va), axis=-1)
        return length, rate, unit, ra, rb

    def _law(self, length, rate):
        x = length - self.unstretched_length
        t = self.stiffness * smooth_ramp(x, self.smoothing) + self.damping * rate * smooth_step(x, self.smoothing)
        return jnp.maximum(t, 0.0)

    def tension(self, q, v, model):
        length, rate, *_ = self._geometry(q, v, model)
        return self._law(length, rate)

    def __call__(self, t, q, v, state, model):
        length, rate, unit, ra, rb = self._geometry(q, v, model)
        f = self._law(length, rate)[:, None] * unit  # force on float a, towards b
        return self.end_loads(f, ra, rb, model.n_bodies), None

    def end_loads(self, f, ra, rb, n_bodies):
        """Generalised loads (nb, 6) of forces ``f`` (nr, 3) on the a ends (towards b) and ``-f`` on the b ends."""
        return float_loads(n_bodies, self.body_a + self.body_b, jnp.concatenate([f, -f]), jnp.concatenate([ra, rb]))

    def outputs(self, t, q, v, state, model):
        tension = self.tension(q, v, model)
        return {f"{n}_tension": tension[i] for i, n in enumerate(self.rope_names)}

    def potential_energy(self, q, model):
        """Elastic energy :math:`\\sum_r k \\int_0^{x} s_\\epsilon` [J] (for energy checks)."""
        length, *_ = self._geometry(q, jnp.zeros_like(q), model)
        x = length - self.unstretched_length
        eps = self.smoothing
        xc = jnp.clip(x, 0.0, eps)
        e = jnp.where(x >= eps, 0.5 * (x - 0.5 * eps) ** 2 + eps**2 / 24.0, xc**3 / (6.0 * eps))
        return jnp.sum(self.stiffness * e)

    def parameters(self):
        out = []
        for kind in sorted(set(self.rope_kind)):
            idx = tuple(i for i, k in enumerate(self.rope_kind) if k == kind)
            out.append(Param(f"{kind}.stiffness", "N/m", f"spring rate of every {kind} rope", lambda e: e.stiffness, (jnp.array(idx),)))
            out.append(Param(f"{kind}.damping", "N s/m", f"axial damping (taut only) of every {kind} rope",
                             lambda e: e.damping, (jnp.array(idx),), positive=False))
        out.append(Param("smoothing", "m", "width of the slack/taut transition", lambda e: e.smoothing))
        for i, n in enumerate(self.rope_names):
            out.append(Param(f"{n}.stiffness", "N/m", f"spring rate of {n}", lambda e: e.stiffness, (i,)))
            out.append(Param(f"{n}.unstretched_length", "m", f"unstretched length of {n}", lambda e: e.unstretched_length, (i,)))
        return out


def ropes_from_array(array: ArrayDefinition, *, smoothing: float = 2.0e-6, name: str = "ropes") -> Ropes:
    """The :class:`Ropes` element of an array definition (topology from the data)."""
    if not array.ropes:
        raise ValueError("the array defines no ropes.")
    resolved = [(array.resolve_hole(r.a), array.resolve_hole(r.b)) for r in array.ropes]
    f64 = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    return Ropes(
        name=name,
        rope_names=tuple(r.name for r in array.ropes),
        rope_kind=tuple(r.kind for r in array.ropes),
        body_a=tuple(a[0] for a, _ in resolved),
        body_b=tuple(b[0] for _, b in resolved),
        hole_a=f64([a[1] for a, _ in resolved]),
        hole_b=f64([b[1] for _, b in resolved]),
        stiffness=f64([array.rope_stiffness(r) for r in array.ropes]),
        unstretched_length=f64([array.rope_unstretched_length(r) for r in array.ropes]),
        damping=f64([r.damping for r in array.ropes]),
        smoothing=f64(smoothing),
    )
