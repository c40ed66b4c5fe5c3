r"""Fits of a subset of the discovery vector, held-out errors, information criteria.

A fit frees some entries of the vector ``x`` of a :class:`~._problem.DiscoveryProblem`
(base parameters, the chosen effects' parameters, the training runs' time offsets)
and runs calibration's Levenberg-Marquardt (:func:`fpvjax.fit.levenberg_marquardt`) on
them, with the training runs' time offsets profiled out (variable projection: each
simulation gets each run's best offset, a grid of +-``OFFSET_SPAN`` around the fit's start
offset then Gauss-Newton on the interpolation, :func:`fpvjax.fit.best_offset`) and step
extension on.  Broyden's forward-only trials are off here: a discovery evaluation always
computes the full sensitivity (:meth:`~._problem.DiscoveryProblem.sensitivity`), so a
forward costs what a Jacobian does and an updated Jacobian would only be a worse one.
Standard errors come from calibration's Gauss-Newton sandwich (:func:`fpvjax.fit.covariance`,
per run and channel, with its lag window for time-correlated residuals).  Every Jacobian is the full one (all
candidates' columns), so the last one of a fit is the screening matrix of the next step.

Held-out error: each held-out run keeps the model's parameters but gets its own time
offset (a nuisance of the recording, fitted by Gauss-Newton on the interpolation alone,
no extra simulation); the error is :math:`\sqrt{\sum r^2}` over the held-out rows, the
normalised RMS error averaged over held-out channels.

Information criterion: the likelihood of the residuals the fit minimises (each channel
normalised by its spread and weighted equally, so one common variance, profiled out),
:math:`\mathrm{BIC} = N \ln(\sum r^2 / N) + k \ln N` with the :math:`k` freed model
parameters (the offsets are the same in every comparison).  A per-channel variance would
let the many motion channels veto an effect that fixes the tensions while the other
missing effect still spoils the motions.  The BIC assumes white residuals; because a
missing effect leaves correlated residuals, acceptance also asks for a held-out gain
(:mod:`._workflow`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..fit import TIME_OFFSET_SCALE, best_offset, covariance, levenberg_marquardt, residual
from ..sim import SimulationError
from ._admissible import BoundedView, candidate_bounds, start_inside

LOG = logging.getLogger("fpvjax.discover")


class _Subset:
    """The optimiser's problem interface (:mod:`fpvjax.fit._lm`) over the freed entries ``active`` of the discovery vector.

    The freed entries are ordered model parameters first, then time offsets (``order``), so that
    the offsets trail as the profiled optimiser expects.
    """

    logger = LOG

    def __init__(self, problem, active, x_full, runs):
        self.p = problem
        model = [i for i in active if i < problem.n_params]
        offsets = [i for i in active if i >= problem.n_params]
        self.active = model + offsets
        self.x_full = np.array(x_full, dtype=float)
        self.runs = list(runs)
        self.n_runs = len(offsets)
        self.can_profile = sorted(offsets) == sorted(problem.offset_index(k) for k in self.runs)
        self.centers = {k: float(self.x_full[problem.offset_index(k)]) * TIME_OFFSET_SCALE for k in self.runs}
        self.model_columns = tuple(model)  # the sensitivities a fit needs: its freed model entries only
        self.last = None

    def full(self, xs):
        x = self.x_full.copy()
        x[self.active] = xs
        return x

    def _columns(self, k):
        """Column of run k's Jacobian (P + 1 wide) feeding each full-vector entry (-1: none)."""
        p = self.p
        return [i if i < p.n_params else (p.n_params if i == p.offset_index(k) else -1) for i in range(p.n_params + len(p.preps))]

    def jacobian(self, xs):
        x = self.full(xs)
        rows, jacs, ok = [], [], True
        for k in self.runs:
            r, jk, _, okk = self.p.jacobian(x, k, self.model_columns)
            ok = ok and okk
            cols = self._columns(k)
            full = np.zeros((r.size, len(cols)))
            for i, c in enumerate(cols):
                if c >= 0:
                    full[:, i] = jk[:, c]
            rows.append(r)
            jacs.append(full)
        r, jac = np.concatenate(rows), np.concatenate(jacs)
        self.last = (x, r, jac)
        return r, jac[:, self.active], {}, ok

    def forward(self, xs):
        x = self.full(xs)
        out = [self.p.forward(x, k, self.model_columns) for k in self.runs]
        return np.concatenate([o[0] for o in out]), {}, all(o[2] for o in out)

    def profiled(self, xs):
        """``xs`` with every run's offset at its best for the simulation at the model entries of ``xs``."""
        x = self.full(xs)
        for k in self.runs:
            sim, _, _, ok = self.p.sensitivity(x, k, self.model_columns)
            if ok:
                tau = _best_offset(sim, self.p.kernels[k], jnp.asarray(self.centers[k]), OFFSET_SPAN, OFFSET_POINTS)
                x[self.p.offset_index(k)] = float(tau) / TIME_OFFSET_SCALE
        return x[self.active]

    def profiled_forward(self, xs):
        xs = self.profiled(xs)
        return (xs, *self.forward(xs))

    def profiled_jacobian(self, xs):
        xs = self.profiled(xs)
        return (xs, *self.jacobian(xs))

    def values(self, xs):
        x = self.full(xs)
        return self.p.values(x, [self.p.names[i] for i in self.active if i < self.p.n_params])


