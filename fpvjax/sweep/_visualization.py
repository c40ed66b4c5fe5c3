"""Plots of a sweep Dataset: statistics and snatch events against the swept values (matplotlib, Agg)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np


def _axes_values(ds):
    """(x name, x values (n,), list of (label, index dict)) for plotting against the first swept name."""
    names = json.loads(ds.attrs["swept"])
    if ds.attrs["mode"] == "zip":
        return names[0], ds[names[0]].values, [("", {})], "run"
    x = names[0]
    others = names[1:]
    combos = list(itertools.product(*[range(ds.sizes[n]) for n in others])) or [()]
    series = [(", ".join(f"{n}={ds[n].values[i]:.4g}" for n, i in zip(others, c)), dict(zip(others, c))) for c in combos]
    return x, ds[x].values, series, x


def _unit(ds, name):
    return ds[name].attrs.get("units", "")


def default_channels(ds) -> list[str]:
    """The most loaded straight-index rope, the most loaded diagonal-index rope (by the largest max), the
    most loaded line, and float 1's surge: what the rope-stiffness study looks at."""
    chans = [str(c) for c in ds["channel"].values]
    mx = ds["statistics"].sel(statistic="max")
    def top(cands):
        cands = [c for c in cands if c in chans]
        if not cands:
            return []
        vals = [float(np.nanmax(mx.sel(channel=c).values)) for c in cands]
        return [cands[int(np.nanargmax(vals))]]
    ropes = [c for c in chans if c.startswith("rope") and c.endswith("_tension")]
    kinds = json.loads(ds.attrs.get("rope_kinds", "{}")) if "rope_kinds" in ds.attrs else {}
    straight = [c for c in ropes if kinds.get(c[: -len("_tension")], "straight") == "straight"]
    diagonal = [c for c in ropes if kinds.get(c[: -len("_tension")]) == "diagonal"]
    out = top(straight) + top(diagonal) + top([c for c in chans if c.startswith("line") and c.endswith("_tension")])
    return out + [c for c in ("body1_surge",) if c in chans]


def plot_sweep(ds, directory, *, channels=None, statistics=("max", "std", "mean")) -> list[Path]:
    """Write ``statistics.png`` (each channel's statistics against the first swept value) and
    ``snatch_events.png`` into ``directory``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    x, xv, series, dim = _axes_values(ds)
    channels = list(channels or default_channels(ds))
    paths = []
    fig, axes = plt.subplots(len(statistics), max(1, len(channels)), figsize=(3.6 * max(1, len(channels)), 2.8 * len(statistics)),
                             squeeze=False, sharex=True)
    for j, c in enumerate(channels):
        for i, s in enumerate(statistics):
            ax = axes[i, j]
            da = ds["statistics"].sel(channel=c, statistic=s)
            for label, idx in series:
                ax.plot(xv, da.isel(idx).values if idx else da.values, "o-", label=label or None)
            ax.set_title(f"{c} {s}", fontsize=9)
            ax.grid(alpha=0.3)
            if i == len(statistics) - 1:
                ax.set_xlabel(f"{x} [{_unit(ds, x)}]", fontsize=8)
    if len(series) > 1:
        axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{ds.attrs.get('case', '')}: sweep of {x}", fontsize=10)
    fig.tight_layout()
    paths.append(directory / "statistics.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    ev = ds["snatch_events"]
    elements = [str(e) for e in ds["element"].values if int(ev.sel(element=e).sum()) > 0]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for e in elements or [str(ds["element"].values[0])]:
        for label, idx in series:
            y = ev.sel(element=e)
            ax.plot(xv, y.isel(idx).values if idx else y.values, "o-", label=f"{e} {label}".strip())
    ax.set_xlabel(f"{x} [{_unit(ds, x)}]")
    ax.set_ylabel("snatch events (whole run)")
    ax.set_title(f"{ds.attrs.get('case', '')}: snatch events" + ("" if elements else " (none)"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    paths.append(directory / "snatch_events.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
