r"""First-harmonic amplitude and phase of regular-wave runs, and RAOs from them.

Phase convention (the project's time-domain one, not Capytaine's): a harmonic signal is
written :math:`x(t) = \mathrm{Re}(X e^{i\omega t}) = |X| \cos(\omega t + \arg X)`,
with time measured from ``t = 0`` of the record's own clock (not from the window start),
so response and wave phases taken from the same clock can be divided directly.
"""

from __future__ import annotations

import math

import numpy as np

from ._stats import _as_signal, _as_time, _same_length


def _window_mask(t: np.ndarray, period: float, window) -> np.ndarray:
    """Samples of the last whole number of periods inside ``window``, as a boolean mask."""
    if not (np.isfinite(period) and period > 0.0):
        raise ValueError(f"period must be a positive number of seconds, got {period!r}.")
    duration = t[-1] - t[0]
    if period > duration * (1.0 + 1e-9):
        raise ValueError(
            f"period {period!r} s is longer than the record ({duration!r} s). Suggested solution: "
            "pass a record that covers at least one whole period (several, for a steady window)."
        )
    if window is None:
        t_start, t_end = t[0], t[-1]
    else:
        t_start, t_end = (float(v) for v in window)
        if not t_end > t_start:
            raise ValueError(f"window must be (t_start, t_end) with t_end > t_start, got {window!r}.")
        if t_start < t[0] - 1e-9 * max(1.0, abs(t[0])) or t_end > t[-1] + 1e-9 * max(1.0, abs(t[-1])):
            raise ValueError(
                f"window {window!r} s reaches outside the record [{t[0]!r}, {t[-1]!r}] s. "
                "Suggested solution: choose a window inside the record."
            )
    # A whole number of periods ending at t_end: a harmonic n >= 2 of the period, and the
    # mean, are then (near-)orthogonal to the first harmonic and do not leak into it.
    n_periods = math.floor((t_end - t_start) / period * (1.0 + 1e-9))
    if n_periods < 1:
        raise ValueError(
            f"window {window!r} s is shorter than one period ({period!r} s). Suggested solution: "
            "widen the window to a whole number of periods."
        )
    tol = 1e-6 * float(np.median(np.diff(t)))
    t_start = t_end - n_periods * period
    # Half-open [t_start, t_end): uniform samples then cover each phase exactly n_periods times.
    mask = (t >= t_start - tol) & (t < t_end - tol)
    if np.count_nonzero(mask) < 3:
        raise ValueError(
            "fewer than 3 samples in the fit window. Suggested solution: sample faster or widen the window."
        )
    return mask


def first_harmonic(t, x, period: float, *, window=None) -> tuple[float, float]:
    r"""Amplitude and phase of the first harmonic of ``x`` at the given period.

    Least-squares fit of :math:`x(t) \approx c + a\cos\omega t + b\sin\omega t`,
    :math:`\omega = 2\pi/T`, over the last whole number of periods inside ``window``
    (the interval ``[t_end - nT, t_end)`` with the largest ``n`` that fits), then
    :math:`x \approx c + A\cos(\omega t + \varphi)` with :math:`A = \sqrt{a^2+b^2}`,
    :math:`\varphi = \operatorname{atan2}(-b, a)`, i.e. complex amplitude
    :math:`X = a - ib = A e^{i\varphi}`. Exact for a noise-free sinusoid plus a constant.

    Args:
        t: time [s], shape ``(n,)``, strictly increasing (need not be uniform).
        x: signal, shape ``(n,)``, any unit; NaN samples in the window are dropped.
        period: wave period T [s], at most the record length.
        window: ``(t_start, t_end)`` [s], the steady part of the run; default the whole
            record (the fit then uses its last whole number of periods).

    Returns:
        ``(amplitude, phase_rad)``: A in the unit of ``x`` and phi [rad] in (-pi, pi].
    """
    t = _as_time(t)
    x = _as_signal(x, "x", allow_nan=True)
    _same_length(t, x, "t", "x")
    period = float(period)
    mask = _window_mask(t, period, window) & np.isfinite(x)
    if np.count_nonzero(mask) < 3:
        raise ValueError("fewer than 3 finite samples of x in the fit window. Suggested solution: check x for NaNs.")
    tw, xw = t[mask], x[mask]
    omega = 2.0 * math.pi / period
    # Centre the time on the window for conditioning; phase is shifted back to t = 0 below.
    t0 = 0.5 * (tw[0] + tw[-1])
    phase_arg = omega * (tw - t0)
    design = np.column_stack([np.ones_like(tw), np.cos(phase_arg), np.sin(phase_arg)])
    (_, a, b), *_ = np.linalg.lstsq(design, xw, rcond=None)
    amplitude_complex = complex(a, -b) * np.exp(-1j * omega * t0)
    return float(abs(amplitude_complex)), float(np.angle(amplitude_complex))


def rao_from_regular(t, response, wave, period: float, window=None, *, wave_time=None) -> complex:
    r"""Response amplitude operator from one regular-wave run.

    :math:`\mathrm{RAO} = X_\mathrm{response} / X_\mathrm{wave}`, the ratio of the complex
    first harmonics of :func:`first_harmonic` (same window, same clock), so that
    :math:`|\mathrm{RAO}|` is response amplitude per wave amplitude and
    :math:`\arg \mathrm{RAO}` is the phase lead of the response over the wave.

    Args:
        t: time [s] of ``response``, shape ``(n,)``.
        response: response signal, shape ``(n,)`` (m, rad, N, ...).
        wave: wave elevation [m], shape ``(n,)``, or shape ``(m,)`` on ``wave_time``.
        period: wave period [s].
        window: ``(t_start, t_end)`` [s] steady window, applied to both signals.
        wave_time: time [s] of ``wave`` when it was sampled at another rate (e.g. a
            50 Hz gauge against 120 Hz motions); default ``t``.

    Returns:
        complex RAO, unit of ``response`` per metre of wave amplitude.
    """
    a_r, p_r = first_harmonic(t, response, period, window=window)
    a_w, p_w = first_harmonic(t if wave_time is None else wave_time, wave, period, window=window)
    if a_w == 0.0:
        raise ValueError("the wave has zero first-harmonic amplitude. Suggested solution: check the wave signal.")
    return complex(a_r / a_w * np.exp(1j * (p_r - p_w)))


def rao_curve(runs) -> tuple[np.ndarray, np.ndarray]:
    """RAOs of a set of regular-wave runs.

    Args:
        runs: sequence of ``(period, t, response, wave)`` or
            ``(period, t, response, wave, window)`` tuples, as for :func:`rao_from_regular`.

    Returns:
        ``(periods, rao)``: periods [s], shape ``(n_runs,)``, sorted ascending, and the
        complex RAOs, shape ``(n_runs,)``, in the same order.
    """
    runs = list(runs)
    if not runs:
        raise ValueError("runs is empty. Suggested solution: pass at least one (period, t, response, wave) run.")
    periods, raos = [], []
    for k, run in enumerate(runs):
        if len(run) not in (4, 5):
            raise ValueError(
                f"run {k} has {len(run)} items; expected (period, t, response, wave[, window])."
            )
        period, t, response, wave, *rest = run
        periods.append(float(period))
        raos.append(rao_from_regular(t, response, wave, float(period), rest[0] if rest else None))
    order = np.argsort(periods, kind="stable")
    return np.asarray(periods)[order], np.asarray(raos, dtype=complex)[order]
