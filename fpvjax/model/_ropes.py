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
from ._smooth import smooth_ramp, smooth_step


def _skew(x):
    """[x]_x (..., 3, 3): the matrix of the cross product x cross ."""
    z = jnp.zeros_like(x[..., 0])
    return jnp.stack([jnp.stack([z, -x[..., 2], x[..., 1]], -1), jnp.stack([x[..., 2], z, -x[..., 0]], -1),
                      jnp.stack([-x[..., 1], x[..., 0], z], -1)], axis=-2)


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

    def jacobian(self, t, q, v, state, model):
        r"""(dF/dq, dF/dv) (nb, 6, nb, 6) in closed form, every rope at once (``jax.jacfwd`` over all 12 nb
        coordinates costs about ten times more in kernels on these small arrays; the suite checks both agree).

        Per rope, with :math:`d = p_b - p_a`, :math:`l = |d|`, :math:`u = d/l`, :math:`P = I - uu^T`,
        relative end velocity :math:`W` and rate :math:`\dot l = u\cdot W`: :math:`\partial T/\partial d =
        (k s' + c\dot l s'')u^T + c s' W^TP/l`, :math:`\partial T/\partial W = c s' u^T`, and
        :math:`f = Tu` gives :math:`\partial f/\partial d = u\,\partial T/\partial d + TP/l`.  A point
        :math:`p = x + R h` moves with the angles as :math:`\partial r/\partial\theta = -[r]_\times A`,
        :math:`A = (R e_x,\ R_z e_y,\ e_z)` (the axes of roll, pitch and yaw of :math:`R_zR_yR_x`)."""
        nb, nr = q.shape[0], len(self.body_a)
        ends = jnp.asarray(self.body_a + self.body_b)
        p, vel, lever = float_points(model.body_position, q, v, self.body_a + self.body_b,
                                     jnp.concatenate([self.hole_a, self.hole_b]))
        ang, omega = q[ends, 3:], v[ends, 3:]
        zero, one = jnp.zeros(2 * nr, q.dtype), jnp.ones(2 * nr, q.dtype)
        cp, sp, ct, st = jnp.cos(ang[:, 2]), jnp.sin(ang[:, 2]), jnp.cos(ang[:, 1]), jnp.sin(ang[:, 1])
        axes = jnp.stack([jnp.stack([cp * ct, sp * ct, -st], -1), jnp.stack([-sp, cp, zero], -1),
                          jnp.stack([zero, zero, one], -1)], axis=-1)  # (2nr, 3, 3): columns a1, a2, a3
        skew_r = _skew(lever)
        g = -skew_r @ axes  # dr/d(angles)
        dpos = jnp.concatenate([jnp.broadcast_to(jnp.eye(3), (2 * nr, 3, 3)), g], axis=-1)  # dp/dq_end (3, 6)
        dvel_dq = jnp.concatenate([jnp.zeros((2 * nr, 3, 3), q.dtype), _skew(omega) @ g], axis=-1)
        dvel_dv = jnp.concatenate([jnp.broadcast_to(jnp.eye(3), (2 * nr, 3, 3)), -skew_r], axis=-1)
        d, w = p[nr:] - p[:nr], vel[nr:] - vel[:nr]
        length = safe_norm(d)
        unit = d / jnp.maximum(length, 1e-12)[:, None]
        proj = jnp.eye(3) - unit[:, :, None] * unit[:, None, :]
        x, eps = length - self.unstretched_length, self.smoothing
        rate = jnp.sum(unit * w, axis=-1)
        s1 = smooth_step(x, eps)
        s2 = jnp.where((x > 0.0) & (x < eps), 1.0 / eps, 0.0)
        raw = self.stiffness * smooth_ramp(x, eps) + self.damping * rate * s1
        on = (raw > 0.0).astype(q.dtype)
        tension = jnp.maximum(raw, 0.0)
        inv_l = 1.0 / jnp.maximum(length, 1e-12)
        dt_dd = on[:, None] * ((self.stiffness * s1 + self.damping * rate * s2)[:, None] * unit
                               + (self.damping * s1 * inv_l)[:, None] * jnp.einsum("ri,rij->rj", w, proj))
        dt_dw = (on * self.damping * s1)[:, None] * unit
        df_dd = unit[:, :, None] * dt_dd[:, None, :] + (tension * inv_l)[:, None, None] * proj  # (nr, 3, 3)
        df_dw = unit[:, :, None] * dt_dw[:, None, :]
        sign = jnp.concatenate([-jnp.ones(nr), jnp.ones(nr)])[:, None, None]  # d = p_b - p_a, W = w_b - w_a
        df_dd2, df_dw2 = jnp.concatenate([df_dd, df_dd]), jnp.concatenate([df_dw, df_dw])
        df_dq = sign * (df_dd2 @ dpos + df_dw2 @ dvel_dq)  # (2nr, 3, 6): df/dq of each end's float
        df_dv = sign * (df_dw2 @ dvel_dv)
        f = tension[:, None] * unit
        force_sign = jnp.concatenate([jnp.ones(nr), -jnp.ones(nr)])[:, None, None]  # +f on a, -f on b
        skew_f = _skew(jnp.concatenate([f, f]))
        # load of end e: s_e (f, r_e x f); its derivative by the float of end j: s_e (df, [r_e] df), plus the
        # lever's own dependence when j is e's float: s_e (0, -[f] dr_e/dangles)

        def loads(df_j):  # (2nr, 3, 6) by end j -> (nr, 2 ends e, 2 ends j, 6, 6)
            df_j = df_j.reshape(2, nr, 3, 6).transpose(1, 0, 2, 3)  # (nr, j, 3, 6)
            sk = skew_r.reshape(2, nr, 3, 3).transpose(1, 0, 2, 3)  # (nr, e, 3, 3)
            fs = jnp.stack([jnp.ones(nr), -jnp.ones(nr)], axis=1)  # (nr, e): +f on a, -f on b
            top = jnp.broadcast_to(df_j[:, None], (nr, 2, 2, 3, 6))
            bottom = jnp.einsum("reik,rjkl->rejil", sk, df_j)
            return fs[:, :, None, None, None] * jnp.concatenate([top, bottom], axis=3)

        dq, dv = loads(df_dq), loads(df_dv)
        own = -jnp.einsum("rik,rkl->ril", skew_f, g) * force_sign  # (2nr, 3, 3) lever term, end e by its float
        own = own.reshape(2, nr, 3, 3).transpose(1, 0, 2, 3)
        dq = dq.at[:, jnp.arange(2), jnp.arange(2), 3:, 3:].add(own)
        rows = jnp.stack([jnp.asarray(self.body_a), jnp.asarray(self.body_b)], axis=1)  # (nr, 2) float of each end
        out_q, out_v = jnp.zeros((nb, 6, nb, 6), q.dtype), jnp.zeros((nb, 6, nb, 6), q.dtype)
        for j in range(2):
            out_q = out_q.at[rows, :, rows[:, j:j + 1], :].add(dq[:, :, j])
            out_v = out_v.at[rows, :, rows[:, j:j + 1], :].add(dv[:, :, j])
        return out_q, out_v

    def end_loads(self, f, ra, rb, n_bodies):
        """Generalised loads (nb, 6) of forces ``f`` (nr, 3) on the a ends (towards b) and ``-f`` on the b ends."""
        return float_loads(n_bodies, self.body_a + self.body_b, jnp.concatenate([f, -f]), jnp.concatenate([ra, rb]))

    def outputs(self, t, q, v, state, model):
        tension = self.tension(q, v, model)
        return {f"{n}_tension": tension[i] for i, n in enumerate(self.rope_names)}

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
