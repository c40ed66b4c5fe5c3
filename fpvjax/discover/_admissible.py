r"""What the data can support: physical ranges in the fits, significance, consistency across runs, the noise floor.

A workflow whose purpose is to name missing physics must never name physics the data
cannot support.  Four checks, each a number in the report:

* **Physical range, enforced by the transform.**  A candidate parameter :math:`p` with
  range :math:`[lo, hi]` (declared with its effect, :mod:`._library`) is fitted through
  calibration's bounded transform, :math:`p = lo + (hi - lo)\,\sigma(z)`
  (:class:`BoundedView`): no iterate ever leaves the range.  The screen works in the
  problem's linear coordinates (:math:`p = s\,u`, exact columns at the neutral value,
  which is often the range's edge), the full fits in :math:`z`.
* **Supported** (:func:`verdict`): a fit that ends at the edge of its range (within
  ``EDGE`` typical sizes of a bound) or whose value is not significant
  (:math:`|p| < 2\,\mathrm{SE}`) is "not supported by the data" and is not added.
* **Consistency** (:func:`consistency`): a physical effect has one value for every run.
  The candidate is also fitted on each training run alone (its parameters and that run's
  time offset); :math:`\chi^2 = \sum_k (p_k - \bar p)^2 / \mathrm{SE}_k^2`, :math:`\bar p` the
  inverse-variance mean, on :math:`R - 1` degrees of freedom per parameter; a term that fits
  unrelated structure takes a different value on every run.
* **Noise floor** (:func:`noise_floor`): the held-out error a perfect model would leave,
  estimated from the records alone: per channel the sensor noise variance from third
  differences, :math:`\hat\sigma^2 = \overline{(\Delta^3 y)^2}/20` (white noise:
  :math:`\mathrm{Var}\,\Delta^3 e = 20\sigma^2`; a smooth signal at frequency :math:`f`
  sampled at :math:`f_s` leaks :math:`(2\sin \pi f/f_s)^6` of its variance, 4e-6 for a 1 Hz
  wave at 50 Hz), with samples beyond 6 robust deviations (a snatch transient) left out;
  then weighted as the residual is, :math:`\mathrm{floor}^2 = \sum a^2 \hat\sigma^2`.
  A record whose signal itself has content near the sampling rate (a rope tension ringing
  after every snatch) leaks much more: measured 2-9 times the sensor noise on the tension
  channels of a drag-damped WR3.  So the floor is tightened with the same estimate taken on
  the current model's held-out residual, channel by channel, whenever the model changes
  (both are upper bounds; the smaller is kept): a model that reproduces the ringing removes
  it from its residual, and at the true model the residual is the noise itself.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from ..calibrate._noise import difference_noise

#: A fitted value within this many typical sizes of a bound is "at the edge of its range".
EDGE = 0.02
#: Significance: |value| >= SIGNIFICANCE standard errors.
SIGNIFICANCE = 2.0


def _sigmoid(z):
    return 1.0 / (1.0 + np.exp(-np.asarray(z, dtype=float)))


class BoundedView:
    """A discovery problem seen through the bounded transform of some of its candidate parameters.

    Entries ``bounded`` {index: (lo, hi)} of the vector are ``z`` with ``p = lo + (hi - lo) sigmoid(z)``
    (the problem's own coordinate is linear, ``p = scale * u``); every other entry is the problem's.  It
    offers what the fits call (``jacobian``, ``forward``, ``sensitivity``, ``values``, ``derivative``) with the
    chain rule applied, and passes everything else through, so the problem's compiled solves are reused.
    """

    def __init__(self, problem, bounded: dict):
        self.problem = problem
        self.bounded = {int(i): (float(lo), float(hi)) for i, (lo, hi) in bounded.items()}

    def __getattr__(self, name):
        return getattr(self.problem, name)

    def _scale(self, i) -> float:
        return float(self.problem.params[i].scale)

    def to_problem(self, xz) -> np.ndarray:
        x = np.array(xz, dtype=float)
        for i, (lo, hi) in self.bounded.items():
            x[i] = (lo + (hi - lo) * float(_sigmoid(xz[i]))) / self._scale(i)
        return x

    def from_problem(self, x, margin: float = 1e-6) -> np.ndarray:
        """z of a problem vector (a value on or beyond a bound is moved ``margin`` of the range inside)."""
        z = np.array(x, dtype=float)
        for i, (lo, hi) in self.bounded.items():
            f = (float(x[i]) * self._scale(i) - lo) / (hi - lo)
            f = min(max(f, margin), 1.0 - margin)
            z[i] = math.log(f / (1.0 - f))
        return z

    def dudz(self, xz, i) -> float:
        lo, hi = self.bounded[i]
        s = float(_sigmoid(xz[i]))
        return (hi - lo) * s * (1.0 - s) / self._scale(i)

    def jacobian(self, xz, k: int, columns=None):
        r, jac, sim, ok = self.problem.jacobian(self.to_problem(xz), k, columns)
        jac = np.array(jac)
        for i in self.bounded:
            jac[:, i] *= self.dudz(xz, i)
        return r, jac, sim, ok

    def forward(self, xz, k: int, columns=None):
        return self.problem.forward(self.to_problem(xz), k, columns)

    def sensitivity(self, xz, k: int, columns=None):
        """The simulation (and its sensitivity in the problem's own coordinates) at ``xz``: for offset profiling."""
        return self.problem.sensitivity(self.to_problem(xz), k, columns)

    def values(self, xz, names=None) -> dict:
        return self.problem.values(self.to_problem(xz), names)

    def derivative(self, xz, i: int) -> float:
        d = self.problem.derivative(self.to_problem(xz), i)
        return d * self.dudz(xz, i) if i in self.bounded else d


def candidate_bounds(problem, indices) -> dict:
    """{index: (lo, hi)} physical ranges of candidate parameters ``indices`` of ``problem``."""
    from ._library import admissible_range

    return {i: admissible_range(problem.names[i], problem.array) for i in indices}


def start_inside(problem, bounds: dict, x, *, fraction: float = 0.25) -> np.ndarray:
    """``x`` with every bounded entry moved inside its range: an estimate within ``fraction`` of the typical size
    of a bound (or beyond it) starts ``fraction`` typical sizes inside, so the fit can move both ways."""
    x = np.array(x, dtype=float)
    for i, (lo, hi) in bounds.items():
        s = problem.params[i].scale
        p = float(x[i]) * s
        margin = min(fraction * s, 0.25 * (hi - lo))
        x[i] = min(max(p, lo + margin), hi - margin) / s
    return x


def verdict(value: float, std_error: float | None, bounds: tuple, typical: float) -> dict:
    """``{"supported": bool, "reason": str, "edge": bool, "significance": |value| / SE (None: SE 0)}`` of one fitted
    parameter."""
    lo, hi = bounds
    edge = min(value - lo, hi - value) < EDGE * typical
    se = std_error if std_error is not None and math.isfinite(std_error) else math.inf
    z = abs(value) / se if se > 0 else math.inf
    if edge:
        side = "lower" if value - lo < hi - value else "upper"
        reason = f"at the {side} edge of its physical range [{lo:.3g}, {hi:.3g}]"
    elif z < SIGNIFICANCE:
        reason = f"not significant (|value| = {z:.2f} standard errors < {SIGNIFICANCE:g})"
    else:
        reason = f"inside its range, {z:.1f} standard errors from 0"
    return {"supported": (not edge) and z >= SIGNIFICANCE, "reason": reason, "edge": bool(edge),
            "significance": z if math.isfinite(z) else None}


def consistency(per_run: dict) -> dict:
    """Chi-square test that per-run values agree (module doc).

    Args:
        per_run: {run label: {parameter: (value, std_error)}}.
    Returns:
        ``{"chi2", "dof", "p_value", "mean": {param: inverse-variance mean}, "per_run": ...}`` (p = 1 with one run).
    """
    runs = list(per_run)
    params = sorted({p for v in per_run.values() for p in v})
    chi2, dof, means = 0.0, 0, {}
    for p in params:
        vals = np.array([per_run[r][p][0] for r in runs if p in per_run[r]], dtype=float)
        se = np.array([per_run[r][p][1] for r in runs if p in per_run[r]], dtype=float)
        ok = np.isfinite(vals) & np.isfinite(se) & (se > 0)
        if ok.sum() < 2:
            continue
        w = 1.0 / se[ok] ** 2
        mean = float(np.sum(w * vals[ok]) / np.sum(w))
        means[p] = mean
        chi2 += float(np.sum(w * (vals[ok] - mean) ** 2))
        dof += int(ok.sum()) - 1
    p_value = float(stats.chi2.sf(chi2, dof)) if dof > 0 else 1.0
    return {"chi2": chi2, "dof": dof, "p_value": p_value, "mean": means,
            "per_run": {r: {p: {"value": v[0], "std_error": v[1]} for p, v in d.items()} for r, d in per_run.items()}}


def spread_verdict(cons: dict) -> dict:
    """Whether an effect whose per-run values disagree (:func:`consistency`) still stands on their spread.

    Each parameter's inverse-variance mean gets the standard error the runs' scatter shows, the fits' own scaled by
    the Birge ratio sqrt(chi2 / dof) where that exceeds 1 (what metrology does with inconsistent measurements of one
    quantity); the effect stands when every parameter keeps one sign on every run and its mean is at least
    :data:`SIGNIFICANCE` of those standard errors from zero.  A term fitting structure that differs from run to run
    fails it (its values change sign, or scatter about zero); a real effect whose per-run standard errors are too
    small (a second effect's correlated share of each run, a model error common to the runs) passes it.

    Returns ``{"stands": bool, "birge": ratio, "per_parameter": {p: {"mean", "std_error", "significance",
    "one_sign"}}, "reason": str}``.
    """
    birge = math.sqrt(cons["chi2"] / cons["dof"]) if cons["dof"] > 0 else 1.0
    per, stands, why = {}, bool(cons["mean"]), []
    for p, mean in cons["mean"].items():
        rows = [v for v in cons["per_run"].values() if p in v]
        vals = np.array([r[p]["value"] for r in rows], dtype=float)
        se = np.array([r[p]["std_error"] for r in rows], dtype=float)
        ok = np.isfinite(vals) & np.isfinite(se) & (se > 0)
        se_mean = math.sqrt(1.0 / float(np.sum(1.0 / se[ok] ** 2))) * max(birge, 1.0)
        z = abs(mean) / se_mean if se_mean > 0 else math.inf
        one_sign = bool(np.all(vals[ok] > 0) or np.all(vals[ok] < 0))
        per[p] = {"mean": mean, "std_error": se_mean, "significance": z, "one_sign": one_sign}
        if not one_sign:
            stands = False
            why.append(f"{p} changes sign between runs")
        elif z < SIGNIFICANCE:
            stands = False
            why.append(f"{p} is {z:.2f} spread-scaled standard errors from 0 (< {SIGNIFICANCE:g})")
    reason = ("; ".join(why) if why else
              f"one sign on every run and significant with the standard errors scaled by the runs' spread (Birge ratio "
              f"{birge:.2g})")
    return {"stands": stands, "birge": birge, "per_parameter": per, "reason": reason}


def noise_floor(problem, runs=None, residuals=None) -> dict:
    """The held-out error a perfect model would leave on ``runs`` (default the held-out runs; module doc).

    ``residuals`` ({run: residual vector}, e.g. a held-out evaluation's): each channel's noise is then also estimated
    from the third differences of the model's residual there, and the smaller of the two estimates is kept.  Both
    are upper bounds (noise plus the part of a signal's high-frequency content the differences let through); a
    model that reproduces the content, e.g. a rope tension's ringing after each snatch, removes it from its residual.

    Returns ``{"error": floor of the normalised RMS error, "per_channel": {"run:channel": sigma / spread},
    "tightened": channels where the residual's estimate was the smaller}``.
    """
    runs = (problem.holdout_runs or problem.train_runs) if runs is None else list(runs)
    total, per, tightened = 0.0, {}, []
    for k in runs:
        kern = problem.kernels[k]
        res, row0 = (None if residuals is None or k not in residuals else np.asarray(residuals[k])), 0
        for s, idx in enumerate(kern.streams):
            a, y = np.asarray(kern.a[s]), np.asarray(kern.y[s])
            rows = res[row0: row0 + a.size].reshape(a.shape) if res is not None else None
            row0 += a.size
            for row, c in enumerate(idx):
                good = a[row] > 0
                if good.sum() < 16:
                    continue
                sigma = difference_noise(y[row][good])
                if not math.isfinite(sigma):
                    continue
                name = kern.channels[c]
                if rows is not None:  # the residual is a (model - data): back to the record's units
                    from_residual = difference_noise(rows[row][good] / a[row][good])
                    if math.isfinite(from_residual) and from_residual < sigma:
                        sigma = from_residual
                        tightened.append(f"{problem.labels[k]}:{name}")
                total += float(np.sum(a[row][good] ** 2)) * sigma**2
                per[f"{problem.labels[k]}:{name}"] = sigma / problem.preps[k].scale[name]
    return {"error": math.sqrt(total), "per_channel": per, "tightened": tightened}


def gap_closed(before: float, after: float, floor: float) -> float:
    """Fraction of the gap between the held-out error and the noise floor an addition closes."""
    gap = before - floor
    return (before - after) / gap if gap > 0 else 0.0
