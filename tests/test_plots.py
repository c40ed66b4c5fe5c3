"""Plots: the figures carry the data they were given, in the displayed units, and the files are real PNGs.

Each test reads numbers back from the figure (line data, bar heights, collection
segments, colour normalisation) and compares them with the input converted to mm, deg
or N, exactly (the conversion is one multiplication), or with the PNG's pixel size.
"""

from __future__ import annotations

import math
import os

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from matplotlib.patches import Rectangle

import fpvjax.plots._run as plots_run
from fpvjax.analysis import decay_analysis, detect_snatch, fit_linear_quadratic_damping, statistics, welch_spectrum
from fpvjax.array import default_array
from fpvjax.io import Run
from fpvjax.plots import (
    KIND_COLORS,
    plot_array_plan,
    plot_decay,
    plot_rao,
    plot_run,
    plot_snatch,
    plot_spectra,
    plot_tension_statistics,
    plot_time_series,
    save_figure,
)

T_WAVE = 1.2
OMEGA = 2.0 * math.pi / T_WAVE
T_MOTION = np.arange(2400) / 120.0  # 20 s at 120 Hz
T_TENSION = np.arange(1000) / 50.0  # 20 s at 50 Hz
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _run(scale=1.0, lag=0.0, case="WR3"):
    t, tt = T_MOTION - lag, T_TENSION - lag
    channels = {
        "body1_surge": (T_MOTION, scale * 0.010 * np.sin(OMEGA * t)),
        "body1_heave": (T_MOTION, scale * 0.020 * np.cos(OMEGA * t)),
        "body1_pitch": (T_MOTION, scale * 0.10 * np.sin(OMEGA * t)),
        "wave_elevation": (T_MOTION, 0.0225 * np.cos(OMEGA * T_MOTION)),
    }
    for k in range(1, 19):  # ropes slack for part of each cycle: snatch events
        channels[f"rope{k}_tension"] = (T_TENSION, np.maximum(0.0, 0.05 + 0.01 * k * np.sin(OMEGA * tt + k)))
    for j in range(1, 5):
        channels[f"line{j}_tension"] = (T_TENSION, 0.245 + 0.02 * j * np.sin(OMEGA * tt + j))
    return Run(channels, {"case": case, "kind": "regular", "wave_period": T_WAVE, "wave_height": 0.045})


def _assert_png(path, fig, dpi):
    """A complete PNG of the figure's pixel size, not blank."""
    data = open(path, "rb").read()
    assert data[:8] == PNG_SIGNATURE and len(data) > 10_000
    image = mpimg.imread(path)
    width, height = fig.get_size_inches() * dpi
    assert abs(image.shape[0] - height) < 1.0 and abs(image.shape[1] - width) < 1.0  # Agg truncates
    assert float(np.std(image[..., :3])) > 0.02  # drawn, not one flat colour


def test_time_series_overlay_in_display_units(tmp_path):
    sim, meas = _run(scale=1.1, case="sim"), _run(case="tank")
    path = tmp_path / "overlay.png"
    fig = plot_time_series([sim, meas], ["body1_surge", "body1_pitch", ("rope1_tension", "rope2_tension")],
                           path=path, dpi=80)
    axes = fig.axes
    assert len(axes) == 3
    assert [ax.get_ylabel() for ax in axes] == ["body 1 surge [mm]", "body 1 pitch [deg]", "tension [N]"]
    surge = axes[0].get_lines()
    assert [line.get_label() for line in surge] == ["sim", "tank"]
    np.testing.assert_array_equal(surge[0].get_ydata(), 1e3 * sim.channel("body1_surge")[1])
    np.testing.assert_array_equal(axes[1].get_lines()[1].get_ydata(), (180.0 / math.pi) * meas.channel("body1_pitch")[1])
    ropes = axes[2].get_lines()
    assert [line.get_label() for line in ropes] == ["sim: rope 1", "sim: rope 2", "tank: rope 1", "tank: rope 2"]
    np.testing.assert_array_equal(ropes[3].get_xdata(), T_TENSION)
    _assert_png(path, fig, 80)
    windowed = plot_time_series(meas, ["wave_elevation"], window=(2.0, 5.0))
    assert windowed.axes[0].get_xlim() == (2.0, 5.0)
    assert windowed.axes[0].get_lines()[0].get_xdata().size == 361  # 2.0 .. 5.0 s at 120 Hz


