"""Motion statistics against sinusoid and Rayleigh (narrow-band Gaussian) theory."""

import math

import numpy as np
import pytest
from scipy.stats import norm

from fpvjax.analysis import positive_peaks, statistics

# Rayleigh peaks of scale sigma: mean sqrt(pi/2) sigma; the highest third lies above
# a0 = sigma sqrt(2 ln 3) and its mean is a0 + 3 sqrt(2 pi) sigma Q(a0/sigma).
RAYLEIGH_MEAN = math.sqrt(math.pi / 2.0)
_A0 = math.sqrt(2.0 * math.log(3.0))
RAYLEIGH_THIRD = _A0 + 3.0 * math.sqrt(2.0 * math.pi) * norm.sf(_A0)


def test_rayleigh_constants():
    # H_1/3 = 4.004 sqrt(m0) for wave heights is the textbook value (Goda, Random Seas).
    assert RAYLEIGH_MEAN == pytest.approx(1.2533, abs=1e-4)
    assert 2.0 * RAYLEIGH_THIRD == pytest.approx(4.004, abs=1e-3)  # height = 2 x amplitude


def test_sinusoid_statistics():
    amplitude, period, n_periods = 0.3, 1.25, 20
    t = np.arange(n_periods * 400) * (period / 400)
    x = amplitude * np.sin(2 * np.pi * t / period + 0.3)
    s = statistics(x)
    assert s["rms"] == pytest.approx(amplitude / math.sqrt(2), rel=1e-9)
    assert s["std"] == pytest.approx(amplitude / math.sqrt(2), rel=1e-9)
    assert s["mean"] == pytest.approx(0.0, abs=1e-12)
    # 400 samples a period: a sampled crest is within A (1 - cos(pi/400)) = 3e-5 A of A.
    assert s["max"] == pytest.approx(amplitude, rel=4e-5)
    assert s["min"] == pytest.approx(-amplitude, rel=4e-5)
    assert s["mean_peak"] == pytest.approx(amplitude, rel=4e-5)
    assert s["significant"] == pytest.approx(amplitude, rel=4e-5)
    # 20 up-crossings, one in each period, bound 19 complete cycles.
    assert s["n_peaks"] == n_periods - 1


def test_peaks_are_raw_values_not_from_the_mean():
    t = np.arange(8000) * (1.0 / 400)
    x = 1.5 + 0.3 * np.sin(2 * np.pi * t + 0.3)
    s = statistics(x)
    assert s["mean_peak"] == pytest.approx(1.8, rel=4e-5)
    assert s["rms"] == pytest.approx(math.sqrt(1.5**2 + 0.3**2 / 2), rel=1e-9)


def test_positive_peaks_by_hand():
    # mean 8/9: up-crossings before samples 1, 5 and 7 bound the cycles [1, 5) and [5, 7).
    x = [-1.0, 1.0, 3.0, 1.0, -1.0, 2.0, -1.0, 5.0, -1.0]
    np.testing.assert_array_equal(positive_peaks(x), [3.0, 2.0])


def test_rayleigh_cycles_give_rayleigh_statistics():
    # Cycles a_k sin(2 pi j / 64) with Rayleigh a_k: each cycle's sampled crest is a_k
    # exactly and the record std equals the Rayleigh scale. 20000 cycles: sampling
    # error of the ratios about 0.5 %, tolerance 2 %.
    rng = np.random.default_rng(7)
    a = rng.rayleigh(scale=0.04, size=20000)
    x = (a[:, None] * np.sin(2 * np.pi * np.arange(64) / 64)[None, :]).ravel()
    s = statistics(x)
    assert s["n_peaks"] == a.size - 1
    assert s["mean_peak"] / s["std"] == pytest.approx(RAYLEIGH_MEAN, rel=0.02)
    assert s["significant"] / s["std"] == pytest.approx(RAYLEIGH_THIRD, rel=0.02)


def test_narrow_band_gaussian_process():
    # Random-phase synthesis over 0.95-1.05 Hz (a 10 % band, ~2600 components): Gaussian,
    # narrow-band, so crests per zero-up-crossing cycle are close to Rayleigh: mean peak
    # 1.2533 sigma, significant (H_s/2) 2.002 sigma. ~2600 independent envelope values.
    rng = np.random.default_rng(3)
    n, dt = 2**19, 0.05
    f = np.fft.rfftfreq(n, dt)
    spectrum = np.where((f > 0.95) & (f < 1.05), np.exp(2j * np.pi * rng.random(f.size)), 0.0)
    x = np.fft.irfft(spectrum, n)
    s = statistics(x)
    assert s["mean_peak"] / s["std"] == pytest.approx(1.2533, rel=0.02)
    assert s["significant"] / s["std"] == pytest.approx(2.002, rel=0.02)


def test_nans_are_ignored():
    rng = np.random.default_rng(0)
    x = np.sin(np.linspace(0, 40, 2001)) + 0.1 * rng.standard_normal(2001)
    with_nans = x.copy()
    with_nans[[5, 300, 1700]] = np.nan
    expected = statistics(np.delete(x, [5, 300, 1700]))
    got = statistics(with_nans)
    for key in expected:
        assert got[key] == pytest.approx(expected[key], rel=1e-14, nan_ok=True)


def test_no_complete_cycle_gives_nan_peaks():
    s = statistics(np.linspace(0.0, 1.0, 50))
    assert s["n_peaks"] == 0 and math.isnan(s["mean_peak"]) and math.isnan(s["significant"])
    assert s["max"] == 1.0 and s["mean"] == pytest.approx(0.5)


def test_bad_input_messages():
    with pytest.raises(ValueError, match="empty"):
        statistics([])
    with pytest.raises(ValueError, match="no finite samples"):
        statistics([np.nan, np.nan])
    with pytest.raises(ValueError, match="1-D"):
        positive_peaks(np.zeros((3, 4)))
