r"""The named stages of the discrepancy workflow (:func:`fpvjax.discover.discover` runs them in order).

* :func:`compare` - fit the base model, evaluate it held out, estimate the noise floor;
* :func:`screen` - the linearised joint fit of every remaining candidate, its parameters held
  inside their physical ranges;
* :func:`refine` - full fits of the leading candidates through the bounded transform;
* :func:`judge` - the first trial (by held-out error) that the data support: every parameter
  inside its range and significant, a significant BIC gain, a stated fraction of the gap to
  the noise floor closed, one value for every training run;
* :func:`accept` - add it, drop the fudge terms it replaces, fit on.

Each stage takes and returns plain objects (:class:`State`, :class:`~._fit.Fit`, lists), so a
stage can be run, inspected or replaced on its own.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..sim import SimulationError
from ._admissible import candidate_bounds, consistency, gap_closed, noise_floor, verdict
from ._consensus import per_run_fits, per_run_values
from ._eliminate import Drop, eliminate, neutral_value, stays_out
from ._fit import bounded_fit, fit, fit_on, heldout, information
from ._locate import describe, signature

LOG = logging.getLogger("fpvjax.discover")


@dataclass
class Score:
    """A candidate's linearised score at one step.

    ``explained`` is the fraction of the training residual's energy the candidate's force
    (through the model's dynamics, jointly with the base parameters) accounts for.
    ``clipped``: the unconstrained linearised estimate left the physical range and was held at its edge.
    """

    effect: str
    parameters: dict
    delta_bic: float
    heldout_error: float
    training_error: float
    explained: float = 0.0
    refitted_heldout_error: float | None = None
    clipped: bool = False

    def to_dict(self) -> dict:
        return {"effect": self.effect, "score": self.heldout_error, "delta_bic": self.delta_bic,
                "training_error": self.training_error, "explained_fraction": self.explained,
                "refitted_heldout_error": self.refitted_heldout_error, "parameters": self.parameters,
                "clipped_to_range": self.clipped}


@dataclass
class State:
    """Where the workflow stands: the current fit, its held-out evaluation and error, the residual's signature."""

    current: object
    held: object
    err: float
    sig: dict
    floor: float
    bounded: list = field(default_factory=list)


@dataclass
class Trial:
    """A candidate fitted fully: its fit, held-out evaluation and error, and (after :func:`judge`) its verdict."""

    score: Score
    extra: list
    fit: object
    held: object
    err: float
    checks: dict = field(default_factory=dict)
    drops: list = field(default_factory=list)


def param_table(problem, f, names) -> dict:
    units = {p.name: p.unit for p in problem.params}
    return {n: {"value": f.values[n], "std_error": f.std_errors.get(n), "unit": units[n]} for n in names}


def residuals_by_run(problem, f, held) -> dict:
    """{run: residual vector} of the training runs (split from the fit's) and the held-out runs."""
    res, row = {}, 0
    for k in problem.train_runs:
        n = problem.block_id[k].size
        res[k] = f.residuals[row: row + n]
        row += n
    if held is not None:
        res.update(held.residuals)
    return res


def signature_of(problem, f, held) -> dict:
    return signature(problem, residuals_by_run(problem, f, held))


def floor_of(problem, f, held, floor: float = math.inf) -> float:
    """The noise floor tightened with the model's residuals (:func:`~._admissible.noise_floor`), never above
    ``floor`` (each estimate is an upper bound)."""
    return min(floor, noise_floor(problem, residuals=residuals_by_run(problem, f, held))["error"])


def compare(problem, *, base_iterations: int, refine_iterations: int, progress: bool = False) -> State:
    """Stage 1: the base fit (base parameters and training offsets), its held-out error, the noise floor."""
    base_idx = [problem.names.index(n) for n in problem.base_fit]
    offsets = [problem.offset_index(k) for k in problem.train_runs]
    LOG.info("compare: fitting the base model %s", problem.base_fit)
    current = fit(problem, base_idx + offsets, problem.x0(), max_iterations=base_iterations, progress=progress)
    current = fit_on(problem, current, refine_iterations, progress)
    held = heldout(problem, current.x) if problem.holdout_runs else None
    err = held.error if held is not None else current.error
    floor = floor_of(problem, current, held)
    sig = signature_of(problem, current, held)
    LOG.info("base: training error %.4g, held-out error %.4g (noise floor %.4g); residual %s", current.error, err, floor,
             describe(sig))
    return State(current, held, err, sig, floor)


def _clip_solve(problem, jac, r, active, extra, delta, bounds):
    """The linearised step with the candidate's entries held in their ranges (refit the rest with them fixed)."""
    cols = active + extra
    est = {i: float(delta[cols.index(i)]) for i in extra}
    clipped = False
    for i in extra:
        lo, hi = bounds[i]
        s = problem.params[i].scale
        p = (est[i] + 0.0) * s
        if p < lo or p > hi:
            est[i] = min(max(p, lo), hi) / s
            clipped = True
    if not clipped:
        return delta, False
    fixed = jac[:, extra] @ np.array([est[i] for i in extra])
    da = np.linalg.lstsq(jac[:, active], -(r + fixed), rcond=None)[0] if active else np.zeros(0)
    return np.concatenate([da, [est[i] for i in extra]]), True


def screen(problem, current, held, remaining) -> list[Score]:
    """Stage 3: linearised joint fit of each remaining candidate with the current free parameters, each candidate
    parameter held inside its physical range; ranked by predicted held-out error (training BIC without held-out runs).

    Candidates start at their neutral value 0, so the current value of each candidate entry is 0 and the step is
    the estimate itself.
    """
    current.refresh_jacobian(problem)
    r, jac, blocks = current.residuals, current.jacobian, current.block_id
    hold = [(k, *problem.jacobian(held.x, k)[:2]) for k in problem.holdout_runs] if held is not None else []
    scores = []
    for name in remaining:
        extra = list(problem.candidate_index[name])
        cols = current.active + extra
        delta = np.linalg.lstsq(jac[:, cols], -r, rcond=None)[0]
        delta, clipped = _clip_solve(problem, jac, r, current.active, extra, delta, candidate_bounds(problem, extra))
        rn = r + jac[:, cols] @ delta
        d_bic = information(rn, blocks, current.n_model_params + len(extra)) - current.bic
        step = np.zeros(problem.n_params)
        for c, d in zip(cols, delta):
            if c < problem.n_params:
                step[c] = d
        total = 0.0
        for _, rh, jh in hold:
            pred = rh + jh[:, : problem.n_params] @ step
            jt = jh[:, problem.n_params]
            pred = pred + jt * (-float(jt @ pred) / max(float(jt @ jt), 1e-300))
            total += float(pred @ pred)
        x = current.x.copy()
        x[: problem.n_params] += step
        params = problem.values(x, [problem.names[i] for i in extra])
        explained = 1.0 - float(rn @ rn) / max(float(r @ r), 1e-300)
        scores.append(Score(name, params, d_bic, math.sqrt(total) if hold else math.nan, math.sqrt(float(rn @ rn)),
                            explained, clipped=clipped))
    key = (lambda s: s.heldout_error) if hold else (lambda s: s.delta_bic)
    return sorted(scores, key=key)


def fit_on_bounded(problem, current, bounded, iterations: int, progress: bool = False):
    """One more round for a fit that stopped at its iteration limit (every candidate is judged against a finished
    current model: left unfinished, each candidate's fit would claim the rest of the current fit's gain)."""
    if current.converged:
        return current
    LOG.info("fit: the current model stopped at its iteration limit; fitted on for %d more", iterations)
    more = bounded_fit(problem, current.active, current.x, bounded, iterations, progress)
    return more if more.loss < current.loss else current


def refit_pinned(problem, f, pinned: dict, bounded, iterations: int, with_heldout: bool, progress: bool = False):
    """``f`` refitted to convergence with the entries ``pinned`` ({index: value in problem coordinates}) held fixed:
    (fit, held-out evaluation or None, error)."""
    x = f.x.copy()
    for i, u in pinned.items():
        x[i] = u
    active = [j for j in f.active if j not in pinned]
    out = fit_on_bounded(problem, bounded_fit(problem, active, x, bounded, iterations, progress), bounded, iterations,
                         progress)
    held = heldout(problem, out.x) if with_heldout else None
    return out, held, (held.error if held is not None else out.error)


def fit_candidate(problem, state, cand: Score, iterations: int, progress: bool = False):
    """Stage 4 for one candidate: the bounded full fit from its (clipped) linearised estimate; a candidate whose
    parameters all stay below their typical sizes is fitted once more from those sizes (Coulomb friction has a
    spurious minimum near zero) and the lower training loss is kept."""
    current = state.current
    extra = list(problem.candidate_index[cand.effect])
    active, bounded = current.active + extra, state.bounded + extra
    x = current.x.copy()
    for i, name in zip(extra, cand.parameters):
        x[i] = cand.parameters[name] / problem.params[i].scale
    try:
        refined = bounded_fit(problem, active, x, bounded, iterations, progress, fresh=extra)
    except SimulationError:
        LOG.info("name: %s fails at its linearised estimate; refitted from near neutral", cand.effect)
        refined = bounded_fit(problem, active, current.x.copy(), bounded, iterations, progress, fresh=extra)
    names = [problem.names[i] for i in extra]
    if all(abs(refined.values[n]) < problem.params[i].scale for n, i in zip(names, extra)):
        x = current.x.copy()
        x[extra] = 1.0  # p = scale * u: u = 1 is the typical size
        try:
            far = bounded_fit(problem, active, x, bounded, iterations, progress, fresh=extra)
            LOG.info("name: %s refitted from its typical size: training error %.4g (from the estimate %.4g)",
                     cand.effect, far.error, refined.error)
            refined = far if far.loss < refined.loss else refined
        except SimulationError:
            pass
    return extra, refined


#: A base fudge term (a ``damping.*`` leaf) that a candidate's fit drives below this fraction of its value before
#: the candidate was added is tried pinned at zero within the candidate's trial (:func:`replace_fudge`).
REPLACE_FRACTION = 0.5


def replace_fudge(problem, state: State, effect: str, extra, refined, held, err: float, iterations: int,
                  progress: bool = False):
    """Stage 4's swap: the candidate fitted in place of a fudge term it makes unneeded.

    A fudge damping is nearly collinear with a physical dissipation.  When the candidate is the physics the damping
    stood in for, the joint fit drives the damping towards zero, and on its log scale zero is an endless valley: the
    fit stops at its iteration limit part way down (0.14 -> 0.023 in six iterations for a hidden surge drag), with
    the candidate's value and its standard error taken on the valley's side.  Judged there (range, significance,
    consistency across runs), the right effect can be refused for a fit that never finished.  So each fudge term the
    trial drives below :data:`REPLACE_FRACTION` of its current value is pinned at zero and the trial refitted
    without it; the swap is kept on the backward elimination's rule (the held-out error does not rise; without
    held-out runs, the training BIC falls).  Returns (fit, held-out, error, [Drop, ...] of the swaps kept).
    """
    drops = []
    bounded = state.bounded + list(extra)
    for name in problem.base_fit:
        i = problem.names.index(name)
        u0 = neutral_value(problem.params[i])
        if u0 is None or i not in refined.active:
            continue
        before = float(problem.params[i].to_physical(state.current.x[i]))
        value = float(problem.params[i].to_physical(refined.x[i]))
        if not abs(value) < REPLACE_FRACTION * abs(before):
            continue
        try:
            swapped, held_new, err_new = refit_pinned(problem, refined, {i: u0}, bounded, iterations, held is not None,
                                                      progress)
        except SimulationError:
            continue
        d_bic = swapped.bic - refined.bic
        keep = stays_out(held is not None, err, err_new, d_bic)
        LOG.info("name: %s in place of %s (%.4g -> %.4g in its fit): held-out %.4g -> %.4g, dBIC %.4g; %s", effect,
                 name, before, value, err, err_new, d_bic, "swapped" if keep else "kept")
        if keep:  # a swap refused here is tested again by the backward elimination once the candidate is accepted
            drops.append(Drop(name, effect, value, err, err_new, d_bic, True))
            refined, held, err = swapped, held_new, err_new
    return refined, held, err, drops


def refine(problem, state: State, ranking, *, n_refine: int, refine_band: float, iterations: int,
           progress: bool = False, backward: bool = True) -> list[Trial]:
    """Stage 4: full bounded fits of the leading candidates (the ``n_refine`` best and all within ``refine_band``
    of the best's predicted error), each judged by its actual held-out error; with ``backward``, each fudge term a
    candidate drives towards zero is tried pinned at zero in its trial (:func:`replace_fudge`)."""
    score = (lambda c: c.heldout_error) if state.held is not None else (lambda c: c.training_error)
    best = score(ranking[0])
    leaders = [c for i, c in enumerate(ranking) if i < max(1, n_refine) or score(c) <= best * (1 + refine_band)]
    trials = []
    for cand in leaders:
        try:
            extra, refined = fit_candidate(problem, state, cand, iterations, progress)
            held = heldout(problem, refined.x) if state.held is not None else None
        except SimulationError:
            LOG.info("name: %s cannot be fitted (the simulation fails); skipped", cand.effect)
            continue
        err = held.error if held is not None else refined.error
        drops = []
        if backward:
            refined, held, err, drops = replace_fudge(problem, state, cand.effect, extra, refined, held, err,
                                                      iterations, progress)
        cand.refitted_heldout_error = err
        LOG.info("name: %s fitted: held-out error %.4g, dBIC %.4g", cand.effect, err, refined.bic - state.current.bic)
        trials.append(Trial(cand, extra, refined, held, err, drops=drops))
    return sorted(trials, key=lambda t: t.err)


def check_trial(problem, state: State, trial: Trial, *, min_gain: float, min_gap_closed: float, min_delta_bic: float,
                consistency_alpha: float, iterations: int) -> dict:
    """The judge's checks of one trial (module doc); ``checks["accepted"]`` and ``checks["reason"]``."""
    from ._library import admissible_range

    checks = {"gap_closed": gap_closed(state.err, trial.err, state.floor), "delta_bic": trial.fit.bic - state.current.bic,
              "relative_gain": 1.0 - trial.err / state.err if state.err > 0 else 0.0, "parameters": {}}
    for i in trial.extra:
        n = problem.names[i]
        v = verdict(trial.fit.values[n], trial.fit.std_errors.get(n), admissible_range(n, problem.array),
                    problem.params[i].scale)
        checks["parameters"][n] = {"value": trial.fit.values[n], "std_error": trial.fit.std_errors.get(n), **v}
    unsupported = {n: v["reason"] for n, v in checks["parameters"].items() if not v["supported"]}
    if unsupported:
        reason = "not supported by the data: " + "; ".join(f"{n} {r}" for n, r in unsupported.items())
    elif checks["delta_bic"] > -min_delta_bic:
        reason = f"BIC gain not significant (dBIC {checks['delta_bic']:.3g} > -{min_delta_bic:g})"
    elif checks["gap_closed"] < min_gap_closed or checks["relative_gain"] < min_gain:
        reason = (f"closes {100 * checks['gap_closed']:.0f} % of the gap to the noise floor ({state.err:.4g} -> "
                  f"{trial.err:.4g}, floor {state.floor:.4g}); {100 * min_gap_closed:.0f} % needed")
    else:
        reason = ""
        if len(problem.train_runs) >= 2:
            fits = per_run_fits(problem, trial, iterations)
            cons = consistency(per_run_values(problem, trial, fits))
            checks["consistency"] = cons
            restarted = [problem.labels[k] for k, f in fits.items() if f.restarted]
            if restarted:  # the joint fit may sit in the basin those runs left: the recheck refits it from the runs
                checks["restarted"] = restarted
            if cons["p_value"] < consistency_alpha:
                why = (f"inconsistent across training runs (chi2 {cons['chi2']:.3g} on {cons['dof']} dof, "
                       f"p = {cons['p_value']:.2g} < {consistency_alpha:g})")
                white = signature_of(problem, trial.fit, trial.held)["whiteness"]["white"]
                if trial.err > DEFER_CONSISTENCY * state.floor or not white:
                    checks["consistency_deferred"] = why
                else:
                    reason = why
    checks["accepted"] = not reason
    checks["reason"] = reason or ("supported: inside its range, significant, closes the gap; " + (
        f"{checks['consistency_deferred']} while the residual still has structure (held-out error "
        f"{trial.err / state.floor:.1f}x the noise floor estimate), so rechecked with the final model"
        if "consistency_deferred" in checks else "consistent"))
    return checks


#: A trial whose residual is not white, or whose held-out error is still above this many noise floors, leaves a model
#: error that can pull the candidate's value differently on every run (a second missing effect does: a hidden friction
#: made a hidden drag's per-run coefficients disagree at chi2 278 on 2 dof); its consistency is rechecked once the
#: model is complete (:func:`~._recheck.recheck`) instead of refusing it now.  The whiteness test is the one that matters where
#: the floor is overestimated (ringing rope tensions: 0.14 against a true-model error of 0.044).
DEFER_CONSISTENCY = 2.0


def judge(problem, state: State, trials: list[Trial], **options) -> Trial | None:
    """Stage 5: the best trial (by held-out error) that passes every check; every trial checked on the way keeps its
    ``checks`` (so the report says why the better ones were refused)."""
    for trial in trials:
        trial.checks = check_trial(problem, state, trial, **options)
        LOG.info("judge: %s: %s", trial.score.effect, trial.checks["reason"])
        if trial.checks["accepted"]:
            return trial
    return None


def accept(problem, state: State, trial: Trial, *, backward: bool, iterations: int, progress: bool = False):
    """Stage 6: make the trial the current model, drop the fudge terms it replaces, fit on.  Returns (state, drops)."""
    current, held, err = trial.fit, trial.held, trial.err
    bounded = state.bounded + trial.extra
    drops = list(trial.drops)  # the fudge terms the trial already replaced (refine's swap)
    if backward:
        def refit(active, x):
            f = bounded_fit(problem, active, x, bounded, iterations, progress)
            # A trial whose loss is still ten times the model's after a full round is plainly worse (a needed damping
            # pinned at zero: 2500x in a smoke run): fitting it on would only confirm that the term is needed.  Short
            # of that it is fitted on, since a drag taking a fudge damping's place needs more than one round.
            return f if f.loss > 10.0 * current.loss else fit_on_bounded(problem, f, bounded, iterations, progress)

        current, held, err, more = eliminate(problem, current, held, err, trial.score.effect, refit=refit)
        drops += more
    polished = fit_on_bounded(problem, current, bounded, iterations, progress)
    if polished is not current:
        current = polished
        held = heldout(problem, current.x) if held is not None else None
        err = held.error if held is not None else current.error
    return (State(current, held, err, signature_of(problem, current, held), floor_of(problem, current, held, state.floor),
                  bounded), drops)
