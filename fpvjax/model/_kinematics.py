r"""Rigid-body kinematics of the floats (pure JAX).

The generalised coordinates of float i are :math:`q_i = (x, y, z, \phi, \theta, \psi)`:
the displacement of its reference point (waterplane centre) from rest and its
roll, pitch and yaw.  The hydrodynamics use them linearly (small angles), but
points on a float (rope holes, fairleads) are placed with the full rotation
:math:`R = R_z(\psi) R_y(\theta) R_x(\phi)`, so connectors see the true geometry at
large yaw or pitch.  The angle rates are taken as the angular velocity (exact to
first order); a force :math:`F` at a point with lever arm :math:`r = R s` acts on
the float as :math:`(F, r \times F)`, which keeps the connector power
:math:`F\cdot\dot p` equal to the generalised power.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def rotation_matrix(angles):
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) for angles (..., 3) [rad] -> (..., 3, 3)."""
    phi, theta, psi = angles[..., 0], angles[..., 1], angles[..., 2]
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    row0 = jnp.stack([cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf], axis=-1)
    row1 = jnp.stack([sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf], axis=-1)
    row2 = jnp.stack([-st, ct * sf, ct * cf], axis=-1)
    return jnp.stack([row0, row1, row2], axis=-2)


def point_kinematics(rest_position, q, v, local):
    """Global position and velocity of a point fixed on a float.

    Args:
        rest_position: (3,) float reference point at rest (global) [m].
        q, v: (6,) coordinates and velocities of the float.
        local: (3,) the point in the float frame [m].
    Returns:
        (position (3,), velocity (3,), lever arm r = R local (3,)).
    """
    r = rotation_matrix(q[3:]) @ local
    pos = rest_position + q[:3] + r
    vel = v[:3] + jnp.cross(v[3:], r)
    return pos, vel, r


def point_load(force, lever):
    """Generalised force (6,) of a force (3,) [N] applied at lever arm r (3,) [m]."""
    return jnp.concatenate([force, jnp.cross(lever, force)])


def safe_norm(x, axis=-1):
    """Euclidean norm whose gradient is finite (zero) at x = 0 (double-where trick)."""
    sq = jnp.sum(x * x, axis=axis)
    nonzero = sq > 0.0
    return jnp.where(nonzero, jnp.sqrt(jnp.where(nonzero, sq, 1.0)), 0.0)


#: Up to this many floats, gathers and scatters of point quantities are one-hot matmuls (dense, fast on
#: CPU and under vmap); above it, indexed gathers and scatter-adds (cost linear in the number of points).
ONE_HOT_MAX_BODIES = 16


def _one_hot(body_index, n_bodies):
    return jnp.asarray(np.eye(n_bodies)[list(body_index)])


def _gather(x, body_index, n_bodies):
    """Rows ``x[body_index]`` of a per-float array (nb, ...) -> (np, ...)."""
    if n_bodies <= ONE_HOT_MAX_BODIES:
        s = _one_hot(body_index, n_bodies)
        return (s @ x.reshape(n_bodies, -1)).reshape((len(body_index),) + x.shape[1:])
    return x[jnp.asarray(body_index)]


def float_points(rest_positions, q, v, body_index, local):
    """Global positions, velocities and lever arms of points fixed on floats, for many points at once.

    The rotation matrix of each float is computed once (six trigonometric functions per float, not
    per point) and gathered to the points; the result equals :func:`point_kinematics` per point.

    Args:
        rest_positions: (nb, 3) float reference points at rest [m].
        q, v: (nb, 6) coordinates and velocities of all floats.
        body_index: static tuple of the float of each point (np,).
        local: (np, 3) the points in their float frames [m].
    Returns:
        (positions (np, 3), velocities (np, 3), lever arms (np, 3)).
    """
    nb = q.shape[0]
    # one gather of every per-float quantity at once (rotation, coordinates, velocities, rest position):
    # on these tiny arrays each separate gather is a separate kernel, and the kernels are the cost
    per_float = jnp.concatenate([rotation_matrix(q[:, 3:]).reshape(nb, 9), q, v, rest_positions], axis=1)
    g = _gather(per_float, body_index, nb)
    rot, qb, vb, rest = g[:, :9].reshape(-1, 3, 3), g[:, 9:15], g[:, 15:21], g[:, 21:24]
    lever = jnp.einsum("pij,pj->pi", rot, local)
    pos = rest + qb[:, :3] + lever
    return pos, vb[:, :3] + jnp.cross(vb[:, 3:], lever), lever


def float_loads(n_bodies: int, body_index, force, lever):
    """Generalised loads (nb, 6) of point forces (np, 3) [N] at lever arms (np, 3) [m] on floats ``body_index``
    (summed per float; :func:`point_load` per point)."""
    load = jax.vmap(point_load)(force, lever)
    if n_bodies <= ONE_HOT_MAX_BODIES:
        return _one_hot(body_index, n_bodies).T @ load
    return jnp.zeros((n_bodies, 6), dtype=load.dtype).at[jnp.asarray(body_index)].add(load)