@dataclass
class Fit:
    """A finished fit (training runs).

    Attributes:
        x: full discovery vector at the optimum; active: freed entries.
        residuals, jacobian: training residuals and full Jacobian (all entries of x) at x.
        block_id: residual block (run, channel) per row.
        loss: sum of squared residuals; bic: information criterion; n_model_params: freed model parameters.
        values, std_errors: {name: SI} of the freed model parameters; offsets: {run: s}.
        warnings: identifiability warnings; iterations; converged: the Gauss-Newton step fell below the tolerance
            in standard errors (:mod:`fpvjax.fit._lm`); stop_reason: what stopped it; step_se: the final
            Gauss-Newton step's largest entry [standard errors]; restarted: a per-run fit that a restart from the
            other runs' consensus moved to a lower loss (:func:`~._consensus.consensus_restarts`).
    """

    x: np.ndarray
    active: list
    residuals: np.ndarray
    jacobian: np.ndarray
    block_id: np.ndarray
    loss: float
    bic: float
    n_model_params: int
    values: dict = field(default_factory=dict)
    std_errors: dict = field(default_factory=dict)
    offsets: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    iterations: int = 0
    converged: bool = True
    stop_reason: str = ""
    step_se: float = math.nan
    restarted: bool = False
    full_jacobian: bool = True

    def refresh_jacobian(self, problem) -> None:
        """Replace a fit's Jacobian, whose columns are those of its freed entries only (the others zero), by the one
        along every entry at the same point (for screening the next candidates)."""
        if self.full_jacobian:
            return
        sub = _Subset(problem, self.active, self.x, problem.train_runs)
        sub.model_columns = None
        r, _, _, _ = sub.jacobian(self.x[sub.active])
        if r.size != self.residuals.size:
            raise ValueError("refresh_jacobian: the fit was not on the problem's training runs")
        self.jacobian = sub.last[2]
        self.full_jacobian = True

    @property
    def error(self) -> float:
        return math.sqrt(self.loss)


def information(residuals, block_id, k: int) -> float:
    """BIC of the fitted (normalised, channel-weighted) residuals with one common variance (module doc)."""
    r = residuals[block_id >= 0]
    return float(r.size * math.log(max(float(r @ r) / r.size, 1e-300)) + k * math.log(r.size))


