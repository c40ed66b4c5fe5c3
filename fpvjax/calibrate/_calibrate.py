"""``calibrate``: fit named model leaves to measured runs by gradient, with standard errors."""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from ._optimise import METHODS, optimise
from ._noise import uncertainty_report
from ._problem import CalibrationProblem
from ._restart import far_above_the_floor, restart_allowed, statistics_restart
from ._result import CalibrationResult
from ._rounding import model_rounding, quantised_channels, rounding_slopes
from ..fit import CalibrationError, covariance

LOG = logging.getLogger("fpvjax.calibrate")

_OPTIONS = {
    "lm": {"max_iterations", "step_tolerance", "stall_steps", "max_rejections", "max_step", "profile_offsets", "extend",
           "broyden"},
    "gauss-newton": {"max_iterations", "step_tolerance", "stall_steps", "max_rejections", "max_step", "profile_offsets"},
    "adam": {"max_iterations", "learning_rate", "ftol", "gtol", "patience"},
    "lbfgs": {"max_iterations", "memory", "ftol", "xtol", "gtol", "max_backtracks"},
}


def calibrate(runs, fit, *, method: str = "lm", progress: bool = False, measure_cost: bool = True,
              problem: CalibrationProblem | None = None, rounding: bool = True, **kwargs) -> CalibrationResult:
    """Fit the model leaves named in ``fit`` to ``runs``; everything else stays frozen.

    Args:
        runs: a :class:`fpvjax.io.Run`, a run file, or a list of them; all share one parameter set.
        fit: parameter names (``fpvjax params``), e.g. ``["damping.quadratic.surge", "ropes.straight.stiffness"]``.
        method: ``"lm"`` (Levenberg-Marquardt, default), ``"gauss-newton"``, ``"adam"`` or ``"lbfgs"``.
        progress: tqdm progress bar on stderr (iteration, loss, parameters).
        measure_cost: time a Jacobian/gradient against a forward after the fit (one extra
            compile of the forward), so that ``n_simulations`` counts them at their measured cost.
        problem: a ready :class:`CalibrationProblem` (then the problem arguments are not used).
        rounding: model the rounding of channels recorded in steps coarser than their noise (a load cell's
            resolution; :mod:`fpvjax.fit._rounding`): after the fit, each such channel's noise under the rounding is
            estimated and the fit continued against the expected recorded values (False: plain least squares on
            the recorded values, biased on such channels by an amount a longer record does not shrink).

    Problem arguments (see :class:`CalibrationProblem`):
        array, model, db, mooring: the calibration model (default: the reference 3x2, quasi-static lines).
        wave_loads: ``"linear"`` (default), ``"nonlinear"`` or ``"nonlinear-phase"`` for the default model
            (:func:`fpvjax.model.wave_load_elements`); every run's wave field is bound into the nonlinear elements of
            the model, given or default.
        params: fixed values {name: SI} on top of each run's case reference parameters.
        initial, bounds, transforms, scales: per fitted name: start value, (lower, upper),
            ``"log"``/``"linear"`` (see :mod:`fpvjax.fit._transforms`), linear scale.
        channels: channel names or glob patterns (default every channel the model produces).
        weights: {glob pattern: weight} per channel (default 1).
        loss: ``"time"`` (default), ``"spectral"``, ``"statistics"`` or a dict of them with weights.
        t_start, t_end: fitted window [s] (a number, a list per run or a dict by run label;
            default: the case's steady window for waves, the whole record for a decay).
        fit_time_offset: fit one response time offset per run (default True).
        waves: per run (dict by label, list, or one for all): a wave, or ``"measured"`` to replay
            the run's ``wave_elevation``; default the run's regular-wave attributes or its case.
        cases_file: TOML with extra case definitions.
        grid_rate: simulation output rate [Hz] interpolated onto the measured times (default 400).
        max_time_offset: simulated margin beyond the record [s] (default 0.1).
        max_frequency: top of the spectral loss's band [Hz] (default 5).
        settings: :class:`fpvjax.sim.SolverSettings` (default :func:`calibration_settings`: at rtol 1e-9, atol 1e-12,
            Dopri8 where every run's wave is regular or absent, else Tsit5).
        max_steps: the solver's step budget (default: that of the settings).

    Optimiser options: ``max_iterations`` (all methods); ``step_tolerance`` (the convergence threshold on
    the Gauss-Newton step in standard errors, default 0.1), ``stall_steps``, ``max_rejections``, ``max_step``,
    ``profile_offsets`` (lm, gauss-newton), ``extend``, ``broyden`` (lm): the accelerations, all on by
    default (see :mod:`fpvjax.fit._lm`); ``ftol``, ``gtol`` and ``learning_rate``, ``patience`` (adam),
    ``xtol``, ``memory`` (lbfgs).

    Returns:
        a :class:`CalibrationResult`.
    Raises:
        CalibrationError: unknown names, missing channels, runs of another array, runs without a wave.
        fpvjax.sim.SimulationError: the simulation fails at the start values.
    """
    if method not in METHODS:
        raise CalibrationError(f"unknown method {method!r}; use one of {METHODS}.")
    options = {k: kwargs.pop(k) for k in list(kwargs) if k in set().union(*_OPTIONS.values())}
    wrong = sorted(set(options) - _OPTIONS[method])
    if wrong:
        raise CalibrationError(f"options {wrong} do not apply to method {method!r}; it takes {sorted(_OPTIONS[method])}.")
    t0 = time.perf_counter()
    runs_given = problem is None
    if problem is None:
        problem = CalibrationProblem(runs, fit, **kwargs)
    elif kwargs:
        raise CalibrationError(f"problem= given together with problem arguments {sorted(kwargs)}: give one or the other.")
    outcome, pending = _first_stage(problem, method, problem.x0, options, progress, rounding)
    restart = {}
    if restart_allowed(problem, method, built_here=runs_given):
        # before the rounding stage: a fit in the wrong basin would only spend that stage's iterations there too
        outcome, restart = statistics_restart(runs, fit, kwargs, problem, outcome, method, options, progress,
                                              lambda x0: _fit_sequence(problem, method, x0, options, progress, rounding))
        pending = pending and restart.get("kept", "first") == "first"
    if pending:
        outcome = _second_stage(problem, method, outcome, options, progress, rounding)
    if measure_cost:
        problem.measure_costs(outcome.x)
    result = _result(problem, outcome, method, time.perf_counter() - t0)
    if restart:
        restart["final_loss"] = float(outcome.loss)
        warning = far_above_the_floor(restart)
        if warning:
            LOG.warning(warning)
            result.warnings.append(warning)
    return dataclasses.replace(result, restart=restart)


