r"""Free-decay analysis: natural period, logarithmic decrement, linear + quadratic damping.

For a free decay of :math:`M\ddot x + B_1\dot x + B_2\dot x|\dot x| + Kx = 0`
(M including added mass) the energy lost per cycle of amplitude X at frequency
:math:`\omega` is :math:`\pi B_1\omega X^2 + \tfrac83 B_2\omega^2X^3`, the same as a linear
damper :math:`B_{eq} = B_1 + \tfrac{8}{3\pi}\omega X B_2` (Journée & Massie, *Offshore
Hydromechanics*, sec. 6.4.1; Faltinsen, *Sea Loads*, ch. 7). Equating with the linear
oscillator, whose decrement per cycle is :math:`\delta = 2\pi\zeta/\sqrt{1-\zeta^2}`,
i.e. :math:`\zeta = \delta/\sqrt{4\pi^2+\delta^2}`, and
:math:`\zeta = B_{eq}/(2\sqrt{KM}) = B_{eq}/(2M\omega_n) = B_{eq}\omega_n/(2K)`:

.. math:: \zeta(X) = \frac{B_1}{2M\omega_n} + \frac{4}{3\pi}\frac{\omega}{\omega_n}\frac{B_2}{M} X,

a straight line in X whose intercept gives B_1 and whose slope gives B_2.
"""

from __future__ import annotations

import math

import numpy as np

from ._stats import _as_signal, _as_time, _same_length

_KINDS = ("positive", "negative", "both")


def _lobe_extrema(t: np.ndarray, y: np.ndarray, threshold: float):
    """One extremum per lobe of ``y``, lobes separated with hysteresis ``threshold``.

    A new lobe starts where ``y`` first passes beyond ``+threshold`` or ``-threshold`` on
    the other side from the current one (a Schmitt trigger), so noise near zero does not
    split lobes and a tail decayed below the threshold ends the sequence. Extrema at the
    record ends (a release from rest at the first sample, a cut-off lobe) are dropped. Each
    extremum is refined by a parabola through it and its two neighbours, so peak times and
    values are accurate well below the sampling interval.
    """
    armed = np.flatnonzero(np.abs(y) > threshold)
    if armed.size == 0:
        return np.empty(0), np.empty(0)
    sign = y[armed] > 0.0
    starts = np.r_[armed[0], armed[1:][sign[1:] != sign[:-1]]]
    bounds = np.r_[starts, y.size]
    times, values = [], []
    for a, b in zip(bounds[:-1], bounds[1:]):
        i = a + int(np.argmax(np.abs(y[a:b])))
        if i == 0 or i == y.size - 1:
            continue
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        ti, yi = t[i], y1
        denom = y0 - 2.0 * y1 + y2
        if denom != 0.0:
            p = 0.5 * (y0 - y2) / denom  # vertex offset in samples, |p| <= 1/2 at an extremum
            if abs(p) <= 1.0:
                h = t[i + 1] - t[i] if p > 0 else t[i] - t[i - 1]
                ti, yi = t[i] + p * h, y1 - 0.25 * (y0 - y2) * p
        times.append(ti)
        values.append(yi)
    return np.asarray(times), np.asarray(values)


