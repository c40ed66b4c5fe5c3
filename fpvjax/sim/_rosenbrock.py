r"""A linearly implicit (Rosenbrock-W) diffrax solver for the stiff connectors and lines.

Why this method.  The moored array's stiff modes are undamped oscillations (the ropes'
float-yaw modes near 377 rad/s, the lumped-mass lines' axial modes near 8000 rad/s) that
carry almost no energy at wave frequencies.  Any explicit Runge-Kutta method is held by
their stability limit; a fully implicit method (diffrax's Kvaerno5) iterates Newton on the
dense Jacobian of the whole state.  A Rosenbrock-W method replaces the Newton iteration by
one linear solve per stage with the matrix :math:`W = I - h\gamma J` (one factorisation per
step, no iteration, so nothing can fail to converge), and stays of full order for *any*
approximation :math:`J` of the Jacobian (Steihaug & Wolfbrandt 1979; Hairer & Wanner,
*Solving ODEs II*, IV.7): the structured linearisation of
:mod:`fpvjax.sim._linearise` may leave parts out (the wave load's time dependence, unknown
element states) without losing accuracy, only stability for the parts left out.

The scheme is ROS34PW2 (Rang & Angermann 2005, BIT 45: 761-787): 4 stages, order 3 as a
W-method, an embedded order-2 solution for the error estimate, L-stable and stiffly
accurate, so an undamped stiff mode is damped by :math:`|R(h\lambda)| \to 0` rather than
resolved (the stiff modes carry no energy here; the wave-frequency motion is resolved by
the error control).  In the transformed variables :math:`u_i = \sum_j \gamma_{ij} k_j`
(Hairer & Wanner IV.7, eq. 7.3') each stage is

.. math::
    (I - h\gamma J)\,u_i = h\gamma\Bigl[f\bigl(t_0 + \alpha_i h,\ y_0 + \textstyle\sum_{j<i} a_{ij} u_j\bigr)
    + \textstyle\sum_{j<i} \tfrac{c_{ij}}{h} u_j\Bigr], \qquad y_1 = y_0 + \textstyle\sum_i m_i u_i,

with :math:`a = \alpha\Gamma^{-1}`, :math:`c = \gamma^{-1}I - \Gamma^{-1}`, :math:`m = b\,\Gamma^{-1}`.
Dense output: the cubic Hermite polynomial of :math:`y_0, y_1, f(y_0), f(y_1)`; :math:`f(y_1)` is the
next step's first stage (first same as last), so a step costs 4 evaluations, one
linearisation and one factorisation.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def _ros34pw2_original():
    """ROS34PW2's coefficients as published (alpha, Gamma lower triangular with gamma on the diagonal, b, b_hat)."""
    gamma = 4.3586652150845900e-01
    big_gamma = np.diag([gamma] * 4)
    big_gamma[1, 0] = -8.7173304301691801e-01
    big_gamma[2, 0], big_gamma[2, 1] = -9.0338057013044082e-01, 5.4180672388095326e-02
    big_gamma[3, :3] = 2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01
    alpha = np.zeros((4, 4))
    alpha[1, 0] = 8.7173304301691801e-01
    alpha[2, 0], alpha[2, 1] = 8.4457060015369423e-01, -1.1299064236484185e-01
    alpha[3, 2] = 1.0
    b = np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, 4.3586652150845900e-01])
    b_hat = np.array([3.7810903145819369e-01, -9.6042292212423178e-02, 5.0e-01, 2.1793326075422950e-01])
    return alpha, big_gamma, b, b_hat


def _transformed(alpha, big_gamma, b, b_hat):
    """The tableau in the transformed form (a, c, m, m_hat, stage times, gamma)."""
    inv = np.linalg.inv(big_gamma)
    gamma = big_gamma[0, 0]
    return alpha @ inv, np.eye(4) / gamma - inv, b @ inv, b_hat @ inv, alpha.sum(axis=1), gamma


ORIGINAL = _ros34pw2_original()
TABLEAU = _transformed(*ORIGINAL)


def stability_function(z, embedded: bool = False):
    r"""ROS34PW2's stability function :math:`R(z) = 1 + z\,b^T (I - z(lpha + \Gamma))^{-1}\mathbf 1`
    (Hairer & Wanner IV.7, eq. 7.13; :math:`z = h\lambda` for :math:`y' = \lambda y` with the exact
    Jacobian): the factor by which one step multiplies a mode.  ``embedded``: the same for the
    embedded solution (:math:`\hat b`)."""
    alpha, big_gamma, b, b_hat = ORIGINAL
    weights = b_hat if embedded else b
    z = np.asarray(z, dtype=complex)
    flat = z.reshape(-1)
    one = np.ones(4)
    out = np.array([1.0 + zi * weights @ np.linalg.solve(np.eye(4) - zi * (alpha + big_gamma), one) for zi in flat])
    return out.reshape(z.shape)