def _fit_sequence(problem, method, x0, options, progress, rounding):
    """The fit from ``x0``: one stage, or two where the records' rounding is modelled after the first."""
    outcome, pending = _first_stage(problem, method, x0, options, progress, rounding)
    return _second_stage(problem, method, outcome, options, progress, rounding) if pending else outcome


def _first_stage(problem, method, x0, options, progress, rounding):
    """(the first fit from ``x0``, whether :func:`_second_stage` is to follow)."""
    # A rounding stage may follow: the first fit's convergence is then judged on its current Jacobian, exact or
    # updated, and it ends without an exact one, which the second fit computes at that point on its own residual
    staged = rounding and not problem.rounding and method in ("lm", "gauss-newton") and bool(quantised_channels(problem))
    first = {**options, "exact": False} if staged else options
    return optimise(problem, method, x0, progress=progress, **first), staged


def _second_stage(problem, method, outcome, options, progress, rounding):
    """The fit continued from a staged first fit: against the expected recorded values where the rounding of some
    channels is coarser than their noise, else on the exact criterion and Jacobian."""
    left = options.get("max_iterations", math.inf) - outcome.iterations  # one iteration budget for both stages
    more = {**options, "max_iterations": int(max(left, 0))} if "max_iterations" in options else options
    jacobian0 = outcome.approximate_jacobian if method == "lm" and options.get("broyden", True) else None
    if rounding and outcome.predictions and not problem.rounding and left >= 1:
        found = [f for f in model_rounding(problem, outcome.predictions) if f["modelled"]]
        if found and jacobian0 is not None:
            jacobian0 = rounding_slopes(problem, outcome.predictions)[:, None] * jacobian0
        if found:
            LOG.info("%d channel(s) recorded in steps coarser than their noise (e.g. %s: steps of %.3g, noise %.2f "
                     "steps): fitting on against their expected recorded values", len(found), found[0]["channel"],
                     found[0]["step"], found[0]["relative_noise"])
    # with the rounding modelled, or none to model after all (or no iterations left): finish on the exact criterion.
    # The first fit's last Jacobian (exact or updated), its rows scaled by the rounding's slopes, starts the second
    # as an updated one: chord steps and their Broyden updates correct it, a failed chord trial refreshes it, and
    # the optimum gets its exact Jacobian as always.
    if jacobian0 is not None:
        more = {**more, "jacobian0": jacobian0}
    return _joined(outcome, optimise(problem, method, outcome.x, progress=progress, **more))


