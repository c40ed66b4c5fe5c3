r"""Static equilibrium of the whole moored system.

Solves, for the float coordinates :math:`q` at rest (:math:`\dot q = 0`),

.. math:: -C q + \sum_e F_e(q, 0, s_e(q)) = 0,

with a Newton root find (optimistix), where :math:`s_e(q)` is the static state of an
element that has one (a lumped-mass line's static shape between its fairlead at
:math:`q` and its pulley: every node at rest with zero net force).  The solution is
differentiable with respect to every model leaf by the implicit function theorem
(optimistix's ``ImplicitAdjoint``), not by unrolling the iterations.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import optimistix as optx

from ..model._model import Model


def static_residual(q_flat, model: Model, elements=None):
    """Net static generalised force on the floats at coordinates q (flattened) [N, N m]."""
    q = q_flat.reshape(model.n_bodies, 6)
    if elements is None:
        elements = model.initial_state(q).elements
    f_elem, _ = model.element_forces(0.0, q, jnp.zeros_like(q), elements)
    return -model.hydrostatic_stiffness @ q_flat + f_elem.reshape(-1)


def _has_element_state(model: Model) -> bool:
    return any(s is not None for s in (model.initial_state().elements or ()))


@eqx.filter_jit
def static_state(model: Model, *, rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 100):
    """Pure Newton solve of the whole system: (q (nbody, 6), element states at rest, optimistix result).

    Elements with a state give their static state for given float coordinates (``initial_state(model, q)``:
    a lumped-mass line's static shape, itself a differentiable Newton solve), so the outer unknowns are the
    float coordinates only.
    """
    solver = optx.Newton(rtol=rtol, atol=atol)
    sol = optx.root_find(static_residual, solver, jnp.zeros(model.n_dofs), args=model, max_steps=max_steps, throw=False)
    q = sol.value.reshape(model.n_bodies, 6)
    return q, model.initial_state(q).elements, sol.result


def static_solve(model: Model, *, rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 100):
    """Pure (jit-, vmap- and grad-able) Newton solve: (coordinates (nbody, 6), optimistix result code)."""
    q, _, result = static_state(model, rtol=rtol, atol=atol, max_steps=max_steps)
    return q, result


def static_equilibrium(model: Model, *, rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 100,
                       with_elements: bool = False):
    """Coordinates (nbody, 6) of the static equilibrium (ropes, lines and hydrostatics balanced).

    ``with_elements``: return ``(q, element states)`` (e.g. the lines' static shapes).

    Raises:
        RuntimeError: when Newton does not converge (e.g. a free DOF with no restoring force).
    """
    q, elements, result = static_state(model, rtol=rtol, atol=atol, max_steps=max_steps)
    if result != optx.RESULTS.successful:
        raise RuntimeError(
            "the static equilibrium did not converge. Suggested solution: check that every float is held in "
            "surge, sway and yaw (mooring lines or springs) and that the ropes are not all slack."
        )
    return (q, elements) if with_elements else q
