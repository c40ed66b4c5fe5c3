r"""One-sided spectral densities, cross-spectra, transfer functions and spectral moments.

Conventions (Bendat & Piersol, *Random Data*, 4th ed., ch. 5 and 11):

- one-sided densities G(f), f in [0, f_N], f_N = 1/(2 dt), unit x^2/Hz, normalised so
  that the variance is their integral, :math:`\sigma_x^2 = \int_0^{f_N} G_{xx}(f)\,df`;
- cross-spectrum :math:`G_{xy} = 2 \lim E[X^*(f) Y(f)]/T`, the transform of
  :math:`R_{xy}(\tau) = E[x(t)\,y(t+\tau)]`, so that for :math:`y = h * x` the estimate
  :math:`H_1 = G_{xy}/G_{xx}` is the frequency response :math:`Y/X`;
- coherence :math:`\gamma^2 = |G_{xy}|^2 / (G_{xx} G_{yy})`.

Two estimators: Welch averaging of tapered, overlapping segments (``scipy.signal``), and
the Blackman-Tukey estimate with a Parzen lag window (Bendat & Piersol sec. 11.5.2), whose
effective bandwidth is :math:`B_e = (280/151)/(M\,dt) \approx 1.854/(M\,dt)` and whose
number of degrees of freedom is :math:`\nu = 2 B_e N dt \approx 3.709\,N/M` for maximum
lag M samples (Jenkins & Watts 1968, table 6.5).
"""

from __future__ import annotations

import numpy as np
from scipy import signal as _signal
from scipy.integrate import trapezoid as _trapezoid

from ._stats import _as_signal, _same_length, _uniform_step

#: Effective bandwidth of the Parzen lag window times its maximum lag, 1 / int w(u)^2 du.
PARZEN_BANDWIDTH_LAG = 280.0 / 151.0


def _pair(t_or_dt, x, y=None):
    x = _as_signal(x, "x", min_size=2)
    if y is not None:
        y = _as_signal(y, "y", min_size=2)
        _same_length(x, y, "x", "y")
    return _uniform_step(t_or_dt, x.size), x, y


def _welch_nperseg(dt: float, n: int, segment_duration, overlap: float) -> tuple[int, int]:
    if segment_duration is None:
        raise ValueError("segment_duration [s] is required for the Welch estimate, e.g. 10 wave periods.")
    nperseg = int(round(float(segment_duration) / dt))
    if nperseg < 2 or nperseg > n:
        raise ValueError(
            f"segment_duration {segment_duration!r} s gives {nperseg} samples per segment, outside "
            f"[2, {n}] (the record length). Suggested solution: choose a segment shorter than the record."
        )
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"overlap must be a fraction in [0, 1), got {overlap!r}.")
    return nperseg, int(round(overlap * nperseg))


def _parzen_max_lag(dt: float, n: int, bandwidth_hz, max_lag) -> int:
    if (bandwidth_hz is None) == (max_lag is None):
        raise ValueError("give exactly one of bandwidth_hz [Hz] or max_lag [samples] for the Parzen estimate.")
    if max_lag is None:
        if not bandwidth_hz > 0.0:
            raise ValueError(f"bandwidth_hz must be positive, got {bandwidth_hz!r}.")
        max_lag = int(round(PARZEN_BANDWIDTH_LAG / (float(bandwidth_hz) * dt)))
    max_lag = int(max_lag)
    if max_lag < 2 or max_lag >= n:
        raise ValueError(
            f"the Parzen maximum lag is {max_lag} samples, outside [2, {n - 1}]. Suggested solution: "
            "widen bandwidth_hz (a lag much shorter than the record, M <= N/10, keeps the estimate stable)."
        )
    return max_lag


def parzen_lag_window(u) -> np.ndarray:
    r"""Parzen lag window :math:`w(u)`: :math:`1 - 6u^2 + 6|u|^3` for :math:`|u| \le 1/2`,
    :math:`2(1-|u|)^3` for :math:`1/2 < |u| \le 1`, 0 beyond; ``u`` = lag / max lag."""
    a = np.abs(np.asarray(u, dtype=float))
    return np.where(a <= 0.5, 1.0 - 6.0 * a**2 + 6.0 * a**3, np.where(a <= 1.0, 2.0 * (1.0 - a) ** 3, 0.0))


