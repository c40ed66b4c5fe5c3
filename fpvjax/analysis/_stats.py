"""Motion and load statistics of a sampled record, and input checks shared by the analysis modules.

The peak statistics follow the wave-height convention of the field (IAHR/PIANC list of
sea-state parameters; Goda, *Random Seas and Design of Maritime Structures*, 3rd ed.,
sec. 2.1): a record is cut into cycles at the zero up-crossings of ``x - mean(x)``, each
complete cycle contributes one positive peak (its maximum), and the "significant" value
is the mean of the highest third of those peaks, as H_1/3 is for wave heights.
"""

from __future__ import annotations

import numpy as np

# ---------------------------------------------------------------------------
# Input checks shared by the analysis modules (private).
# ---------------------------------------------------------------------------


def _as_signal(x, name: str = "x", *, allow_nan: bool = False, min_size: int = 1) -> np.ndarray:
    """``x`` as a 1-D float64 array, or a ValueError that says what to fix."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(
            f"{name} must be a 1-D array of samples, got shape {arr.shape}. "
            "Suggested solution: pass one signal at a time (e.g. x[:, k])."
        )
    if arr.size < min_size:
        raise ValueError(
            f"{name} is empty or too short: {arr.size} samples, at least {min_size} needed. "
            "Suggested solution: pass a longer record."
        )
    if not allow_nan and not np.all(np.isfinite(arr)):
        raise ValueError(
            f"{name} contains NaN or inf values. Suggested solution: remove or interpolate the "
            "missing samples before the analysis."
        )
    return arr


def _as_time(t, name: str = "t") -> np.ndarray:
    """Time vector [s]: 1-D, finite, at least 2 samples, strictly increasing."""
    arr = _as_signal(t, name, min_size=2)
    if np.any(np.diff(arr) <= 0.0):
        k = int(np.flatnonzero(np.diff(arr) <= 0.0)[0])
        raise ValueError(
            f"{name} must be strictly increasing (non-monotonic time at index {k + 1}: "
            f"{arr[k]!r} then {arr[k + 1]!r}). Suggested solution: sort the samples by time "
            "and drop duplicated time stamps."
        )
    return arr


def _same_length(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    if a.shape[0] != b.shape[0]:
        raise ValueError(
            f"{name_a} and {name_b} have mismatched lengths ({a.shape[0]} and {b.shape[0]}). "
            f"Suggested solution: pass {name_b} sampled on the same time vector as {name_a}."
        )


def _uniform_step(t_or_dt, n: int) -> float:
    """Sampling interval [s] from a scalar ``dt`` or a uniformly sampled time vector of ``n`` samples."""
    arr = np.asarray(t_or_dt, dtype=float)
    if arr.ndim == 0:
        dt = float(arr)
        if not np.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}.")
        return dt
    t = _as_time(arr, "t")
    _same_length(t, np.empty(n), "t", "x")
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if np.max(np.abs(steps - dt)) > 1e-3 * dt:
        raise ValueError(
            "t is not uniformly sampled (steps vary by more than 0.1 %). Suggested solution: "
            "resample the record onto a uniform grid first (e.g. numpy.interp)."
        )
    return dt


# ---------------------------------------------------------------------------
# Public statistics.
# ---------------------------------------------------------------------------


def positive_peaks(x) -> np.ndarray:
    r"""Positive peaks of a record, one per zero up-crossing cycle.

    With :math:`y = x - \bar x` (NaN samples dropped first), the zero up-crossings are
    the sample pairs with :math:`y_i \le 0 < y_{i+1}`. Each complete cycle between two
    successive up-crossings contributes the maximum of ``x`` over that cycle; the
    partial cycles before the first and after the last up-crossing are discarded.

    Args:
        x: samples, shape ``(n,)``, any unit; NaN (and inf) samples are dropped.

    Returns:
        Peak values in the unit of ``x``, shape ``(n_peaks,)``, measured from zero
        (not from the mean), in time order. Empty if fewer than two up-crossings.
    """
    arr = _as_signal(x, "x", allow_nan=True)
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        raise ValueError("x has no finite samples. Suggested solution: pass a record with data.")
    y = arr - np.mean(arr)
    up = np.flatnonzero((y[:-1] <= 0.0) & (y[1:] > 0.0)) + 1  # first sample of each cycle
    if up.size < 2:
        return np.empty(0)
    return np.maximum.reduceat(arr[: up[-1]], up[:-1])


def statistics(x) -> dict:
    r"""Summary statistics of a motion or load record.

    - ``max``, ``min``, ``mean``: of the samples;
    - ``std``: population standard deviation :math:`\sqrt{\overline{(x-\bar x)^2}}`;
    - ``rms``: root mean square about zero, :math:`\sqrt{\overline{x^2}}`
      (so :math:`\mathrm{rms}^2 = \mathrm{std}^2 + \mathrm{mean}^2`);
    - ``mean_peak``: mean of the positive peaks of :func:`positive_peaks`;
    - ``significant``: mean of the highest third of them (the ``n_peaks // 3``
      largest, at least one), the analogue of H_1/3;
    - ``n_peaks``: number of positive peaks.

    For a sinusoid of amplitude A: rms = A/sqrt(2), mean_peak = significant = A. For a
    narrow-band Gaussian process of standard deviation sigma the peaks are Rayleigh
    distributed: mean_peak = sqrt(pi/2) sigma = 1.2533 sigma and significant = 2.002 sigma.

    Args:
        x: samples, shape ``(n,)``, any unit; NaN (and inf) samples are dropped.

    Returns:
        dict of floats (``n_peaks`` an int), in the unit of ``x``. ``mean_peak`` and
        ``significant`` are NaN when the record holds no complete cycle.
    """
    arr = _as_signal(x, "x", allow_nan=True)
    finite = arr[np.isfinite(arr)]
    if finite.size == 0:
        raise ValueError("x has no finite samples. Suggested solution: pass a record with data.")
    peaks = positive_peaks(finite)
    n_peaks = int(peaks.size)
    if n_peaks:
        top = np.sort(peaks)[::-1][: max(1, n_peaks // 3)]
        mean_peak, significant = float(np.mean(peaks)), float(np.mean(top))
    else:
        mean_peak = significant = float("nan")
    return {
        "max": float(np.max(finite)),
        "min": float(np.min(finite)),
        "mean": float(np.mean(finite)),
        "std": float(np.std(finite)),
        "rms": float(np.sqrt(np.mean(finite**2))),
        "mean_peak": mean_peak,
        "significant": significant,
        "n_peaks": n_peaks,
    }
