r"""The discrepancy workflow: compare, locate, name, add, drop and show (forward selection, backward elimination).

1. **Compare**: fit the base parameters (and each training run's time offset) to the
   training runs; evaluate on the held-out runs.
2. **Locate**: the residual's signature (:mod:`._locate`): offsets, bands around the wave
   frequency and its harmonics, slack spikes, scaling with wave height and period,
   whiteness.
3. **Name**: every remaining candidate is fitted *jointly* with the base parameters in one
   Gauss-Newton step from the current optimum, using the full Jacobian the last fit
   left (each candidate is neutral there, so its column is the data's sensitivity to
   it); the step predicts its training BIC and its held-out error (the held-out
   Jacobian at the current model, held-out offsets re-fitted).  Candidates are ranked by
   predicted held-out error (cross-validated loss).
4. **Add**: the leading candidates are fitted fully (Levenberg-Marquardt with the base
   parameters, the effects chosen so far and the offsets) and judged by their *actual*
   held-out error; the best one is the step's.  Leading means the ``n_refine`` best
   (default 2) and every other candidate whose predicted error is within
   ``refine_band`` (default 5 %) of the best's: where the screen cannot tell the
   candidates apart, its order is no evidence.  The screen only stops the search
   outright when the residuals are white and no candidate promises ``min_gain``; a
   non-white residual is always followed by full fits, because the linearisation at
   the neutral value underestimates strongly nonlinear effects (Coulomb friction: its
   Gauss-Newton step from zero can predict a small fraction of the gain its fit then
   finds).  A candidate whose fitted parameters all stay below their typical sizes is
   fitted once more from those sizes, and the lower training loss is kept (Coulomb
   friction has a spurious minimum near zero).  The step's effect is kept when it earns
   its parameters: the held-out error falls by at least ``min_gain`` (relative) **and**
   the training BIC falls.  Then repeat from 3, until no candidate earns its parameters,
   the residuals are white, or ``max_steps``.
5. **Drop** (backward elimination, after every accepted addition): each base parameter
   that is a fudge term with a neutral value of zero (the ``damping.*`` leaves, e.g. the
   quadratic surge damping a reference study fits per case) is pinned at zero and the
   rest refitted; it is dropped when the held-out error does not rise.  A fitted fudge
   damping is nearly collinear with physical dissipation (viscous drag, friction): left
   in, it absorbs part of the effects found later and biases their fitted values.

The held-out gain guards against the BIC's optimism when residuals are correlated
(a missing effect leaves structure, so the white-noise likelihood overstates the
evidence for anything that soaks up part of it).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ._eliminate import eliminate
from ._fit import fit, fit_on, heldout, information, second_start
from ._locate import describe, signature
from ._problem import DiscoveryProblem

from ..sim import SimulationError

LOG = logging.getLogger("fpvjax.discover")


@dataclass
class Score:
    """A candidate's linearised score at one step.

    ``explained`` is the fraction of the training residual's energy the candidate's force
    (through the model's dynamics, jointly with the base parameters) accounts for: the
    correlation of the residual with that regressor.
    """

    effect: str
    parameters: dict
    delta_bic: float
    heldout_error: float
    training_error: float
    explained: float = 0.0
    refitted_heldout_error: float | None = None

    def to_dict(self) -> dict:
        return {"effect": self.effect, "score": self.heldout_error, "delta_bic": self.delta_bic,
                "training_error": self.training_error, "explained_fraction": self.explained,
                "refitted_heldout_error": self.refitted_heldout_error, "parameters": self.parameters}


@dataclass
class Step:
    """One accepted (or the last rejected) addition.

    ``heldout_error_after`` and ``parameters`` are those of the model after the step, backward elimination
    included (the error of the addition alone is then the :class:`Drop`'s ``heldout_error_before``).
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

    def to_dict(self) -> dict:
        return {"effect": self.effect, "parameters": self.parameters, "score": self.score,
                "heldout_error_before": self.heldout_error_before, "heldout_error_after": self.heldout_error_after,
                "delta_bic": self.delta_bic, "accepted": self.accepted, "explained": self.explained,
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
               "signature_before": _jsonable(self.signature_before), "signature_after": _jsonable(self.signature_after),
               "simulations": {"jacobians": self.problem.n_jacobian, "tangents_per_jacobian": self.problem.n_params}}
        if self.learned is not None:
            out["learned"] = self.learned
        return out


def _jsonable(sig: dict) -> dict:
    w = sig.get("whiteness", {})
    return {**{k: v for k, v in sig.items() if k != "whiteness"},
            "whiteness": {k: v for k, v in w.items() if k != "channels"}}


def _param_table(problem, f, names) -> dict:
    units = {p.name: p.unit for p in problem.params}
    return {n: {"value": f.values[n], "std_error": f.std_errors.get(n), "unit": units[n]} for n in names}


def screen(problem, current, held, remaining) -> list[Score]:
    """Linearised joint fit of each remaining candidate with the current free parameters (module doc)."""
    r, jac, blocks = current.residuals, current.jacobian, current.block_id
    hold = [(k, *problem.jacobian(held.x, k)[:2]) for k in problem.holdout_runs] if held is not None else []
    scores = []
    for name in remaining:
        extra = list(problem.candidate_index[name])
        cols = current.active + extra
        delta = np.linalg.lstsq(jac[:, cols], -r, rcond=None)[0]
        rn = r + jac[:, cols] @ delta
        k_model = current.n_model_params + len(extra)
        d_bic = information(rn, blocks, k_model) - current.bic
        step = np.zeros(problem.n_params)
        for c, d in zip(cols, delta):
            if c < problem.n_params:
                step[c] = d
        total = 0.0
        for _, rh, jh in hold:
            pred = rh + jh[:, : problem.n_params] @ step
            jt = jh[:, problem.n_params]
            tau = -float(jt @ pred) / max(float(jt @ jt), 1e-300)
            pred = pred + jt * tau
            total += float(pred @ pred)
        x = current.x.copy()
        x[: problem.n_params] += step
        params = problem.values(x, [problem.names[i] for i in extra])
        explained = 1.0 - float(rn @ rn) / max(float(r @ r), 1e-300)
        scores.append(Score(name, params, d_bic, math.sqrt(total) if hold else math.nan, math.sqrt(float(rn @ rn)), explained))
    key = (lambda s: s.heldout_error) if hold else (lambda s: s.delta_bic)
    return sorted(scores, key=key)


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


def _signature_of(problem, f, held) -> dict:
    res, row = {}, 0
    for k in problem.train_runs:
        n = problem.block_id[k].size
        res[k] = f.residuals[row: row + n]
        row += n
    if held is not None:
        res.update(held.residuals)
    return signature(problem, res)


def discover(train, holdout=(), *, candidates=None, fit_parameters=("damping.quadratic.surge",), min_gain: float = 0.05,
             max_steps: int = 3, base_iterations: int = 8, refine_iterations: int = 6, n_refine: int = 2,
             refine_band: float = 0.05, backward: bool = True, problem: DiscoveryProblem | None = None,
             learned: bool = False, progress: bool = False, **problem_kwargs) -> DiscoveryResult:
    """Find, name and add the effects the model is missing (module doc).

    Args:
        train, holdout: measured runs (``Run`` or files) to fit and to judge on.
        candidates: library effect names (default all the array supports; ``fpvjax effects``).
        fit_parameters: base model leaves fitted at every step.
        min_gain: relative held-out error reduction an effect must bring (default 5 %).
        max_steps: most effects to add.
        base_iterations, refine_iterations: Levenberg-Marquardt iterations of the base and the candidate fits.
        n_refine: leading candidates (by the linearised screen) fitted fully at each step; the best held-out wins.
        refine_band: also fitted fully: every candidate whose predicted error is within this fraction of the best's.
        backward: after every accepted addition, test whether the base fudge parameters (``damping.*``) are still
            needed and drop those whose removal does not raise the held-out error (module doc, step 5).
        problem: a ready :class:`DiscoveryProblem` (then ``train``, ``holdout`` and problem arguments are unused).
        learned: when no library effect earns its place but the residual is not white, train the learned
            correction (:func:`fpvjax.discover.learned_correction`) and regress it onto the library.
        problem_kwargs: ``array``, ``db``, ``channels``, ``t_start``, ``grid_rate``, ``settings``.
    Returns:
        a :class:`DiscoveryResult`; ``to_dict()`` is the ``fpvjax discover --json`` object.
    """
    if not (isinstance(min_gain, (int, float)) and 0 <= min_gain < 1):
        raise ValueError(f"min_gain must be a fraction in [0, 1), got {min_gain!r}.")
    if not (isinstance(refine_band, (int, float)) and refine_band >= 0):
        raise ValueError(f"refine_band must be a non-negative fraction, got {refine_band!r}.")
    if problem is None:
        problem = DiscoveryProblem(train, holdout, candidates=candidates, fit=fit_parameters, **problem_kwargs)
    base_idx = [problem.names.index(n) for n in problem.base_fit]
    offsets = [problem.offset_index(k) for k in problem.train_runs]
    LOG.info("compare: fitting the base model %s", problem.base_fit)
    current = fit(problem, base_idx + offsets, problem.x0(), max_iterations=base_iterations, progress=progress)
    current = fit_on(problem, current, refine_iterations, progress)
    held = heldout(problem, current.x) if problem.holdout_runs else None
    err = held.error if held is not None else current.error
    sig0 = _signature_of(problem, current, held)
    LOG.info("base: training error %.4g, held-out error %.4g; residual %s", current.error, err, describe(sig0))
    base = {"parameters": _param_table(problem, current, problem.base_fit), "training_error": current.error,
            "heldout_error": err, "time_offsets": current.offsets, "signature": describe(sig0)}
    steps, rejected, first_ranking, fits, helds, drops = [], None, [], [current], [held], []
    remaining = list(problem.candidates)
    sig = sig0
    for _ in range(max_steps):
        if not remaining:
            break
        ranking = screen(problem, current, held, remaining)
        first_ranking = first_ranking or ranking
        best = ranking[0]
        score = (lambda c: c.heldout_error) if held is not None else (lambda c: c.training_error)
        predicted = score(best)
        LOG.info("name: best candidate %s (predicted held-out error %.4g, dBIC %.4g); ranking %s", best.effect, predicted,
                 best.delta_bic, ", ".join(f"{c.effect} {score(c):.4g}" for c in ranking))
        white = sig["whiteness"]["white"]
        if white and predicted > err * (1.0 - min_gain):
            rejected = Step(best.effect, {n: {"value": v} for n, v in best.parameters.items()}, best.heldout_error, err,
                            predicted, best.delta_bic, False,
                            "the residuals are white and no candidate promises min_gain", ranking)
            break
        # The linearisation at the neutral value underestimates strongly nonlinear effects, so the leading
        # candidates are all fitted fully and judged by their actual held-out error (module doc, step 4).
        leaders = [c for i, c in enumerate(ranking) if i < max(1, n_refine) or score(c) <= score(best) * (1 + refine_band)]
        trials = []
        for cand in leaders:
            extra = list(problem.candidate_index[cand.effect])
            x_start = current.x.copy()
            for i, name in zip(extra, cand.parameters):
                x_start[i] = cand.parameters[name] / problem.params[i].scale
            try:
                refined = fit(problem, current.active + extra, x_start, max_iterations=refine_iterations,
                              progress=progress)
            except SimulationError:
                # The linearised estimate can be unphysical for a strongly nonlinear effect (a rope pushing
                # at half its tension); start that candidate from its neutral value instead.
                LOG.info("name: %s fails at its linearised estimate; refitted from neutral", cand.effect)
                try:
                    refined = fit(problem, current.active + extra, current.x.copy(), max_iterations=refine_iterations,
                                  progress=progress)
                except SimulationError:
                    LOG.info("name: %s cannot be fitted (the simulation fails); skipped", cand.effect)
                    continue
            refined = second_start(problem, current, extra, refined, refine_iterations, progress)
            held_new = heldout(problem, refined.x) if held is not None else None
            err_new = held_new.error if held_new is not None else refined.error
            LOG.info("name: %s fitted: held-out error %.4g, dBIC %.4g", cand.effect, err_new, refined.bic - current.bic)
            trials.append((err_new, cand, extra, refined, held_new))
        if not trials:
            rejected = Step(best.effect, {n: {"value": v} for n, v in best.parameters.items()}, best.heldout_error, err,
                            predicted, best.delta_bic, False, "no leading candidate could be fitted (the simulation "
                            "fails at its parameters)", ranking)
            break
        err_new, best, extra, refined, held_new = min(trials, key=lambda item: item[0])
        for trial_error, trial, *_ in trials:
            trial.refitted_heldout_error = trial_error
        d_bic = refined.bic - current.bic
        sig_new = _signature_of(problem, refined, held_new)
        step = Step(best.effect, _param_table(problem, refined, [problem.names[i] for i in extra]), err_new, err, err_new,
                    d_bic, False, _explained(sig, sig_new), ranking, sig_new)
        if err_new <= err * (1.0 - min_gain) and d_bic < 0:
            step.accepted = True
            steps.append(step)
            LOG.info("add: %s earns its parameters (held-out %.4g -> %.4g); %s", best.effect, err, err_new, step.explained)
            current, held, err, sig = refined, held_new, err_new, sig_new
            if backward:
                current, held, err, records = eliminate(problem, current, held, err, best.effect,
                                                        iterations=refine_iterations, progress=progress)
                drops += records
            polished = fit_on(problem, current, refine_iterations, progress)
            if polished is not current:  # an accepted drop was fitted on already and has its held-out error
                current = polished
                held = heldout(problem, current.x) if held is not None else None
                err = held.error if held is not None else current.error
            if current is not refined:
                sig = _signature_of(problem, current, held)
                step.heldout_error_after = err
                step.parameters = _param_table(problem, current, [problem.names[i] for i in extra])
            fits.append(current)
            helds.append(held)
            remaining.remove(best.effect)
        else:
            rejected = step
            LOG.info("stop: %s does not earn its parameters (held-out %.4g -> %.4g, dBIC %.4g)", best.effect, err, err_new, d_bic)
            break
    dropped = {d.parameter for d in drops if d.dropped}
    all_names = [n for n in problem.base_fit if n not in dropped] + [
        problem.names[i] for s in steps for i in problem.candidate_index[s.effect]]
    final = {"heldout_error": err, "training_error": current.error, "residual_white": bool(sig["whiteness"]["white"]),
             "effects": [s.effect for s in steps], "dropped": sorted(dropped),
             "parameters": _param_table(problem, current, all_names),
             "time_offsets": {**current.offsets, **(held.offsets if held is not None else {})},
             "signature": describe(sig), "warnings": current.warnings}
    result = DiscoveryResult(steps=steps, rejected=rejected, base=base, final=final, ranking=first_ranking,
                             signature_before=sig0, signature_after=sig, problem=problem, fits=fits, heldouts=helds,
                             eliminations=drops)
    if learned and not sig["whiteness"]["white"]:
        from ._learned import learned_correction

        result.learned = learned_correction(problem, current, held).to_dict()
    return result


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
