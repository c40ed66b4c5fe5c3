r"""Most probable maxima (MPM) of a load over a stated duration.

For a Gaussian response with standard deviation :math:`\sigma`, spectral bandwidth
:math:`\epsilon` and :math:`N_p` peaks in the duration, the peaks are Rice distributed and
the most probable largest is (Ochi 1973; DNV-RP-C205 sec. 3.5.11 for the narrow band)

.. math::
    x_{mpm} = \bar x + \sigma\sqrt{2\ln\Bigl(\frac{2\sqrt{1-\epsilon^2}}{1+\sqrt{1-\epsilon^2}} N_p\Bigr)},

which for a narrow band (:math:`\epsilon \to 0`) is Rayleigh's
:math:`\bar x + \sigma\sqrt{2\ln N}` with :math:`N` the zero up-crossings.  A response that is
not Gaussian (snatching ropes, fender impacts: skewed, heavy-tailed) gets a peak-over-threshold
fit instead: a Weibull tail :math:`P(X - \bar x > y) = \exp(-(y/\lambda)^k)` fitted on Weibull
paper to the cycle peaks above the median peak, extrapolated to the duration's peak count
(:math:`y^* = \lambda (\ln N_p)^{1/k}`), or Gumbel fits to block maxima, whose mode is the MPM.
"""

from __future__ import annotations

import math

import numpy as np

from ._stats import _as_signal, _as_time, _same_length, positive_peaks

#: |skewness| and |excess kurtosis| below which a record is treated as Gaussian (Rice/Rayleigh MPM).
GAUSSIAN_SKEWNESS, GAUSSIAN_KURTOSIS = 0.3, 0.5


def rayleigh_mpm(std: float, n_cycles: float, mean: float = 0.0) -> float:
    """MPM of the largest of ``n_cycles`` Rayleigh peaks of a narrow-band Gaussian process: mean + std sqrt(2 ln N)."""
    if not n_cycles > 1:
        raise ValueError(f"n_cycles must be > 1, got {n_cycles!r}. Suggested solution: a longer duration.")
    return float(mean + std * math.sqrt(2.0 * math.log(n_cycles)))


def rice_mpm(std: float, n_peaks: float, bandwidth: float, mean: float = 0.0) -> float:
    """MPM of the largest of ``n_peaks`` Rice peaks with spectral bandwidth ``bandwidth`` (Ochi's form above)."""
    if not 0.0 <= bandwidth < 1.0:
        raise ValueError(f"bandwidth must lie in [0, 1), got {bandwidth!r}.")
    s = math.sqrt(1.0 - bandwidth**2)
    return rayleigh_mpm(std, 2.0 * s / (1.0 + s) * n_peaks, mean)


def record_bandwidth(x) -> tuple[float, int, int]:
    """(epsilon, zero up-crossings, local maxima) of a record: :math:`\\epsilon^2 = 1 - (N_z/N_p)^2`."""
    x = _as_signal(x, "x", min_size=3)
    y = x - x.mean()
    n_up = int(np.count_nonzero((y[:-1] <= 0) & (y[1:] > 0)))
    n_max = int(np.count_nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])))
    ratio = min(1.0, n_up / max(n_max, 1))
    return math.sqrt(max(0.0, 1.0 - ratio**2)), n_up, n_max


def weibull_tail(x) -> tuple[float, float, int]:
    """(scale lambda, shape k, peaks per record) of the Weibull tail of the cycle peaks above the median peak.

    Peaks are one per zero up-crossing cycle of ``x - mean`` (:func:`positive_peaks`), measured from the mean;
    plotting positions are Gringorten's, :math:`P_i = (i - 0.44)/(n + 0.12)` for the i-th largest of all n."""
    x = _as_signal(x, "x", min_size=3)
    peaks = np.sort(positive_peaks(x) - x.mean())[::-1]
    n = peaks.size
    if n < 8:
        raise ValueError(f"the record has {n} complete cycles; a tail fit needs at least 8. Suggested solution: a longer record.")
    top = peaks[: n // 2]
    top = top[top > 0]
    p_exc = (np.arange(1, top.size + 1) - 0.44) / (n + 0.12)
    k, c = np.polyfit(np.log(top), np.log(-np.log(p_exc)), 1)
    return float(math.exp(-c / k)), float(k), n


def pot_weibull_mpm(x, n_peaks_target: float) -> float:
    """MPM from the Weibull tail of :func:`weibull_tail`, for ``n_peaks_target`` cycles: mean + lambda (ln N)^(1/k)."""
    lam, k, _ = weibull_tail(x)
    return float(np.mean(x) + lam * math.log(n_peaks_target) ** (1.0 / k))


def gumbel_mpm(maxima) -> float:
    """Mode (= MPM) of a Gumbel distribution fitted (maximum likelihood) to block maxima."""
    from scipy.stats import gumbel_r

    m = _as_signal(maxima, "maxima", min_size=5)
    loc, _ = gumbel_r.fit(m)
    return float(loc)


def most_probable_maximum(t, x, *, duration: float | None = None) -> dict:
    """MPM of ``x`` over ``duration`` [s] (default the record's length), by the method that suits the record.

    Gaussian records (|skewness| < 0.3, |excess kurtosis| < 0.5) get Rice's MPM with the record's bandwidth
    (Rayleigh for a narrow band); others the peak-over-threshold Weibull tail.

    Returns:
        ``{"value", "method" ("rice" | "pot-weibull"), "bandwidth", "skewness", "excess_kurtosis", "duration_s"}``.
    """
    t = _as_time(t)
    x = _as_signal(x, "x", min_size=3)
    _same_length(t, x, "t", "x")
    record = float(t[-1] - t[0])
    duration = record if duration is None else float(duration)
    std = float(np.std(x))
    out = {"duration_s": duration}
    if std == 0.0:
        return {**out, "value": float(x[0]), "method": "constant", "bandwidth": None, "skewness": None, "excess_kurtosis": None}
    z = (x - x.mean()) / std
    skew, kurt = float(np.mean(z**3)), float(np.mean(z**4) - 3.0)
    eps, n_up, n_max = record_bandwidth(x)
    out.update(bandwidth=eps, skewness=skew, excess_kurtosis=kurt)
    if abs(skew) < GAUSSIAN_SKEWNESS and abs(kurt) < GAUSSIAN_KURTOSIS:
        value = rice_mpm(std, n_max * duration / record, min(eps, 0.999), float(x.mean()))
        return {**out, "value": value, "method": "rice"}
    value = pot_weibull_mpm(x, max(n_up, 2) * duration / record)
    return {**out, "value": value, "method": "pot-weibull"}
