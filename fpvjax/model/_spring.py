"""A linear spring and dashpot on chosen DOFs of every float (stateless force element).

:math:`F = -K q - C \\dot q` per float and DOF.  Used as a weak horizontal spring that
holds the mean position of free floats in tests, or as a linearised mooring.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..array import DOF_NAMES
from ._forces import ForceElement, Param


class DofSpring(ForceElement):
    """Attributes: stiffness, damping: (nbody, 6) [N/m, N m/rad; N s/m, N m s/rad]."""

    stiffness: jnp.ndarray
    damping: jnp.ndarray

    def __call__(self, t, q, v, state, model):
        return -self.stiffness * q - self.damping * v, None

    def stiffness_matrix(self):
        """The (n, n) stiffness this element adds (for frequency-domain comparisons)."""
        return jnp.diag(self.stiffness.reshape(-1))

    def damping_matrix(self):
        return jnp.diag(self.damping.reshape(-1))

    def parameters(self):
        out = []
        for j, dof in enumerate(DOF_NAMES):
            out.append(Param(f"stiffness.{dof}", "N/m" if j < 3 else "N m/rad", f"spring in {dof}, every float",
                             lambda e: e.stiffness, (slice(None), j), positive=False))
        return out


def dof_spring(n_bodies: int, *, name: str = "spring", stiffness=None, damping=None) -> DofSpring:
    """A :class:`DofSpring` from per-DOF values (6,) or (nbody, 6)."""
    k = jnp.broadcast_to(jnp.asarray(0.0 if stiffness is None else stiffness, dtype=float), (n_bodies, 6))
    c = jnp.broadcast_to(jnp.asarray(0.0 if damping is None else damping, dtype=float), (n_bodies, 6))
    return DofSpring(name=name, stiffness=jnp.array(k), damping=jnp.array(c))
