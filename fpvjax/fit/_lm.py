r"""Levenberg-Marquardt with offset profiling, step extension and Broyden updates, on the host.

The problem interface (what calibration's :class:`~fpvjax.calibrate.CalibrationProblem` and
discovery's subset fits provide):

* ``forward(x) -> (r, predictions, ok)`` and ``jacobian(x) -> (r, J, predictions, ok)``;
* ``values(x) -> {name: value}`` (progress messages);
* with ``profile=True`` also ``n_runs`` (the trailing ``n_runs`` entries of ``x`` are time
  offsets) and ``profiled_forward(x) -> (x', r, predictions, ok)``,
  ``profiled_jacobian(x) -> (x', r, J, predictions, ok)``, where ``x'`` is ``x`` with each
  offset replaced by its best value for that simulation.

The method (Moré 1978): the step solves
:math:`(J^T J + \lambda\,\operatorname{diag} J^T J)\,\delta = -J^T r`; the damping follows
Nielsen's rule (:math:`\lambda \leftarrow \lambda \max(1/3, 1 - (2\rho - 1)^3)` on success,
:math:`\lambda \leftarrow \nu\lambda,\ \nu \leftarrow 2\nu` on failure, :math:`\rho` = actual /
predicted decrease).  The Jacobian is computed at each trial point together with the
residual, so an accepted step needs no second solve.  Every step is capped at ``max_step``
(default 1) in each unconstrained entry - a factor :math:`e` on a log-parameter, 10 ms on a
time offset - a trust region without which a start a few times off can jump into a far basin in one
step.

Three accelerations (each off unless asked for):

- ``profile`` (variable projection, Golub & Pereyra 1973): the time offsets enter only the
  interpolation of the simulated channels, so for every simulation the problem finds each
  run's best offset itself, and the optimiser steps in the physical parameters alone with
  the offset columns projected out of the Jacobian (Kaufman's approximation, :func:`projected`).
  Without it the offset walks in 10 ms trust-region steps while the stiffnesses change the
  response's phase, out and back over many iterations.
- ``extend``: after a step whose actual decrease exceeded 1.5x its prediction (the loss is
  nearly linear along it), forwards at 2x and 4x the next step (within the trust region) are
  tried first and the farthest that keeps improving is taken; one forward each.
- ``broyden``: after a step whose linear model was accurate (:math:`|\rho - 1| < 0.25`) the next
  trial is a forward only and the Jacobian follows by Broyden's rank-1 secant update
  (Broyden 1965; Madsen, Nielsen & Tingleff 2004, sec. 3.4); a rejected trial, or a linearised
  model that promises nothing more, on an updated Jacobian refreshes the exact one first, and
  the optimum always gets an exact Jacobian (for the standard errors).

``gauss_newton=True``: :math:`\lambda = 0` and step halving.

Stopping (scale-free, tied to the uncertainty; Bates & Watts 1981).  At the current point
with an exact Jacobian the Gauss-Newton step :math:`\delta = -J_p^+ r` is compared with the
white-noise standard errors :math:`\sigma_i = s \sqrt{(J_p^T J_p)^{-1}_{ii}}`,
:math:`s^2 = r^T r / (n - p)`: the fit has **converged** when
:math:`\max_i |\delta_i| / \sigma_i \le` ``step_tolerance`` (default 0.1: the optimum is known
to a tenth of a standard error) and the relative offset
:math:`\sqrt{\delta^T J_p^T J_p \delta / p} / s` - the projected gradient against the noise,
the loss decrease still on offer in noise variances per parameter - is below it too.
Time-correlated residuals make the honest standard errors larger than these (see
:func:`~._uncertainty.covariance`), so the rule is conservative.  A relative loss decrease
is no criterion: on a long record a step worth many standard errors lowers the loss by
less than 1e-6 relative.

Stall: when a damped step promises nothing measurable (predicted decrease below
:math:`10^{-3} s^2`) while the Gauss-Newton step is still above the tolerance, or when
``stall_steps`` accepted steps in a row each cover less than half the Gauss-Newton step
(creeping along a valley), the optimiser refreshes the exact Jacobian and searches along
the Gauss-Newton direction (steps 1, 2, 4, 8 x while they improve, else 1/2, 1/4, 1/8),
then lowers the damping a hundredfold.  If nothing lowers the loss along the exact
Gauss-Newton step at any of those lengths the loss is at its minimum to working precision:
the fit stops with criterion ``"precision"`` and says how many standard errors the remaining
step is (more than one: the simulation's numerical error, not the data's noise, limits the
fit - a noise-free record, or solver tolerances too loose for the record's length).
Other stops: ``max_iterations``; a loss below 1e-30 (an exact fit).  The outcome carries
the criterion, the final step in standard errors and the relative offset.

Stages: a fit that another continues on another residual (calibration's rounding stage)
passes ``exact=False``: its convergence is judged on the current Jacobian, exact or updated,
and it ends without refreshing it (``Outcome.approximate_jacobian``).  The continuing fit may
start from that one (``jacobian0``, with each row rescaled to its own residual by the caller):
its start is then a forward and its first trial a chord step, and it ends on its exact Jacobian.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ._outcome import Outcome, Progress, history_entry, start_failed

LOG = logging.getLogger("fpvjax.fit")


def projected(jac, p: int) -> np.ndarray:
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


def gauss_newton_report(jp, r):
    """(Gauss-Newton step, its largest entry in white-noise standard errors, relative offset, standard errors) (module doc)."""
    used = np.any(jp != 0.0, axis=1) | (r != 0.0)
    n, p = int(used.sum()), jp.shape[1]
    delta = np.linalg.lstsq(jp, -r, rcond=None)[0]
    h = jp.T @ jp
    s2 = float(r @ r) / max(n - p, 1)
    se = np.sqrt(np.maximum(np.diag(np.linalg.pinv(h, rcond=1e-14, hermitian=True)), 0.0) * s2)
    with np.errstate(divide="ignore", invalid="ignore"):
        step_se = float(np.max(np.where(se > 0, np.abs(delta) / se, np.where(delta == 0, 0.0, np.inf)))) if p else 0.0
        offset = math.sqrt(max(float(delta @ h @ delta), 0.0) / max(p, 1) / s2) if s2 > 0 else 0.0
    return delta, step_se, offset, se


class _Evaluations:
    """The problem's evaluations as the optimiser sees them: ``(x', r, J or None, predictions, ok)``, counted."""

    def __init__(self, problem, x, profile: bool):
        self.counts = {"forward": 0, "jacobian": 0, "gradient": 0}
        self.p = x.size - problem.n_runs if profile else x.size
        self.problem, self.profile = problem, profile

    def __call__(self, z, with_jacobian: bool):
        pb = self.problem
        if with_jacobian:
            self.counts["jacobian"] += 1
            return pb.profiled_jacobian(z) if self.profile else (z, *pb.jacobian(z))
        self.counts["forward"] += 1
        z, rz, pz, okz = pb.profiled_forward(z) if self.profile else (z, *pb.forward(z))
        return z, rz, None, pz, okz


@dataclass
class _State:
    """The current point: x, residuals, Jacobian (None after a Broyden step), its projected form and the damping."""

    x: np.ndarray
    r: np.ndarray
    jac: np.ndarray | None
    jp: np.ndarray
    pred: dict
    loss: float
    fresh: bool = True  # jp is the exact projected Jacobian at x (False: a Broyden update of an earlier one)
    lam: float = 1e-3
    nu: float = 2.0
    last_rho: float = 0.0

    def normal_equations(self):
        g, h = self.jp.T @ self.r, self.jp.T @ self.jp
        diag = np.maximum(np.diag(h), 1e-12 * max(np.max(np.diag(h)), 1e-300))
        return g, h, diag


class _Run:
    """One Levenberg-Marquardt run, in named stages (:meth:`iterate` is one iteration, :meth:`valley_search` the stall remedy)."""

    def __init__(self, evaluate, state, *, gauss_newton, max_step, max_rejections, extend, max_extend, broyden):
        self.evaluate, self.s = evaluate, state
        self.gauss_newton, self.max_step = gauss_newton, max_step
        self.max_rejections, self.extend, self.max_extend, self.broyden = max_rejections, extend, max_extend, broyden

    @property
    def p(self) -> int:
        return self.evaluate.p

    def noise(self) -> float:
        """The white-noise variance per residual row at the current point, :math:`s^2 = r^T r / (n - p)`."""
        s = self.s
        n = int(np.count_nonzero(np.any(s.jp != 0.0, axis=1) | (s.r != 0.0)))
        return s.loss / max(n - self.p, 1)

    def refresh(self):
        """The exact Jacobian at the current point (after Broyden updates)."""
        s = self.s
        s.x, s.r, s.jac, s.pred, _ = self.evaluate(s.x, True)
        s.jp, s.fresh = projected(s.jac, self.p), True
        s.loss = float(s.r @ s.r)

    def trial_step(self, g, h, diag, attempt: int):
        """The damped (or halved Gauss-Newton) step within the trust region, and its predicted decrease."""
        s = self.s
        if self.gauss_newton:
            step = np.linalg.lstsq(s.jp, -s.r, rcond=None)[0] * (0.5 ** attempt)
        else:
            step = np.linalg.solve(h + s.lam * np.diag(diag), -g)
        longest = np.max(np.abs(step))
        if longest > self.max_step:  # trust region: far from the optimum the linearisation overshoots
            step *= self.max_step / longest
        return step, -(2.0 * g @ step + step @ h @ step)

    def extended(self, step, predicted, it: int):
        """The step times 2, 4 ... while each longer one beats the last (after a step that gained over 1.5x its prediction)."""
        s = self.s
        factor, best = 1.0, s.loss - predicted
        while (self.extend and not self.gauss_newton and s.last_rho > 1.5 and factor < self.max_extend
               and np.max(np.abs(2.0 * factor * step)) <= self.max_step):
            xl = s.x.copy()
            xl[: self.p] += 2.0 * factor * step
            xl, rl, _, _, okl = self.evaluate(xl, False)
            ll = float(rl @ rl) if okl else math.inf
            LOG.debug("trial %d.x%g: loss %.8g (to beat: %.8g)", it, 2.0 * factor, ll, best)
            if not ll < best:
                break
            factor, best = 2.0 * factor, ll
        return factor * step

    def accept(self, step, rho, chord, xn, rn, jn, pn, okn):
        """Take the trial point: Broyden update or exact Jacobian, then Nielsen's damping update."""
        s = self.s
        if chord and rho > 0.5:  # Broyden (1965): the secant condition along the step
            s.jp = s.jp + np.outer(rn - s.r - s.jp @ step, step) / (step @ step)
            s.jac, s.fresh = None, False
        elif jn is None:
            xn, rn, jn, pn, okn = self.evaluate(xn, True)
        if jn is not None:
            s.jac, s.jp, s.fresh = jn, projected(jn, self.p), True
        if not self.gauss_newton:
            s.lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            s.nu = 2.0
        s.last_rho = rho
        s.x, s.r, s.pred = xn, rn, pn

    def reject(self):
        if not self.gauss_newton:
            self.s.lam *= self.s.nu
            self.s.nu *= 2.0

    def iterate(self, it: int):
        """One iteration: ('accepted', step, old loss) | ('exhausted' | 'no-decrease' | 'refreshed', None, None)."""
        s = self.s
        g, h, diag = s.normal_equations()
        floor = 1e-3 * self.noise()  # a decrease below a thousandth of a noise variance is not measurable
        # Chord trial (broyden): the last step's linear model was accurate, so this trial costs a
        # forward and the Jacobian follows by a rank-1 update; a poor or failed trial refreshes it.
        chord = self.broyden and not self.gauss_newton and abs(s.last_rho - 1.0) < 0.25
        with_jacobian = not chord
        exhausted = False
        for attempt in range(self.max_rejections):
            step, predicted = self.trial_step(g, h, diag, attempt)
            if predicted <= floor or np.max(np.abs(step)) <= 1e-12:
                exhausted = True  # the damped linear model promises nothing measurable
                break
            if attempt == 0:
                step = self.extended(step, predicted, it)
            xn = s.x.copy()
            xn[: self.p] += step
            # The first trial also returns the Jacobian (an accepted step needs no second solve), and so
            # does the retry after a refreshed Jacobian; chord trials and retries at larger damping are forward-only.
            xn, rn, jn, pn, okn = self.evaluate(xn, with_jacobian)
            ln = float(rn @ rn) if okn else math.inf
            rho = (s.loss - ln) / predicted
            LOG.debug("trial %d.%d%s: loss %.10g, rho %.3g, lambda %.3g, step %s", it, attempt, " (chord)" if chord else "",
                      ln, rho, s.lam, np.array2string(step, precision=3))
            if okn and ln < s.loss and (self.gauss_newton or rho > 0):
                old = s.loss
                self.accept(step, rho, chord, xn, rn, jn, pn, okn)
                s.loss = ln
                return "accepted", step, old
            chord, s.last_rho = False, 0.0
            if not s.fresh:  # an updated Jacobian misled: refresh it at x, retry with the same damping
                self.refresh()
                g, h, diag = s.normal_equations()
                with_jacobian = True
                continue
            with_jacobian = False
            self.reject()
        if not s.fresh:  # judged on an updated Jacobian: refresh and look again
            self.refresh()
            s.last_rho = 0.0
            return "refreshed", None, None
        return ("exhausted" if exhausted else "no-decrease"), None, None

    def valley_search(self, it: int) -> bool:
        """The stall remedy (module doc): along the exact Gauss-Newton step, the best of 1, 2, 4, 8 x (else 1/2 .. 1/8)."""
        s = self.s
        if not s.fresh:
            self.refresh()
        delta = np.linalg.lstsq(s.jp, -s.r, rcond=None)[0]
        longest = np.max(np.abs(delta))
        if longest > 4.0 * self.max_step:
            delta *= 4.0 * self.max_step / longest
        best, best_x = s.loss, None

        def trial(alpha):
            xt = s.x.copy()
            xt[: self.p] += alpha * delta
            xt, rt, _, _, okt = self.evaluate(xt, False)
            lt = float(rt @ rt) if okt else math.inf
            LOG.debug("valley search %d: x%g loss %.10g (to beat %.10g)", it, alpha, lt, best)
            return xt, lt

        for alphas in ((1.0, 2.0, 4.0, 8.0), (0.5, 0.25, 0.125)):
            for alpha in alphas:
                xt, lt = trial(alpha)
                if not lt < best:
                    break
                best, best_x = lt, xt
            if best_x is not None:
                break
        if best_x is None:
            return False
        s.x, s.r, s.jac, s.pred, _ = self.evaluate(best_x, True)
        s.jp, s.fresh, s.loss, s.last_rho = projected(s.jac, self.p), True, float(s.r @ s.r), 0.0
        s.lam = max(s.lam * 1e-2, 1e-12)
        return True


