"""The final consistency recheck of the discrepancy workflow (:func:`fpvjax.discover.discover` runs it once the
forward selection of :mod:`._stages` ends): every effect whose consistency across training runs was deferred is
judged again with the complete model, kept (flagged, when it stands on the runs' spread) or withdrawn."""

from __future__ import annotations

from dataclasses import replace

from ..sim import SimulationError
from ._admissible import consistency, spread_verdict
from ._consensus import inverse_variance_mean, per_run_fits, per_run_values
from ._fit import bounded_fit, heldout
from ._stages import LOG, Score, State, Trial, fit_on_bounded, floor_of, refit_pinned, signature_of


def consensus_refit(problem, state: State, fits: dict, iterations: int, progress: bool = False) -> State | None:
    """The final model refitted on every training run from the inverse-variance mean of the per-run fits ``fits``
    ({run index: Fit}, :func:`~._stages.per_run_fits`) when a restart moved one of them to a lower loss: a run whose
    own fit had stopped in another basin has pulled the joint fit there too (the reference study's WR1 held the joint
    drag coefficient at 1.969 against 2.000 on the other runs).  Returns the new state when its training loss is
    lower than the current one's, else None."""
    if not any(f.restarted for f in fits.values()):
        return None
    model = [i for i in state.current.active if i < problem.n_params]
    x = state.current.x.copy()
    for i in model:
        pooled = inverse_variance_mean(fits.values(), problem.names[i])
        if pooled is not None:
            x[i] = problem.params[i].unconstrained(pooled[0])
    try:
        f = fit_on_bounded(problem, bounded_fit(problem, state.current.active, x, state.bounded, iterations, progress),
                           state.bounded, iterations, progress)
    except SimulationError:
        return None
    LOG.info("recheck: the final model refitted from the per-run consensus: training loss %.6g -> %.6g%s",
             state.current.loss, f.loss, "" if f.loss < state.current.loss else " (not lower; kept the current fit)")
    if f.loss >= state.current.loss:
        return None
    held = heldout(problem, f.x) if state.held is not None else None
    err = held.error if held is not None else f.error
    return State(f, held, err, signature_of(problem, f, held), floor_of(problem, f, held, state.floor), state.bounded)


def recheck(problem, state: State, steps: list, alpha: float, iterations: int, progress: bool = False,
            drops: list = ()):
    """After the forward selection: each effect added with its consistency deferred, or whose per-run fits needed a
    restart from the runs' consensus (:func:`~._consensus.consensus_restarts`), is fitted on each training run again
    with the final model, every other effect in it; when a run's fit moves to another basin, the final model is
    first refitted from the runs' consensus (:func:`consensus_refit`).  All of them are judged before any is
    withdrawn, so that withdrawing one never leaves its partner to be judged without it.  One whose per-run values
    still disagree is kept, flagged, when it stands on their spread (:func:`~._admissible.spread_verdict`: one sign
    on every run, significant with the Birge-scaled standard error); otherwise it is withdrawn: its parameters pinned
    at their neutral values, the fudge terms it replaced (``drops``) restored, the rest refitted.

    Returns (state, [(step, consistency), ...] withdrawn, {effect: Birge ratio} of those kept flagged)."""
    judged, flagged = [], {}
    for step in reversed(list(steps)):
        checks = step.checks.get(step.effect, {})
        if "consistency_deferred" not in checks and not checks.get("restarted"):
            continue
        extra = list(problem.candidate_index[step.effect])
        final = Trial(Score(step.effect, {}, 0.0, 0.0, 0.0), extra, state.current, state.held, state.err)
        fits = per_run_fits(problem, final, iterations)
        moved = consensus_refit(problem, state, fits, iterations, progress)
        if moved is not None:  # the joint fit had followed one run into its other basin: judge from the new one
            state = moved
            final = Trial(Score(step.effect, {}, 0.0, 0.0, 0.0), extra, state.current, state.held, state.err)
            fits = per_run_fits(problem, final, iterations)
        cons = consistency(per_run_values(problem, final, fits))
        checks["consistency_final"] = cons
        LOG.info("recheck: %s across training runs with the final model: chi2 %.3g on %d dof, p = %.2g; per run %s",
                 step.effect, cons["chi2"], cons["dof"], cons["p_value"], cons["per_run"])
        if cons["p_value"] >= alpha:
            continue
        spread = spread_verdict(cons)
        checks["consistency_spread"] = spread
        LOG.info("recheck: %s %s: %s", step.effect, "stands (flagged)" if spread["stands"] else "falls",
                 spread["reason"])
        if spread["stands"]:
            flagged[step.effect] = spread["birge"]
        else:
            judged.append((step, cons, extra))
    if not judged:
        return state, [], flagged
    pinned = {i: 0.0 for _, _, extra in judged for i in extra}  # every candidate parameter is neutral at 0
    gone = {step.effect for step, _, _ in judged}
    x, active = state.current.x.copy(), [j for j in state.current.active if j not in pinned]
    for d in drops:
        if d.dropped and d.after_effect in gone:  # the fudge term the withdrawn effect had replaced comes back
            i = problem.names.index(d.parameter)
            x[i] = problem.params[i].unconstrained(d.value_before)
            active.append(i)
            d.dropped = False
    bounded = [i for i in state.bounded if i not in pinned]
    f, held, err = refit_pinned(problem, replace(state.current, x=x, active=sorted(set(active))), pinned, bounded,
                                iterations, state.held is not None, progress)
    LOG.info("withdraw: %s (still inconsistent across training runs; held-out %.4g -> %.4g without)",
             ", ".join(sorted(gone)), state.err, err)
    state = State(f, held, err, signature_of(problem, f, held), floor_of(problem, f, held, state.floor), bounded)
    return state, [(step, cons) for step, cons, _ in judged], flagged