def _parzen_cross(dt: float, x: np.ndarray, y: np.ndarray, max_lag: int, oversample: int):
    """Parzen-smoothed one-sided cross-spectrum G_xy on f_j = j / (2 L dt), j = 0..L, L = oversample * M."""
    n = x.size
    x, y = x - np.mean(x), y - np.mean(y)
    nfft = int(2 ** np.ceil(np.log2(n + max_lag)))
    # Biased cross-covariance R_xy(k) = (1/N) sum_n x_n y_{n+k}, negative lags at the end.
    r = np.fft.irfft(np.conj(np.fft.rfft(x, nfft)) * np.fft.rfft(y, nfft), nfft) / n
    lags = np.arange(max_lag)
    w = parzen_lag_window(lags / max_lag)
    n_half = int(oversample) * max_lag
    c = np.zeros(2 * n_half)
    c[lags] = w * r[lags]
    c[-lags[1:]] = w[1:] * r[-lags[1:]]
    g = 2.0 * dt * np.fft.fft(c)[: n_half + 1]
    return np.arange(n_half + 1) / (2.0 * n_half * dt), g


def welch_spectrum(t_or_dt, x, *, segment_duration: float, overlap: float = 0.5, window: str = "hann"):
    r"""One-sided auto-spectral density by Welch averaging.

    Segments of ``segment_duration`` overlap by ``overlap``, are mean-removed and tapered
    by ``window``; the resolution is :math:`\Delta f = 1/\text{segment duration}`. The
    normalisation makes :math:`\sum_j G_j \Delta f` (rectangle rule, f = 0 and f_N bins
    not doubled) equal to the variance exactly for one rectangular-window segment, and in
    expectation for a taper.

    Args:
        t_or_dt: sampling interval dt [s], or the uniformly sampled time vector [s], shape ``(n,)``.
        x: signal, shape ``(n,)``, unit U.
        segment_duration: segment length [s].
        overlap: fraction of a segment shared with the next, in [0, 1).
        window: taper name for ``scipy.signal.get_window`` (``"boxcar"`` for none).

    Returns:
        ``(f, G)``: frequencies [Hz], shape ``(m,)``, and G [U^2/Hz], shape ``(m,)``.
    """
    dt, x, _ = _pair(t_or_dt, x)
    nperseg, noverlap = _welch_nperseg(dt, x.size, segment_duration, overlap)
    return _signal.welch(x, fs=1.0 / dt, window=window, nperseg=nperseg, noverlap=noverlap, detrend="constant")


def parzen_spectrum(t_or_dt, x, *, bandwidth_hz: float | None = None, max_lag: int | None = None, oversample: int = 1):
    r"""One-sided auto-spectral density smoothed by a Parzen lag window (Blackman-Tukey).

    .. math:: G(f) = 2\,dt \Big[R_0 + 2\sum_{k=1}^{M-1} w(k/M)\,R_k \cos(2\pi f k\,dt)\Big],
       \qquad R_k = \frac1N \sum_n (x_n-\bar x)(x_{n+k}-\bar x),

    on :math:`f_j = j/(2 L\,dt)`, j = 0..L, L = ``oversample`` M. The smoothing is set by
    ``bandwidth_hz`` :math:`B_e` (then :math:`M = \mathrm{round}(1.854/(B_e\,dt))`) or by
    ``max_lag`` M directly; a wider band gives a smoother, more biased estimate with
    :math:`\nu \approx 3.709 N/M` degrees of freedom. The smoothing conserves variance:
    the trapezoidal integral over the grid equals :math:`R_0` (the mean-removed variance)
    to round-off.

    Args:
        t_or_dt: dt [s] or uniformly sampled time [s], shape ``(n,)``.
        x: signal, shape ``(n,)``, unit U.
        bandwidth_hz: effective resolution bandwidth [Hz]; or
        max_lag: maximum lag M [samples], 2 <= M < n.
        oversample: integer frequency-grid refinement (the resolution stays B_e).

    Returns:
        ``(f, G)``: frequencies [Hz] and G [U^2/Hz], shape ``(oversample*M + 1,)``.
    """
    dt, x, _ = _pair(t_or_dt, x)
    m = _parzen_max_lag(dt, x.size, bandwidth_hz, max_lag)
    if int(oversample) != oversample or oversample < 1:
        raise ValueError(f"oversample must be a positive integer, got {oversample!r}.")
    f, g = _parzen_cross(dt, x, x, m, int(oversample))
    return f, g.real


