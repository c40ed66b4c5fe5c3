"""Spectral estimates against white-noise, AR(1) and FIR-filter theory."""

import math

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.signal import lfilter

from fpvjax.analysis import (
    PARZEN_BANDWIDTH_LAG,
    cross_spectrum,
    parzen_lag_window,
    parzen_spectrum,
    spectral_moment,
    transfer_function,
    welch_spectrum,
)

DT = 0.02  # 50 Hz, the tension sampling rate of the reference tests


def _rect_sum(f, S):
    return float(np.sum(S) * (f[1] - f[0]))


def test_parzen_constants():
    # 1 / int_{-1}^{1} w(u)^2 du = 280/151 (Jenkins & Watts table 6.5: bandwidth 1.86/M).
    u = np.linspace(-1.0, 1.0, 200001)
    assert 1.0 / trapezoid(parzen_lag_window(u) ** 2, u) == pytest.approx(PARZEN_BANDWIDTH_LAG, rel=1e-8)
    assert parzen_lag_window([0.0, 0.5, 1.0]).tolist() == [1.0, 0.25, 0.0]


def test_welch_single_boxcar_segment_is_parseval_exact():
    x = np.random.default_rng(0).standard_normal(4096) + 3.0
    f, S = welch_spectrum(DT, x, segment_duration=4096 * DT, window="boxcar")
    assert _rect_sum(f, S) == pytest.approx(np.var(x), rel=1e-12)


def test_welch_white_noise_level_and_variance():
    # White noise of variance s^2 has G = 2 s^2 dt; ~2000 averaged segments.
    x = 0.3 * np.random.default_rng(1).standard_normal(2**18)
    t = np.arange(x.size) * DT
    f, S = welch_spectrum(t, x, segment_duration=256 * DT)
    assert np.mean(S[1:-1]) == pytest.approx(2 * 0.09 * DT, rel=0.01)
    assert spectral_moment(f, S, 0) == pytest.approx(np.var(x), rel=0.01)


@pytest.mark.parametrize("oversample", [1, 3])
def test_parzen_smoothing_conserves_variance(oversample):
    x = np.cumsum(np.random.default_rng(2).standard_normal(5000))  # strongly red
    f, S = parzen_spectrum(DT, x, max_lag=400, oversample=oversample)
    assert f.size == 400 * oversample + 1 and f[-1] == pytest.approx(0.5 / DT)
    assert spectral_moment(f, S, 0) == pytest.approx(np.var(x), rel=1e-10)


def test_parzen_ar1_matches_theory():
    # x_n = phi x_{n-1} + e_n: G(f) = 2 s_e^2 dt / |1 - phi e^{-i 2 pi f dt}|^2.
    # N/M = 1024 gives nu = 3.709 N/M = 3798 dof, 2.3 % scatter per estimate.
    phi, n, m = 0.6, 2**18, 256
    x = lfilter([1.0], [1.0, -phi], np.random.default_rng(3).standard_normal(n))
    f, S = parzen_spectrum(DT, x, max_lag=m)
    theory = 2 * DT / np.abs(1 - phi * np.exp(-2j * np.pi * f * DT)) ** 2
    ratio = S[1:-1] / theory[1:-1]
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.01)
    assert np.max(np.abs(ratio - 1.0)) < 5 * math.sqrt(2 * m / (PARZEN_BANDWIDTH_LAG * 2 * n))


def test_parzen_bandwidth_sets_the_scatter():
    # Relative variance of a smoothed estimate is 1/(B_e T) = 2/nu (Bendat & Piersol
    # eq. 8.158): checks the bandwidth <-> lag constant on 40 white-noise records.
    rng = np.random.default_rng(4)
    n, bandwidth = 2**15, 0.9
    estimates = np.array([parzen_spectrum(DT, rng.standard_normal(n), bandwidth_hz=bandwidth)[1] for _ in range(40)])
    m = estimates.shape[1] - 1
    assert m == round(PARZEN_BANDWIDTH_LAG / (bandwidth * DT))
    effective_bandwidth = PARZEN_BANDWIDTH_LAG / (m * DT)
    scatter = np.mean(np.std(estimates[:, 1:-1], axis=0) / (2 * DT))
    assert scatter == pytest.approx(1.0 / math.sqrt(effective_bandwidth * n * DT), rel=0.1)


H_TAPS = (0.5, 0.3)


def _fir_response(f):
    return H_TAPS[0] + H_TAPS[1] * np.exp(-2j * np.pi * f * DT)


@pytest.mark.parametrize("method,kw", [("welch", {"segment_duration": 512 * DT}), ("parzen", {"max_lag": 256})])
def test_transfer_function_noise_free(method, kw):
    x = np.random.default_rng(5).standard_normal(2**16)
    y = lfilter(H_TAPS, [1.0], x)
    f, H, coh = transfer_function(DT, x, y, method=method, **kw)
    assert np.max(np.abs(H - _fir_response(f)) / np.abs(_fir_response(f))) < 0.01
    assert np.min(coh) > 0.99


