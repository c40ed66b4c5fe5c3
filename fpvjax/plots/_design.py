"""Design statistics plot: the fatigue DEL and the most probable maximum of every connector load."""

from __future__ import annotations

import numpy as np

from ._common import finish, new_figure

_MOMENT = ("_moment_x", "_moment_y", "_moment_z")


def plot_design_statistics(stats, *, path=None, title=None, dpi: float = 120.0):
    """Bars of the damage-equivalent load and the most probable maximum per connector load channel.

    Args:
        stats: ``{channel: {"del": ..., "mpm": ..., "slope": ..., "reference_cycles": ...}}`` as
            :func:`fpvjax.analysis.run_design_statistics` gives (an MPM of None, too few cycles, is drawn
            as a missing bar).
        path: if given, the figure is also saved there; title: figure title.

    Returns:
        the :class:`matplotlib.figure.Figure`: forces (tensions, joint forces, fender forces) [N] in the
        first column and joint moments [N m] in the second when there are any; DEL in the top row, MPM below;
        one bar per channel in name order.

    Raises:
        ValueError: ``stats`` is empty or an entry has no ``del``.
    """
    if not stats:
        raise ValueError("stats is empty. Suggested solution: pass fpvjax.analysis.run_design_statistics(run) of a "
                         "run with tension, joint or fender channels.")
    for name, entry in stats.items():
        if "del" not in entry:
            raise ValueError(f"stats[{name!r}] has no 'del' (it has {sorted(entry)}). Suggested solution: pass "
                             "the dicts of fpvjax.analysis.run_design_statistics.")
    groups = [(unit, sorted(n for n in stats if n.endswith(_MOMENT) == moment))
              for unit, moment in (("N", False), ("N m", True))]
    groups = [(unit, names) for unit, names in groups if names]
    width = max(6.0, 0.3 * max(len(names) for _, names in groups) * len(groups) + 2.0)
    fig, axes = new_figure(2, len(groups), width=width, row_height=2.4)
    slopes = sorted({float(e["slope"]) for e in stats.values() if "slope" in e})
    for col, (unit, names) in enumerate(groups):
        x = np.arange(len(names))
        for row, (key, label) in enumerate((("del", "DEL"), ("mpm", "MPM"))):
            ax = axes[row, col]
            ax.bar(x, [np.nan if stats[n].get(key) is None else float(stats[n][key]) for n in names],
                   color="C0" if row == 0 else "C3", edgecolor="0.2", linewidth=0.5)
            ax.set_ylabel(f"{label} [{unit}]")
            ax.grid(True, axis="y", alpha=0.3)
            ax.set_xticks(x, names if row == 1 else [""] * len(names), rotation=90, fontsize="x-small")
    slope = f" (S-N slope {', '.join(f'{s:g}' for s in slopes)})" if slopes else ""
    fig.suptitle(title if title is not None else f"design statistics: fatigue DEL{slope} and most probable maximum")
    return finish(fig, path, dpi)
