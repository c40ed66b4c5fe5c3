"""How a force beyond linear hydrodynamics plugs into the model.

Every extra force - connecting ropes, mooring lines, mean wave drift, a current,
an effect found by the discrepancy workflow - is a :class:`ForceElement`: an
equinox module whose physical numbers are leaves (differentiable, ``vmap``-able)
and whose counts and topology are static fields.  The model sums the generalised
forces of its elements into the equation of motion of every float.

An element may carry its own state (the node positions and velocities of a
lumped-mass line, the extension of a mooring spring): it says so by returning a
pytree from :meth:`ForceElement.initial_state` and returns that state's time
derivative from :meth:`ForceElement.__call__`.  Stateless elements return ``None``.

An element names its tunable leaves with :meth:`ForceElement.parameters`; those
names, prefixed by the element's ``name``, join the one naming scheme that
``fpvjax params``, ``--param``, calibration, sweeps and discovery share
(:mod:`fpvjax.model._params`).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, Callable

import equinox as eqx
import jax
import jax.numpy as jnp


@dataclass(frozen=True)
class Param:
    """One named model leaf (or a group of entries of a leaf).

    Attributes:
        name: dotted name, e.g. ``damping.quadratic.surge``.
        unit: SI unit of the value.
        description: one line for ``fpvjax params``.
        where: model -> the array leaf that holds it (for ``eqx.tree_at``).
        index: which entries of that leaf the name sets (all to one value); None = the whole leaf.
        positive: the value must be > 0 (calibration then fits its logarithm).
    """

    name: str
    unit: str
    description: str
    where: Callable[[Any], Any]
    index: Any = None
    positive: bool = True

    def get(self, model):
        leaf = self.where(model)
        return jnp.mean(leaf if self.index is None else leaf[self.index])

    def set(self, model, value):
        def replace(leaf):
            value_ = jnp.asarray(value, dtype=leaf.dtype)
            if self.index is None:
                return jnp.broadcast_to(value_, leaf.shape)
            return leaf.at[self.index].set(value_)

        return eqx.tree_at(self.where, model, replace=replace(self.where(model)))


class ForceElement(eqx.Module):
    """Base class of every extra force on the floats.

    Subclasses set ``name`` (static) and implement :meth:`__call__`.
    """

    name: str = eqx.field(static=True)

    def initial_state(self, model, q=None) -> Any:
        """The element's own state at rest with the floats at coordinates ``q`` (nbody, 6)
        (None: at their rest positions); None when the element has no state.  A lumped-mass
        line returns its static shape for those fairlead positions."""
        return None

    def jacobian(self, t, q, v, state, model):
        """The derivatives of this element's generalised force with respect to the floats' coordinates and
        velocities at fixed element state: ``(dF/dq, dF/dv)``, each (nbody, 6, nbody, 6), or None.

        None (the default) makes :class:`fpvjax.sim.ModelLinearisation` take them by ``jax.jacfwd`` over all
        12 nbody coordinates and velocities.  An element that knows its coupling (a rope touches two floats, a
        mooring line one) returns them for the cost of a few tangents (:func:`self_coupled_jacobian`)."""
        return None

    @abc.abstractmethod
    def __call__(self, t, q, v, state, model):
        """Generalised force on every float and the element's state derivative.

        Args:
            t: time [s].
            q, v: (nbody, 6) coordinates and velocities of the floats.
            state: the element's own state (or None).
            model: the whole model (rest positions, environment).
        Returns:
            (force (nbody, 6) [N, N m], state derivative or None).
        """

    def outputs(self, t, q, v, state, model) -> dict:
        """Named output channels (e.g. ``rope3_tension`` [N]) at one instant."""
        return {}

    def parameters(self) -> list[Param]:
        """Tunable leaves, with ``where`` relative to this element."""
        return []

    def check_outputs(self, t, outputs: dict) -> str | None:
        """After a simulation: a message saying what went wrong (the simulation then fails with it), or None.

        ``t`` (nt,) [s] and ``outputs`` (name -> (nt,) NumPy arrays) are the element output channels
        (e.g. a fender whose edges went deeper than its stated penalty depth)."""
        return None



def self_coupled_jacobian(force, q, v, *, velocity: bool = True):
    """``(dF/dq, dF/dv)`` (nbody, 6, nbody, 6) of ``force(q, v) -> (nbody, 6)`` whose load on each float depends on
    that float's own coordinates and velocities only (a mooring line, a wind or current load per float).

    The Jacobian is then block diagonal, so one tangent per DOF seeded on every float at once gives all of it:
    6 tangents (12 with ``velocity``) instead of 12 nbody.  ``velocity=False``: the force does not depend on v
    (dF/dv is zero)."""
    nb = q.shape[0]
    eye = jnp.eye(6, dtype=q.dtype)
    seeds = jnp.broadcast_to(eye[:, None, :], (6, nb, 6))  # tangent k: DOF k of every float

    def along(dq, dv):
        return jax.jvp(force, (q, v), (dq, dv))[1]

    zero = jnp.zeros_like(seeds)
    blocks_q = jax.vmap(along)(seeds, zero)  # (6 k, nb, 6 i): dF_{b,i}/dq_{b,k}
    diag = jnp.eye(nb, dtype=q.dtype)[:, None, :, None]

    def dense(blocks):
        return diag * jnp.transpose(blocks, (1, 2, 0))[:, :, None, :]

    dq = dense(blocks_q)
    dv = dense(jax.vmap(along)(zero, seeds)) if velocity else jnp.zeros_like(dq)
    return dq, dv
