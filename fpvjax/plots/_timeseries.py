"""Time-series overlays of runs: one subplot per channel (or per group of channels)."""

from __future__ import annotations

import numpy as np

from ._common import channel_display, channel_title, finish, labelled, new_figure


def run_labels(runs) -> list[str]:
    """Default legend labels: each run's ``case`` attribute, numbered where they repeat."""
    names = [str(run.attrs.get("case", f"run {k + 1}")) for k, run in enumerate(runs)]
    return [f"{n} #{k + 1}" if names.count(n) > 1 else n for k, n in enumerate(names)]


def _groups(channels) -> list[tuple[str, ...]]:
    if isinstance(channels, str):
        channels = [channels]
    groups = [(c,) if isinstance(c, str) else tuple(c) for c in channels]
    if not groups or any(not g for g in groups):
        raise ValueError(
            "channels is empty (or holds an empty group). Suggested solution: name the channels to "
            "plot, e.g. ['body1_surge', 'body1_heave'] or a tuple per subplot to overlay."
        )
    for g in groups:
        units = {channel_display(c)[1] for c in g}
        if len(units) > 1:
            raise ValueError(
                f"channel group {g} mixes units {sorted(units)}: one subplot has one y axis. "
                "Suggested solution: put channels of different quantities in separate entries."
            )
    return groups


def _axis_name(group: tuple[str, ...]) -> str:
    """y-axis name: the channel, or for a group the shared measure (``tension``) or the quantity."""
    if len(group) == 1:
        return channel_title(group[0])
    measures = {c.partition("_")[2].replace("_", " ") or c for c in group}
    return measures.pop() if len(measures) == 1 else channel_display(group[0])[2]


def plot_time_series(runs, channels, *, labels=None, window=None, path=None, title=None, dpi: float = 120.0):
    """Overlay the records of one or more runs, one subplot per channel, sharing the time axis.

    Args:
        runs: a :class:`fpvjax.io.Run`, or a list of runs to overlay (e.g. simulated and measured).
        channels: channel names, one subplot each; an entry that is a tuple of names
            overlays those channels in one subplot (same quantity), e.g. all rope tensions.
        labels: one legend label per run; default each run's ``case``.
        window: ``(t_start, t_end)`` [s] to show; default each record in full.
        path: if given, the figure is also saved there (format from the suffix).
        title: figure title.

    Axes show time [s] and the channel in mm, deg or N. NaN samples show as gaps.

    Returns:
        the :class:`matplotlib.figure.Figure`.

    Raises:
        ValueError: an unknown channel name, a channel no run holds, mismatched label count.
    """
    pairs = labelled(runs, labels, "run")
    if labels is None:
        pairs = list(zip(run_labels([r for _, r in pairs]), (r for _, r in pairs)))
    groups = _groups(channels)
    for g in groups:
        for c in g:
            if not any(c in run.channels for _, run in pairs):
                have = sorted({n for _, run in pairs for n in run.names})
                raise ValueError(
                    f"unknown channel {c!r}: no run to plot holds it (they hold {have}). "
                    "Suggested solution: pick channels of the runs."
                )
    if window is not None:
        t0, t1 = (float(v) for v in window)
        if not t1 > t0:
            raise ValueError(f"window must be (t_start, t_end) [s] with t_end > t_start, got {window!r}.")
    fig, axes = new_figure(len(groups), 1, sharex=True, row_height=2.2)
    for ax, g in zip(axes[:, 0], groups):
        factor, unit, _ = channel_display(g[0])
        measure = _axis_name(g)
        for label, run in pairs:
            for c in g:
                if c not in run.channels:
                    continue
                t, x = run.channel(c)
                if window is not None:
                    keep = (t >= t0) & (t <= t1)
                    t, x = t[keep], x[keep]
                member = channel_title(c).removesuffix(f" {measure}")
                name = label if len(g) == 1 else (f"{label}: {member}" if len(pairs) > 1 else member)
                ax.plot(t, factor * np.asarray(x), lw=0.9, label=name)
        ax.set_ylabel(f"{measure} [{unit}]")
        ax.grid(True, alpha=0.3)
        n_lines = len(ax.get_lines())
        if n_lines > 4:  # many lines: the legend beside the panel, not over the data
            ax.legend(fontsize="x-small", ncols=(n_lines + 9) // 10, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        elif n_lines > 1:
            ax.legend(fontsize="x-small", loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    if window is not None:
        axes[-1, 0].set_xlim(t0, t1)
    if title is not None:
        fig.suptitle(title)
    return finish(fig, path, dpi)