def test_time_series_bad_input():
    run = _run()
    with pytest.raises(ValueError, match="unknown channel 'body1_foo'"):
        plot_time_series(run, ["body1_foo"])
    with pytest.raises(ValueError, match=r"unknown channel 'body2_surge': no run to plot holds it"):
        plot_time_series(run, ["body2_surge"])
    with pytest.raises(ValueError, match=r"mixes units \['N', 'mm'\]"):
        plot_time_series(run, [("body1_surge", "rope1_tension")])
    with pytest.raises(ValueError, match="1 labels for 2 runs: mismatched lengths"):
        plot_time_series([run, run], ["body1_surge"], labels=["a"])
    with pytest.raises(ValueError, match="channels is empty"):
        plot_time_series(run, [])


def test_rao_plot_amplitude_and_phase_with_reference(tmp_path):
    periods = np.array([1.29, 1.0, 1.2, 1.11])  # unsorted on purpose
    rao = 0.8 * np.exp(1j * np.array([-0.5, 0.1, -0.3, -0.1]))  # rad/m
    ref_t = np.linspace(0.9, 1.4, 30)
    ref = 0.75 * np.exp(-1j * (ref_t - 1.0))
    fig = plot_rao(periods, rao, channel="body1_pitch", reference=(ref_t, ref), path=tmp_path / "rao.png", dpi=80)
    amp_ax, phase_ax = fig.axes
    assert amp_ax.get_ylabel() == "amplitude [deg/m]" and phase_ax.get_ylabel() == "phase [deg]"
    ref_line, measured = amp_ax.get_lines()
    order = np.argsort(periods)
    np.testing.assert_array_equal(measured.get_xdata(), periods[order])
    np.testing.assert_allclose(measured.get_ydata(), np.degrees(np.abs(rao[order])), rtol=1e-15)
    np.testing.assert_allclose(phase_ax.get_lines()[1].get_ydata(), np.degrees([0.1, -0.1, -0.3, -0.5]), rtol=1e-14)
    np.testing.assert_allclose(ref_line.get_ydata(), np.degrees(0.75) * np.ones(30), rtol=1e-14)
    _assert_png(tmp_path / "rao.png", fig, 80)
    heave = plot_rao(periods, rao, channel="body1_heave")
    assert heave.axes[0].get_ylabel() == "amplitude [m/m]"
    with pytest.raises(ValueError, match="mismatched lengths"):
        plot_rao(periods, rao[:3])


def test_spectra_plot_log_density_in_display_units(tmp_path):
    run = _run()
    f, g = welch_spectrum(*run.channel("body1_heave"), segment_duration=8 * T_WAVE)
    f2, g2 = welch_spectrum(*run.channel("line1_tension"), segment_duration=8 * T_WAVE)
    fig = plot_spectra([{"body1_heave": (f, g), "line1_tension": (f2, g2)}, {"body1_heave": (f, 2 * g)}],
                       labels=["sim", "tank"], path=tmp_path / "spectra.png", dpi=80)
    heave_ax, line_ax = fig.axes
    assert heave_ax.get_yscale() == "log"
    assert heave_ax.get_ylabel() == "body 1 heave\n[mm$^2$/Hz]" and line_ax.get_ylabel() == "line 1 tension\n[N$^2$/Hz]"
    sim, tank = heave_ax.get_lines()
    shown = g > 0.0
    np.testing.assert_array_equal(sim.get_ydata(), 1e6 * g[shown])
    np.testing.assert_array_equal(tank.get_ydata(), 2e6 * g[shown])
    # Six decades below the peak, and the frequency axis ends 1.25x past the last bin in them.
    peak = 2e6 * g.max()
    assert heave_ax.get_ylim() == pytest.approx((peak / 1e6, 3 * peak), rel=1e-12)
    in_band = max(f[(1e6 * g > 0) & (2e6 * g >= peak / 1e6)].max(), f2[g2 >= g2.max() / 1e6].max())
    assert heave_ax.get_xlim()[1] == pytest.approx(1.25 * in_band, rel=1e-12)
    _assert_png(tmp_path / "spectra.png", fig, 80)
    with pytest.raises(ValueError, match="mismatched lengths"):
        plot_spectra({"body1_heave": (f, g[:-1])})
    with pytest.raises(ValueError, match="unknown channel 'heave'"):
        plot_spectra({"heave": (f, g)})


