r"""The discrepancy workflow: compare, locate, name, add, drop and show (forward selection, backward elimination).

The stages are functions of :mod:`._stages`; :func:`discover` runs them in order.

1. **Compare** (:func:`~._stages.compare`): fit the base parameters (and each training run's
   time offset) to the training runs; evaluate on the held-out runs; estimate the noise
   floor, the held-out error a perfect model would leave, from the records alone
   (:func:`~._admissible.noise_floor`).
2. **Locate**: the residual's signature (:mod:`._locate`): offsets, bands around the wave
   frequency and its harmonics, slack spikes, scaling with wave height and period,
   whiteness.
3. **Name** (:func:`~._stages.screen`): every remaining candidate is fitted *jointly* with the
   base parameters in one Gauss-Newton step from the current optimum, using the full
   Jacobian the last fit left (each candidate is neutral there, so its column is the data's
   sensitivity to it), its parameters held inside their physical ranges; the step predicts
   its training BIC and its held-out error.  Candidates are ranked by predicted held-out error.
4. **Fit** (:func:`~._stages.refine`): the leading candidates (the ``n_refine`` best and every
   other within ``refine_band`` of the best's prediction: where the screen cannot tell them
   apart its order is no evidence) are fitted fully through the bounded transform of their
   parameters (no iterate leaves the physical range) and judged by their *actual* held-out
   error.  A candidate whose parameters all stay below their typical sizes is fitted once
   more from those sizes (Coulomb friction has a spurious minimum near zero).  The screen
   stops the search outright only when the residuals are white and no candidate promises
   to close ``min_gap_closed`` of the gap; a non-white residual is always followed by full
   fits, because the linearisation at the neutral value underestimates strongly nonlinear
   effects.
5. **Judge** (:func:`~._stages.judge`): the best trial the data support is the step's.  Every
   parameter must end inside its range (not at its edge) and be significant
   (:math:`|p| \ge 2\,\mathrm{SE}`); the training BIC must fall by at least ``min_delta_bic``
   (10: "very strong" evidence, Kass & Raftery 1995); the held-out error must close at least
   ``min_gap_closed`` (25 %) of the gap between the current held-out error and the noise
   floor; and the candidate fitted on each training run alone must give values that agree
   within their standard errors (chi-square, ``consistency_alpha``); a run whose values lie more
   than ``RESTART_Z`` (3) standard errors from the other runs' is first refitted from their mean,
   and the lower loss kept, so that a run's local minimum is not taken for an inconsistency
   (:func:`~._consensus.consensus_restarts`; when one moves, the recheck refits the final model from
   the runs' consensus too, :func:`~._recheck.consensus_refit`).  While the trial's residual
   is not white, or its held-out error is still above ``DEFER_CONSISTENCY`` (2) noise floors,
   a second missing effect can pull
   the candidate's value differently on every run, so a failed consistency check is deferred
   rather than final: the effect is rechecked with the final model after the forward selection
   (:func:`~._recheck.recheck`, every deferred effect judged with all the others in the model).
   One that still disagrees is kept and flagged when it stands on the runs' spread (one sign on
   every run, significant with its standard error scaled by the Birge ratio sqrt(chi2/dof)),
   and withdrawn otherwise, the fudge terms it replaced restored.  The fraction closed is
   reported for every step.  The held-out gain guards against the BIC's optimism when
   residuals are correlated (a missing effect leaves structure, so the white-noise
   likelihood overstates the evidence for anything that soaks up part of it).
6. **Add and drop** (:func:`~._stages.accept`, after every accepted addition): each base
   parameter that is a fudge term with a neutral value of zero (the ``damping.*`` leaves) is
   pinned at zero and the rest refitted; it is dropped when the held-out error does not rise.
   A fitted fudge damping is nearly collinear with physical dissipation: left in, it absorbs
   part of the effects found later and biases their fitted values.  Then repeat from 3,
   until no candidate passes, the residuals are white, or ``max_steps``.
7. **Beyond the library** (``learned=True``, :mod:`._learned`): when the residual is still not
   white, a learned force is trained through the simulation and named by a sign-constrained
   sparse regression.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field


from ._fit import fit
from ._locate import describe
from ._problem import DiscoveryProblem
from ._recheck import recheck
from ._stages import Score, State, accept, compare, judge, param_table, refine, screen

__all__ = ["Score", "Step", "DiscoveryResult", "discover", "per_case_baseline"]

LOG = logging.getLogger("fpvjax.discover")


@dataclass
class Step:
    """One accepted (or the last rejected) addition.

    ``heldout_error_after`` and ``parameters`` are those of the model after the step, backward elimination
    included (the error of the addition alone is then the :class:`Drop`'s ``heldout_error_before``).
    ``gap_closed``: fraction of the gap between the held-out error before and the noise floor the addition
    closed; ``checks``: the judge's checks of every trial of the step (range, significance, BIC, gap,
    consistency across runs), by effect.
    """

    effect: str
    parameters: dict
    score: float
    heldout_error_before: float
    heldout_error_after: float
    delta_bic: float
    accepted: bool
    explained: str
    ranking: list
    signature_after: dict = field(default_factory=dict)
    gap_closed: float = 0.0
    noise_floor: float = math.nan
    checks: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"effect": self.effect, "parameters": self.parameters, "score": self.score,
                "heldout_error_before": self.heldout_error_before, "heldout_error_after": self.heldout_error_after,
                "delta_bic": self.delta_bic, "accepted": self.accepted, "explained": self.explained,
                "gap_closed": self.gap_closed, "noise_floor": self.noise_floor, "checks": self.checks,
                "ranking": [s.to_dict() for s in self.ranking]}


@dataclass
class DiscoveryResult:
    """What the workflow found (see :func:`discover`)."""

    steps: list
    rejected: Step | None
    base: dict
    final: dict
    ranking: list
    signature_before: dict
    signature_after: dict
    problem: DiscoveryProblem = field(repr=False)
    fits: list = field(default_factory=list, repr=False)
    heldouts: list = field(default_factory=list, repr=False)
    learned: dict | None = None
    eliminations: list = field(default_factory=list)
    withdrawn: list = field(default_factory=list)

    @property
    def dropped(self) -> list[str]:
        """Base parameters the backward elimination pinned at zero."""
        return [d.parameter for d in self.eliminations if d.dropped]

    @property
    def effects(self) -> list[str]:
        return [s.effect for s in self.steps]

    def to_dict(self) -> dict:
        out = {"steps": [s.to_dict() for s in self.steps], "final": self.final,
               "ranking": [s.to_dict() for s in self.ranking], "base": self.base,
               "rejected": self.rejected.to_dict() if self.rejected else None,
               "eliminations": [e.to_dict() for e in self.eliminations], "dropped": self.dropped,
               "withdrawn": [s.to_dict() for s in self.withdrawn],
               "signature_before": _jsonable(self.signature_before), "signature_after": _jsonable(self.signature_after),
               "simulations": {"jacobians": self.problem.n_jacobian, "tangents_per_jacobian": self.problem.n_params}}
        if self.learned is not None:
            out["learned"] = self.learned
        return out


def _jsonable(sig: dict) -> dict:
    w = sig.get("whiteness", {})
    return {**{k: v for k, v in sig.items() if k != "whiteness"},
            "whiteness": {k: v for k, v in w.items() if k != "channels"}}


def _explained(before: dict, after: dict) -> str:
    """Which part of the residual an addition removed: the family and band whose energy fell most."""
    best, text = 0.0, "no residual signature changed"
    for fam, b in before.get("per_family", {}).items():
        a = after.get("per_family", {}).get(fam)
        if not a:
            continue
        e0, e1 = b["rms_normalised"] ** 2, a["rms_normalised"] ** 2
        drop = e0 - e1
        if drop > best:
            best = drop
            bands = {k: b["bands"].get(k, 0) * e0 - a["bands"].get(k, 0) * e1 for k in b["bands"]}
            band = max(bands, key=bands.get) if bands else "?"
            share = bands.get(band, 0.0) / drop if drop > 0 else 0.0
            text = (f"{fam} residual down from {b['rms_normalised']:.3g} to {a['rms_normalised']:.3g} (normalised RMS), "
                    f"{100 * share:.0f} % of the removed energy in the {band} band")
            if b.get("slack_spike_ratio") and a.get("slack_spike_ratio") is not None:
                text += f"; near-slack spike ratio {b['slack_spike_ratio']:.2f} -> {a['slack_spike_ratio']:.2f}"
    return text


def _check_options(min_gain, refine_band, min_gap_closed, min_delta_bic, consistency_alpha) -> None:
    if not (isinstance(min_gain, (int, float)) and 0 <= min_gain < 1):
        raise ValueError(f"min_gain must be a fraction in [0, 1), got {min_gain!r}. Suggested solution: e.g. 0.02.")
    if not (isinstance(refine_band, (int, float)) and refine_band >= 0):
        raise ValueError(f"refine_band must be a non-negative fraction, got {refine_band!r}. Suggested solution: 0.05.")
    if not (isinstance(min_gap_closed, (int, float)) and 0 <= min_gap_closed <= 1):
        raise ValueError(f"min_gap_closed must be a fraction in [0, 1], got {min_gap_closed!r}. Suggested solution: 0.25.")
    if not (isinstance(min_delta_bic, (int, float)) and min_delta_bic >= 0):
        raise ValueError(f"min_delta_bic must be >= 0, got {min_delta_bic!r}. Suggested solution: 10.")
    if not (isinstance(consistency_alpha, (int, float)) and 0 <= consistency_alpha < 1):
        raise ValueError(f"consistency_alpha must be in [0, 1), got {consistency_alpha!r}. Suggested solution: 1e-3.")


def _rejected(best, state, ranking, why: str) -> Step:
    return Step(best.effect, {n: {"value": v} for n, v in best.parameters.items()}, best.heldout_error, state.err,
                best.heldout_error, best.delta_bic, False, why, ranking, noise_floor=state.floor)


def _step_of(problem, state, trial, ranking, trials, accepted: bool) -> Step:
    from ._stages import signature_of

    sig_new = signature_of(problem, trial.fit, trial.held)
    step = Step(trial.score.effect, param_table(problem, trial.fit, [problem.names[i] for i in trial.extra]), trial.err,
                state.err, trial.err, trial.fit.bic - state.current.bic, accepted, _explained(state.sig, sig_new),
                ranking, sig_new, trial.checks.get("gap_closed", 0.0), state.floor,
                {t.score.effect: t.checks for t in trials if t.checks})
    if not accepted:
        step.explained = trial.checks.get("reason", step.explained)
    return step


def discover(train, holdout=(), *, candidates=None, fit_parameters=("damping.quadratic.surge",), min_gain: float = 0.0,
             min_gap_closed: float = 0.25, min_delta_bic: float = 10.0, consistency_alpha: float = 1e-3,
             max_steps: int = 3, base_iterations: int = 8, refine_iterations: int = 6, n_refine: int = 2,
             refine_band: float = 0.05, backward: bool = True, problem: DiscoveryProblem | None = None,
             learned: bool = False, progress: bool = False, **problem_kwargs) -> DiscoveryResult:
    """Find, name and add the effects the model is missing (module doc).

    Args:
        train, holdout: measured runs (``Run`` or files) to fit and to judge on.
        candidates: library effect names (default all the array supports; ``fpvjax effects``), ``sensor.*`` included.
        fit_parameters: base model leaves fitted at every step.
        min_gain: relative held-out error reduction an effect must also bring (default 0: the gap rule decides).
        min_gap_closed: fraction of the gap between the held-out error and the noise floor an effect must close.
        min_delta_bic: the training BIC must fall by at least this.
        consistency_alpha: a candidate whose per-run values disagree with p below this is refused.
        max_steps: most effects to add.
        base_iterations, refine_iterations: optimiser iterations of the base and the candidate fits.
        n_refine: leading candidates (by the linearised screen) fitted fully at each step.
        refine_band: also fitted fully: every candidate whose predicted error is within this fraction of the best's.
        backward: after every accepted addition, drop the base fudge parameters (``damping.*``) no longer needed.
        problem: a ready :class:`DiscoveryProblem` (then ``train``, ``holdout`` and problem arguments are unused).
        learned: when the residual is still not white, train the learned correction
            (:func:`fpvjax.discover.learned_correction`) and regress it onto the library.
        problem_kwargs: ``array``, ``db``, ``channels``, ``t_start``, ``grid_rate``, ``settings``.
    Returns:
        a :class:`DiscoveryResult`; ``to_dict()`` is the ``fpvjax discover --json`` object.
    """
    from ._inputs import check_runs

    _check_options(min_gain, refine_band, min_gap_closed, min_delta_bic, consistency_alpha)
    if problem is None:
        check_runs(train, holdout, channels=problem_kwargs.get("channels"), t_start=problem_kwargs.get("t_start"))
        problem = DiscoveryProblem(train, holdout, candidates=candidates, fit=fit_parameters, **problem_kwargs)
    state = compare(problem, base_iterations=base_iterations, refine_iterations=refine_iterations, progress=progress)
    base = {"parameters": param_table(problem, state.current, problem.base_fit), "training_error": state.current.error,
            "heldout_error": state.err, "noise_floor": state.floor, "time_offsets": state.current.offsets,
            "signature": describe(state.sig)}
    sig0 = state.sig
    steps, rejected, first_ranking, fits, helds, drops = [], None, [], [state.current], [state.held], []
    remaining = list(problem.candidates)
    options = dict(min_gain=min_gain, min_gap_closed=min_gap_closed, min_delta_bic=min_delta_bic,
                   consistency_alpha=consistency_alpha, iterations=refine_iterations)
    for _ in range(max_steps):
        if not remaining:
            break
        ranking = screen(problem, state.current, state.held, remaining)
        first_ranking = first_ranking or ranking
        best = ranking[0]
        predicted = best.heldout_error if state.held is not None else best.training_error
        LOG.info("name: best candidate %s (predicted held-out error %.4g, dBIC %.4g)", best.effect, predicted,
                 best.delta_bic)
        if state.err <= state.floor:
            rejected = _rejected(best, state, ranking, "the held-out error is at the noise floor")
            break
        if state.sig["whiteness"]["white"] and (state.err - predicted) < min_gap_closed * (state.err - state.floor):
            rejected = _rejected(best, state, ranking, "the residuals are white and no candidate promises to close "
                                 f"{100 * min_gap_closed:.0f} % of the gap to the noise floor")
            break
        trials = refine(problem, state, ranking, n_refine=n_refine, refine_band=refine_band,
                        iterations=refine_iterations, progress=progress, backward=backward)
        if not trials:
            rejected = _rejected(best, state, ranking, "no leading candidate could be fitted (the simulation fails at "
                                 "its parameters)")
            break
        chosen = judge(problem, state, trials, **options)
        if chosen is None:
            rejected = _step_of(problem, state, trials[0], ranking, trials, False)
            LOG.info("stop: no candidate the data support (%s)", trials[0].checks["reason"])
            break
        step = _step_of(problem, state, chosen, ranking, trials, True)
        LOG.info("add: %s (held-out %.4g -> %.4g, %.0f %% of the gap closed); %s", chosen.score.effect, state.err,
                 chosen.err, 100 * step.gap_closed, step.explained)
        state, records = accept(problem, state, chosen, backward=backward, iterations=refine_iterations,
                                progress=progress)
        drops += records
        step.heldout_error_after = state.err
        step.parameters = param_table(problem, state.current, [problem.names[i] for i in chosen.extra])
        steps.append(step)
        fits.append(state.current)
        helds.append(state.held)
        remaining.remove(chosen.score.effect)
    state, withdrawn, flagged = recheck(problem, state, steps, consistency_alpha, refine_iterations, progress, drops)
    for step in (s for s in steps if s.effect in flagged):
        checks = step.checks[step.effect]
        cons, spread = checks["consistency_final"], checks["consistency_spread"]
        step.explained += (f"; flagged: its per-run values disagree with the final model (chi2 {cons['chi2']:.3g} "
                           f"on {cons['dof']} dof) but {spread['reason']}; its standard errors are scaled by "
                           f"the Birge ratio {max(spread['birge'], 1.0):.3g}")
    spread_scale = {problem.names[i]: birge for effect, birge in flagged.items() for i in problem.candidate_index[effect]}
    for step, cons in withdrawn:
        steps.remove(step)
        step.accepted = False
        step.explained = (f"withdrawn: inconsistent across training runs with the final model (chi2 {cons['chi2']:.3g} "
                          f"on {cons['dof']} dof, p = {cons['p_value']:.2g})")
    if withdrawn:
        fits.append(state.current)
        helds.append(state.held)
    result = _result(problem, state, steps, rejected, base, first_ranking, sig0, fits, helds, drops, spread_scale)
    result.withdrawn = [step for step, _ in withdrawn]
    if learned and not state.sig["whiteness"]["white"]:
        from ._learned import learned_correction

        result.learned = learned_correction(problem, state.current, state.held, noise_floor=state.floor).to_dict()
    return result


def spread_scaled(table: dict, scale: dict) -> dict:
    """``table`` ({name: {"value", "std_error", ...}}) with the standard errors of the parameters in ``scale``
    ({name: Birge ratio}) multiplied by their ratio, the fit's own kept as ``std_error_fit``.

    A flagged effect's joint standard error assumes the one value for every run that its runs' disagreement refutes;
    scaled, the final table never states a value tighter than the runs' scatter supports."""
    out = {}
    for name, row in table.items():
        row = dict(row)
        birge = scale.get(name)
        if birge is not None and row.get("std_error") is not None:
            row.update(std_error_fit=row["std_error"], std_error=row["std_error"] * max(birge, 1.0),
                       birge_ratio=max(birge, 1.0))
        out[name] = row
    return out


