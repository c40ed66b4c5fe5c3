r"""Static equilibrium of the whole moored system.

Solves :math:`F(q) = -C q + \sum_e F_e(q, \dot q = 0) = 0` for the float coordinates
with a Newton root find (optimistix).  The solution is differentiable with
respect to every model leaf by the implicit function theorem (optimistix's
``ImplicitAdjoint``), not by unrolling the iterations.
"""

from __future__ import annotations

import jax.numpy as jnp
import optimistix as optx

from ..model._model import Model


def static_residual(q_flat, model: Model):
    """Net static generalised force on the floats at coordinates q (flattened) [N, N m]."""
    nb = model.n_bodies
    q = q_flat.reshape(nb, 6)
    state = model.initial_state(q)
    f_elem, _ = model.element_forces(0.0, q, jnp.zeros_like(q), state.elements)
    return -model.hydrostatic_stiffness @ q_flat + f_elem.reshape(-1)


def static_solve(model: Model, *, rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 100):
    """Pure (jit-, vmap- and grad-able) Newton solve: (coordinates (nbody, 6), optimistix result code)."""
    solver = optx.Newton(rtol=rtol, atol=atol)
    sol = optx.root_find(static_residual, solver, jnp.zeros(model.n_dofs), args=model, max_steps=max_steps, throw=False)
    return sol.value.reshape(model.n_bodies, 6), sol.result


def static_equilibrium(model: Model, *, rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 100):
    """Coordinates (nbody, 6) of the static equilibrium (ropes, lines and hydrostatics balanced).

    Raises:
        RuntimeError: when Newton does not converge (e.g. a free DOF with no restoring force).
    """
    q, result = static_solve(model, rtol=rtol, atol=atol, max_steps=max_steps)
    if result != optx.RESULTS.successful:
        raise RuntimeError(
            "the static equilibrium did not converge. Suggested solution: check that every float is held in "
            "surge, sway and yaw (mooring lines or springs) and that the ropes are not all slack."
        )
    return q