def test_tension_statistics_bars_by_kind(tmp_path):
    run, array = _run(), default_array()
    stats = {name: statistics(run.channel(name)[1]) for name in run.names}  # motions too: ignored
    kinds = {r.name: r.kind for r in array.ropes}
    fig = plot_tension_statistics(stats, rope_kinds=kinds, path=tmp_path / "stats.png", dpi=80)
    assert [ax.get_ylabel() for ax in fig.axes] == ["max [N]", "mean [N]", "significant [N]"]
    order = [f"rope{k}_tension" for k in range(1, 19)] + [f"line{j}_tension" for j in range(1, 5)]
    for ax, q in zip(fig.axes, ("max", "mean", "significant")):
        bars = [p for p in ax.patches if isinstance(p, Rectangle)]
        assert len(bars) == 22
        np.testing.assert_allclose([b.get_height() for b in bars], [stats[n][q] for n in order], rtol=1e-15)
    colors = [b.get_facecolor() for b in fig.axes[0].patches]
    expected = [KIND_COLORS[kinds[f"rope{k}"]] for k in range(1, 19)] + [KIND_COLORS["line"]] * 4
    assert colors == [to_rgba(c) for c in expected]
    assert sum(c == to_rgba(KIND_COLORS["diagonal"]) for c in colors) == 4  # ropes 15-18, the X's
    assert [t.get_text() for t in fig.axes[-1].get_xticklabels()][-5:] == ["R18", "L1", "L2", "L3", "L4"]
    _assert_png(tmp_path / "stats.png", fig, 80)
    with pytest.raises(ValueError, match="holds no rope or line tension"):
        plot_tension_statistics({"body1_surge": stats["body1_surge"]})
    with pytest.raises(ValueError, match=r"stats\['rope1'\] has no 'max'"):
        plot_tension_statistics({"rope1": {"mean": 1.0}})


def test_snatch_events_marked(tmp_path):
    t, tension = _run().channel("rope18_tension")
    events = detect_snatch(t, tension)
    # One event per up-crossing of the slack threshold (the record starts slack): 17 in 20 s.
    threshold = 0.01 * np.median(tension)
    assert len(events) == np.count_nonzero((tension[:-1] < threshold) & (tension[1:] >= threshold)) == 17
    fig = plot_snatch(t, tension, events, channel="rope18_tension", path=tmp_path / "snatch.png", dpi=80)
    ax = fig.axes[0]
    peaks = ax.collections[0].get_offsets()
    np.testing.assert_array_equal(peaks, [[e.t_peak, e.peak_tension] for e in events])
    spans = [p for p in ax.patches]
    assert len(spans) == len(events)
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"][0]
    assert dashed.get_ydata()[0] == pytest.approx(threshold, rel=1e-15)
    assert fig.texts[0].get_text() == "rope 18 tension: 17 snatch events"
    _assert_png(tmp_path / "snatch.png", fig, 80)
    with pytest.raises(ValueError, match="outside the record"):
        plot_snatch(t[:100], tension[:100], events)