def fit(problem, active, x_start, *, max_iterations: int = 8, step_tolerance: float = 0.1, progress: bool = False,
        runs=None) -> Fit:
    """Levenberg-Marquardt over the entries ``active`` of the discovery vector, from ``x_start``, on ``runs``
    (default the training runs); the runs' offsets profiled out when they are all freed (module doc).

    It stops as calibration does (:mod:`fpvjax.fit._lm`): converged when the Gauss-Newton step is below
    ``step_tolerance`` standard errors in every freed parameter."""
    runs = problem.train_runs if runs is None else list(runs)
    x_start = np.array(x_start, dtype=float)
    sub = _Subset(problem, active, x_start, runs)
    if not sub.can_profile:  # some offsets fixed, or freed for other runs: search the freed ones once, then fit jointly
        for k in runs:
            if problem.offset_index(k) in active:
                _, sim, ok = problem.forward(x_start, k, sub.model_columns)
                if ok:
                    i = problem.offset_index(k)
                    tau, _ = _offset_gauss_newton(sim, jnp.asarray(x_start[i] * TIME_OFFSET_SCALE), problem.kernels[k])
                    x_start[i] = float(tau) / TIME_OFFSET_SCALE
        sub = _Subset(problem, active, x_start, runs)
    out = levenberg_marquardt(sub, x_start[sub.active], max_iterations=max_iterations, step_tolerance=step_tolerance,
                              progress=progress, profile=sub.can_profile, extend=True)
    x = sub.full(out.x)
    if sub.last is None or not np.array_equal(sub.last[0], x):
        sub.jacobian(out.x)
    _, r, jac = sub.last
    result = finish(problem, x, sub.active, r, jac, iterations=out.iterations, runs=runs)
    result.converged, result.stop_reason, result.step_se = bool(out.converged), out.reason, out.step_se
    result.full_jacobian = False  # the columns of the freed entries only
    return result


def bounded_fit(problem, active, x, bounded, iterations: int, progress: bool = False, runs=None, fresh=()):
    """A fit of entries ``active`` from the problem vector ``x`` with the candidate entries ``bounded`` fitted through
    their bounded transforms (entries ``fresh``, just added, are first moved inside their ranges); returned in the
    problem's own coordinates (x, Jacobian columns), values and standard errors physical."""
    bounds = candidate_bounds(problem, list(bounded))
    view = BoundedView(problem, bounds)
    x = start_inside(problem, {i: bounds[i] for i in fresh}, x)
    f = fit(view, list(active), view.from_problem(x), max_iterations=iterations, progress=progress, runs=runs)
    z = f.x
    jac = np.array(f.jacobian)
    for i in bounds:
        d = view.dudz(z, i)
        if d > 1e-300:
            jac[:, i] /= d
    f.x, f.jacobian = view.to_problem(z), jac
    return f


def finish(problem, x, active, r, jac, iterations: int = 0, runs=None) -> Fit:
    """A :class:`Fit` (standard errors, BIC) at ``x`` from its residuals and full Jacobian on ``runs``."""
    runs = problem.train_runs if runs is None else list(runs)
    blocks = np.concatenate([problem.block_id[k] for k in runs])
    names = [problem.names[i] if i < problem.n_params else f"time_offset[{problem.labels[i - problem.n_params]}]"
             for i in active]
    # every row is a time series (run, channel, time order): Newey-West lags per channel, as calibration does
    cov, _, warnings, _ = covariance(jac[:, active], r, blocks, names, lagged=np.ones(r.size, bool))
    se = np.sqrt(np.abs(np.diag(cov)))
    model_idx = [i for i in active if i < problem.n_params]
    values = problem.values(x, [problem.names[i] for i in model_idx])
    errors = {problem.names[i]: float(se[active.index(i)] * abs(problem.derivative(x, i))) for i in model_idx}
    offsets = {problem.labels[k]: float(x[problem.offset_index(k)] * TIME_OFFSET_SCALE) for k in runs}
    loss = float(r @ r)
    return Fit(x=np.asarray(x), active=list(active), residuals=r, jacobian=jac, block_id=blocks, loss=loss,
               bic=information(r, blocks, len(model_idx)), n_model_params=len(model_idx), values=values, std_errors=errors,
               offsets=offsets, warnings=warnings, iterations=iterations)