class AbstractLinearisation(eqx.Module):
    """How the solver builds and solves :math:`(I - g J)\\,u = r` for an approximation :math:`J` of the Jacobian.

    ``linearise`` runs at the start of a step (every step, or every ``jacobian_every`` steps: its result,
    a pytree of arrays, is kept in the solver state); ``factor`` once per step (it depends on
    :math:`g = h\\gamma`); ``solve`` once per stage.  The state is a flat vector; ``args`` are the solve's.
    """

    @abc.abstractmethod
    def linearise(self, fun, t, y, args):
        """The Jacobian data at (t, y); ``fun(y)`` is the vector field at time t."""

    @abc.abstractmethod
    def factor(self, jac, g, args):
        """The factorised iteration matrix I - g J."""

    @abc.abstractmethod
    def solve(self, factored, r, args):
        """u with (I - g J) u = r."""

    def is_finite(self, factored):
        """False when the iteration matrix (or its factors) hold NaN or inf: the linear solve failed."""
        leaves = [x for x in jax.tree_util.tree_leaves(factored) if jnp.issubdtype(jnp.asarray(x).dtype, jnp.inexact)]
        return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves])) if leaves else jnp.asarray(True)


class DenseLinearisation(AbstractLinearisation):
    """The exact Jacobian by ``jax.jacfwd`` and an LU factorisation of the whole state: for small systems and
    as the reference the structured linearisation is tested against (cost O(n^3) per step)."""

    def linearise(self, fun, t, y, args):
        return jax.jacfwd(fun)(y)

    def factor(self, jac, g, args):
        return jax.scipy.linalg.lu_factor(jnp.eye(jac.shape[0], dtype=jac.dtype) - g * jac)

    def solve(self, factored, r, args):
        return jax.scipy.linalg.lu_solve(factored, r)


class RosenbrockW(diffrax.AbstractAdaptiveSolver):
    """ROS34PW2 Rosenbrock-W method as a diffrax solver (``diffeqsolve``, adaptive step control, adjoints, ``vmap``).

    Attributes:
        linearisation: an :class:`AbstractLinearisation` (default: dense ``jacfwd`` + LU, for small systems;
            :class:`fpvjax.sim.ModelLinearisation` for fpvjax models, which uses the array's structure).

    The state ``y0`` must be a flat vector (``fpvjax.sim.solve`` ravels its state).  A linear solve that fails
    (non-finite iteration matrix) ends the solve with ``diffrax.RESULTS.singular``, reported by
    ``simulate`` as a :class:`~fpvjax.sim.SimulationError` with the time and what to change.
    """

    linearisation: AbstractLinearisation = DenseLinearisation()
    jacobian_every: int = eqx.field(static=True, default=1)

    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar = diffrax.ThirdOrderHermitePolynomialInterpolation

    def order(self, terms):
        return 3

    def error_order(self, terms):
        # y1 - y_hat is the local error of the embedded order-2 solution: O(h^3)
        return 3

    def init(self, terms, t0, t1, y0, args):
        if self.jacobian_every == 1:
            # nothing to keep: a Jacobian in the solver state would be copied into every checkpoint
            return terms.vf(t0, y0, args), None, jnp.asarray(0, dtype=jnp.int32)
        # the first step linearises (age 0); zeros of the right structure keep the graph small
        shape = jax.eval_shape(lambda: self.linearisation.linearise(lambda y: terms.vf(t0, y, args), t0, y0, args))
        jac = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shape)
        return terms.vf(t0, y0, args), jac, jnp.asarray(0, dtype=jnp.int32)

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        a, c, m, m_hat, alpha, gamma = TABLEAU
        f0, jac, age = solver_state
        f0 = jax.lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: f0)
        h = t1 - t0
        g = gamma * h
        if self.jacobian_every == 1:
            jac = self.linearisation.linearise(lambda y: terms.vf(t0, y, args), t0, y0, args)
        else:
            # W-method: any J keeps the order; a J from a few steps back saves the linearisation
            jac = jax.lax.cond(age % self.jacobian_every == 0,
                               lambda: self.linearisation.linearise(lambda y: terms.vf(t0, y, args), t0, y0, args),
                               lambda: jac)
        factored = self.linearisation.factor(jac, g, args)
        u0 = self.linearisation.solve(factored, g * f0, args)
        stages = jnp.zeros((4,) + y0.shape, y0.dtype).at[0].set(u0)

        def stage(i, stages):
            # stages 2-4 in one loop body: the vector field and the structured solve are compiled once, not thrice
            yi = y0 + jnp.tensordot(jnp.asarray(a)[i], stages, axes=1)
            fi = terms.vf(t0 + jnp.asarray(alpha)[i] * h, yi, args)
            rhs = fi + jnp.tensordot(jnp.asarray(c)[i], stages, axes=1) / h
            return stages.at[i].set(self.linearisation.solve(factored, g * rhs, args))

        stages = jax.lax.fori_loop(1, 4, stage, stages)
        y1 = y0 + jnp.tensordot(jnp.asarray(m), stages, axes=1)
        y_hat = y0 + jnp.tensordot(jnp.asarray(m_hat), stages, axes=1)
        f1 = terms.vf(t1, y1, args)
        dense = {"y0": y0, "y1": y1, "k0": h * f0, "k1": h * f1}
        ok = self.linearisation.is_finite(factored)
        result = diffrax.RESULTS.where(ok, diffrax.RESULTS.successful, diffrax.RESULTS.singular)
        return y1, y1 - y_hat, dense, (f1, None if self.jacobian_every == 1 else jac, age + 1), result
