"""Plots of a discovery: held-out overlays before/after, residual spectra, per-channel errors, step history.

Data in SI (channels as ``(t, x)`` pairs), axes in mm, deg and N; Agg figures, never shown.
"""

from __future__ import annotations

import numpy as np

from ._common import channel_display, channel_title, finish, new_figure


def plot_discovery_overlay(measured: dict, before: dict, after: dict, channels, *, title: str = "", path=None):
    """Measured vs base model vs discovered model, one row per channel; dicts {channel: (t, x)}."""
    channels = [c for c in channels if c in measured]
    if not channels:
        raise ValueError("no channel to plot: none of the requested channels is in the measured run.")
    fig, axes = new_figure(len(channels), 1, sharex=True)
    for ax, c in zip(axes[:, 0], channels):
        factor, unit, _ = channel_display(c)
        for data, label, style in ((measured, "measured", dict(color="0.4", lw=0.8)),
                                   (before, "base model", dict(color="tab:red", lw=1.0, ls="--")),
                                   (after, "discovered model", dict(color="tab:blue", lw=1.0))):
            if c in data:
                t, x = data[c]
                ax.plot(t, factor * np.asarray(x), label=label, **style)
        ax.set_ylabel(f"{channel_title(c)} [{unit}]")
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return finish(fig, path)


def plot_residual_spectra(before: dict, after: dict, *, wave_period: float | None = None, title: str = "", path=None):
    """Amplitude spectra of the residuals before and after, per channel family; dicts {family: (t, residual (nc, n))}."""
    families = [f for f in before if f in after]
    if not families:
        raise ValueError("no residuals to plot.")
    fig, axes = new_figure(len(families), 1, row_height=2.0)
    for ax, fam in zip(axes[:, 0], families):
        for data, label, color in ((before, "base model", "tab:red"), (after, "discovered model", "tab:blue")):
            t, e = data[fam]
            e = np.atleast_2d(e)
            dt = float(np.median(np.diff(t)))
            f = np.fft.rfftfreq(e.shape[1], dt)
            amp = np.sqrt(np.mean(np.abs(np.fft.rfft(e - e.mean(axis=1, keepdims=True), axis=1)) ** 2, axis=0)) * 2 / e.shape[1]
            ax.semilogy(f[1:], amp[1:] + 1e-300, label=label, color=color, lw=0.9)
        if wave_period:
            for h in (1, 2, 3):
                ax.axvline(h / wave_period, color="0.7", lw=0.6, ls=":")
        ax.set_ylabel(f"{fam}\n[normalised]")
        ax.set_xlim(0, min(12.0, f[-1]))
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("frequency [Hz] (dotted: f, 2f, 3f of the wave)")
    if title:
        fig.suptitle(title)
    return finish(fig, path)


def plot_channel_errors(before: dict, after: dict, *, title: str = "", path=None):
    """Normalised RMS error per channel before and after (bars); dicts {channel: error}."""
    names = [c for c in before if c in after]
    if not names:
        raise ValueError("no channel errors to plot.")
    fig, axes = new_figure(1, 1, width=max(8.0, 0.22 * len(names)), row_height=3.2)
    ax = axes[0, 0]
    x = np.arange(len(names))
    ax.bar(x - 0.2, [before[n] for n in names], 0.4, color="tab:red", label="base model")
    ax.bar(x + 0.2, [after[n] for n in names], 0.4, color="tab:blue", label="discovered model")
    ax.set_xticks(x, [channel_title(n) for n in names], rotation=90, fontsize=6)
    ax.set_ylabel("held-out normalised RMS error")
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title)
    return finish(fig, path)


def plot_discovery_steps(errors, labels, *, noise_floor: float | None = None, path=None):
    """Held-out error after the base fit and after each added effect."""
    fig, axes = new_figure(1, 1, row_height=3.0)
    ax = axes[0, 0]
    ax.plot(range(len(errors)), errors, "o-", color="tab:blue")
    ax.set_xticks(range(len(errors)), labels, rotation=20, fontsize=8)
    if noise_floor:
        ax.axhline(noise_floor, color="0.5", ls="--", lw=0.8, label="noise floor")
        ax.legend(fontsize=7)
    ax.set_ylabel("held-out normalised RMS error")
    ax.set_ylim(bottom=0)
    return finish(fig, path)