def second_start(problem, current, extra, refined, iterations: int, progress: bool = False):
    """Refit a candidate from its typical size when its fit stayed near neutral; keep the lower training loss.

    Coulomb-like effects have a spurious minimum near zero: in the reference situation, friction fitted from its
    linearised estimate stopped at 0.38 mN (training error 0.194), while from the library's typical size (1 mN)
    it reached 1.47 mN of the hidden 1.5 (training 0.048) in three iterations.  So a candidate whose fitted
    parameters are all smaller than their typical sizes (``EffectSpec.scales``) is fitted once more from those
    sizes (positive), and the better of the two fits is the candidate's.
    """
    names = [problem.names[i] for i in extra]
    if not all(abs(refined.values[n]) < problem.params[i].scale for n, i in zip(names, extra)):
        return refined
    x = current.x.copy()
    for i in extra:
        x[i] = 1.0  # linear candidate parameters: p = scale * u, so u = 1 is the typical size
    try:
        far = fit(problem, current.active + extra, x, max_iterations=iterations, progress=progress)
    except SimulationError:
        return refined
    LOG.info("name: %s refitted from its typical size: training error %.4g (from the linearised estimate %.4g)",
             names[0].split(".")[1], far.error, refined.error)
    return far if far.loss < refined.loss else refined


def fit_on(problem, current, iterations: int, progress: bool = False):
    """Fit on a model whose fit stopped at its iteration limit (one more round of ``iterations``).

    Every candidate is judged against the current model: left unconverged, each candidate's full fit would also
    finish the current model's fit and claim that gain as its own (seen after a drop: every candidate "won"
    8 % by finishing the drag coefficient's fit).
    """
    if current.converged:
        return current
    LOG.info("fit: the current model stopped at its iteration limit; fitted on for %d more", iterations)
    more = fit(problem, current.active, current.x, max_iterations=iterations, progress=progress)
    return more if more.loss < current.loss else current


#: Time offsets searched on a grid of +-OFFSET_SPAN [s] around the current one before any fit: sharp rope
#: tension transients (snatch ringing at the ropes' ~15 Hz) make the loss in the offset multimodal, and a
#: model missing an effect can pull a gradient fit of the offset into a neighbouring basin.
OFFSET_SPAN = 0.05


#: Grid points of that search (0.5 ms apart).
OFFSET_POINTS = 201

_best_offset = eqx.filter_jit(best_offset)


@eqx.filter_jit
def _offset_gauss_newton(sim, tau, kernel):
    """(best offset within +-OFFSET_SPAN of ``tau`` [s], the run's residual there) for a grid simulation."""
    tau = best_offset(sim, kernel, tau, OFFSET_SPAN, OFFSET_POINTS)
    return tau, residual(sim, tau, kernel)


@dataclass
class Heldout:
    """Held-out evaluation at one model: error, per-run residuals, offsets, simulations."""

    error: float
    residuals: dict
    offsets: dict
    sims: dict
    x: np.ndarray


def heldout(problem, x, runs=None) -> Heldout:
    """Held-out error of the model at ``x``, each run with its own fitted offset (module doc)."""
    runs = problem.holdout_runs if runs is None else runs
    x = np.array(x, dtype=float)
    total, res, offsets, sims = 0.0, {}, {}, {}
    for k in runs:
        _, sim, ok = problem.forward(x, k, ())  # no sensitivity needed: the fits' narrow kernel, not the full one
        if not ok:
            raise SimulationError(f"the held-out run {problem.labels[k]!r} cannot be simulated with the fitted model. "
                                  "Suggested solution: check the fitted values for unphysical numbers.")
        tau, r = _offset_gauss_newton(sim, jnp.asarray(x[problem.offset_index(k)] * TIME_OFFSET_SCALE), problem.kernels[k])
        x[problem.offset_index(k)] = float(tau) / TIME_OFFSET_SCALE
        r = np.asarray(r)
        total += float(r @ r)
        res[k], offsets[problem.labels[k]], sims[k] = r, float(tau), sim
    return Heldout(error=math.sqrt(total) if runs else math.nan, residuals=res, offsets=offsets, sims=sims, x=x)
