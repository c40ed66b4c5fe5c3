"""Tension plots: statistics per rope and line, and snatch events on a tension record."""

from __future__ import annotations

import re

import numpy as np
from matplotlib.patches import Patch

from ._common import as_pair, channel_title, finish, new_figure

#: Bar colour per connector kind: ropes by their kind in the array definition, mooring lines.
KIND_COLORS = {"straight": "C0", "diagonal": "C1", "line": "C2", "rope": "0.6"}
_CONNECTOR = re.compile(r"(rope|line)([1-9][0-9]*)(?:_tension)?")


def _connectors(names) -> list[tuple[str, str, int, str]]:
    """``(key, element, number, entity)`` of the rope/line entries, ropes then lines, by number."""
    found = []
    for key in names:
        match = _CONNECTOR.fullmatch(str(key))
        if match is not None:
            found.append((key, f"{match[1]}{match[2]}", int(match[2]), match[1]))
    return sorted(found, key=lambda item: (item[3] != "rope", item[2]))


def plot_tension_statistics(stats, *, rope_kinds=None, quantities=("max", "mean", "significant"), path=None,
                            title=None, dpi: float = 120.0):
    """Bar charts of tension statistics per rope and mooring line, coloured by kind.

    Args:
        stats: mapping ``name -> {"max": ..., "mean": ..., ...}`` [N], keyed by channel
            (``rope3_tension``, ``line1_tension``) or element (``rope3``, ``line1``), as
            :func:`fpvjax.analysis.statistics` gives per channel; other keys (motion
            channels) are ignored.
        rope_kinds: mapping rope name (``rope3``) -> ``"straight"`` or ``"diagonal"``, e.g.
            ``{r.name: r.kind for r in array.ropes}``; ropes not in it are grey.
        quantities: the statistics to chart, one subplot each.
        path: if given, the figure is also saved there.
        title: figure title.

    Returns:
        the :class:`matplotlib.figure.Figure`: one axes per quantity, one bar per rope or
        line (ropes by number, then lines), heights in N.

    Raises:
        ValueError: no rope or line entry, or an entry without one of ``quantities``.
    """
    entries = _connectors(stats)
    if not entries:
        raise ValueError(
            f"stats holds no rope or line tension (keys {sorted(map(str, stats))}). Suggested solution: "
            "pass statistics keyed by 'rope<k>_tension' / 'line<j>_tension'."
        )
    quantities = [quantities] if isinstance(quantities, str) else list(quantities)
    if not quantities:
        raise ValueError("quantities is empty. Suggested solution: name at least one, e.g. ('max',).")
    kinds = {}
    for key, kind in (rope_kinds or {}).items():
        match = _CONNECTOR.fullmatch(str(key))
        kinds[f"{match[1]}{match[2]}" if match else str(key)] = str(kind)
    x = np.arange(len(entries))
    colors = []
    for _, element, _, entity in entries:
        kind = "line" if entity == "line" else kinds.get(element, "rope")
        colors.append(KIND_COLORS.get(kind, KIND_COLORS["rope"]))
    fig, axes = new_figure(len(quantities), 1, sharex=True, width=max(6.0, 0.38 * len(entries) + 1.5), row_height=2.2)
    for ax, q in zip(axes[:, 0], quantities):
        values = []
        for key, _, _, _ in entries:
            if q not in stats[key]:
                raise ValueError(
                    f"stats[{key!r}] has no {q!r} (it has {sorted(stats[key])}). Suggested solution: pass "
                    "the dicts of fpvjax.analysis.statistics, or choose quantities it holds."
                )
            values.append(np.nan if stats[key][q] is None else float(stats[key][q]))  # None: no peaks (JSON)
        ax.bar(x, values, color=colors, edgecolor="0.2", linewidth=0.5)
        ax.set_ylabel(f"{q.replace('_', ' ')} [N]")
        ax.grid(True, axis="y", alpha=0.3)
    labels = [("R" if entity == "rope" else "L") + str(number) for _, _, number, entity in entries]
    axes[-1, 0].set_xticks(x, labels, fontsize="small")
    axes[-1, 0].set_xlabel("rope (R) / mooring line (L)")
    present = []
    for _, element, _, entity in entries:
        kind = "line" if entity == "line" else kinds.get(element, "rope")
        kind = kind if kind in KIND_COLORS else "rope"
        if kind not in present:
            present.append(kind)
    names = {"straight": "straight rope", "diagonal": "diagonal rope", "line": "mooring line", "rope": "rope"}
    axes[0, 0].legend(handles=[Patch(color=KIND_COLORS[k], label=names[k]) for k in present], fontsize="small",
                      ncols=len(present), loc="upper right")
    fig.suptitle(title if title is not None else "tension statistics")
    return finish(fig, path, dpi)


def plot_snatch(t, tension, events, *, channel=None, static_tension=None, slack_fraction=0.01, path=None,
                title=None, dpi: float = 120.0):
    """A tension record with its snatch events marked: slack spells shaded, peaks dotted.

    Args:
        t: time [s], shape ``(n,)``.
        tension: tension [N], shape ``(n,)``.
        events: :class:`fpvjax.analysis.SnatchEvent` list of this record (from
            :func:`fpvjax.analysis.detect_snatch`).
        channel: the channel name, for the title.
        static_tension: the static level [N] the slack threshold refers to; default the
            median of the record (as :func:`~fpvjax.analysis.detect_snatch` does).
        slack_fraction: the slack threshold as a fraction of the static tension, drawn as a
            dashed line; None draws none.
        path: if given, the figure is also saved there.
        title: figure title (default: channel and event count).

    Returns:
        the :class:`matplotlib.figure.Figure`.

    Raises:
        ValueError: mismatched lengths, or an event outside the record (events of another record).
    """
    t, tension = as_pair(t, tension, "t", "tension")
    tension = tension.astype(float)
    events = list(events)
    for k, e in enumerate(events):
        if not (t[0] <= e.t_slack_start <= t[-1] and t[0] <= e.t_peak <= t[-1]):
            raise ValueError(
                f"event {k} (slack at {e.t_slack_start!r} s, peak at {e.t_peak!r} s) lies outside the record "
                f"[{t[0]!r}, {t[-1]!r}] s. Suggested solution: pass the events detected on this record."
            )
    fig, axes = new_figure(1, 1, width=9.0, row_height=3.2)
    ax = axes[0, 0]
    ax.plot(t, tension, lw=0.8, color="C0", label="tension")
    for k, e in enumerate(events):
        ax.axvspan(e.t_slack_start, e.t_retension, color="C3", alpha=0.25, lw=0, label="slack" if k == 0 else None)
    if events:
        ax.scatter([e.t_peak for e in events], [e.peak_tension for e in events], s=28, color="C3", zorder=3,
                   label="snatch peak")
    if slack_fraction is not None:
        finite = tension[np.isfinite(tension)]
        static = float(np.median(finite)) if static_tension is None else float(static_tension)
        ax.axhline(float(slack_fraction) * static, color="0.3", ls="--", lw=0.8,
                   label=f"slack threshold ({100 * float(slack_fraction):g} % of {static:.3g} N)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tension [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    name = channel_title(channel) if channel else "tension"
    fig.suptitle(title if title is not None else f"{name}: {len(events)} snatch event{'s' if len(events) != 1 else ''}")
    return finish(fig, path, dpi)