def levenberg_marquardt(problem, x0, *, max_iterations=30, step_tolerance=0.1, gauss_newton=False, progress=False,
                        max_rejections=8, max_step=1.0, profile=False, extend=False, max_extend=4.0, broyden=False,
                        stall_steps=3, exact=True, jacobian0=None) -> Outcome:
    """Levenberg-Marquardt (module doc) from ``x0``; ``profile``, ``extend`` and ``broyden`` switch on the accelerations.

    ``step_tolerance``: the convergence threshold on the Gauss-Newton step [standard errors];
    ``stall_steps``: accepted steps in a row each under half the Gauss-Newton step that count as a stall;
    ``exact``: judge convergence, and end, on the exact Jacobian (False: a stage another fit continues, module doc);
    ``jacobian0``: an approximation of the projected Jacobian at ``x0`` (the one a staged fit ended with, module doc;
    needs ``broyden``): the start then costs a forward, the first trial is a chord step, and the exact Jacobian
    follows where a chord trial fails and at the optimum, as after any Broyden update.
    """
    if not (isinstance(step_tolerance, (int, float)) and step_tolerance > 0):
        raise ValueError(f"step_tolerance must be a number of standard errors > 0, got {step_tolerance!r}. "
                         "Suggested solution: the default 0.1.")
    x = np.asarray(x0, dtype=float)
    evaluate = _Evaluations(problem, x, profile)
    warm = jacobian0 is not None and broyden and not gauss_newton
    x, r, jac, pred, ok = evaluate(x, not warm)
    loss = float(r @ r) if ok else math.nan
    if not (ok and math.isfinite(loss)):
        start_failed()
    if warm and np.shape(jacobian0) == (r.size, evaluate.p):
        state = _State(x, r, None, np.asarray(jacobian0, dtype=float), pred, loss, fresh=False, last_rho=1.0)
    else:
        if warm:  # an approximation of another shape: start on the exact Jacobian
            x, r, jac, pred, ok = evaluate(x, True)
            loss = float(r @ r)
        state = _State(x, r, jac, projected(jac, evaluate.p), pred, loss)
    run = _Run(evaluate, state, gauss_newton=gauss_newton, max_step=max_step, max_rejections=max_rejections,
               extend=extend, max_extend=max_extend, broyden=broyden)
    out = Outcome(x, loss, r, jac, pred, history=[history_entry(0, loss, x, evaluate.counts)], counts=evaluate.counts,
                  initial_predictions=pred)
    bar = Progress(problem, max_iterations, progress, "gauss-newton" if gauss_newton else "lm")
    fractions: list = []  # per accepted step: its length over the Gauss-Newton step's (Jp^T Jp metric)
    it = 0

    def converged_here() -> bool:
        nonlocal report
        report = gauss_newton_report(state.jp, state.r)
        if exact and report[1] <= step_tolerance and report[2] <= step_tolerance and not state.fresh:
            run.refresh()  # judge convergence on the exact Jacobian
            report = gauss_newton_report(state.jp, state.r)
        return (state.fresh or not exact) and report[1] <= step_tolerance and report[2] <= step_tolerance

    report = gauss_newton_report(state.jp, state.r)
    try:
        while True:
            if state.loss < 1e-30:
                out.converged, out.criterion, out.reason = True, "exact", "exact fit (loss below 1e-30)"
                break
            if converged_here():
                out.converged, out.criterion = True, "standard-errors"
                out.reason = (f"Gauss-Newton step below {step_tolerance:g} standard errors in every parameter (largest "
                              f"{report[1]:.3g}; relative offset {report[2]:.3g})")
                break
            if it >= max_iterations:
                out.criterion = "max-iterations"
                out.reason = (f"max_iterations ({max_iterations}) reached with the Gauss-Newton step still {report[1]:.3g} "
                              "standard errors. Suggested solution: raise max_iterations, or start nearer the optimum.")
                break
            it += 1
            h0 = state.jp.T @ state.jp
            delta_len = math.sqrt(max(float(report[0] @ h0 @ report[0]), 1e-300))
            status, step, _ = run.iterate(it)
            if status == "refreshed":
                it -= 1
                continue
            if status == "accepted":
                fractions.append(math.sqrt(max(float(step @ h0 @ step), 0.0)) / delta_len)
                stalled = len(fractions) >= stall_steps and max(fractions[-stall_steps:]) < 0.5
            else:
                stalled = True
            if stalled:
                out.stalls += 1
                LOG.info("iteration %d: stall (%s; Gauss-Newton step %.3g standard errors): valley search", it,
                         "no measurable decrease from the damped step" if status != "accepted" else
                         f"{stall_steps} steps each under half the Gauss-Newton step", report[1])
                fractions.clear()
                if not run.valley_search(it) and status != "accepted":
                    # Nothing lowers the loss along the exact Gauss-Newton step at any length: the minimum to working
                    # precision (a noise-free record, or numerical error of the simulation above the data's noise).
                    report = gauss_newton_report(state.jp, state.r)
                    out.converged, out.criterion = True, "precision"
                    out.reason = (f"no decrease along the exact Gauss-Newton step at any length: the loss is at its minimum "
                                  f"to working precision (the remaining step is {report[1]:.3g} standard errors)")
                    break
            out.iterations = it
            out.history.append(history_entry(it, state.loss, state.x, evaluate.counts))
            bar.update(it, state.loss, state.x)
    finally:
        bar.close()
    if state.jac is None and exact:  # the last steps were chord steps: the exact Jacobian for the uncertainty
        run.refresh()
        report = gauss_newton_report(state.jp, state.r)
    out.step_se, out.relative_offset = float(report[1]), float(report[2])
    out.x, out.loss, out.residuals, out.jacobian, out.predictions = state.x, state.loss, state.r, state.jac, state.pred
    out.approximate_jacobian = state.jp
    return out
