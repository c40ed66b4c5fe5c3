r"""Comparison of two runs, channel by channel: a simulated run against a measured one.

On each channel the simulated record is resampled (linearly, gaps never filled) onto
the measured sample times inside the common time window, and samples where either
record is missing (NaN) are skipped. With :math:`e_i = s_i - m_i` (simulated minus
measured) over the :math:`n` samples left:

- RMS error :math:`\sqrt{\overline{e^2}}`, normalised RMS error
  :math:`\sqrt{\overline{e^2}}/\sigma_m` (by the measured standard deviation), bias
  :math:`\bar e`, maximum :math:`\max|e_i|`, Pearson correlation :math:`r_{sm}`;
- amplitude ratio :math:`\sigma_s/\sigma_m` (a sinusoid's amplitude ratio);
- time lag :math:`\tau` maximising the normalised cross-correlation
  :math:`\rho(\tau) = \overline{m(t)\,s(t+\tau)}/\sqrt{\overline{m^2}\,\overline{s^2}}`
  (means removed), refined below the sampling interval by a parabola through the peak
  (Bendat & Piersol, *Random Data*, 4th ed., sec. 5.1 and 8.4): :math:`\tau > 0` when
  the simulation lags behind the measurement, :math:`s(t) \approx m(t-\tau)`;
- for regular runs the first harmonics at the wave period (:func:`first_harmonic`,
  whole periods of the common window): amplitude ratio and phase difference
  :math:`\Delta\varphi = \arg(X_s/X_m)` in (-pi, pi] (positive when the simulation
  leads), and the equivalent lag :math:`-\Delta\varphi/\omega`, comparable to :math:`\tau`.
"""

from __future__ import annotations

import math

import numpy as np

from ..io import SI_UNITS, channel_quantity
from ._harmonic import first_harmonic
from ._stats import _as_signal, _same_length, _uniform_step

_MIN_SAMPLES = 4


