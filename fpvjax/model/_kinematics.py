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

import jax.numpy as jnp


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