def test_plan_view_ropes_lines_and_colour_scale(tmp_path):
    array = default_array()
    rope_t = np.linspace(0.05, 0.4, len(array.ropes))
    line_t = {"line1_tension": 0.245, "line2": 0.3, "line3": 0.5, "line4": 0.2}
    fig = plot_array_plan(array, rope_tensions=rope_t, line_tensions=line_t, path=tmp_path / "plan.png", dpi=80)
    ax = fig.axes[0]
    collections = {c.get_label(): c for c in ax.collections if isinstance(c, LineCollection)}
    ropes, lines = collections["ropes"], collections["mooring lines"]
    segments = ropes.get_segments()
    assert len(segments) == len(array.ropes) == 18
    for seg, rope in zip(segments, array.ropes):
        np.testing.assert_allclose(seg, 1e3 * np.array([array.hole_global_position(rope.a)[:2],
                                                        array.hole_global_position(rope.b)[:2]]), rtol=1e-15)
    # One colour scale over ropes and lines: from the smallest (0.05 N) to the largest (0.5 N) tension.
    assert (ropes.norm.vmin, ropes.norm.vmax) == (0.05, 0.5)
    assert lines.norm is ropes.norm or (lines.norm.vmin, lines.norm.vmax) == (0.05, 0.5)
    np.testing.assert_allclose(ropes.get_array(), rope_t, rtol=0)
    np.testing.assert_allclose(ropes.to_rgba(ropes.get_array()), ropes.cmap(ropes.norm(rope_t)), rtol=0)
    np.testing.assert_allclose(lines.get_array(), [0.245, 0.3, 0.5, 0.2], rtol=0)
    colorbar_ax = fig.axes[1]
    assert colorbar_ax.get_ylabel() == "tension [N]" and colorbar_ax.get_ylim() == (0.05, 0.5)
    floats = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(floats) == 6
    assert {(round(p.get_width(), 9), round(p.get_height(), 9)) for p in floats} == {(78.3, 48.3)}
    # Lines point at their pulleys, shown 0.6 x the larger array extent (178.3 mm) long.
    for seg, line in zip(lines.get_segments(), array.mooring_lines):
        start, end = seg
        direction = np.asarray(line.pulley[:2]) * 1e3 - start
        assert np.hypot(*(end - start)) == pytest.approx(0.6 * 178.3, rel=1e-9)
        cross = (end - start)[0] * direction[1] - (end - start)[1] * direction[0]
        assert cross == pytest.approx(0.0, abs=1e-9 * np.hypot(*direction) ** 2)
    _assert_png(tmp_path / "plan.png", fig, 80)


def test_plan_view_partial_and_bad_tensions():
    array = default_array()
    fig = plot_array_plan(array, rope_tensions={"rope3_tension": 0.2, "rope15": 0.1})
    ropes = [c for c in fig.axes[0].collections if c.get_label() == "ropes"][0]
    values = ropes.get_array()
    assert int(np.ma.count(values)) == 2 and (ropes.norm.vmin, ropes.norm.vmax) == (0.1, 0.2)
    assert np.ma.is_masked(values[0]) and values[2] == 0.2 and values[14] == 0.1
    bare = plot_array_plan(array)
    assert len(bare.axes) == 1  # no tensions: no colour bar, ropes coloured by kind
    with pytest.raises(ValueError, match="'rope19', which the array does not have"):
        plot_array_plan(array, rope_tensions={"rope19": 1.0})
    with pytest.raises(ValueError, match="17 values for the 18 ropes of the array: mismatched lengths"):
        plot_array_plan(array, rope_tensions=np.ones(17))


def test_decay_plot_peaks_and_fit(tmp_path):
    zeta, omega_n, mass = 0.03, 2.0 * math.pi / 2.5, 0.08
    omega_d = omega_n * math.sqrt(1.0 - zeta**2)
    t = np.arange(0.0, 40.0, 1.0 / 120.0)
    x = 0.3 * np.exp(-zeta * omega_n * t) * np.cos(omega_d * t)
    decay = decay_analysis(t, x)
    fit = fit_linear_quadratic_damping(decay, mass=mass)
    fig = plot_decay(t, x, decay=decay, fit=fit, channel="body1_surge", path=tmp_path / "decay.png", dpi=80)
    rec_ax, fit_ax = fig.axes
    record, peaks = rec_ax.get_lines()[:2]
    np.testing.assert_array_equal(record.get_ydata(), 1e3 * x)
    np.testing.assert_array_equal(peaks.get_xdata(), decay["peak_time"])
    np.testing.assert_allclose(peaks.get_ydata(), 1e3 * decay["peak_value"], rtol=1e-15)
    points, line = fit_ax.get_lines()
    np.testing.assert_allclose(points.get_xdata(), 1e3 * decay["amplitude"], rtol=1e-15)
    # A linear oscillator: the line is flat at zeta, its slope (quadratic damping) nil.
    assert line.get_ydata()[0] == pytest.approx(zeta, rel=1e-3)
    assert line.get_xdata()[0] == 0.0 and line.get_ydata()[0] == fit["intercept"]
    assert fit_ax.get_xlabel() == "cycle amplitude X [mm]"
    _assert_png(tmp_path / "decay.png", fig, 80)


