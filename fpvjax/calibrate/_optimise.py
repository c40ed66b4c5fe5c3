r"""Optimisers of a :class:`~._problem.CalibrationProblem`, run on the host around compiled evaluations.

* ``"lm"`` - Levenberg-Marquardt on the residual vector (Moré 1978): the step solves
  :math:`(J^T J + \lambda\,\operatorname{diag} J^T J)\,\delta = -J^T r`; the damping
  follows Nielsen's rule (:math:`\lambda \leftarrow \lambda \max(1/3, 1 - (2\rho - 1)^3)`
  on success, :math:`\lambda \leftarrow \nu\lambda,\ \nu \leftarrow 2\nu` on failure,
  :math:`\rho` = actual / predicted decrease).  The Jacobian comes from forward-mode
  differentiation of the simulation; it is computed at each trial point together with
  the residual, so an accepted step needs no second solve.
  Every step is capped at ``max_step`` (default 1) in each unconstrained entry - a
  factor :math:`e` on a log-parameter, 10 ms on a time offset - a trust region
  without which a start 3x off can jump into a far basin (seen: diagonal ropes from
  40 to 4800 N/m in one step).
  Three accelerations, on by default in :func:`~fpvjax.calibrate.calibrate` (each can be
  switched off by its option; ``levenberg_marquardt`` itself defaults to the plain method,
  which the discovery workflow uses).  On the benchmark's four-parameter WR3 problem
  (``benchmarks/calibration.py``) they cut the cost to reach the optimum from 100 to 48
  forward-equivalents:

  - ``profile_offsets`` (variable projection, Golub & Pereyra 1973): the runs' time offsets
    enter only the interpolation of the simulated channels, so for every simulation the
    problem finds each run's best offset itself (a 1 ms grid over +-``max_time_offset``,
    then Gauss-Newton on the interpolation; no extra solve), and the optimiser steps in the
    physical parameters alone with the offset columns projected out of the Jacobian
    (Kaufman's approximation).  Without it the offset walks in 10 ms trust-region steps
    while the stiffnesses change the response's phase (seen: out to 42 ms and back to the
    true 13 ms over 12 iterations).
  - ``extend``: after a step whose actual decrease exceeded 1.5x its prediction (the loss is
    nearly linear along it, a large-residual phase where Gauss-Newton steps are short),
    forwards at 2x and 4x the next step (within the trust region) are tried first and the
    farthest that keeps improving is taken; one forward each.
  - ``broyden``: after a step whose linear model was accurate (:math:`|\rho - 1| < 0.25`)
    the next trial is a forward only and the Jacobian follows by Broyden's rank-1 secant
    update (Broyden 1965; cf. Madsen, Nielsen & Tingleff 2004, sec. 3.4); a rejected trial, or
    a linearised model that promises nothing more, on an updated Jacobian refreshes the exact
    one first (the decrease and step-size stopping tests use actual losses and stand), and
    the optimum always gets an exact Jacobian (for the standard errors).
* ``"gauss-newton"`` - the same with :math:`\lambda = 0` and step halving (with ``profile_offsets``).
* ``"adam"``, ``"lbfgs"`` - optax's Adam, and optax's L-BFGS direction
  (``scale_by_lbfgs``) with a backtracking Armijo line search on the host, on
  reverse-mode gradients of the loss.

Stopping rules (whichever comes first): ``max_iterations``; an accepted step that
lowers the loss by less than ``ftol`` relative; a step with every entry below
``xtol`` (unconstrained units: relative for log-parameters, so the default 1e-4 is 0.01 %;
the adaptive solver's own error makes the loss wander at about that level); a gradient with every entry
below ``gtol``; a loss below 1e-30 (an exact fit); no decrease possible.  Progress
(iteration, loss, parameters) goes to a tqdm bar on stderr (``progress=True``) and to
the ``fpvjax.calibrate`` logger.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np

from ..sim import SimulationError
from ._data import LOG

METHODS = ("lm", "gauss-newton", "adam", "lbfgs")


@dataclass
class Outcome:
    """What an optimiser returns: the optimum, its residuals and Jacobian, the path and the counts."""

    x: np.ndarray
    loss: float
    residuals: np.ndarray | None
    jacobian: np.ndarray | None
    predictions: dict | None
    history: list = field(default_factory=list)
    iterations: int = 0
    counts: dict = field(default_factory=lambda: {"forward": 0, "jacobian": 0, "gradient": 0})
    converged: bool = False
    reason: str = ""
    initial_predictions: dict = field(default_factory=dict)


class _Progress:
    def __init__(self, problem, total: int, enabled: bool, method: str):
        from tqdm import tqdm

        self.problem = problem
        self.bar = tqdm(total=total, desc=f"calibrate ({method})", file=sys.stderr, disable=not enabled, leave=False)

    def update(self, it: int, loss: float, x) -> None:
        values = self.problem.values(x)
        text = ", ".join(f"{n.split('.')[-2] if n.count('.') > 1 else n}={v:.5g}" for n, v in values.items())
        self.bar.set_postfix_str(f"loss {loss:.6g} {text}", refresh=False)
        self.bar.update(1)
        LOG.info("iteration %d: loss %.8g; %s", it, loss, ", ".join(f"{n} = {v:.6g}" for n, v in values.items()))

    def close(self):
        self.bar.close()


def _entry(it, loss, x, counts):
    return {"iteration": it, "loss": float(loss), "x": np.asarray(x, dtype=float).copy(), **{k: int(v) for k, v in counts.items()}}


def _accepted(out, bar, it, loss, x, counts, decrease, small_step, ftol, xtol, exact=False) -> bool:
    """Record an accepted step and apply the shared stopping rules; True when the optimiser should stop."""
    out.iterations = it
    out.history.append(_entry(it, loss, x, counts))
    bar.update(it, loss, x)
    if exact:
        out.converged, out.reason = True, "exact fit (loss below 1e-30)"
    elif decrease < ftol:
        out.converged, out.reason = True, f"relative loss decrease below ftol ({ftol:g})"
    elif small_step:
        out.converged, out.reason = True, f"step below xtol ({xtol:g})"
    else:
        return False
    return True


def _start_failed():
    raise SimulationError("the simulation fails (or is not finite) at the start values. Suggested solution: start from "
                          "physical values (positive masses and stiffnesses), or loosen the solver tolerances.")


def levenberg_marquardt(problem, x0, *, max_iterations=30, ftol=1e-6, xtol=1e-4, gtol=1e-14, gauss_newton=False,
                        progress=False, max_rejections=8, max_step=1.0, profile=False, extend=False, max_extend=4.0,
                        broyden=False) -> Outcome:
    """Levenberg-Marquardt (module doc); ``profile``, ``extend`` and ``broyden`` are the accelerations of
    :func:`calibrate` (module doc), off here so that other callers (discovery) keep the plain method."""
    counts = {"forward": 0, "jacobian": 0, "gradient": 0}
    x = np.asarray(x0, dtype=float)
    if profile:  # variable projection: the trailing time offsets are the problem's own business
        p = x.size - problem.n_runs
        jacobian, forward = problem.profiled_jacobian, problem.profiled_forward
    else:
        p = x.size

        def jacobian(z):
            return (z, *problem.jacobian(z))

        def forward(z):
            return (z, *problem.forward(z))

    def evaluate(z, with_jacobian):
        if with_jacobian:
            counts["jacobian"] += 1
            return jacobian(z)
        counts["forward"] += 1
        z, rz, pz, okz = forward(z)
        return z, rz, None, pz, okz

    x, r, jac, pred, ok = evaluate(x, True)
    if not ok:
        _start_failed()
    loss = float(r @ r)
    jp = _projected(jac, p)
    out = Outcome(x, loss, r, jac, pred, history=[_entry(0, loss, x, counts)], counts=counts, initial_predictions=pred)
    bar = _Progress(problem, max_iterations, progress, "gauss-newton" if gauss_newton else "lm")
    lam, nu, last_rho = 1e-3, 2.0, 0.0
    fresh = True  # jp is the projected Jacobian at x (False: a Broyden update of an earlier one)
    it = 0
    try:
        while it < max_iterations:
            it += 1
            g = jp.T @ r
            h = jp.T @ jp
            if np.max(np.abs(g)) <= gtol:
                out.converged, out.reason = True, f"gradient below gtol ({gtol:g})"
                break
            diag = np.maximum(np.diag(h), 1e-12 * max(np.max(np.diag(h)), 1e-300))
            accepted, exhausted = False, False
            # Chord trial (broyden): the last step's linear model was accurate, so this trial costs a
            # forward and the Jacobian follows by a rank-1 update; a poor or failed trial refreshes it.
            chord = broyden and not gauss_newton and abs(last_rho - 1.0) < 0.25
            with_jacobian = not chord
            for attempt in range(max_rejections):
                if gauss_newton:
                    step = np.linalg.lstsq(jp, -r, rcond=None)[0] * (0.5 ** attempt)
                else:
                    step = np.linalg.solve(h + lam * np.diag(diag), -g)
                longest = np.max(np.abs(step))
                if longest > max_step:  # trust region: far from the optimum the linearisation overshoots
                    step *= max_step / longest
                predicted = -(2.0 * g @ step + step @ h @ step)
                if predicted <= ftol * loss or np.max(np.abs(step)) <= 1e-3 * xtol:
                    exhausted = True  # the linearised model promises nothing more
                    break
                factor, best = 1.0, loss - predicted
                while (attempt == 0 and extend and not gauss_newton and last_rho > 1.5 and factor < max_extend
                       and np.max(np.abs(2.0 * factor * step)) <= max_step):
                    # The last step gained well over its prediction (rho > 1.5: the loss is nearly linear
                    # along it): forwards at twice, four times ... the step, while each beats the last.
                    xl = x.copy()
                    xl[:p] += 2.0 * factor * step
                    xl, rl, _, _, okl = evaluate(xl, False)
                    ll = float(rl @ rl) if okl else math.inf
                    LOG.debug("trial %d.x%g: loss %.8g (to beat: %.8g)", it, 2.0 * factor, ll, best)
                    if not ll < best:
                        break
                    factor, best = 2.0 * factor, ll
                step = factor * step
                xn = x.copy()
                xn[:p] += step
                # The first trial also returns the Jacobian (an accepted step needs no second solve), and so
                # does the retry after a refreshed Jacobian; a chord trial and retries after a rejection
                # at larger damping are forward-only.
                xn, rn, jn, pn, okn = evaluate(xn, with_jacobian)
                ln = float(rn @ rn) if okn else math.inf
                rho = (loss - ln) / predicted
                LOG.debug("trial %d.%d%s: loss %.8g, rho %.3g, lambda %.3g, step %s", it, attempt, " (chord)" if chord else "",
                          ln, rho, lam, np.array2string(step, precision=3))
                if okn and ln < loss and (gauss_newton or rho > 0):
                    accepted = True
                    if chord and rho > 0.5:  # Broyden (1965): the secant condition along the step
                        jp = jp + np.outer(rn - r - jp @ step, step) / (step @ step)
                        jac, fresh = None, False
                    elif jn is None:
                        xn, rn, jn, pn, okn = evaluate(xn, True)
                    if jn is not None:
                        jac, jp, fresh = jn, _projected(jn, p), True
                    if not gauss_newton:
                        lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                        nu = 2.0
                    last_rho = rho
                    break
                chord, last_rho = False, 0.0
                if not fresh:  # an updated Jacobian misled: refresh it at x, retry with the same damping
                    x, r, jac, pred, _ = evaluate(x, True)
                    jp, fresh, with_jacobian = _projected(jac, p), True, True
                    g, h = jp.T @ r, jp.T @ jp
                    diag = np.maximum(np.diag(h), 1e-12 * max(np.max(np.diag(h)), 1e-300))
                    continue
                with_jacobian = False
                if not gauss_newton:
                    lam *= nu
                    nu *= 2.0
            if not accepted:
                if not fresh:  # judged on an updated Jacobian: refresh and look again
                    x, r, jac, pred, _ = evaluate(x, True)
                    jp, fresh, last_rho = _projected(jac, p), True, 0.0
                    it -= 1
                    continue
                out.converged = True
                out.reason = (f"the linearised model predicts a relative decrease below ftol ({ftol:g})" if exhausted else
                              "no decrease found along the step (the loss is at its minimum to working precision)")
                break
            decrease = (loss - ln) / max(loss, 1e-300)
            small_step = np.max(np.abs(step)) <= xtol
            x, r, pred, loss = xn, rn, pn, ln
            if _accepted(out, bar, it, loss, x, counts, decrease, small_step, ftol, xtol, exact=loss < 1e-30):
                break
        else:
            out.reason = f"max_iterations ({max_iterations}) reached"
    finally:
        bar.close()
    if jac is None:  # the last steps were chord steps: the exact Jacobian for the uncertainty
        x, r, jac, pred, _ = evaluate(x, True)
        loss = float(r @ r)
    out.x, out.loss, out.residuals, out.jacobian, out.predictions = x, loss, r, jac, pred
    return out


def _projected(jac, p: int) -> np.ndarray:
    r"""The Jacobian of the residuals with the entries from ``p`` on profiled out (Golub & Pereyra 1973).

    With those entries :math:`\tau` at their optimum for every :math:`u`, the reduced residual's
    Jacobian is :math:`(I - P) J_u`, :math:`P` the projector onto the columns :math:`J_\tau`
    (Kaufman's approximation, exact to first order).  ``p`` = all columns: ``jac`` unchanged.
    """
    if p >= jac.shape[1]:
        return jac
    ju, jt = jac[:, :p], jac[:, p:]
    coef = np.linalg.lstsq(jt, ju, rcond=None)[0]
    return ju - jt @ coef


def _finish_with_jacobian(problem, out: Outcome) -> Outcome:
    r, jac, pred, ok = problem.jacobian(out.x)
    out.counts["jacobian"] += 1
    out.residuals, out.jacobian, out.predictions = (r, jac, pred) if ok else (None, None, None)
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
    bar = _Progress(problem, max_iterations, progress, "adam")
    try:
        for it in range(max_iterations + 1):
            loss, g, ok = problem.value_and_gradient(x)
            counts["gradient"] += 1
            if not ok:
                if it == 0:
                    _start_failed()
                out.reason = "the simulation failed at a trial point; kept the best point"
                break
            out.history.append(_entry(it, loss, x, counts))
            if it:
                bar.update(it, loss, x)
                out.iterations = it
            if loss < best * (1.0 - ftol):
                best_x, best, stale = x, loss, 0
            else:
                stale += 1
            if np.max(np.abs(g)) <= gtol:
                out.converged, out.reason = True, f"gradient below gtol ({gtol:g})"
                break
            if stale >= patience:
                out.converged, out.reason = True, f"no relative decrease above ftol ({ftol:g}) in {patience} iterations"
                break
            if it == max_iterations:
                out.reason = f"max_iterations ({max_iterations}) reached"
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
        _start_failed()
    out = Outcome(x, loss, None, None, None, history=[_entry(0, loss, x, counts)], counts=counts)
    bar = _Progress(problem, max_iterations, progress, "lbfgs")
    try:
        for it in range(1, max_iterations + 1):
            if np.max(np.abs(g)) <= gtol:
                out.converged, out.reason = True, f"gradient below gtol ({gtol:g})"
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
                out.converged, out.reason = True, "line search found no decrease (the loss is at its minimum to working precision)"
                break
            xn = x + step * d
            ln, gn, okn = problem.value_and_gradient(xn)
            counts["gradient"] += 1
            if not okn:
                out.reason = "the simulation failed at a trial point; kept the best point"
                break
            decrease = (loss - ln) / max(loss, 1e-300)
            small = np.max(np.abs(step * d)) <= xtol
            x, loss, g = xn, ln, gn
            if _accepted(out, bar, it, loss, x, counts, decrease, small, ftol, xtol):
                break
        else:
            out.reason = f"max_iterations ({max_iterations}) reached"
    finally:
        bar.close()
    out.x, out.loss = x, loss
    return _finish_with_jacobian(problem, out)


def optimise(problem, method: str, x0, **options) -> Outcome:
    if method in ("lm", "gauss-newton"):
        profile = bool(options.pop("profile_offsets", True)) and getattr(problem, "can_profile", False)
        if method == "lm":
            options = {"extend": True, "broyden": True, **options}
        return levenberg_marquardt(problem, x0, gauss_newton=method == "gauss-newton", profile=profile, **options)
    if method == "adam":
        return adam(problem, x0, **options)
    if method == "lbfgs":
        return lbfgs(problem, x0, **options)
    from ._transforms import CalibrationError

    raise CalibrationError(f"unknown method {method!r}; use one of {METHODS}.")
