"""Per-run fits for the consistency check of the discrepancy workflow, with restarts from the runs' consensus.

A physical effect has one value for every run, so :func:`~._stages.check_trial` and the final
:func:`~._recheck.recheck` refit the model on each training run alone and compare the values
(:func:`~._admissible.consistency`).  A run's own fit can stop in a local minimum, which would read as an
inconsistency; :func:`consensus_restarts` refits such a run from the other runs' mean first.
"""

from __future__ import annotations

import math

import numpy as np

from ..sim import SimulationError
from ._fit import LOG, bounded_fit


#: A run's fitted model parameter this many combined standard errors from the inverse-variance mean of the other
#: runs' is refitted from that mean (:func:`consensus_restarts`).
RESTART_Z = 3.0


def inverse_variance_mean(fits, name: str):
    """(inverse-variance mean, its variance) of parameter ``name`` over the fits ``fits`` that have a finite value
    and a positive, finite standard error for it; None when none has."""
    pairs = [(f.values[name], f.std_errors.get(name, math.nan)) for f in fits if name in f.values]
    pairs = [(v, s) for v, s in pairs if math.isfinite(v) and math.isfinite(s) and s > 0]
    if not pairs:
        return None
    w = np.array([1.0 / s ** 2 for _, s in pairs])
    return float(w @ np.array([v for v, _ in pairs]) / w.sum()), 1.0 / float(w.sum())


def per_run_fits(problem, trial, iterations: int) -> dict:
    """{run index: Fit}: the trial's model refitted on each training run alone, a run that disagrees with the
    others refitted again from their consensus (:func:`consensus_restarts`).

    Every model parameter the trial's fit frees (the base parameters, the effects already in the model and the
    candidate's) is freed again with that run's offset, so each candidate value carries its marginal standard error:
    holding a correlated effect at its joint value instead makes the candidate absorb what that effect would take on
    the run, and its per-run values then disagree for a model that is right (a hidden drag and friction together:
    chi2 369 with the drag held)."""
    model = [i for i in trial.fit.active if i < problem.n_params]
    model += [i for i in trial.extra if i not in model]
    effects = {i for idx in problem.candidate_index.values() for i in idx}
    bounded = [i for i in model if i in effects]
    fits = {}
    for k in problem.train_runs:
        try:
            fits[k] = bounded_fit(problem, model + [problem.offset_index(k)], trial.fit.x, bounded, iterations, runs=[k])
        except SimulationError:
            continue
    return consensus_restarts(problem, fits, model, bounded, iterations)


def per_run_values(problem, trial, fits: dict) -> dict:
    """{run label: {parameter: (value, std_error)}} of the trial's parameters from its per-run fits ``fits``
    (:func:`per_run_fits`)."""
    names = [problem.names[i] for i in trial.extra]
    return {problem.labels[k]: {n: (f.values[n], f.std_errors.get(n, math.nan)) for n in names} for k, f in fits.items()}


def leave_one_out(fits: dict, names) -> dict:
    """{run index: ({parameter: inverse-variance mean of the other runs' values}, largest |z| of the run's values
    against those means)}, from per-run fits ``fits`` ({run index: Fit}) over the parameters ``names``."""
    out = {}
    for k, f in fits.items():
        means, z = {}, 0.0
        for n in names:
            pooled = inverse_variance_mean([g for j, g in fits.items() if j != k], n)
            if pooled is None:
                continue
            means[n] = pooled[0]
            se = math.sqrt(f.std_errors.get(n, math.nan) ** 2 + pooled[1])
            if math.isfinite(se) and se > 0:
                z = max(z, abs(f.values[n] - means[n]) / se)
        out[k] = (means, z)
    return out


def consensus_restarts(problem, fits: dict, model: list, bounded: list, iterations: int) -> dict:
    """Per-run fits ``fits`` ({run index: Fit}), each run whose values lie more than :data:`RESTART_Z` combined
    standard errors from the other runs' mean refitted once more from that mean; the lower loss kept.

    One run's fit can stop in a local minimum of its own (the loss in a coefficient and the run's time offset
    together has more than one basin where rope tensions ring): in the reference study WR1's drag coefficient,
    refitted from the joint model, stopped at 1.968 (offset -9.71 ms, loss 9.37e-4) while WR4 and WR7 gave 2.000;
    from 2.0 it reached 1.999 (offset -8.69 ms, loss 7.65e-4, lower).  A disagreement that a restart removes is a
    basin, not physics; one that survives it is what :func:`~._admissible.consistency` tests."""
    if len(fits) < 2:
        return fits
    names = [problem.names[i] for i in model]
    out = dict(fits)
    for k, (means, z) in leave_one_out(fits, names).items():
        if z <= RESTART_Z or len(means) < len(names):
            continue
        x = fits[k].x.copy()
        for i, n in zip(model, names):
            x[i] = problem.params[i].unconstrained(means[n])
        try:
            again = bounded_fit(problem, model + [problem.offset_index(k)], x, bounded, iterations, runs=[k])
        except SimulationError:
            continue
        # another basin only when the loss falls by more than one noise variance (a chi-square of 1): a restart that
        # lands in the same minimum differs from it by the optimiser's tolerance alone
        variance = fits[k].loss / max(fits[k].residuals.size - len(model) - 1, 1)
        better = again.loss < fits[k].loss - variance
        LOG.info("consistency: %s refitted from the other runs' mean (%.1f standard errors away): loss %.6g -> %.6g"
                 "%s", problem.labels[k], z, fits[k].loss, again.loss,
                 " (kept: another basin)" if better else " (the same minimum or higher; discarded)")
        if better:
            out[k] = again
            again.restarted = True
    return out
