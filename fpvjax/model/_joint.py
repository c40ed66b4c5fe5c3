r"""Six-component elastic joints between two floats: the kernel of hinges and bolted links.

A joint j joins a point :math:`P_a` fixed on float a to a point :math:`P_b` fixed on
float b; the two coincide at rest.  Its axes :math:`E = R_a E_0` (columns: for a hinge
the hinge line, the horizontal normal and the vertical normal) turn with float a.  With
the separation :math:`d = P_b - P_a` and the relative rotation
:math:`\theta = \operatorname{vee}\bigl(\tfrac12 (R_{rel} - R_{rel}^T)\bigr)`,
:math:`R_{rel} = E^T R_b R_a^{-T} E` (the axis times the sine of the relative angle,
smooth at any angle and exact to second order), the joint force and moment on float a,
in joint axes, are

.. math::
    F_j = K_t\, E^T d + C_t\, E^T \dot d, \qquad M_j = K_r\,\theta + C_r\, E^T(\omega_b - \omega_a),

and float b carries :math:`-E F_j` and :math:`-E M_j`.  Both forces act at the midpoint
:math:`\tfrac12 (P_a + P_b)`, so the loads on the two floats balance exactly in force
and in moment about any point (Newton's third law holds to round-off, not only at rest).
The float kinematics are the full rotations of :mod:`fpvjax.model._kinematics`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._forces import ForceElement
from ._kinematics import (
    ONE_HOT_MAX_BODIES,
    _gather,
    _one_hot,
    float_points,
    rotation_matrix,
)

#: joint-frame components of the six output channels
COMPONENTS = ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z")


def _vee_skew(r):
    """vee(0.5 (R - R^T)) for (..., 3, 3) -> (..., 3)."""
    return 0.5 * jnp.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], axis=-1)


def scatter_loads(n_bodies: int, body_index, loads):
    """Sum per-point generalised loads (np, 6) onto their floats -> (nb, 6)."""
    if n_bodies <= ONE_HOT_MAX_BODIES:
        return _one_hot(body_index, n_bodies).T @ loads
    return jnp.zeros((n_bodies, 6), dtype=loads.dtype).at[jnp.asarray(body_index)].add(loads)


class Joints(ForceElement):
    """Elastic six-component joints (base of :class:`~fpvjax.model.Hinges` and :class:`~fpvjax.model.Links`).

    Attributes:
        joint_names: per joint (static); body_a, body_b: float indices (static).
        point_a, point_b: (nj, 3) the joint point in the frames of float a and b [m].
        axes: (nj, 3, 3) joint axes at rest, as columns, in float a's frame (orthonormal).
        stiffness: (nj, 6) along and about the joint axes [N/m, N m/rad].
        damping: (nj, 6) [N s/m, N m s/rad].
    """

    joint_names: tuple = eqx.field(static=True)
    body_a: tuple = eqx.field(static=True)
    body_b: tuple = eqx.field(static=True)
    point_a: jnp.ndarray
    point_b: jnp.ndarray
    axes: jnp.ndarray
    stiffness: jnp.ndarray
    damping: jnp.ndarray

    def _kinematics(self, q, v, model):
        nj = len(self.body_a)
        ends = self.body_a + self.body_b
        p, vel, lever = float_points(model.body_position, q, v, ends, jnp.concatenate([self.point_a, self.point_b]))
        nb = q.shape[0]
        rot = _gather(rotation_matrix(q[:, 3:]).reshape(nb, 9), ends, nb).reshape(-1, 3, 3)
        omega = _gather(v[:, 3:], ends, nb)
        ra, rb = rot[:nj], rot[nj:]
        e = jnp.einsum("jik,jkl->jil", ra, self.axes)  # global joint axes (columns)
        d = p[nj:] - p[:nj]
        d_dot = vel[nj:] - vel[:nj]
        r_rel = jnp.einsum("jki,jkl,jml,jmn->jin", e, rb, ra, e)  # E^T R_b R_a^T E
        theta = _vee_skew(r_rel)
        w = jnp.einsum("jki,jk->ji", e, omega[nj:] - omega[:nj])
        return d, d_dot, theta, w, e, lever[:nj], lever[nj:]

    def joint_loads(self, q, v, model, kinematics=None):
        """(force (nj, 3), moment (nj, 3)) on float a in joint axes [N, N m]; float b carries their negatives."""
        d, d_dot, theta, w, e, _, _ = self._kinematics(q, v, model) if kinematics is None else kinematics
        dj = jnp.einsum("jki,jk->ji", e, d)
        dj_dot = jnp.einsum("jki,jk->ji", e, d_dot)
        f = self.stiffness[:, :3] * dj + self.damping[:, :3] * dj_dot
        m = self.stiffness[:, 3:] * theta + self.damping[:, 3:] * w
        return f, m, (d, e)

    def generalised_loads(self, q, v, model):
        """Loads (nb, 6) on the floats and the per-float-end loads (2 nj, 6) that sum to them."""
        kin = self._kinematics(q, v, model)
        f, m, (d, e) = self.joint_loads(q, v, model, kin)
        la, lb = kin[5], kin[6]
        fg, mg = jnp.einsum("jik,jk->ji", e, f), jnp.einsum("jik,jk->ji", e, m)
        arm_a, arm_b = la + 0.5 * d, lb - 0.5 * d  # lever arms of the common midpoint
        loads = jnp.concatenate([
            jnp.concatenate([fg, jnp.cross(arm_a, fg) + mg], axis=1),
            jnp.concatenate([-fg, jnp.cross(arm_b, -fg) - mg], axis=1),
        ])
        return scatter_loads(model.n_bodies, self.body_a + self.body_b, loads), loads

    def __call__(self, t, q, v, state, model):
        return self.generalised_loads(q, v, model)[0], None

    def outputs(self, t, q, v, state, model):
        f, m, _ = self.joint_loads(q, v, model)
        x = jnp.concatenate([f, m], axis=1)
        return {f"{n}_{c}": x[i, k] for i, n in enumerate(self.joint_names) for k, c in enumerate(COMPONENTS)}

    def potential_energy(self, q, model):
        """:math:`\\sum_j \\tfrac12 (E^T d)^T K_t (E^T d) + \\tfrac12 \\theta^T K_r \\theta` [J] (small-angle energy)."""
        d, _, theta, _, e, _, _ = self._kinematics(q, jnp.zeros_like(q), model)
        dj = jnp.einsum("jki,jk->ji", e, d)
        return 0.5 * jnp.sum(self.stiffness[:, :3] * dj**2) + 0.5 * jnp.sum(self.stiffness[:, 3:] * theta**2)

    def stiffness_matrix(self, model):
        """The (n, n) linear stiffness of the joints at rest (``-d loads / d q``) for modal checks."""
        n = model.n_bodies
        q0 = jnp.zeros((n, 6))

        def loads(qf):
            return self.generalised_loads(qf.reshape(n, 6), jnp.zeros((n, 6)), model)[0].reshape(-1)

        return -jax.jacfwd(loads)(q0.reshape(-1))


def orthonormal_axes(direction) -> np.ndarray:
    """(3, 3) columns: the unit ``direction``, the horizontal normal z x e1, and e1 x e2."""
    e1 = np.asarray(direction, dtype=float)
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross([0.0, 0.0, 1.0], e1)
    if np.linalg.norm(e2) < 1e-9:  # a vertical hinge line
        e2 = np.cross([0.0, 1.0, 0.0], e1)
    e2 = e2 / np.linalg.norm(e2)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=1)


def local_points(array, a: int, b: int, point) -> tuple[np.ndarray, np.ndarray]:
    """A global rest point [m] in the frames of floats a and b (origin at each waterplane centre)."""
    fa, fb = array.floats[a], array.floats[b]
    p = np.asarray(point, dtype=float)
    return p - np.array([fa.x, fa.y, 0.0]), p - np.array([fb.x, fb.y, 0.0])