def test_transfer_function_with_output_noise():
    # Output noise n (white, variance s_n^2) leaves H1 unbiased, biases the auto
    # estimate to sqrt(|H|^2 + s_n^2/s_x^2) and lowers coherence to |H|^2/(|H|^2 + s_n^2/s_x^2).
    rng = np.random.default_rng(6)
    x = rng.standard_normal(2**17)
    y = lfilter(H_TAPS, [1.0], x) + 0.3 * rng.standard_normal(x.size)
    kw = dict(segment_duration=256 * DT)
    f, H1, coh = transfer_function(DT, x, y, **kw)
    _, Ha, _ = transfer_function(DT, x, y, estimator="auto", **kw)
    h2 = np.abs(_fir_response(f)) ** 2
    assert np.median(np.abs(H1 - _fir_response(f)) / np.sqrt(h2)) < 0.03
    assert np.median(np.abs(Ha / np.sqrt(h2 + 0.09) - 1.0)) < 0.03
    assert np.mean(coh - h2 / (h2 + 0.09)) == pytest.approx(0.0, abs=0.01)


def test_cross_spectrum_sign_convention_is_a_delay():
    # y(t) = x(t - d): G_xy = G_xx e^{-i omega d}, so H1 = e^{-i omega d} (E[X* Y] convention).
    # The lag window weights lag d by w(d/M), a magnitude bias of 6 (3/128)^2 = 0.3 %.
    e = np.random.default_rng(8).standard_normal(2**15 + 3)
    x_in, y_out = e[3:], e[:-3]  # y_out[n] = x_in[n - 3]
    f, Gxy = cross_spectrum(DT, x_in, y_out, method="parzen", max_lag=128)
    _, Gxx = cross_spectrum(DT, x_in, x_in, method="parzen", max_lag=128)
    expected = parzen_lag_window(3 / 128) * np.exp(-2j * np.pi * f * 3 * DT)
    assert np.max(np.abs(Gxy / Gxx.real - expected)) < 0.02
    assert np.median(np.abs(Gxy / Gxx.real - expected)) < 0.005


def test_spectral_moments():
    # G(f) = f e^{-f} has m_n = (n + 1)!.
    f = np.linspace(0.0, 60.0, 60001)
    S = f * np.exp(-f)
    for n in range(4):
        assert spectral_moment(f, S, n) == pytest.approx(math.factorial(n + 1), rel=1e-5)
        assert spectral_moment(f, S, n, angular=True) == pytest.approx((2 * np.pi) ** n * math.factorial(n + 1), rel=1e-5)


def test_moments_of_a_sinusoid():
    t = np.arange(2**15) * DT
    x = 0.04 * np.sin(2 * np.pi * 0.8 * t)
    f, S = welch_spectrum(t, x, segment_duration=50.0)
    m0, m1 = spectral_moment(f, S, 0), spectral_moment(f, S, 1)
    assert m0 == pytest.approx(0.04**2 / 2, rel=0.01)
    assert m1 / m0 == pytest.approx(0.8, rel=0.01)


def test_bad_input_messages():
    x = np.zeros(100)
    t_bad = np.cumsum(np.r_[0.02 * np.ones(50), 0.03 * np.ones(50)])
    with pytest.raises(ValueError, match="uniformly sampled"):
        welch_spectrum(t_bad, x, segment_duration=0.5)
    with pytest.raises(ValueError, match="mismatched lengths"):
        welch_spectrum(t_bad[:-1], x, segment_duration=0.5)
    with pytest.raises(ValueError, match="shorter than the record"):
        welch_spectrum(DT, x, segment_duration=10.0)
    with pytest.raises(ValueError, match="segment_duration"):
        welch_spectrum(DT, x, segment_duration=None)
    with pytest.raises(ValueError, match="exactly one of bandwidth_hz"):
        parzen_spectrum(DT, x, bandwidth_hz=1.0, max_lag=10)
    with pytest.raises(ValueError, match="widen bandwidth_hz"):
        parzen_spectrum(DT, x, bandwidth_hz=0.01)
    with pytest.raises(ValueError, match="mismatched lengths"):
        cross_spectrum(DT, x, x[:-1], segment_duration=0.5)
    with pytest.raises(ValueError, match="empty or too short"):
        welch_spectrum(DT, [], segment_duration=0.5)
    with pytest.raises(ValueError, match="strictly increasing"):
        spectral_moment([0.0, 2.0, 1.0], [1.0, 1.0, 1.0], 0)
    with pytest.raises(ValueError, match="oversample must be a positive integer"):
        parzen_spectrum(DT, np.random.default_rng(0).standard_normal(100), max_lag=10, oversample=0)