def test_plot_run_writes_the_standard_set(tmp_path):
    out = tmp_path / "plots"
    paths = plot_run(_run(), out, array=default_array(), prefix="WR3_", dpi=60)
    names = ["motions", "spectra", "tensions", "tension_statistics", "snatch", "plan", "design_statistics"]
    assert paths == [out / f"WR3_{n}.png" for n in names]
    assert sorted(os.listdir(out)) == sorted(p.name for p in paths)  # no temporary files left
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE and len(data) > 10_000
        assert float(np.std(mpimg.imread(p)[..., :3])) > 0.02
    motions = mpimg.imread(paths[0])
    assert motions.shape[:2] == (round(4 * 2.2 * 60), 8 * 60)  # four panels of 2.2 in, 8 in wide
    no_array = plot_run(_run().select(["body1_heave", "rope1_tension"]), tmp_path / "few", dpi=60)
    assert [p.name for p in no_array] == ["motions.png", "spectra.png", "tensions.png", "tension_statistics.png",
                                          "snatch.png", "design_statistics.png"]


def test_plot_run_leaves_nothing_half_written(tmp_path, monkeypatch):
    out = tmp_path / "plots"
    first = plot_run(_run(), out, dpi=60)
    before = {p.name: p.read_bytes() for p in first}

    def broken(*args, **kwargs):
        raise RuntimeError("renderer failed")

    monkeypatch.setattr(plots_run, "plot_snatch", broken)
    with pytest.raises(RuntimeError, match="renderer failed"):
        plot_run(_run(scale=2.0), out, dpi=60)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # old set intact, no temporaries
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError):
        plot_run(_run(), fresh, dpi=60)
    assert list(fresh.iterdir()) == []


def test_plot_run_bad_input(tmp_path):
    nothing = Run({"body3_yaw": (T_MOTION, 0.0 * T_MOTION)})
    with pytest.raises(ValueError, match="none of the channels plot_run draws"):
        plot_run(nothing, tmp_path)
    with pytest.raises(ValueError, match="decay_channel 'body1_roll' is not a channel"):
        plot_run(_run(), tmp_path, decay_channel="body1_roll")
    assert list(tmp_path.iterdir()) == []


def test_save_figure_is_atomic(tmp_path):
    fig = plot_time_series(_run(), ["body1_heave"])
    with pytest.raises(ValueError, match="cannot tell the image format"):
        save_figure(fig, tmp_path / "figure")
    with pytest.raises(ValueError):
        save_figure(fig, tmp_path / "figure.notaformat")
    assert list(tmp_path.iterdir()) == []
    path = save_figure(fig, tmp_path / "heave.png", dpi=50)
    _assert_png(path, fig, 50)


def test_design_statistics_bars_are_the_dels_and_mpms(tmp_path):
    """Forces in N on the left, joint moments in N m on the right; each bar the statistic of its channel (a missing
    MPM a missing bar)."""
    from fpvjax.analysis import run_design_statistics
    from fpvjax.plots import plot_design_statistics

    stats = run_design_statistics(_run())
    assert {"rope1_tension", "line1_tension"} <= set(stats)
    stats["hinge1_moment_x"] = {"del": 12.5, "mpm": None, "slope": 3.0, "reference_cycles": 10.0}
    fig = plot_design_statistics(stats, path=tmp_path / "design.png", dpi=80)
    forces = sorted(n for n in stats if not n.endswith("_moment_x"))
    (del_n, del_nm), (mpm_n, mpm_nm) = [fig.axes[0], fig.axes[1]], [fig.axes[2], fig.axes[3]]
    assert [a.get_ylabel() for a in (del_n, del_nm, mpm_n, mpm_nm)] == ["DEL [N]", "DEL [N m]", "MPM [N]", "MPM [N m]"]
    np.testing.assert_allclose([b.get_height() for b in del_n.patches], [stats[n]["del"] for n in forces], rtol=1e-15)
    np.testing.assert_allclose([b.get_height() for b in mpm_n.patches],
                               [np.nan if stats[n]["mpm"] is None else stats[n]["mpm"] for n in forces], rtol=1e-15)
    assert [b.get_height() for b in del_nm.patches] == [12.5] and np.isnan(mpm_nm.patches[0].get_height())
    assert [t.get_text() for t in mpm_n.get_xticklabels()] == forces
    _assert_png(tmp_path / "design.png", fig, 80)
    with pytest.raises(ValueError, match="stats is empty"):
        plot_design_statistics({})
    with pytest.raises(ValueError, match=r"stats\['rope1_tension'\] has no 'del'"):
        plot_design_statistics({"rope1_tension": {"mpm": 1.0}})
