r"""Optimisers of a :class:`~._problem.CalibrationProblem`, run on the host around compiled evaluations.

* ``"lm"`` - Levenberg-Marquardt (:func:`fpvjax.fit.levenberg_marquardt`) with its three
  accelerations on (offset profiling, step extension, Broyden updates; each can be switched
  off by its option).  On the benchmark's four-parameter WR3 problem
  (``benchmarks/calibration.py``) they cut the cost to reach the optimum from 100 to 48
  forward-equivalents.
* ``"gauss-newton"`` - the same with :math:`\lambda = 0` and step halving (with ``profile_offsets``).
* ``"adam"``, ``"lbfgs"`` - optax's Adam, and optax's L-BFGS direction
  (``scale_by_lbfgs``) with a backtracking Armijo line search on the host, on
  reverse-mode gradients of the loss.

Progress (iteration, loss, parameters) goes to a tqdm bar on stderr (``progress=True``) and to
the ``fpvjax.calibrate`` logger.
"""

from __future__ import annotations

import math

import numpy as np

from ..fit import CalibrationError, Outcome, Progress, gauss_newton_report, history_entry, levenberg_marquardt, start_failed

METHODS = ("lm", "gauss-newton", "adam", "lbfgs")


def _accepted(out, bar, it, loss, x, counts, decrease, small_step, ftol, xtol) -> bool:
    """Record an accepted step and apply the relative-decrease and step-size rules; True when the optimiser should stop."""
    out.iterations = it
    out.history.append(history_entry(it, loss, x, counts))
    bar.update(it, loss, x)
    if decrease < ftol:
        out.converged, out.criterion, out.reason = True, "relative-decrease", f"relative loss decrease below ftol ({ftol:g})"
    elif small_step:
        out.converged, out.criterion, out.reason = True, "step-size", f"step below xtol ({xtol:g})"
    else:
        return False
    return True


def _finish_with_jacobian(problem, out: Outcome) -> Outcome:
    """The exact Jacobian at the end, and the Gauss-Newton step there in standard errors (how far from the optimum)."""
    r, jac, pred, ok = problem.jacobian(out.x)
    out.counts["jacobian"] += 1
    out.residuals, out.jacobian, out.predictions = (r, jac, pred) if ok else (None, None, None)
    if ok:
        _, out.step_se, out.relative_offset, _ = gauss_newton_report(jac, r)
    return out


def adam(problem, x0, *, max_iterations=200, learning_rate=0.05, ftol=1e-9, gtol=1e-12, patience=10,
         progress=False) -> Outcome:
    import optax

    counts = {"forward": 0, "jacobian": 0, "gradient": 0}
    x = np.asarray(x0, dtype=float)
    opt = optax.adam(learning_rate)
    state = opt.init(x)
    best_x, best, stale = x, math.inf, 0
    out = Outcome(x, math.inf, None, None, None, counts=counts)
    bar = Progress(problem, max_iterations, progress, "adam")
    try:
        for it in range(max_iterations + 1):
            loss, g, ok = problem.value_and_gradient(x)
            counts["gradient"] += 1
            if not ok:
                if it == 0:
                    start_failed()
                out.criterion, out.reason = "simulation-failed", "the simulation failed at a trial point; kept the best point"
                break
            out.history.append(history_entry(it, loss, x, counts))
            if it:
                bar.update(it, loss, x)
                out.iterations = it
            if loss < best * (1.0 - ftol):
                best_x, best, stale = x, loss, 0
            else:
                stale += 1
            if np.max(np.abs(g)) <= gtol:
                out.converged, out.criterion, out.reason = True, "gradient", f"gradient below gtol ({gtol:g})"
                break
            if stale >= patience:
                out.converged, out.criterion, out.reason = True, "relative-decrease", f"no relative decrease above ftol ({ftol:g}) in {patience} iterations"
                break
            if it == max_iterations:
                out.criterion, out.reason = "max-iterations", f"max_iterations ({max_iterations}) reached"
                break
            updates, state = opt.update(g, state, x)
            x = np.asarray(optax.apply_updates(x, updates))
    finally:
        bar.close()
    out.x, out.loss = best_x, best
    return _finish_with_jacobian(problem, out)


def lbfgs(problem, x0, *, max_iterations=100, memory=10, ftol=1e-9, xtol=1e-4, gtol=1e-12, progress=False,
          max_backtracks=20) -> Outcome:
    import jax.numpy as jnp
    import optax

    counts = {"forward": 0, "jacobian": 0, "gradient": 0}
    x = np.asarray(x0, dtype=float)
    direction = optax.scale_by_lbfgs(memory_size=memory)
    state = direction.init(jnp.asarray(x))
    loss, g, ok = problem.value_and_gradient(x)
    counts["gradient"] += 1
    if not ok:
        start_failed()
    out = Outcome(x, loss, None, None, None, history=[history_entry(0, loss, x, counts)], counts=counts)
    bar = Progress(problem, max_iterations, progress, "lbfgs")
    try:
        for it in range(1, max_iterations + 1):
            if np.max(np.abs(g)) <= gtol:
                out.converged, out.criterion, out.reason = True, "gradient", f"gradient below gtol ({gtol:g})"
                break
            d, state = direction.update(jnp.asarray(g), state, jnp.asarray(x))
            d = -np.asarray(d)
            if g @ d >= 0:
                d = -g
            step = min(1.0, 1.0 / max(np.max(np.abs(d)), 1e-300))  # at most a factor e per log-parameter per trial
            for _ in range(max_backtracks):
                ln = problem.loss(x + step * d)
                counts["forward"] += 1
                if ln <= loss + 1e-4 * step * (g @ d):
                    break
                step *= 0.5
            else:
                out.converged, out.criterion, out.reason = True, "no-decrease", "line search found no decrease (the loss is at its minimum to working precision)"
                break
            xn = x + step * d
            ln, gn, okn = problem.value_and_gradient(xn)
            counts["gradient"] += 1
            if not okn:
                out.criterion, out.reason = "simulation-failed", "the simulation failed at a trial point; kept the best point"
                break
            decrease = (loss - ln) / max(loss, 1e-300)
            small = np.max(np.abs(step * d)) <= xtol
            x, loss, g = xn, ln, gn
            if _accepted(out, bar, it, loss, x, counts, decrease, small, ftol, xtol):
                break
        else:
            out.criterion, out.reason = "max-iterations", f"max_iterations ({max_iterations}) reached"
    finally:
        bar.close()
    out.x, out.loss = x, loss
    return _finish_with_jacobian(problem, out)


def optimise(problem, method: str, x0, **options) -> Outcome:
    if method in ("lm", "gauss-newton"):
        profile = bool(options.pop("profile_offsets", True)) and getattr(problem, "can_profile", False)
        if method == "lm":
            options = {"extend": True, "broyden": True, **options}
            if options["extend"] or options["broyden"]:  # their trials are forwards: compiled beside the first Jacobian
                problem.compile_forward_in_background(x0)
        return levenberg_marquardt(problem, x0, gauss_newton=method == "gauss-newton", profile=profile, **options)
    if method == "adam":
        return adam(problem, x0, **options)
    if method == "lbfgs":
        return lbfgs(problem, x0, **options)
    raise CalibrationError(f"unknown method {method!r}; use one of {METHODS}.")