def _result(problem, state: State, steps, rejected, base, ranking, sig0, fits, helds, drops,
            spread_scale=None) -> DiscoveryResult:
    dropped = {d.parameter for d in drops if d.dropped}
    all_names = [n for n in problem.base_fit if n not in dropped] + [
        problem.names[i] for s in steps for i in problem.candidate_index[s.effect]]
    held, current = state.held, state.current
    table = spread_scaled(param_table(problem, current, all_names), spread_scale or {})
    final = {"heldout_error": state.err, "training_error": current.error, "noise_floor": state.floor,
             "residual_white": bool(state.sig["whiteness"]["white"]), "effects": [s.effect for s in steps],
             "dropped": sorted(dropped), "parameters": table,
             "time_offsets": {**current.offsets, **(held.offsets if held is not None else {})},
             "signature": describe(state.sig), "warnings": current.warnings}
    return DiscoveryResult(steps=steps, rejected=rejected, base=base, final=final, ranking=ranking,
                           signature_before=sig0, signature_after=state.sig, problem=problem, fits=fits, heldouts=helds,
                           eliminations=drops)


def per_case_baseline(problem: DiscoveryProblem, parameter: str = "damping.quadratic.surge", runs=None,
                      iterations: int = 6) -> dict:
    """The reference study's remedy as a baseline: ``parameter`` fitted to each run on its own (its time offset too),
    the candidates at neutral.  On held-out runs this is an oracle (each case gets its own best value), so a
    single physical model that beats it on them explains the cases better than any per-case fudge.

    Returns ``{"error": normalised RMS over the runs, "per_run": {label: {"value", "std_error", "error"}}}``.
    """
    runs = problem.holdout_runs if runs is None else list(runs)
    if parameter not in problem.names:
        raise ValueError(f"{parameter!r} is not a fitted base parameter of this problem ({problem.base_fit}). "
                         "Suggested solution: include it in fit_parameters.")
    i = problem.names.index(parameter)
    total, per_run = 0.0, {}
    for k in runs:
        f = fit(problem, [i, problem.offset_index(k)], problem.x0(), max_iterations=iterations, runs=[k])
        total += f.loss
        per_run[problem.labels[k]] = {"value": f.values[parameter], "std_error": f.std_errors[parameter],
                                      "error": math.sqrt(f.loss)}
    return {"error": math.sqrt(total), "per_run": per_run}
