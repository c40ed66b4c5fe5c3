r"""Fenders: unilateral penalty contact between the facing edges of two floats (stateless force element).

Fender f presses the two ends :math:`P` of float a's facing edge (at the fender's height)
against the facing side of float b.  With :math:`n = R_b n_0` the outward normal of b's
side (towards a), :math:`c_b` b's reference point and :math:`h_b` the distance of that side
from it, the gap of a contact point and the normal contact force are

.. math::
    g = n\cdot(P - c_b) - h_b, \qquad
    f_n = \max\bigl(k\, s_\epsilon(-g) + c\,(-\dot g)\, s'_\epsilon(-g),\ 0\bigr),

with the ramp :math:`s_\epsilon` of the ropes (:func:`~fpvjax.model._ropes.smooth_ramp`):
exactly no force while the edges are apart (:math:`g \ge 0`), a C1 switch over the
width :math:`\epsilon` (``smoothing``) and the linear penalty beyond.  The force
:math:`f_n n` acts on a at :math:`P` and :math:`-f_n n` on b at the same point, so
:math:`\dot g = n\cdot(\dot P_a - \dot P_b)` (the normal's own rotation cancels) and the
undamped contact stores and returns the energy :math:`k\int s_\epsilon` exactly.

``max_penetration`` is the stated penalty depth: :meth:`Fenders.check_outputs` fails a
simulation whose edges went deeper, naming the time and the pair (a stiffer fender or a
larger depth is the fix).  Output channels: ``<fender>_gap`` [m] (the smaller of the two
points' gaps; negative in contact) and ``<fender>_force`` [N] (the total normal force).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..array import ArrayDefinition, shared_edge
from ._forces import ForceElement, Param
from ._joint import scatter_loads
from ._kinematics import _gather, float_points, rotation_matrix
from ._smooth import smooth_ramp, smooth_step

POINTS_PER_FENDER = 2


class Fenders(ForceElement):
    """All fenders of an array.

    Attributes:
        fender_names, body_a, body_b: per fender (static).
        point_a: (2 nf, 3) contact points in float a's frame [m] (two per fender, in fender order).
        normal_b: (2 nf, 3) outward normal of b's facing side in b's frame; offset_b: (2 nf,) its distance [m].
        stiffness: (nf,) [N/m per point]; damping: (nf,) [N s/m per point]; max_penetration: (nf,) [m];
        smoothing: (nf,) width of the contact switch [m].
    """

    fender_names: tuple = eqx.field(static=True)
    body_a: tuple = eqx.field(static=True)
    body_b: tuple = eqx.field(static=True)
    pair_names: tuple = eqx.field(static=True)
    point_a: jnp.ndarray
    normal_b: jnp.ndarray
    offset_b: jnp.ndarray
    stiffness: jnp.ndarray
    damping: jnp.ndarray
    max_penetration: jnp.ndarray
    smoothing: jnp.ndarray

    def _per_point(self, x):
        return jnp.repeat(x, POINTS_PER_FENDER)

    def _contact(self, q, v, model):
        pa_idx = tuple(b for b in self.body_a for _ in range(POINTS_PER_FENDER))
        pb_idx = tuple(b for b in self.body_b for _ in range(POINTS_PER_FENDER))
        p, vel_a, lever_a = float_points(model.body_position, q, v, pa_idx, self.point_a)
        nb = q.shape[0]
        per_float = jnp.concatenate([rotation_matrix(q[:, 3:]).reshape(nb, 9), q, v, model.body_position], axis=1)
        g = _gather(per_float, pb_idx, nb)
        rot_b, qb, vb, rest_b = g[:, :9].reshape(-1, 3, 3), g[:, 9:15], g[:, 15:21], g[:, 21:24]
        n = jnp.einsum("pij,pj->pi", rot_b, self.normal_b)
        lever_b = p - rest_b - qb[:, :3]
        vel_b = vb[:, :3] + jnp.cross(vb[:, 3:], lever_b)
        gap = jnp.sum(n * lever_b, axis=-1) - self.offset_b
        gap_rate = jnp.sum(n * (vel_a - vel_b), axis=-1)
        return gap, gap_rate, n, lever_a, lever_b, pa_idx, pb_idx

    def _law(self, gap, gap_rate):
        pen, eps = -gap, self._per_point(self.smoothing)
        f = self._per_point(self.stiffness) * smooth_ramp(pen, eps) - self._per_point(self.damping) * gap_rate * smooth_step(pen, eps)
        return jnp.maximum(f, 0.0)

    def __call__(self, t, q, v, state, model):
        gap, rate, n, la, lb, ia, ib = self._contact(q, v, model)
        f = self._law(gap, rate)[:, None] * n
        loads = jnp.concatenate([
            jnp.concatenate([f, jnp.cross(la, f)], axis=1),
            jnp.concatenate([-f, jnp.cross(lb, -f)], axis=1),
        ])
        return scatter_loads(model.n_bodies, ia + ib, loads), None

    def point_forces(self, q, v, model):
        """(gap (2 nf,) [m], normal force (2 nf,) [N]) of every contact point."""
        gap, rate, *_ = self._contact(q, v, model)
        return gap, self._law(gap, rate)

    def outputs(self, t, q, v, state, model):
        gap, f = self.point_forces(q, v, model)
        gap, f = gap.reshape(-1, POINTS_PER_FENDER), f.reshape(-1, POINTS_PER_FENDER)
        out = {}
        for i, n in enumerate(self.fender_names):
            out[f"{n}_gap"] = jnp.min(gap[i])
            out[f"{n}_force"] = jnp.sum(f[i])
        return out

    def potential_energy(self, q, model):
        """Energy stored in the penalties, :math:`\\sum k \\int_0^{-g} s_\\epsilon` [J]."""
        gap, *_ = self._contact(q, jnp.zeros_like(q), model)
        x, eps = -gap, self._per_point(self.smoothing)
        xc = jnp.clip(x, 0.0, eps)
        e = jnp.where(x >= eps, 0.5 * (x - 0.5 * eps) ** 2 + eps**2 / 24.0, xc**3 / (6.0 * eps))
        return jnp.sum(self._per_point(self.stiffness) * e)

    def check_outputs(self, t, outputs) -> str | None:
        """A message if any fender's edges went deeper than its ``max_penetration`` (else None)."""
        depth = np.asarray(self.max_penetration)
        for i, n in enumerate(self.fender_names):
            gap = np.asarray(outputs[f"{n}_gap"])
            bad = np.flatnonzero(gap < -depth[i])
            if bad.size:
                k = int(bad[0])
                return (f"fender {n} (floats {self.pair_names[i][0]} and {self.pair_names[i][1]}): the facing edges penetrate "
                        f"{-gap[k]:.4g} m at t = {float(t[k]):.4g} s, beyond its penalty depth max_penetration = "
                        f"{depth[i]:.4g} m. Suggested solution: raise the fender stiffness (the penetration goes as "
                        "1/sqrt(k)) or its max_penetration, or add fender damping.")
        return None

    def parameters(self):
        out = [Param("stiffness", "N/m", "contact stiffness of every fender (per contact point)", lambda e: e.stiffness),
               Param("damping", "N s/m", "contact damping of every fender (per contact point)", lambda e: e.damping,
                     positive=False)]
        for i, n in enumerate(self.fender_names):
            out.append(Param(f"{n}.stiffness", "N/m", f"contact stiffness of {n}", lambda e: e.stiffness, (i,)))
        return out