def cross_spectrum(t_or_dt, x, y, *, method: str = "welch", segment_duration=None, overlap: float = 0.5,
                   bandwidth_hz=None, max_lag=None, window: str = "hann"):
    r"""One-sided cross-spectral density :math:`G_{xy}(f)` (complex, :math:`E[X^*Y]` convention).

    ``method="welch"`` uses ``segment_duration``/``overlap``/``window`` as
    :func:`welch_spectrum`; ``method="parzen"`` uses ``bandwidth_hz`` or ``max_lag`` as
    :func:`parzen_spectrum`, with the two-sided lag window on the cross-covariance.

    Args:
        t_or_dt: dt [s] or uniformly sampled time [s], shape ``(n,)``.
        x, y: signals, shape ``(n,)``, units U and V.

    Returns:
        ``(f, G_xy)``: frequencies [Hz] and G_xy [U V/Hz], complex.
    """
    dt, x, y = _pair(t_or_dt, x, y)
    if method == "welch":
        nperseg, noverlap = _welch_nperseg(dt, x.size, segment_duration, overlap)
        return _signal.csd(x, y, fs=1.0 / dt, window=window, nperseg=nperseg, noverlap=noverlap, detrend="constant")
    if method == "parzen":
        return _parzen_cross(dt, x, y, _parzen_max_lag(dt, x.size, bandwidth_hz, max_lag), 1)
    raise ValueError(f"method must be 'welch' or 'parzen', got {method!r}.")


def transfer_function(t_or_dt, x_in, y_out, *, estimator: str = "cross", method: str = "welch",
                      segment_duration=None, overlap: float = 0.5, bandwidth_hz=None, max_lag=None,
                      window: str = "hann"):
    r"""Transfer function from an input record (wave) to an output record (response).

    - ``estimator="cross"`` (default): :math:`H_1 = G_{xy}/G_{xx}`, complex; unbiased by
      noise on the output.
    - ``estimator="auto"``: :math:`|H| = \sqrt{G_{yy}/G_{xx}}`, real; biased high by output
      noise (:math:`|H|^2 + G_{nn}/G_{xx}`) and blind to phase.

    Coherence :math:`\gamma^2 = |G_{xy}|^2/(G_{xx}G_{yy})` in [0, 1] says where H can be
    trusted (the linear, noise-free part of the output power).

    Args:
        t_or_dt: dt [s] or uniformly sampled time [s], shape ``(n,)``.
        x_in: input, shape ``(n,)``, unit U (e.g. wave elevation, m).
        y_out: output, shape ``(n,)``, unit V.
        estimator: ``"cross"`` or ``"auto"`` (above).
        method, segment_duration, overlap, window, bandwidth_hz, max_lag: as in :func:`cross_spectrum`.

    Returns:
        ``(f, H, coherence)``: [Hz], H [V/U] and gamma^2 [-], each shape ``(m,)``.
    """
    if estimator not in ("cross", "auto"):
        raise ValueError(f"estimator must be 'cross' or 'auto', got {estimator!r}.")
    kw = dict(method=method, segment_duration=segment_duration, overlap=overlap,
              bandwidth_hz=bandwidth_hz, max_lag=max_lag, window=window)
    f, gxx = cross_spectrum(t_or_dt, x_in, x_in, **kw)
    _, gyy = cross_spectrum(t_or_dt, y_out, y_out, **kw)
    _, gxy = cross_spectrum(t_or_dt, x_in, y_out, **kw)
    gxx, gyy = gxx.real, gyy.real
    with np.errstate(divide="ignore", invalid="ignore"):
        coherence = np.abs(gxy) ** 2 / (gxx * gyy)
        h = gxy / gxx if estimator == "cross" else np.sqrt(gyy / gxx)
    return f, h, coherence


def spectral_moment(f, S, n: int, *, angular: bool = False) -> float:
    r"""Spectral moment :math:`m_n = \int f^n G(f)\,df` (trapezoidal rule).

    With ``angular=True``, :math:`m_n = \int \omega^n S(\omega)\,d\omega = (2\pi)^n \int f^n G(f)\,df`
    (the same density expressed per rad/s). So :math:`m_0` is the variance,
    :math:`T_{m01} = m_0/m_1` and :math:`T_z = \sqrt{m_0/m_2}` are periods [s] (``angular=False``).

    Args:
        f: frequencies [Hz], shape ``(m,)``, increasing.
        S: one-sided density [U^2/Hz], shape ``(m,)``.
        n: order (integer >= 0).

    Returns:
        m_n in U^2 Hz^n (U^2 (rad/s)^n with ``angular=True``).
    """
    f = _as_signal(f, "f", min_size=2)
    S = _as_signal(S, "S")
    _same_length(f, S, "f", "S")
    if np.any(np.diff(f) <= 0.0):
        raise ValueError("f must be strictly increasing. Suggested solution: sort (f, S) by frequency.")
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}.")
    scale = (2.0 * np.pi) ** n if angular else 1.0
    return float(scale * _trapezoid(f**n * S, f))
