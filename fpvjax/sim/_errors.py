"""Simulation failures: :class:`SimulationError` and the messages that say why a solve failed, where, and what
to change (diffrax's own result code kept, the time of the first non-finite state, the fastest-changing output)."""

from __future__ import annotations

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from ..model._model import Model, State


class SimulationError(RuntimeError):
    """A solve that failed (step-size collapse, too many steps, NaN), with advice."""


#: What ``_explain`` suggests for a stiff model: only options that run at a usable speed (``benchmarks/mooring_line.py``:
#: Bosh3 on a constant step just inside its stability bound is the fastest measured for lumped-mass lines).
STIFF_ADVICE = ("quasi-static lines (--mooring quasi-static), or for lumped-mass lines solver='bosh3' with a constant "
                "step of 1.5 / omega_max (omega_max ~ 8000 rad/s at the reference EA: step=1.9e-4)")


#: diffrax's failure codes by name (its enumeration does not list its items).
RESULT_NAMES = ("max_steps_reached", "dt_min_reached", "singular", "breakdown", "nonlinear_divergence",
                "nonlinear_max_steps_reached", "max_steps_rejected", "internal_error", "event_occurred")


def _result_name(result) -> str:
    """The diffrax result's name and message, e.g. ``singular (...)``."""
    for name in RESULT_NAMES:
        item = getattr(diffrax.RESULTS, name, None)
        if item is not None and bool(result == item):
            return f"{name}: {diffrax.RESULTS[item]}" if diffrax.RESULTS[item] else name
    return str(result)


def _explain(result, settings, max_steps: int, where: str = "") -> str:
    """Why the solve failed (``settings``: the :class:`~fpvjax.sim.SolverSettings` of the solve) and what to change.  ``where``: e.g. ``" near t = 3.1 s (rope3_tension ...)"``."""
    name = settings.solver_name
    if result == diffrax.RESULTS.max_steps_reached:
        alternative = STIFF_ADVICE
        return (f"the solver ({name}) reached max_steps = {max_steps} before the end{where}. Suggested solution: raise "
                f"max_steps (--max-steps on the command line), loosen rtol/atol (now {settings.rtol:g}/{settings.atol:g}), "
                f"or use {alternative} if the model is stiff (stiff ropes or lumped-mass lines).")
    if result == diffrax.RESULTS.singular:
        return (f"the solve failed with diffrax's code {_result_name(result)}{where}: the implicit stage's linear system "
                "(I - h gamma J) is singular or non-finite. Suggested solution: check for unphysical parameters "
                "(negative mass, stiffness or damping, zero line length) or use an explicit solver (solver='tsit5').")
    if result == diffrax.RESULTS.dt_min_reached:
        return (f"the step size collapsed ({_result_name(result)}){where}. Suggested solution: check for unphysical "
                f"parameters (negative mass, stiffness or damping), soften very stiff elements, or use {STIFF_ADVICE}.")
    return (f"the solve failed with diffrax's code {_result_name(result)}{where}. Suggested solution: check the "
            "parameters and loosen the tolerances.")


def _first_bad_time(times, arrays):
    """The first of ``times`` at which any of ``arrays`` (nt, ...) is non-finite, or None."""
    bad = np.zeros(len(times), bool)
    for a in arrays:
        a = np.asarray(a)
        if a.size:
            bad |= ~np.isfinite(a.reshape(len(times), -1)).all(axis=1)
    return float(times[int(np.argmax(bad))]) if bad.any() else None


def _failure_site(model: Model, t_tension, tension: State) -> str:
    """Where a failed or non-finite solve went wrong: the time of the first non-finite saved state and the
    output channel that changed fastest just before it (the element that most likely set the step)."""
    leaves = [tension.q, tension.v] + jax.tree_util.tree_leaves(tension.elements)
    t_bad = _first_bad_time(t_tension, leaves)
    if t_bad is None:
        return ""
    i = int(np.searchsorted(t_tension, t_bad))
    text = f" near t = {t_bad:.4g} s"
    if i >= 2 and model.forces:
        jumps = {}
        for k, e in enumerate(model.forces):
            def at(t, y, e=e, k=k):
                return e.outputs(t, y.q, y.v, None if y.elements is None else y.elements[k], model)

            pick = jax.tree_util.tree_map(lambda x: x[i - 2:i], tension)
            for name, val in jax.vmap(at)(jnp.asarray(t_tension[i - 2:i]), pick).items():
                val = np.asarray(val)
                if np.all(np.isfinite(val)):
                    jumps[(e.name, name)] = abs(float(val[1] - val[0]))
        if jumps:
            element, channel = max(jumps, key=jumps.get)
            text += f" (the fastest-changing output just before: {channel} of element {element!r})"
    return text
