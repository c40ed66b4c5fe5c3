r"""A residual bootstrap of a finished calibration: refits on resampled noise, batched with ``vmap``.

The fitted model's residuals :math:`\hat r` (weighted, one record per run and channel) are
resampled by a block wild bootstrap (the dependent wild bootstrap of Shao 2010 with
block-constant Rademacher multipliers): each record is cut into blocks of its lag window, at
a random phase, and every block's residuals are multiplied by an independent random sign,
:math:`e^*_i = w_{b(i)} \hat r_i`.  The blocks keep the residuals' time correlation, and
every residual keeps its place in the record, so a residual whose size depends on where it
is keeps that dependence: a channel fitted against its expected recorded value
(:mod:`fpvjax.fit._rounding`) has residuals and Jacobian rows only near level crossings, and
moving blocks (Kunsch 1989), which carry residuals to other places, read 0.6 of the
sandwich's standard error there.  Replicate data are :math:`y^* = \hat x(\hat\theta) - e^*/a`.  Because the residual is linear in the data, a
replicate's residual is :math:`r^*(\theta) = r(\theta) - \hat r + e^*`, so each refit needs no
new data files:

* the first Gauss-Newton step from the optimum uses its Jacobian,
  :math:`\theta^*_1 = \hat\theta - J^+ e^*` (one Jacobian for all replicates);
* ``refine=True`` takes one more exact Gauss-Newton step at every :math:`\theta^*_1`, all
  replicates' Jacobians in one ``jax.vmap``-batched solve
  (:meth:`~._problem.CalibrationProblem.batched_jacobian`): ``n`` Jacobians, compiled once.

The spread of the :math:`\theta^*` is the bootstrap standard error; the result states the
cost in Jacobians, simulation-equivalents and wall time.  The time offsets are refitted with
the parameters (columns of the full Jacobian), not profiled.
"""

from __future__ import annotations

import time

import numpy as np

from ..fit import TIME_OFFSET_SCALE, CalibrationError, lag_window
from ..fit._uncertainty import lag_one_correlation


def _resample(r: np.ndarray, block_id: np.ndarray, lagged: np.ndarray, rng) -> np.ndarray:
    """One block-wild resample of the residual vector, record by record (module doc; masked rows stay 0)."""
    out = np.zeros_like(r)
    for b in np.unique(block_id):
        if b < 0:
            continue
        rows = np.flatnonzero(block_id == b)
        x = r[rows]
        n = rows.size
        length = lag_window(n, lag_one_correlation(x)) + 1 if lagged[rows[0]] else 1
        block = (np.arange(n) + rng.integers(0, length)) // length
        out[rows] = x * rng.choice((-1.0, 1.0), size=int(block[-1]) + 1)[block]
    return out


def bootstrap(result, n: int = 20, *, seed: int = 0, refine: bool = False) -> dict:
    """Bootstrap standard errors of a :class:`~._result.CalibrationResult` (module doc); also stored as ``result.bootstrap``.

    Args:
        result: a finished calibration (its ``problem`` attached).
        n: replicates (>= 5).
        seed: random seed of the resampling.
        refine: one more exact Gauss-Newton step per replicate (``n`` Jacobians in one batched solve).
    Returns:
        {"std_errors": {name: SI}, "replicates", "refine", "cost": {"jacobians", "simulations", "wall_s"},
        "values": {name: [replicate values]}}.
    """
    problem = result.problem
    if problem is None:
        raise CalibrationError("this result carries no problem to resimulate. Suggested solution: bootstrap the result "
                               "calibrate() returned.")
    if not (isinstance(n, int) and n >= 5):
        raise CalibrationError(f"n must be a whole number of replicates >= 5, got {n!r}.")
    t0 = time.perf_counter()
    x_hat = np.array([p.unconstrained(result.parameters[p.name]) for p in problem.parameters]
                     + ([result.time_offsets[k] / TIME_OFFSET_SCALE for k in problem.labels] if problem.fit_time_offset else []))
    # the fit's own compiled evaluation (offsets profiled: they come back at their fitted values)
    x_hat, r_hat, jac, _, ok = (problem.profiled_jacobian(x_hat, count=False) if problem.can_profile
                                else (x_hat, *problem.jacobian(x_hat, count=False)))
    if not ok:
        raise CalibrationError("the simulation fails at the fitted values: no bootstrap. Suggested solution: check the fit.")
    rng = np.random.default_rng(seed)
    pinv = np.linalg.pinv(jac, rcond=1e-12)
    noise = np.stack([_resample(r_hat, problem.block_id, problem.block_lagged, rng) for _ in range(n)])
    xs = x_hat[None, :] - noise @ pinv.T
    jacobians = 1  # the optimum's own
    if refine:
        r_b, j_b, ok_b = problem.batched_jacobian(xs)
        jacobians += n
        for i in range(n):
            if ok_b[i]:
                xs[i] = xs[i] - np.linalg.lstsq(j_b[i], r_b[i] - r_hat + noise[i], rcond=None)[0]
    values = {name: [float(problem.parameters[k].to_physical(xs[i, k])) for i in range(n)] for k, name in enumerate(problem.names)}
    cj = problem.counters.cost("jacobian")
    out = {"std_errors": {name: float(np.std(v, ddof=1)) for name, v in values.items()}, "replicates": n, "refine": bool(refine),
           "cost": {"jacobians": jacobians, "simulations": jacobians * cj * problem.n_runs if cj else None,
                    "wall_s": time.perf_counter() - t0},
           "values": values}
    result.bootstrap = out
    return out
