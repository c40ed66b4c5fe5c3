r"""What the noise in the fitted data is, and so what the standard errors can claim (host side).

The standard errors (:func:`fpvjax.fit.covariance`) are a Newey-West sandwich whose lag
window follows each channel's residual correlation; this module names the three sources of
correlated or non-Gaussian error a calibration meets and reports them with the result:

* **time correlation** - per channel record the lag-one residual autocorrelation
  :math:`\rho`, the lag window used and the effective sample size :math:`n (1-\rho)/(1+\rho)`;
* **quantisation** - a channel recorded in steps :math:`q` (a load cell's resolution) carries
  a rounding error of variance :math:`q^2/12`, white only when the signal moves by more than
  :math:`q` between samples; a channel whose rounding is at least ``QUANTISED_SHARE`` of its
  residual variance is listed with its step and share (its errors are correlated over the
  samples the signal takes to cross a step, which the lag window then has to carry); where
  the noise under the rounding is below a step, the calibration compares the model with the
  channel's expected recorded value (:mod:`fpvjax.fit._rounding`, ``calibrate(rounding=True)``,
  the default) and the entry says so, with the noise it estimated;
* **the simulation grid** - the simulation is interpolated onto the measured times (cubic
  convolution from ``grid_rate``), not the data resampled, so the data's noise is untouched;
  the interpolation error is a deterministic model error (:mod:`fpvjax.calibrate._residuals`:
  1e-4 of a channel's spread at 400 Hz) and is reported as the grid rate used.
"""

from __future__ import annotations

import math

import numpy as np

from ..fit._rounding import DITHERED

#: Share of a channel's residual variance above which its rounding (q^2/12) is reported.
QUANTISED_SHARE = 0.05


def quantisation_step(y: np.ndarray) -> float:
    """The recording step of ``y`` (the smallest spacing of its distinct values when they sit on a lattice, else 0)."""
    values = np.unique(y[np.isfinite(y)])
    if values.size < 3 or values.size > 0.5 * y.size:
        return 0.0
    gaps = np.diff(values)
    q = float(gaps.min())
    if q <= 0 or not np.allclose(gaps / q, np.round(gaps / q), atol=1e-3):
        return 0.0
    return q


def difference_noise(y, order: int = 3) -> float:
    """Noise standard deviation of a uniformly sampled record ``y`` from its ``order``-th differences.

    A smooth signal sampled finely leaves almost nothing in its third differences, and white noise of
    variance s^2 leaves C(6, 3) s^2 = 20 s^2, so the estimate is an upper bound: noise plus whatever high-frequency
    content of the signal the differences let through.  Outliers beyond 6 robust deviations are dropped."""
    y = np.asarray(y, dtype=float)
    if y.size < order + 8:
        return math.nan
    d = np.diff(y, n=order)
    norm = math.comb(2 * order, order)
    robust = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    if robust > 0:
        d = d[np.abs(d) <= 6.0 * robust]
    return math.sqrt(float(np.mean(d**2)) / norm)


#: Periods tried by :func:`periodic_noise`, in wave periods: a snatching rope's response is often period-doubled.
SUBHARMONICS = (1, 2, 3, 4)


