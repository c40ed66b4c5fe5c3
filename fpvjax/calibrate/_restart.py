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
make the answer better and never worse.

Scans.  A record can also have a basin that no smooth loss leads into.  On a steep regular wave whose ropes snatch,
the response is period-doubled and its snatch pattern depends on the rope stiffness so sharply that the time loss
has a well a few percent wide around the truth, with a rugged plateau outside it, in the time histories, in an
early window of the record and in the statistics alike.  When the fit is still above ``RESTART_RATIO`` times the
floor after the statistics restart, each fitted parameter of the first fit (the one from the user's start: the
statistics fit can be far off in what the statistics do not pin down) is scanned in turn at ``SCAN_FACTORS`` times
its value (the others at the best point so far, the run offsets profiled: one forward each), the best point
replaces the start when it lowers the loss, and the time fit runs again from there when the scanned start is below
the best fit so far.  Its cost is at most ``len(SCAN_FACTORS)``
forwards per fitted parameter and one more fit, paid only by fits that end far above the floor.

The result's ``restart`` entry gives the losses, the floor and the fit that was kept (and is empty when the floor
could not be estimated).  A fit that ends near the floor (the common case) costs nothing more.  A fit that ends
far above it whatever the restarts do carries a warning (:func:`far_above_the_floor`): its standard errors
describe a local minimum or a model that misses something in the records, not the noise.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from ._noise import noise_floor_loss

LOG = logging.getLogger("fpvjax.calibrate")

#: A final time loss above this multiple of the noise floor starts the statistics-first fit.
RESTART_RATIO = 2.0

#: Multiples of a parameter's value at which a scan evaluates the loss: 4 % steps from 0.70 to 1.38 (the narrowest
#: well measured, the straight ropes' on a snatching WR10 run, is about +-6 % wide at its rim).
SCAN_FACTORS = tuple(round(f, 2) for f in np.arange(0.70, 1.41, 0.04) if abs(f - 1.0) > 1e-9)


def restart_allowed(problem, method: str, *, built_here: bool) -> bool:
    """A least-squares fit on the time loss alone, whose problem ``calibrate`` built (so it can build the other)."""
    return built_here and method in ("lm", "gauss-newton") and tuple(k for k, _ in problem.losses) == ("time",)


def _rounding_state(problem):
    return list(problem.groups), list(problem.rounding)


def far_above_the_floor(restart: dict) -> str | None:
    """The warning for a fit whose final loss stays above ``RESTART_RATIO`` times the noise floor (None otherwise)."""
    floor, final = restart.get("noise_floor_loss", 0.0), restart.get("final_loss", math.nan)
    if not (floor > 0 and final > RESTART_RATIO * floor):
        return None
    tried = [k for k in ("statistics", "scans") if k in restart.get("tried", [])]
    return (f"the fit ends at a time loss of {final:.4g}, {final / floor:.1f} times the records' noise floor ({floor:.3g})"
            + (f" after the {' and '.join(tried)} restart{'s' if len(tried) > 1 else ''}" if tried else "")
            + ": the residual is not noise, so the values are those of a local minimum or of a model that misses "
            "something in these records, and the standard errors understate their error. Suggested solution: fit from "
            "other starts (initial={...}), fit fewer parameters, or look for missing physics (fpvjax discover).")