def _finite_or_none(value: float):
    """A float for JSON, or None where the value is undefined (NaN/inf)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _peak_refine(r: np.ndarray, k: int) -> tuple[float, float]:
    """Vertex (offset in samples, value) of the parabola through r[k-1], r[k], r[k+1]."""
    if k == 0 or k == r.size - 1:
        return 0.0, float(r[k])
    y0, y1, y2 = r[k - 1], r[k], r[k + 1]
    denom = y0 - 2.0 * y1 + y2
    if not (np.isfinite(y0) and np.isfinite(y2)) or denom >= 0.0:  # no strict maximum: keep the sample
        return 0.0, float(y1)
    p = 0.5 * (y0 - y2) / denom
    return float(p), float(y1 - 0.25 * (y0 - y2) * p)


def time_lag(t_or_dt, reference, delayed, *, max_lag: float) -> tuple[float, float]:
    r"""Time lag of ``delayed`` behind ``reference`` by normalised cross-correlation.

    .. math:: \rho_k = \frac{\sum_i a_i b_{i+k}}{\sqrt{\sum_i a_i^2 [b_{i+k}\ \mathrm{valid}]
              \;\sum_i b_{i+k}^2 [a_i\ \mathrm{valid}]}},

    with :math:`a, b` the records less their means, NaN samples left out of every sum
    (so gaps neither count as zeros nor bias the normalisation). The lag is
    :math:`\tau = (k^* + p)\,dt`, :math:`k^*` the largest :math:`\rho_k` with
    :math:`|k\,dt| \le` ``max_lag`` and :math:`p` the parabolic sub-sample offset.
    For :math:`b(t) = c\,a(t-\tau) + d` with :math:`c > 0` the peak is 1 at the true
    :math:`\tau`. A periodic record's lag is only defined modulo its period: keep
    ``max_lag`` below half of it.

    Args:
        t_or_dt: sampling interval dt [s], or the uniformly sampled time [s], shape ``(n,)``.
        reference: shape ``(n,)``, any unit; NaN = missing.
        delayed: shape ``(n,)``, any unit; NaN = missing.
        max_lag: largest lag searched [s], at most half the record.

    Returns:
        ``(lag_s, peak_correlation)``: tau [s] (positive when ``delayed`` lags) and
        :math:`\rho` at the refined peak [-].
    """
    a = _as_signal(reference, "reference", allow_nan=True, min_size=_MIN_SAMPLES)
    b = _as_signal(delayed, "delayed", allow_nan=True, min_size=_MIN_SAMPLES)
    _same_length(a, b, "reference", "delayed")
    dt = _uniform_step(t_or_dt, a.size)
    n = a.size
    k_max = int(math.floor(float(max_lag) / dt + 1e-9))
    if not (float(max_lag) > 0.0 and 1 <= k_max <= n // 2):
        raise ValueError(
            f"max_lag = {max_lag!r} s is {k_max} samples, outside [1, {n // 2}] (half the record of "
            f"{n} samples at dt = {dt!r} s). Suggested solution: choose a max_lag between dt and half the record."
        )
    ma, mb = np.isfinite(a), np.isfinite(b)
    if np.count_nonzero(ma) < _MIN_SAMPLES or np.count_nonzero(mb) < _MIN_SAMPLES:
        raise ValueError(
            f"fewer than {_MIN_SAMPLES} finite samples in reference or delayed. "
            "Suggested solution: pass records with data (NaN marks a missing sample)."
        )
    a0 = np.where(ma, a - np.mean(a[ma]), 0.0)
    b0 = np.where(mb, b - np.mean(b[mb]), 0.0)
    nfft = int(2 ** math.ceil(math.log2(n + k_max + 1)))

    def corr(u, v):  # c_k = sum_i u_i v_{i+k}, lags -k_max..k_max
        c = np.fft.irfft(np.conj(np.fft.rfft(u, nfft)) * np.fft.rfft(v, nfft), nfft)
        return np.r_[c[nfft - k_max:], c[: k_max + 1]]

    num = corr(a0, b0)
    den = np.sqrt(np.clip(corr(a0**2, mb.astype(float)), 0.0, None) * np.clip(corr(ma.astype(float), b0**2), 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(den > 1e-300, num / den, np.nan)
    if not np.any(np.isfinite(rho)):
        raise ValueError(
            "the cross-correlation is undefined: a record is constant over the overlap. "
            "Suggested solution: compare records that vary, or leave the constant channel out."
        )
    # Pick the peak on the biased estimate, whose (n - |k|)/n taper prefers the shortest of
    # equally good lags (a periodic record), then climb to the nearest maximum of the
    # normalised one, unbiased by the overlap, and refine there.
    k = int(np.argmax(num))
    while True:
        left = rho[k - 1] if k > 0 else -np.inf
        right = rho[k + 1] if k < rho.size - 1 else -np.inf
        here = rho[k] if np.isfinite(rho[k]) else -np.inf
        if right > here and right >= left:
            k += 1
        elif left > here:
            k -= 1
        else:
            break
    p, peak = _peak_refine(rho, k)
    return float((k - k_max + p) * dt), float(peak)


def _regular_period(simulated, measured, wave_period):
    """Wave period [s] of a regular comparison, or None for other runs."""
    if wave_period is not None:
        period = float(wave_period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"wave_period must be a positive number of seconds, got {wave_period!r}.")
        return period
    kinds = {run.attrs.get("kind") for run in (simulated, measured)} - {None}
    if "regular" not in kinds:
        return None
    periods = [float(run.attrs["wave_period"]) for run in (measured, simulated) if "wave_period" in run.attrs]
    if not periods:
        raise ValueError(
            "a regular run without a wave_period attribute: the first harmonic needs the period. "
            "Suggested solution: pass wave_period= [s] or set the run attribute 'wave_period'."
        )
    if len(periods) == 2 and abs(periods[0] - periods[1]) > 1e-9 * periods[0]:
        raise ValueError(
            f"the runs have different wave periods (measured {periods[0]!r} s, simulated {periods[1]!r} s). "
            "Suggested solution: compare runs of the same case, or pass wave_period= to choose one."
        )
    return periods[0]


def _channel_window(name, t_s, t_m, window):
    lo, hi = max(t_s[0], t_m[0]), min(t_s[-1], t_m[-1])
    if not hi > lo:
        raise ValueError(
            f"channel {name!r}: no overlap in time; the simulated record spans [{t_s[0]!r}, {t_s[-1]!r}] s "
            f"and the measured one [{t_m[0]!r}, {t_m[-1]!r}] s. Suggested solution: put both runs on the "
            "same clock (shift the time of one) or compare runs of the same experiment."
        )
    if window is not None:
        w0, w1 = window
        lo, hi = max(lo, w0), min(hi, w1)
        if not hi > lo:
            raise ValueError(
                f"channel {name!r}: window {tuple(window)!r} s does not overlap the common time "
                f"[{max(t_s[0], t_m[0])!r}, {min(t_s[-1], t_m[-1])!r}] s of the two runs. "
                "Suggested solution: choose a window inside the common time."
            )
    return float(lo), float(hi)


def _compare_channel(name, simulated, measured, window, period, max_lag):
    t_s, _ = simulated.channel(name)
    t_m, x_m = measured.channel(name)
    lo, hi = _channel_window(name, t_s, t_m, window)
    inside = (t_m >= lo) & (t_m <= hi)
    t, m = t_m[inside], x_m[inside]
    s = simulated.resample(name, t)
    valid = np.isfinite(m) & np.isfinite(s)
    n = int(np.count_nonzero(valid))
    if n < _MIN_SAMPLES:
        raise ValueError(
            f"channel {name!r}: only {n} samples in [{lo!r}, {hi!r}] s where both runs have data "
            f"(at least {_MIN_SAMPLES} needed). Suggested solution: leave the channel out (channels=) "
            "or widen the window."
        )
    sv, mv = s[valid], m[valid]
    e = sv - mv
    std_m, std_s = float(np.std(mv)), float(np.std(sv))
    rms = float(np.sqrt(np.mean(e**2)))
    # A constant record (ptp = 0; its computed std may be round-off, not 0) has no
    # correlation, and nothing to normalise by.
    constant_m, constant_s = np.ptp(mv) == 0.0, np.ptp(sv) == 0.0
    nrms = math.nan if constant_m else rms / std_m
    ratio = math.nan if constant_m else std_s / std_m
    corr = math.nan if constant_m or constant_s else float(np.mean((sv - sv.mean()) * (mv - mv.mean())) / (std_s * std_m))
    out = {
        "unit": SI_UNITS[channel_quantity(name)],
        "t_start": lo,
        "t_end": hi,
        "n_samples": n,
        "rms_error": rms,
        "normalised_rms_error": _finite_or_none(nrms),
        "bias": float(np.mean(e)),
        "max_abs_error": float(np.max(np.abs(e))),
        "correlation": _finite_or_none(corr),
        "amplitude_ratio": _finite_or_none(ratio),
        "time_lag_s": None,
        "lag_correlation": None,
        "lag_at_search_limit": False,
        "first_harmonic": None,
    }
    if not (constant_m or constant_s):
        # A uniform grid at the measured rate for the cross-correlation; the samples where
        # either record is missing stay NaN and drop out of its sums.
        dt = float(np.median(np.diff(t)))
        grid = lo + dt * np.arange(int(math.floor((hi - lo) / dt * (1.0 + 1e-12))) + 1)
        a, b = measured.resample(name, grid), simulated.resample(name, grid)
        a[~np.isfinite(b)] = np.nan
        b[~np.isfinite(a)] = np.nan
        search = float(max_lag) if max_lag is not None else (0.5 * period if period else 0.25 * (hi - lo))
        search = min(search, 0.5 * (grid.size - 1) * dt)
        lag, peak = time_lag(dt, a, b, max_lag=search)
        out["time_lag_s"], out["lag_correlation"] = lag, _finite_or_none(peak)
        out["lag_at_search_limit"] = bool(abs(lag) >= math.floor(search / dt + 1e-9) * dt * (1.0 - 1e-9))
    if period is not None:
        m_h, s_h = np.where(valid, m, np.nan), np.where(valid, s, np.nan)
        try:
            a_m, p_m = first_harmonic(t, m_h, period)
            a_s, p_s = first_harmonic(t, s_h, period)
        except ValueError as err:
            raise ValueError(f"channel {name!r}, first harmonic at T = {period!r} s: {err}") from None
        dphi = float(np.angle(np.exp(1j * (p_s - p_m))))
        out["first_harmonic"] = {
            "period_s": period,
            "amplitude_simulated": a_s,
            "amplitude_measured": a_m,
            "amplitude_ratio": _finite_or_none(a_s / a_m) if a_m > 0.0 else None,
            "phase_difference_rad": dphi,
            "phase_lag_s": -dphi * period / (2.0 * math.pi),
        }
    return out


def compare_runs(simulated, measured, *, channels=None, window=None, wave_period=None, max_lag=None) -> dict:
    r"""Per-channel comparison of a simulated run with a measured one (module docstring).

    Args:
        simulated: :class:`fpvjax.io.Run`, resampled onto the measured times.
        measured: :class:`fpvjax.io.Run`, the reference whose sample times are used.
        channels: names to compare; default every channel present in both runs.
        window: ``(t_start, t_end)`` [s] to restrict the comparison (e.g. the steady part
            of a regular run); default the whole common time of each channel.
        wave_period: wave period [s] for the first-harmonic comparison; default the runs'
            ``wave_period`` attribute when either run's ``kind`` is ``"regular"``.
        max_lag: largest time lag searched [s]; default half the wave period for regular
            runs (their lag is defined only modulo the period), else a quarter of the
            common time.

    Returns:
        ``{channel: {...}}``, plain JSON-able Python: ``unit`` (SI unit of the channel),
        ``t_start``, ``t_end`` [s], ``n_samples``, ``rms_error``, ``bias``,
        ``max_abs_error`` (unit of the channel), ``normalised_rms_error``,
        ``correlation``, ``amplitude_ratio`` [-], ``time_lag_s`` [s], ``lag_correlation``
        [-], ``lag_at_search_limit`` (True when the lag found is the edge of the search:
        widen ``max_lag``), and ``first_harmonic`` (None for non-regular runs, else
        ``period_s``, ``amplitude_simulated``, ``amplitude_measured``, ``amplitude_ratio``,
        ``phase_difference_rad``, ``phase_lag_s``). Values undefined for a constant
        record (a ratio by a zero std) are None.

    Raises:
        ValueError: a channel missing from a run, no common channel, no overlap in time,
            a bad window, or a regular run without a wave period.
    """
    if channels is None:
        names = [name for name in measured.names if name in simulated.channels]
        if not names:
            raise ValueError(
                f"the runs have no channel in common (simulated: {list(simulated.names)}, measured: "
                f"{list(measured.names)}). Suggested solution: check that both use the channel names "
                "of the measured-run format."
            )
    else:
        names = [channels] if isinstance(channels, str) else list(channels)
        if not names:
            raise ValueError("channels is empty. Suggested solution: name at least one channel, or pass None for all.")
        for name in names:
            for label, run in (("simulated", simulated), ("measured", measured)):
                if name not in run.channels:
                    raise ValueError(
                        f"unknown channel {name!r}: the {label} run has no such channel; it has "
                        f"{list(run.names)}. Suggested solution: compare channels present in both runs."
                    )
    if window is not None:
        window = tuple(float(v) for v in window)
        if len(window) != 2 or not window[1] > window[0]:
            raise ValueError(f"window must be (t_start, t_end) [s] with t_end > t_start, got {window!r}.")
    if max_lag is not None and not float(max_lag) > 0.0:
        raise ValueError(f"max_lag must be a positive number of seconds, got {max_lag!r}.")
    period = _regular_period(simulated, measured, wave_period)
    return {name: _compare_channel(name, simulated, measured, window, period, max_lag) for name in names}