def _joined(first, second):
    """One outcome of a fit continued from ``first``'s optimum (the path, counts and iterations of both)."""
    shift = first.iterations
    history = first.history + [{**h, "iteration": h["iteration"] + shift, **{k: h[k] + first.counts[k] for k in first.counts}}
                               for h in second.history[1:]]
    counts = {k: first.counts[k] + second.counts[k] for k in first.counts}
    return dataclasses.replace(second, history=history, counts=counts, iterations=first.iterations + second.iterations,
                               initial_predictions=first.initial_predictions, stalls=first.stalls + second.stalls)


def _result(problem, outcome, method, wall) -> CalibrationResult:
    names = problem.names
    x = outcome.x
    n_fit = len(names)
    labels = [f"time_offset[{k}]" for k in problem.labels] if problem.fit_time_offset else []
    uncertainty = {}
    if outcome.jacobian is not None:
        diagnostics: dict = {}
        cov, corr, warnings, cond = covariance(outcome.jacobian, outcome.residuals, problem.block_id, names + labels,
                                               lagged=problem.block_lagged, diagnostics=diagnostics)
        uncertainty, more = uncertainty_report(problem, outcome.predictions or {}, diagnostics)
        warnings = warnings + more
    else:
        p = x.size
        cov, corr, cond = np.full((p, p), np.nan), np.full((p, p), np.nan), math.nan
        warnings = ["no Jacobian at the optimum (the simulation failed there): no standard errors."]
    if outcome.criterion == "precision" and outcome.step_se > 1.0:
        warnings.append(f"the fit is limited by the simulation's precision, not the data's noise: no step lowers the loss "
                        f"although the Gauss-Newton step is {outcome.step_se:.3g} standard errors, so the standard errors "
                        "understate the uncertainty. Suggested solution: tighten the solver tolerances "
                        "(settings=SolverSettings(rtol=..., atol=...)).")
    if not outcome.converged:
        warnings.append(f"the fit did not converge ({outcome.reason}): the values and standard errors are those of where it "
                        "stopped.")
    for w in warnings:
        LOG.warning(w)
    se_x = np.sqrt(np.abs(np.diag(cov))) * np.abs(problem.derivatives(x))
    values = problem.values(x)
    offsets = problem.time_offsets(x) if problem.fit_time_offset else {}
    cj, cg = problem.counters.cost("jacobian"), problem.counters.cost("gradient")
    history = []
    for h in outcome.history:
        history.append({"iteration": h["iteration"], "loss": h["loss"], "parameters": problem.values(h["x"]),
                        "simulations": problem.simulations(h["forward"], h["jacobian"], h["gradient"]),
                        "counts": {k: h[k] for k in ("forward", "jacobian", "gradient")}})
    c = outcome.counts
    return CalibrationResult(
        names=list(names), parameters=values, initial={p.name: p.initial for p in problem.parameters},
        units={p.name: p.unit for p in problem.parameters}, std_errors={n: float(se_x[k]) for k, n in enumerate(names)},
        correlation=np.asarray(corr[:n_fit, :n_fit]),
        time_offsets=offsets,
        time_offset_std_errors={k: float(se_x[n_fit + i]) for i, k in enumerate(problem.labels)} if offsets else {},
        loss_initial=float(outcome.history[0]["loss"]), loss_final=float(outcome.loss),
        loss_history=[float(h["loss"]) for h in outcome.history], history=history, iterations=int(outcome.iterations),
        converged=bool(outcome.converged), stop_reason=outcome.reason, criterion=outcome.criterion,
        step_se=float(outcome.step_se), relative_offset=float(outcome.relative_offset), stalls=int(outcome.stalls),
        uncertainty=uncertainty,
        n_forward=c["forward"], n_jacobian=c["jacobian"],
        n_gradient=c["gradient"], jacobian_cost=cj, gradient_cost=cg,
        n_simulations=problem.simulations(c["forward"], c["jacobian"], c["gradient"]), n_runs=problem.n_runs,
        method=method, warnings=warnings, condition_number=float(cond), wall_s=float(wall),
        runs=[{"label": p.label, "case": p.case.name, "kind": p.case.kind, "channels": list(p.channels),
               "excluded_channels": list(p.excluded), "window_s": [p.t_start, p.t_end]} for p in problem.preps],
        losses=problem.losses, predictions_initial=outcome.initial_predictions, predictions_final=outcome.predictions or {},
        measured={p.label: p.run for p in problem.preps}, problem=problem,
        timings={k: list(getattr(problem.counters, k)) for k in ("forward", "jacobian", "gradient")},
    )