def statistics_restart(runs, fit, kwargs, problem, outcome, method, options, progress, refit):
    """(the outcome to keep, the ``restart`` record) for ``outcome``, the time fit of ``problem`` (module doc).

    ``refit(x0)`` runs the same time fit (with its rounding stage) from ``x0``.
    """
    from ._problem import CalibrationProblem
    from ._optimise import optimise

    floor = noise_floor_loss(problem)
    if not floor > 0:
        return outcome, {}
    record = {"noise_floor_loss": float(floor), "first_loss": float(outcome.loss), "ratio": RESTART_RATIO,
              "final_loss": float(outcome.loss), "kept": "first", "tried": []}
    if not (np.isfinite(outcome.loss) and outcome.loss > RESTART_RATIO * floor):
        return outcome, record
    LOG.info("the time fit stopped at %.4g, %.1f times the records' noise floor (%.3g): fitting the channels' means and "
             "standard deviations from the start, then the time histories from there", outcome.loss,
             outcome.loss / floor, floor)
    saved = _rounding_state(problem)  # none modelled yet: the restart comes before the rounding stage
    stats = CalibrationProblem(runs, fit, **{**kwargs, "loss": "statistics"})
    first_fit = optimise(stats, method, stats.x0, progress=progress, **options)
    n = len(problem.names)
    second = refit(np.concatenate([np.asarray(first_fit.x)[:n], np.asarray(problem.x0)[n:]]))
    first_again = problem.loss(outcome.x, count=False)  # the first fit's end on the second's residual (rounding)
    record.update(statistics_loss=float(first_fit.loss), statistics_iterations=int(first_fit.iterations),
                  restarted_loss=float(second.loss), first_loss_same_residual=float(first_again),
                  statistics_values=stats.values(first_fit.x), tried=["statistics"])
    fits = {"first": outcome, "statistics": first_fit, "restart": second}  # in the order they ran
    if second.loss < first_again:
        kept, kept_loss = "restart", float(second.loss)
    else:
        problem.groups[:], problem.rounding = saved
        kept, kept_loss = "first", float(first_again)
    forwards = 0
    if kept_loss > RESTART_RATIO * floor:
        kept, kept_loss, forwards = _scan_restart(problem, record, fits, kept, kept_loss, float(first_again), saved, refit)
    record.update(kept=kept, final_loss=kept_loss)
    LOG.info("restart: kept the %s fit, time loss %.6g (the first fit's %.6g)", kept, kept_loss, first_again)
    counts = {k: sum(f.counts[k] for f in fits.values()) for k in outcome.counts}
    counts["forward"] += forwards
    best = fits[kept]
    if best is outcome:
        return dataclasses.replace(outcome, counts=counts), record
    # the path: the first fit, then the kept one, its evaluations and iterations counted after all that ran before it
    order = list(fits)
    shift = sum(fits[k].iterations for k in order[: order.index(kept)])
    before = {k: counts[k] - best.counts[k] for k in counts}
    history = outcome.history + [{**h, "iteration": h["iteration"] + shift, **{k: h[k] + before[k] for k in before}}
                                 for h in best.history]
    return dataclasses.replace(best, counts=counts, history=history, iterations=shift + best.iterations,
                               initial_predictions=outcome.initial_predictions), record


def _scan_restart(problem, record, fits, kept, kept_loss, first_loss, saved, refit):
    """The scans of the module doc around the first fit (the fit from the user's start, at ``first_loss`` on the current
    residual; the statistics fit can be far off in what the statistics do not pin down): (the kept fit's name, its
    loss, the scans' forwards), the kept fit ``fits[kept]`` at ``kept_loss`` so far; a fit from the scanned start is
    added to ``fits`` as ``"scan"``."""
    n = len(problem.names)
    x = np.array(fits["first"].x, dtype=float)
    current, forwards, moved = first_loss, 0, []
    for k, par in enumerate(problem.parameters):
        value = problem.values(x)[par.name]
        trial = []
        for f in SCAN_FACTORS:
            v = value * f
            if (par.bounded and not par.lower < v < par.upper) or (par.transform == "log" and not v > 0):
                continue
            xi = x.copy()
            xi[k] = par.unconstrained(v)
            xo, r, _, ok = problem.profiled_forward(xi, count=False)
            forwards += 1
            trial.append((float(r @ r) if ok else math.inf, f, xo))
        loss, f, xo = min(trial, key=lambda e: e[0]) if trial else (math.inf, 1.0, x)
        if loss < current:
            x, current = np.array(xo, dtype=float), loss
            moved.append({"parameter": par.name, "factor": f, "loss": float(loss)})
    record["tried"] = record["tried"] + ["scans"]
    record["scans"] = {"forwards": forwards, "factors": list(SCAN_FACTORS), "moves": moved, "start_loss": float(current)}
    if not moved or current >= kept_loss:
        LOG.info("scans: no scanned value of any fitted parameter lowers the loss below the kept fit's (%d forwards)",
                 forwards)
        return kept, kept_loss, forwards
    LOG.info("scans: the loss falls to %.4g at %s; fitting from there", current,
             ", ".join(f"{m['factor']:g} x {m['parameter']}" for m in moved))
    here = _rounding_state(problem)
    problem.groups[:], problem.rounding = saved
    fits["scan"] = third = refit(np.concatenate([x[:n], np.asarray(problem.x0)[n:]]))
    kept_again = problem.loss(fits[kept].x, count=False)  # on the scanned fit's residual
    record["scans"]["fit_loss"] = float(third.loss)
    if third.loss < kept_again:
        return "scan", float(third.loss), forwards
    problem.groups[:], problem.rounding = here
    return kept, kept_loss, forwards
