"""Snatch-load detection on records with planted slack-then-retension events."""

import math

import numpy as np
import pytest

from fpvjax.analysis import detect_snatch, snatch_summary

DT = 0.02          # 50 Hz, as the tensions of the reference tests
PRETENSION = 0.245  # N, mooring-line pretension of the reference system
# (start sample, slack samples, peak [N], rise rate [N/s]); rises last whole samples.
PLANTED = [(500, 25, 1.0, 25.0), (1250, 10, 1.5, 25.0), (2000, 40, 2.0, 100.0)]


def _record(noise_in_slack=0.0, seed=0):
    n = 3000
    t = np.arange(n) * DT
    tension = PRETENSION + 0.02 * np.sin(2 * np.pi * t / 1.2)
    rng = np.random.default_rng(seed)
    for start, slack, peak, rate in PLANTED:
        tension[start:start + slack] = noise_in_slack * rng.random(slack)
        rise = round(peak / rate / DT)
        i0 = start + slack - 1  # last slack sample, tension 0 (or noise)
        tension[i0] = 0.0
        tension[i0:i0 + rise + 1] = rate * DT * np.arange(rise + 1)
        i_peak = i0 + rise
        tail = np.arange(1, 100)
        tension[i_peak + 1:i_peak + 100] = tension[i_peak + 1:i_peak + 100] + (peak - PRETENSION) * np.exp(-tail * DT / 0.2)
    return t, tension


def test_planted_events_found():
    t, tension = _record()
    events = detect_snatch(t, tension)
    assert len(events) == len(PLANTED)
    for e, (start, slack, peak, rate) in zip(events, PLANTED):
        assert e.peak_tension == pytest.approx(peak, rel=1e-12)
        assert e.max_rise_rate == pytest.approx(rate, rel=1e-9)
        # Slack begins between the last taut sample and the first zero one.
        assert t[start - 1] <= e.t_slack_start <= t[start]
        # Re-tension at 1 % of the median (~pretension) on the ramp: within one sample.
        i_ret = start + slack - 1
        assert t[i_ret] < e.t_retension <= t[i_ret + 1]
        assert e.index == i_ret + 1
        assert e.t_peak == pytest.approx(t[i_ret + round(peak / rate / DT)], abs=1e-12)
        assert e.slack_duration == pytest.approx(slack * DT, abs=DT)
    summary = snatch_summary(events)
    assert summary["events"] == 3
    assert summary["max_peak_N"] == pytest.approx(2.0, rel=1e-12)
    assert summary["max_rise_N_per_s"] == pytest.approx(100.0, rel=1e-9)


def test_taut_record_has_no_events():
    t = np.arange(3000) * DT
    tension = PRETENSION + 0.2 * np.sin(2 * np.pi * t / 1.2)  # dips to 0.045 N, never slack
    events = detect_snatch(t, tension)
    assert events == []
    summary = snatch_summary(events)
    assert summary["events"] == 0 and math.isnan(summary["max_peak_N"])


def test_several_lines_report_where():
    t, tension = _record()
    taut = PRETENSION + 0.05 * np.sin(2 * np.pi * t / 1.5)
    events = detect_snatch(t, np.column_stack([taut, tension, tension]))
    assert snatch_summary(events)["events_per_line"] == {1: 3, 2: 3}


def test_hysteresis_merges_noise_around_the_threshold():
    # Slack spells of noise in [0, 5 mN) straddle the 2.45 mN slack threshold: without
    # hysteresis each upward crossing is an event, with a 20 % re-tension level one per spell.
    t, tension = _record(noise_in_slack=0.005, seed=1)
    assert len(detect_snatch(t, tension)) > len(PLANTED)
    events = detect_snatch(t, tension, retension_fraction=0.2)
    assert len(events) == len(PLANTED)
    assert [e.peak_tension for e in events] == pytest.approx([p for _, _, p, _ in PLANTED], rel=1e-12)


def test_peak_window_and_min_slack_duration():
    t, tension = _record()
    # Only the 40-sample (0.8 s) spell lasts longer than 0.6 s.
    events = detect_snatch(t, tension, min_slack_duration=0.6)
    assert [e.peak_tension for e in events] == pytest.approx([2.0])
    # A window shorter than the 0.06 s rise of event 2 cuts its peak to the ramp at 0.04 s.
    events = detect_snatch(t, tension, peak_window=0.045)
    assert events[1].peak_tension == pytest.approx(25.0 * 0.04, rel=1e-9)


def test_static_tension_given():
    t, tension = _record()
    events = detect_snatch(t, tension, static_tension=PRETENSION)
    assert len(events) == 3


def test_bad_input_messages():
    t = np.arange(100) * DT
    with pytest.raises(ValueError, match="pass static_tension="):
        detect_snatch(t, np.zeros(100))
    with pytest.raises(ValueError, match="mismatched lengths"):
        detect_snatch(t, np.ones(99))
    with pytest.raises(ValueError, match="strictly increasing"):
        detect_snatch(t[::-1], np.ones(100))
    with pytest.raises(ValueError, match="slack_fraction <= retension_fraction"):
        detect_snatch(t, np.ones(100), slack_fraction=0.1, retension_fraction=0.05)
    with pytest.raises(ValueError, match="one per column of tension"):
        detect_snatch(t, np.ones((100, 2)), static_tension=[0.2, 0.2, 0.2])