def periodic_noise(t, y, period: float, subharmonics=SUBHARMONICS):
    """Noise standard deviation of a record of a steady response to a regular wave of ``period`` [s].

    For each k in ``subharmonics``: the least-squares fit of a Fourier series of period k T with every harmonic below
    the record's Nyquist frequency, plus slow cosines over the record (a start-up transient, below half the wave
    frequency); the residual's variance over its n - p degrees of freedom estimates the noise's without bias when the
    response is k T-periodic.  The smallest over k is returned (the record's k), or nan where no k leaves at least
    max(32, n / 4) degrees of freedom.  Like :func:`difference_noise` an upper bound (noise plus what is neither
    periodic nor slow), and the tighter one where the response has sharp features: a rope's snatches and ringing
    pass through third differences as if they were noise, but repeat from period to period.

    ``y`` is one record (n,) or several on the same times (n, m), fitted together (one factorisation per k):
    a float, or one value per column.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    ys = y.reshape(y.shape[0], -1)
    n = ys.shape[0]
    best = np.full(ys.shape[1], np.nan)
    if n >= 64 and period > 0:
        rate = 1.0 / float(np.median(np.diff(t)))
        span = float(t[-1] - t[0])
        slow = [np.cos(math.pi * j * (t - t[0]) / span) for j in range(1, int(span / period) + 1)] if span > 0 else []
        for k in subharmonics:
            harmonics = int(math.floor(0.5 * rate * k * period - 1e-9))
            if n - (1 + len(slow) + 2 * harmonics) < max(32, n // 4):
                continue
            w = 2.0 * math.pi / (k * period)
            phase = np.outer(t, w * np.arange(1, harmonics + 1))
            basis = np.concatenate([np.ones((n, 1)), np.stack(slow, axis=1) if slow else np.zeros((n, 0)),
                                    np.cos(phase), np.sin(phase)], axis=1)
            # the residual off the span of an orthonormal basis q of the columns: n - p degrees of freedom whatever the
            # basis's rank (aliased harmonics), so the estimate stays unbiased
            q = np.linalg.qr(basis)[0]
            r = ys - q @ (q.T @ ys)
            sigma = np.sqrt(np.sum(r * r, axis=0) / (n - basis.shape[1]))
            best = np.fmin(best, sigma)
    return float(best[0]) if y.ndim == 1 else best


def channel_noises(prep) -> dict:
    """{channel: noise standard deviation} of a prepared run: :func:`difference_noise`, or :func:`periodic_noise`
    where the run is a regular wave's and that is smaller (both are upper bounds).  Channels on the same sample
    times are folded together."""
    sigma = {c: difference_noise(prep.y[c][prep.mask[c]]) for c in prep.channels}
    case = getattr(prep, "case", None)
    if case is None or getattr(case, "kind", None) != "regular" or not hasattr(prep, "t"):
        return sigma
    groups: dict = {}
    for c in prep.channels:
        times = prep.t[c][prep.mask[c]]
        groups.setdefault((times.size, hash(times.tobytes())), (times, []))[1].append(c)
    for times, names in groups.values():
        periodic = periodic_noise(times, np.stack([prep.y[c][prep.mask[c]] for c in names], axis=1), case.wave_period)
        for c, p in zip(names, periodic):
            if math.isfinite(p) and not p >= sigma[c]:
                sigma[c] = float(p)
    return sigma


def noise_floor_loss(problem) -> float:
    """The time loss a perfect model would leave on ``problem``'s records: sum over runs and channels of
    (weight / total weight) (sigma / scale)^2, with each channel's noise sigma from :func:`channel_noises`
    (an upper bound, so the floor is one too).  The time loss normalises each channel by its samples, weight and
    scale the same way (:meth:`~._problem.CalibrationProblem._build_group`).  Channels too short for the
    estimate count nothing."""
    total, weight = 0.0, problem._total_weight
    for prep in problem.preps:
        for c, sigma in channel_noises(prep).items():
            if math.isfinite(sigma) and prep.scale[c] > 0:
                total += prep.weight[c] / weight * (sigma / prep.scale[c]) ** 2
    return total


def _decode(problem, block: int) -> tuple:
    """(loss kind, channel, run label) of a residual block id (:meth:`CalibrationProblem._build_group`)."""
    run = block % problem.n_runs
    rest = block // problem.n_runs
    channel = problem._all_channels[rest % len(problem._all_channels)]
    return problem.losses[rest // len(problem._all_channels)][0], channel, problem.labels[run]


def uncertainty_report(problem, predictions: dict, diagnostics: dict) -> tuple[dict, list]:
    """(the result's ``uncertainty`` dict, extra warnings) from the covariance's ``diagnostics`` and the final predictions."""
    channels = []
    for b in diagnostics.get("blocks", []):
        _, channel, label = _decode(problem, b["block"])
        channels.append({"run": label, "channel": channel, "samples": b["n"], "lag1_correlation": round(b["rho"], 4),
                         "lag_window": b["lag"], "effective_samples": round(b["effective_n"], 1)})
    quantised, warnings = [], []
    rounding = {(r["run"], r["channel"]): r for r in problem.rounding}
    for prep in problem.preps:
        for c in prep.channels:
            m = prep.mask[c]
            q = quantisation_step(prep.y[c][m])
            if not q or prep.label not in predictions or c not in predictions[prep.label]:
                continue
            resid = predictions[prep.label][c][1][m] - prep.y[c][m]
            var = float(np.var(resid))
            share = (q * q / 12.0) / var if var > 0 else np.inf
            r = rounding.get((prep.label, c), {})
            if share >= QUANTISED_SHARE or r.get("modelled"):
                quantised.append({"run": prep.label, "channel": c, "step": q, "rounding_share": round(float(share), 4),
                                  "modelled": bool(r.get("modelled")), "noise_steps": r.get("relative_noise")})
    # a channel whose noise under the rounding is a step or more is dithered: its rounding is white noise
    unmodelled = [x for x in quantised if not x["modelled"] and not (x["noise_steps"] or 0.0) >= DITHERED]
    if unmodelled:
        worst = max(unmodelled, key=lambda x: x["rounding_share"])
        warnings.append(f"{len(unmodelled)} channel(s) are quantised coarsely against their residuals (worst {worst['channel']} "
                        f"of {worst['run']}: steps of {worst['step']:.3g}, {100 * worst['rounding_share']:.0f} % of its "
                        "residual variance); their rounding errors are correlated in time and carried by the lag window.")
    report = {
        "method": "Newey-West sandwich (Bartlett weights; per channel lag window max(Newey-West 1994, Andrews 1991 AR(1)))",
        "effective_samples": round(float(diagnostics.get("effective_n", 0.0)), 1),
        "undetermined": list(diagnostics.get("undetermined", [])),
        "grid_rate_hz": problem.grid_rate,
        "channels": channels,
        "quantised_channels": quantised,
    }
    return report, warnings
