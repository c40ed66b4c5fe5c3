"""Comparison of a simulated run with a measured one, on signals of known lag, bias and scale.

Tolerances: on one time axis the statistics are closed-form sums, exact to round-off.
Across rates the simulated record is interpolated linearly onto the measured times: at a
fraction u of a step h between samples, cos(omega t) comes out short by
(omega h)^2 u (1 - u) / 2 times the local value. 200 Hz onto 120 Hz visits u = 0, 1/3, 2/3
equally, so a sinusoid's amplitude is scaled by 1 - (omega h)^2 (4/27) / 2 (5.1e-5 at
T = 1.2 s), which the test predicts rather than tolerates. The parabolic lag refinement
on a correlation peak sampled at 120 Hz is good to ~1e-5 s for these band-limited signals.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fpvjax.analysis import compare_runs, time_lag
from fpvjax.io import Run

T_WAVE = 1.2
OMEGA = 2.0 * math.pi / T_WAVE
T_MEAS = np.arange(3600) / 120.0  # 30 s at 120 Hz: 25 whole wave periods
T_SIM = np.arange(6000) / 200.0  # 30 s at 200 Hz
REGULAR = {"case": "WR3", "kind": "regular", "wave_period": T_WAVE, "wave_height": 0.045}
#: Amplitude factor of 200 Hz -> 120 Hz linear interpolation at T_WAVE (module docstring).
INTERP_GAIN = 1.0 - (OMEGA / 200.0) ** 2 * (4.0 / 27.0) / 2.0


def _heave(t, lag=0.0):
    return 0.02 * np.cos(OMEGA * (t - lag))


def _irregular(t, lag=0.0, seed=3):
    rng = np.random.default_rng(seed)
    f = np.linspace(0.4, 2.0, 80)
    a = 0.01 * rng.uniform(0.5, 1.0, f.size)
    phase = rng.uniform(0.0, 2.0 * math.pi, f.size)
    return np.sum(a[:, None] * np.cos(2.0 * math.pi * f[:, None] * (t - lag) + phase[:, None]), axis=0)


def test_bias_and_scale_on_one_time_axis_are_exact():
    amplitude, scale, bias = 0.02, 1.25, 0.003
    x = amplitude * np.sin(OMEGA * T_MEAS)  # samples hit the crest: t = 0.3 s is sample 36
    measured = Run({"body1_surge": (T_MEAS, x)})
    simulated = Run({"body1_surge": (T_MEAS, scale * x + bias)})
    r = compare_runs(simulated, measured)["body1_surge"]
    rms = math.sqrt((scale - 1.0) ** 2 * amplitude**2 / 2.0 + bias**2)
    assert r["unit"] == "m" and r["n_samples"] == 3600
    assert r["t_start"] == 0.0 and r["t_end"] == pytest.approx(T_MEAS[-1], abs=0.0)
    assert r["rms_error"] == pytest.approx(rms, rel=1e-12)
    assert r["normalised_rms_error"] == pytest.approx(rms / (amplitude / math.sqrt(2.0)), rel=1e-12)
    assert r["bias"] == pytest.approx(bias, rel=1e-10)
    assert r["max_abs_error"] == pytest.approx((scale - 1.0) * amplitude + bias, rel=1e-12)
    assert r["correlation"] == pytest.approx(1.0, abs=1e-12)
    assert r["amplitude_ratio"] == pytest.approx(scale, rel=1e-12)
    assert r["time_lag_s"] == pytest.approx(0.0, abs=1e-12)
    assert r["first_harmonic"] is None  # no kind attribute: not a regular run


def test_regular_lag_across_sampling_rates():
    tau = 0.0437  # 5.24 measured samples
    measured = Run({"body1_heave": (T_MEAS, _heave(T_MEAS))}, REGULAR)
    simulated = Run({"body1_heave": (T_SIM, 1.1 * _heave(T_SIM, tau))}, REGULAR)
    r = compare_runs(simulated, measured)["body1_heave"]
    assert r["time_lag_s"] == pytest.approx(tau, abs=1e-5)
    assert r["lag_correlation"] == pytest.approx(1.0, abs=1e-6)
    assert r["lag_at_search_limit"] is False
    h = r["first_harmonic"]
    assert h["period_s"] == T_WAVE
    assert h["amplitude_measured"] == pytest.approx(0.02, rel=1e-12)
    assert h["amplitude_ratio"] == pytest.approx(1.1 * INTERP_GAIN, rel=1e-6)
    assert h["phase_difference_rad"] == pytest.approx(-OMEGA * tau, abs=1e-6)
    assert h["phase_lag_s"] == pytest.approx(tau, abs=1e-7)
    # Lag and phase say the same for a sinusoid; the correlation at zero lag is cos(omega tau).
    assert r["correlation"] == pytest.approx(math.cos(OMEGA * tau), abs=1e-4)
    assert r["amplitude_ratio"] == pytest.approx(1.1 * INTERP_GAIN, rel=1e-6)


def test_regular_lag_is_taken_within_half_a_period():
    # A lag of 0.8 T looks like a lead of 0.2 T: the first harmonic cannot tell them apart.
    tau = 0.8 * T_WAVE
    measured = Run({"body1_pitch": (T_MEAS, _heave(T_MEAS))}, REGULAR)
    simulated = Run({"body1_pitch": (T_MEAS, _heave(T_MEAS, tau))}, REGULAR)
    r = compare_runs(simulated, measured)["body1_pitch"]
    assert r["unit"] == "rad"
    assert r["time_lag_s"] == pytest.approx(tau - T_WAVE, abs=1e-5)
    assert r["first_harmonic"]["phase_lag_s"] == pytest.approx(tau - T_WAVE, abs=1e-9)


def test_irregular_lag_bias_scale_with_gaps():
    tau, scale, bias = -0.031, 0.8, -0.002  # simulation leads by 3.7 samples
    x_m = _irregular(T_MEAS)
    x_m[1000:1100] = np.nan  # a measured drop-out
    x_s = scale * _irregular(T_SIM, tau) + bias
    x_s[4000:4050] = np.nan  # a simulated gap (t = 20 .. 20.25 s)
    measured = Run({"body2_sway": (T_MEAS, x_m)}, {"kind": "irregular"})
    simulated = Run({"body2_sway": (T_SIM, x_s)}, {"kind": "irregular"})
    r = compare_runs(simulated, measured)["body2_sway"]
    assert r["time_lag_s"] == pytest.approx(tau, abs=2e-5)
    assert r["lag_correlation"] == pytest.approx(1.0, abs=1e-4)
    # Samples where either is missing are skipped: the sim gap [20, 20.245] s knocks out
    # the measured samples strictly inside (20 - 1/200, 20.25) s (linear interpolation).
    n_sim_gap = np.count_nonzero((T_MEAS > 20.0 - 1.0 / 200.0) & (T_MEAS < 20.25))
    assert r["n_samples"] == 3600 - 100 - n_sim_gap
    # Reference by hand on the valid samples, with the exact (not interpolated) simulation.
    s_exact = scale * _irregular(T_MEAS, tau) + bias
    valid = np.isfinite(x_m) & ~((T_MEAS > 20.0 - 1.0 / 200.0) & (T_MEAS < 20.25))
    e = s_exact[valid] - x_m[valid]
    assert r["bias"] == pytest.approx(np.mean(e), abs=1e-6)
    assert r["rms_error"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-3)
    assert r["amplitude_ratio"] == pytest.approx(np.std(s_exact[valid]) / np.std(x_m[valid]), rel=1e-3)
    assert r["first_harmonic"] is None


def test_common_window_and_tension_rates():
    t_m = np.arange(0.0, 20.0, 0.02)  # tensions at 50 Hz, 0 .. 20 s
    t_s = 5.0 + np.arange(2500) / 100.0  # simulation at 100 Hz, 5 .. 29.99 s
    measured = Run({"rope3_tension": (t_m, 0.1 + 0.02 * np.cos(OMEGA * t_m))}, REGULAR)
    simulated = Run({"rope3_tension": (t_s, 0.12 + 0.02 * np.cos(OMEGA * t_s))}, REGULAR)
    r = compare_runs(simulated, measured)["rope3_tension"]
    assert r["unit"] == "N"
    assert r["t_start"] == 5.0 and r["t_end"] == pytest.approx(19.98, abs=1e-12)
    assert r["n_samples"] == 750
    assert r["bias"] == pytest.approx(0.02, abs=1e-6)
    assert r["rms_error"] == pytest.approx(0.02, rel=1e-4)
    assert r["first_harmonic"]["phase_difference_rad"] == pytest.approx(0.0, abs=1e-6)
    w = compare_runs(simulated, measured, window=(8.0, 14.0))["rope3_tension"]
    assert (w["t_start"], w["t_end"], w["n_samples"]) == (8.0, 14.0, 301)


def test_only_common_channels_and_json():
    measured = Run({"body1_surge": (T_MEAS, _heave(T_MEAS)), "wave_elevation": (T_MEAS, _heave(T_MEAS))}, REGULAR)
    simulated = Run({"body1_surge": (T_SIM, _heave(T_SIM)), "line1_tension": (T_SIM, 0.245 + 0 * T_SIM)}, REGULAR)
    result = compare_runs(simulated, measured)
    assert list(result) == ["body1_surge"]
    again = json.loads(json.dumps(result, allow_nan=False))
    assert again["body1_surge"]["first_harmonic"]["amplitude_ratio"] == pytest.approx(INTERP_GAIN, rel=1e-6)


def test_constant_record_gives_none_not_nan():
    measured = Run({"line1_tension": (T_MEAS, np.full(T_MEAS.size, 0.245))})
    simulated = Run({"line1_tension": (T_MEAS, np.full(T_MEAS.size, 0.25))})
    r = compare_runs(simulated, measured)["line1_tension"]
    assert r["bias"] == pytest.approx(0.005, rel=1e-12)
    assert r["normalised_rms_error"] is None and r["correlation"] is None and r["time_lag_s"] is None
    json.dumps(r, allow_nan=False)


def test_time_lag_on_arrays():
    dt = 1.0 / 120.0
    a = _irregular(T_MEAS)
    b = _irregular(T_MEAS, 0.1)
    lag, peak = time_lag(T_MEAS, a, b, max_lag=1.0)
    assert lag == pytest.approx(0.1, abs=1e-5) and peak == pytest.approx(1.0, abs=1e-4)
    lag, _ = time_lag(dt, b, a, max_lag=1.0)
    assert lag == pytest.approx(-0.1, abs=1e-5)


def test_bad_input_is_refused_with_the_fix():
    measured = Run({"body1_surge": (T_MEAS, _heave(T_MEAS))}, REGULAR)
    late = Run({"body1_surge": (T_MEAS + 100.0, _heave(T_MEAS))}, REGULAR)
    with pytest.raises(ValueError, match=r"channel 'body1_surge': no overlap in time.*same clock"):
        compare_runs(late, measured)
    with pytest.raises(ValueError, match=r"unknown channel 'body1_heave': the simulated run has no such channel"):
        compare_runs(measured, measured, channels=["body1_heave"])
    other = Run({"rope1_tension": (T_MEAS, _heave(T_MEAS))})
    with pytest.raises(ValueError, match="no channel in common"):
        compare_runs(other, measured)
    with pytest.raises(ValueError, match=r"window \(40.0, 50.0\) s does not overlap"):
        compare_runs(measured, measured, window=(40.0, 50.0))
    with pytest.raises(ValueError, match="t_end > t_start"):
        compare_runs(measured, measured, window=(5.0, 1.0))
    no_period = Run({"body1_surge": (T_MEAS, _heave(T_MEAS))}, {"kind": "regular"})
    with pytest.raises(ValueError, match="pass wave_period="):
        compare_runs(no_period, no_period)
    other_period = Run({"body1_surge": (T_MEAS, _heave(T_MEAS))}, {**REGULAR, "wave_period": 1.0})
    with pytest.raises(ValueError, match="different wave periods"):
        compare_runs(other_period, measured)
    gappy = Run({"body1_surge": (T_MEAS, np.full(T_MEAS.size, np.nan))})
    with pytest.raises(ValueError, match=r"only 0 samples .* leave the channel out"):
        compare_runs(measured, gappy)
    with pytest.raises(ValueError, match="mismatched lengths"):
        time_lag(0.01, np.zeros(100), np.zeros(90), max_lag=0.1)
    with pytest.raises(ValueError, match="half the record"):
        time_lag(0.01, np.ones(100), np.ones(100), max_lag=0.9)
