"""Spectral densities of one or more channels, one subplot per channel, log y."""

from __future__ import annotations

import numpy as np

from ._common import as_pair, channel_display, channel_title, finish, labelled, new_figure


def plot_spectra(spectra, *, labels=None, f_max=None, dynamic_range: float | None = 1.0e6, path=None, title=None,
                 dpi: float = 120.0):
    """One-sided spectral densities against frequency, on a log density axis.

    Args:
        spectra: a mapping ``channel -> (f, G)`` with f [Hz] and G [SI^2/Hz] (e.g. from
            :func:`fpvjax.analysis.welch_spectrum`), or a list of such mappings to
            overlay (e.g. simulated and measured); one subplot per channel.
        labels: one legend label per mapping.
        f_max: upper frequency shown [Hz]; default 1.25 times the highest frequency at which
            a density is within ``dynamic_range`` of its subplot's peak (so a regular run's
            round-off floor up to the Nyquist frequency does not squeeze the peak).
        dynamic_range: range shown below each subplot's peak, as a ratio (default 1e6,
            six decades); None shows the full range.
        path: if given, the figure is also saved there.
        title: figure title.

    The density axis is mm^2/Hz, deg^2/Hz or N^2/Hz; zero and negative values are not drawn
    (log axis).

    Returns:
        the :class:`matplotlib.figure.Figure`.

    Raises:
        ValueError: an unknown channel name, ``f`` and ``G`` of mismatched lengths.
    """
    pairs = labelled(spectra, labels, "spectrum")
    channels: list[str] = []
    for _, mapping in pairs:
        if not hasattr(mapping, "items"):
            raise ValueError(
                f"spectra must map channel -> (f, G), got {type(mapping).__name__}. "
                "Suggested solution: pass {'body1_heave': (f, G), ...} or a list of such dicts."
            )
        for c in mapping:
            channel_display(c)
            if c not in channels:
                channels.append(c)
    if not channels:
        raise ValueError("spectra holds no channel. Suggested solution: pass at least one channel -> (f, G).")
    if f_max is not None and not float(f_max) > 0.0:
        raise ValueError(f"f_max must be a positive frequency [Hz], got {f_max!r}.")
    if dynamic_range is not None and not float(dynamic_range) > 1.0:
        raise ValueError(f"dynamic_range must be a ratio above 1 (e.g. 1e6), got {dynamic_range!r}.")
    fig, axes = new_figure(len(channels), 1, sharex=True, width=7.0, row_height=2.3)
    f_end, f_band = 0.0, 0.0
    for ax, c in zip(axes[:, 0], channels):
        factor, unit, _ = channel_display(c)
        curves = []
        for label, mapping in pairs:
            if c not in mapping:
                continue
            f, g = as_pair(*mapping[c], f"f of {c!r}", f"G of {c!r}")
            curves.append((label, f, factor**2 * g.astype(float)))
        peak = max((float(np.nanmax(g, initial=0.0)) for _, _, g in curves), default=0.0)
        floor = peak / float(dynamic_range) if dynamic_range is not None and peak > 0.0 else 0.0
        for label, f, g in curves:
            shown = g > 0.0
            ax.plot(f[shown], g[shown], lw=1.0, label=label)
            f_end = max(f_end, float(np.max(f)))
            band = f[shown & (g >= floor)]
            f_band = max(f_band, float(band.max()) if band.size else 0.0)
        ax.set_yscale("log")
        if floor > 0.0:
            ax.set_ylim(floor, 3.0 * peak)
        ax.set_ylabel(f"{channel_title(c)}\n[{unit}$^2$/Hz]")
        ax.grid(True, which="both", alpha=0.3)
        if len(pairs) > 1:
            ax.legend(fontsize="x-small")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    if f_max is None:
        f_max = min(f_end, 1.25 * f_band) if dynamic_range is not None and f_band > 0.0 else f_end
    axes[-1, 0].set_xlim(0.0, float(f_max))
    if title is not None:
        fig.suptitle(title)
    return finish(fig, path, dpi)
