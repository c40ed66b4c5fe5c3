"""First-harmonic fits and RAOs against known sinusoids."""

import math

import numpy as np
import pytest

from fpvjax.analysis import first_harmonic, rao_curve, rao_from_regular


def test_phase_convention():
    # x = A cos(omega t + phi): cos gives phase 0, sin gives -pi/2.
    t = np.arange(0.0, 20.0, 0.01)
    omega = 2 * np.pi / 1.25
    amplitude, phase = first_harmonic(t, 0.1 * np.sin(omega * t), 1.25)
    assert amplitude == pytest.approx(0.1, abs=1e-12)
    assert phase == pytest.approx(-math.pi / 2, abs=1e-10)


@pytest.mark.parametrize("window", [None, (3.3, 17.9)])
def test_noise_free_sinusoid_exact(window):
    # Least squares on c + a cos + b sin is exact for a sinusoid plus a constant,
    # whatever the window and sampling (1.3725 s is not a whole number of 0.01 s steps).
    t = np.arange(0.0, 25.0, 0.01)
    period = 1.3725
    x = 0.2 + 0.05 * np.cos(2 * np.pi * t / period + 0.7)
    amplitude, phase = first_harmonic(t, x, period, window=window)
    assert amplitude == pytest.approx(0.05, abs=1e-10)
    assert phase == pytest.approx(0.7, abs=1e-10)


def test_whole_periods_reject_higher_harmonics():
    # 100 samples a period: over whole periods the 2nd and 3rd harmonics are exactly
    # orthogonal to the first, so they do not leak into it.
    t = np.arange(0.0, 30.0, 0.01)
    w = 2 * np.pi / 1.0
    x = 0.3 + 0.05 * np.cos(w * t + 0.7) + 0.02 * np.cos(2 * w * t + 1.0) + 0.01 * np.sin(3 * w * t)
    amplitude, phase = first_harmonic(t, x, 1.0, window=(2.0, 29.55))
    assert amplitude == pytest.approx(0.05, abs=1e-10)
    assert phase == pytest.approx(0.7, abs=1e-10)
    # Not a whole number of samples a period: leakage stays below 1e-4 of the amplitude.
    period = 1.3725
    w = 2 * np.pi / period
    x = 0.05 * np.cos(w * t + 0.7) + 0.02 * np.cos(2 * w * t + 1.0)
    amplitude, phase = first_harmonic(t, x, period)
    assert amplitude == pytest.approx(0.05, rel=1e-4)
    assert phase == pytest.approx(0.7, abs=1e-4)


def _run(period, rao, t, wave_amplitude=0.02, wave_phase=0.4):
    w = 2 * np.pi / period
    wave = wave_amplitude * np.cos(w * t + wave_phase)
    response = abs(rao) * wave_amplitude * np.cos(w * t + wave_phase + np.angle(rao)) + 0.001
    return response, wave


def test_rao_noise_free_exact():
    t = np.arange(0.0, 30.0, 1 / 120)
    rao = 1.7 * np.exp(-0.9j)
    response, wave = _run(1.29, rao, t)
    assert abs(rao_from_regular(t, response, wave, 1.29) - rao) < 1e-10
    assert abs(rao_from_regular(t, response, wave, 1.29, window=(10.0, 28.0)) - rao) < 1e-10


def test_rao_with_wave_on_its_own_clock():
    # Motions at 120 Hz and the wave gauge at 50 Hz, as in the reference tank test.
    t_motion, t_wave = np.arange(0.0, 30.0, 1 / 120), np.arange(0.0, 30.0, 0.02)
    rao = 0.8 * np.exp(2.1j)
    response, _ = _run(1.52, rao, t_motion)
    _, wave = _run(1.52, rao, t_wave)
    got = rao_from_regular(t_motion, response, wave, 1.52, window=(5.0, 29.0), wave_time=t_wave)
    assert abs(got - rao) < 1e-10


def test_rao_within_one_percent_with_ten_percent_noise():
    # Noise of std 10 % of each amplitude, 50 periods of 120 samples: the amplitude
    # standard error is 0.1 A sqrt(2/6000) = 0.18 % per signal, 1 % is > 3 sigma of the ratio.
    rng = np.random.default_rng(11)
    period = 1.0
    t = np.arange(0.0, 50 * period, period / 120)
    rao = 1.3 * np.exp(-0.5j)
    response, wave = _run(period, rao, t)
    response = response + 0.1 * abs(rao) * 0.02 * rng.standard_normal(t.size)
    wave = wave + 0.1 * 0.02 * rng.standard_normal(t.size)
    got = rao_from_regular(t, response, wave, period)
    assert abs(got - rao) / abs(rao) < 0.01


def test_rao_curve_sorts_by_period():
    t = np.arange(0.0, 30.0, 0.01)
    cases = {1.45: 1.1 * np.exp(-0.2j), 1.00: 0.4 * np.exp(-0.05j), 1.20: 0.8 * np.exp(-0.1j)}
    runs = [(p, t, *_run(p, r, t)) for p, r in cases.items()]
    runs[1] = runs[1] + ((5.0, 29.0),)  # a run with its own steady window
    periods, raos = rao_curve(runs)
    np.testing.assert_allclose(periods, [1.00, 1.20, 1.45])
    np.testing.assert_allclose(raos, [cases[1.00], cases[1.20], cases[1.45]], atol=1e-10)


def test_bad_input_messages():
    t = np.arange(0.0, 5.0, 0.01)
    x = np.cos(t)
    with pytest.raises(ValueError, match="longer than the record"):
        first_harmonic(t, x, 6.0)
    with pytest.raises(ValueError, match="mismatched lengths"):
        first_harmonic(t, x[:-1], 1.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        first_harmonic(t[::-1], x, 1.0)
    with pytest.raises(ValueError, match="empty"):
        first_harmonic([], [], 1.0)
    with pytest.raises(ValueError, match="shorter than one period"):
        first_harmonic(t, x, 1.0, window=(1.0, 1.5))
    with pytest.raises(ValueError, match="outside the record"):
        first_harmonic(t, x, 1.0, window=(1.0, 9.0))
    with pytest.raises(ValueError, match="positive number of seconds"):
        first_harmonic(t, x, -1.0)
    with pytest.raises(ValueError, match="zero first-harmonic amplitude"):
        rao_from_regular(t, x, np.zeros_like(t), 1.0)
