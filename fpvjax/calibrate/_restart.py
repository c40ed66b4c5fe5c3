r"""A second start for a time-domain fit that stops far above the records' noise: from a fit of the channels'
means and standard deviations.

Why.  The time loss compares histories sample by sample, so it is a function of phase.  A stiffness or spring
rate that moves a float's natural frequency moves the phase of its response by an amount that grows with
time, and over a record of many periods the loss has more than one basin.  A Levenberg-Marquardt fit started
outside the true basin then converges, honestly by its own criteria, to values several standard errors wide
of the truth.  For example, on a 20 s irregular run the fit went from the model's defaults to a diagonal rope
stiffness of 200 N/m against a truth of 115 N/m, and its loss was 30 times the truth's.  The channels'
means and standard deviations (``loss="statistics"``) carry no phase.  They set the same stiffnesses through
the response levels, and their loss has one wide basin.  The same run fitted on them from the same start
lands near the truth in a few iterations, and the time fit from there converges.

When.  After the time fit, its loss is compared with the loss a perfect model would leave,
:func:`~._noise.noise_floor_loss`: each channel's noise from its third differences, an upper bound.  A final
loss above ``RESTART_RATIO`` times that floor is a local minimum or missing physics; only then the restart
runs (the floor overestimates channels with physical high-frequency content, a rope tension's ringing: on the
20 s irregular run about 6 times, so the ratio is kept low; a fit in the right basin ends below the floor):
the statistics fit from the first fit's start, then the time fit from its values (the run offsets start at 0
again).  The fit with the lower time loss, measured on the same residual, is kept, so the restart can
make the answer better and never worse.  The result's ``restart`` entry gives the losses, the floor and the
fit that was kept.  A fit that ends near the floor (the common case) costs nothing more.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from ._noise import noise_floor_loss

LOG = logging.getLogger("fpvjax.calibrate")

#: A final time loss above this multiple of the noise floor starts the statistics-first fit.
RESTART_RATIO = 2.0


def restart_allowed(problem, method: str, *, built_here: bool) -> bool:
    """A least-squares fit on the time loss alone, whose problem ``calibrate`` built (so it can build the other)."""
    return built_here and method in ("lm", "gauss-newton") and tuple(k for k, _ in problem.losses) == ("time",)


def _rounding_state(problem):
    return list(problem.groups), list(problem.rounding)


def statistics_restart(runs, fit, kwargs, problem, outcome, method, options, progress, refit):
    """(the outcome to keep, the ``restart`` record) for ``outcome``, the time fit of ``problem`` (module doc).

    ``refit(x0)`` runs the same time fit (with its rounding stage) from ``x0``.
    """
    from ._problem import CalibrationProblem
    from ._optimise import optimise

    floor = noise_floor_loss(problem)
    record = {"noise_floor_loss": float(floor), "first_loss": float(outcome.loss), "ratio": RESTART_RATIO}
    if not (np.isfinite(outcome.loss) and floor > 0 and outcome.loss > RESTART_RATIO * floor):
        return outcome, {}
    LOG.info("the time fit stopped at %.4g, %.1f times the records' noise floor (%.3g): fitting the channels' means and "
             "standard deviations from the start, then the time histories from there", outcome.loss,
             outcome.loss / floor, floor)
    stats = CalibrationProblem(runs, fit, **{**kwargs, "loss": "statistics"})
    first_fit = optimise(stats, method, stats.x0, progress=progress, **options)
    n = len(problem.names)
    x0 = np.concatenate([np.asarray(first_fit.x)[:n], np.asarray(problem.x0)[n:]])
    saved = _rounding_state(problem)  # none modelled yet: the restart comes before the rounding stage
    second = refit(x0)
    first_again = problem.loss(outcome.x, count=False)  # the first fit's end on the second's residual (rounding)
    record.update(statistics_loss=float(first_fit.loss), statistics_iterations=int(first_fit.iterations),
                  restarted_loss=float(second.loss), first_loss_same_residual=float(first_again),
                  statistics_values=stats.values(first_fit.x))
    before = {k: outcome.counts[k] + first_fit.counts[k] for k in outcome.counts}
    counts = {k: before[k] + second.counts[k] for k in outcome.counts}
    if second.loss < first_again:
        record["kept"] = "restart"
        LOG.info("restart kept: time loss %.6g (the first fit's %.6g)", second.loss, first_again)
        # the path: the first fit, then the restarted one (its evaluations counted after the statistics fit's)
        shift = outcome.iterations + first_fit.iterations
        history = outcome.history + [{**h, "iteration": h["iteration"] + shift, **{k: h[k] + before[k] for k in before}}
                                     for h in second.history]
        return dataclasses.replace(second, counts=counts, history=history, iterations=shift + second.iterations,
                                   initial_predictions=outcome.initial_predictions), record
    problem.groups[:], problem.rounding = saved
    record["kept"] = "first"
    LOG.info("restart discarded: time loss %.6g, not below the first fit's %.6g", second.loss, first_again)
    return dataclasses.replace(outcome, counts=counts), record