def fenders_from_array(array: ArrayDefinition, *, name: str = "fenders") -> Fenders | None:
    """The :class:`Fenders` element of an array definition (None if it has no fenders)."""
    fenders = [c for c in array.connectors if c.kind == "fender"]
    if not fenders:
        return None
    pts, normals, offsets = [], [], []
    for fd in fenders:
        ia, ib = array.float_index(fd.a), array.float_index(fd.b)
        e = shared_edge(array, fd.a, fd.b)
        fa, _fb = array.floats[ia], array.floats[ib]
        ta, tb = array.type_of(ia), array.type_of(ib)
        half_a, half_b = (0.5 * ta.length, 0.5 * ta.width), (0.5 * tb.length, 0.5 * tb.width)
        ca = (fa.x, fa.y)
        for along in e.span:  # the two ends of the overlap of the facing edges
            p = [0.0, 0.0, fd.height]
            p[e.axis] = e.sign * half_a[e.axis]
            p[1 - e.axis] = along - ca[1 - e.axis]
            pts.append(p)
            nrm = [0.0, 0.0, 0.0]
            nrm[e.axis] = -float(e.sign)
            normals.append(nrm)
            offsets.append(half_b[e.axis])
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    return Fenders(name=name, fender_names=tuple(f.name for f in fenders),
                   body_a=tuple(array.float_index(f.a) for f in fenders), body_b=tuple(array.float_index(f.b) for f in fenders),
                   pair_names=tuple((f.a, f.b) for f in fenders), point_a=f64(pts), normal_b=f64(normals), offset_b=f64(offsets),
                   stiffness=f64([f.stiffness for f in fenders]), damping=f64([f.damping for f in fenders]),
                   max_penetration=f64([f.max_penetration for f in fenders]), smoothing=f64([f.smoothing for f in fenders]))