def decay_analysis(t, x, *, kind: str = "positive", equilibrium: float = 0.0, min_amplitude=None) -> dict:
    r"""Natural period and damping of a free-decay record.

    The record :math:`y = x - x_{eq}` is cut into lobes of alternating sign, a new lobe
    starting where :math:`|y|` first exceeds ``min_amplitude`` (default 1 % of
    :math:`\max|y|`) on the other side of zero: this hysteresis keeps noise near zero from
    splitting lobes, and a tail decayed into the noise gives no further peaks. Each lobe
    gives one peak (parabolic refinement; extrema on the first or last sample, such as a
    release from rest, are dropped). ``kind`` picks the peaks used: ``"positive"``
    (maxima), ``"negative"`` (minima) or ``"both"`` (each sign on its own, results pooled,
    twice the estimates per record). A sign's sequence stops at the first gap longer
    than 1.5 median periods (a lobe lost in the noise). For successive same-sign peaks
    :math:`x_i, x_{i+1}` (one cycle apart):

    - period :math:`T_i = t_{i+1} - t_i` (damped natural period);
    - decrement :math:`\delta_i = \ln(x_i/x_{i+1})`;
    - damping ratio :math:`\zeta_i = \delta_i/\sqrt{4\pi^2+\delta_i^2}` (exact for linear
      damping; :math:`\approx\delta_i/2\pi` when small);
    - amplitude :math:`X_i = (|x_i| - |x_{i+1}|)/\delta_i`, the cycle-mean of an
      exponential envelope through both peaks (used by :func:`fit_linear_quadratic_damping`).

    Args:
        t: time [s], shape ``(n,)``, strictly increasing.
        x: displacement, shape ``(n,)`` (m or rad).
        kind: ``"positive"``, ``"negative"`` or ``"both"``.
        equilibrium: rest position, unit of ``x`` (e.g. the mean of the settled tail).
        min_amplitude: hysteresis level, unit of ``x``: set it above the noise amplitude.

    Returns:
        dict with ``peak_time`` [s] and ``peak_value`` (relative to equilibrium) of the used
        peaks; per-cycle arrays ``periods`` [s], ``decrement``, ``damping_ratio``,
        ``amplitude``; scalars ``period`` (mean of ``periods``) [s], ``mean_decrement``,
        ``mean_damping_ratio`` and ``undamped_period`` :math:`T\sqrt{1-\bar\zeta^2}` [s].
    """
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}.")
    t = _as_time(t)
    x = _as_signal(x, "x")
    _same_length(t, x, "t", "x")
    y = x - float(equilibrium)
    threshold = 0.01 * np.max(np.abs(y)) if min_amplitude is None else float(min_amplitude)
    tp, yp = _lobe_extrema(t, y, threshold)
    signs = {"positive": (1.0,), "negative": (-1.0,), "both": (1.0, -1.0)}[kind]
    periods, decrement, amplitude, used = [], [], [], np.zeros(yp.size, bool)
    for sign in signs:
        sel = np.flatnonzero(sign * yp > 0.0)
        gaps = np.diff(tp[sel])
        # A lobe that failed to arm near the noise floor merges two cycles: stop there.
        merged = np.flatnonzero(gaps > 1.5 * np.median(gaps)) if gaps.size else gaps
        if merged.size:
            sel = sel[: int(merged[0]) + 1]
        used[sel] = True
        a_i, a_j = np.abs(yp[sel[:-1]]), np.abs(yp[sel[1:]])
        d = np.log(a_i / a_j)
        periods.append(np.diff(tp[sel]))
        decrement.append(d)
        with np.errstate(divide="ignore", invalid="ignore"):
            amplitude.append(np.where(np.abs(d) > 1e-12, (a_i - a_j) / d, 0.5 * (a_i + a_j)))
    periods, decrement, amplitude = (np.concatenate(v) for v in (periods, decrement, amplitude))
    if periods.size == 0:
        raise ValueError(
            "fewer than two same-sign peaks above min_amplitude in the record. Suggested solution: "
            "pass the decay measured from its equilibrium (set equilibrium=), a longer record, or a "
            "smaller min_amplitude."
        )
    zeta = decrement / np.sqrt(4.0 * math.pi**2 + decrement**2)
    period, zeta_mean = float(np.mean(periods)), float(np.mean(zeta))
    return {
        "peak_time": tp[used],
        "peak_value": yp[used],
        "periods": periods,
        "decrement": decrement,
        "damping_ratio": zeta,
        "amplitude": amplitude,
        "period": period,
        "mean_decrement": float(np.mean(decrement)),
        "mean_damping_ratio": zeta_mean,
        "undamped_period": period * math.sqrt(max(0.0, 1.0 - zeta_mean**2)),
    }


def fit_linear_quadratic_damping(decay: dict, *, mass=None, stiffness=None) -> dict:
    r"""Linear and quadratic damping coefficients from a free decay.

    Least-squares line :math:`\zeta_i = p_0 + p_1 X_i` through the per-cycle damping
    ratios and amplitudes of :func:`decay_analysis`, then (module docstring)

    .. math:: B_1 = 2M\omega_n\,p_0, \qquad B_2 = \frac{3\pi}{4}\frac{\omega_n}{\omega_d} M\,p_1,

    with :math:`\omega_d = 2\pi/T` from the measured period,
    :math:`\omega_n = \omega_d/\sqrt{1-\bar\zeta^2}` unless both M and K are given
    (then :math:`\sqrt{K/M}`), and :math:`M = K/\omega_n^2` when only K is given.

    Args:
        decay: result of :func:`decay_analysis`.
        mass: mass including added mass M [kg] (or inertia [kg m^2] for a rotation).
        stiffness: restoring stiffness K [N/m] (or [N m/rad]).

    Returns:
        dict: ``linear_damping`` B_1 [N s/m], ``quadratic_damping`` B_2 [N s^2/m^2],
        ``mass`` [kg], ``stiffness`` [N/m], ``omega_n`` [rad/s], ``critical_damping``
        :math:`2\sqrt{KM}` [N s/m], ``intercept`` p_0 [-], ``slope`` p_1 [1/m] and
        ``residual_rms`` of the fit [-].
    """
    if mass is None and stiffness is None:
        raise ValueError(
            "give mass= (including added mass) or stiffness=; the decay alone fixes only the "
            "damping ratio, not the damping coefficients."
        )
    zeta, amp = np.asarray(decay["damping_ratio"], float), np.asarray(decay["amplitude"], float)
    if zeta.size < 2 or np.ptp(amp) == 0.0:
        raise ValueError(
            "need at least two cycles of different amplitude to separate linear from quadratic "
            "damping. Suggested solution: start the decay from a larger offset or record longer."
        )
    omega_d = 2.0 * math.pi / float(decay["period"])
    omega_n = omega_d / math.sqrt(max(1e-300, 1.0 - float(decay["mean_damping_ratio"]) ** 2))
    if mass is not None and stiffness is not None:
        mass, stiffness = float(mass), float(stiffness)
        omega_n = math.sqrt(stiffness / mass)
    elif mass is not None:
        mass = float(mass)
        stiffness = mass * omega_n**2
    else:
        stiffness = float(stiffness)
        mass = stiffness / omega_n**2
    (slope, intercept) = np.polyfit(amp, zeta, 1)
    residual = zeta - (intercept + slope * amp)
    return {
        "linear_damping": float(2.0 * mass * omega_n * intercept),
        "quadratic_damping": float(0.75 * math.pi * (omega_n / omega_d) * mass * slope),
        "mass": mass,
        "stiffness": stiffness,
        "omega_n": omega_n,
        "critical_damping": 2.0 * math.sqrt(stiffness * mass),
        "intercept": float(intercept),
        "slope": float(slope),
        "residual_rms": float(np.sqrt(np.mean(residual**2))),
    }
