"""Calibration reports: the result as JSON plus plots (measured / initial / fitted overlays, loss history).

Host side only (matplotlib through :mod:`fpvjax.plots`); nothing here is traced.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..io import Run
from ..io._runs import atomic_write
from ..fit import CalibrationError
from .._json import strict as _strict

#: Channels shown in the overlays when present in the fit, in this order (then the others).
PREFERRED = ("body1_surge", "body1_heave", "body1_pitch", "body4_surge", "line1_tension", "line3_tension",
             "rope1_tension", "rope15_tension", "body1_sway")


def overlay_channels(fitted: list[str], n: int = 6) -> list[str]:
    """Up to ``n`` channels to show: the preferred ones that were fitted, then the rest in order."""
    first = [c for c in PREFERRED if c in fitted]
    return (first + [c for c in fitted if c not in first])[:n]


def _safe(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in label)


def plot_loss_history(result, path=None):
    """Loss (log scale) and each parameter relative to its fitted value against iterations."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..plots import save_figure

    fig = Figure(figsize=(8.0, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_loss, ax_par = fig.subplots(2, 1, sharex=True)
    it = [h["iteration"] for h in result.history]
    ax_loss.semilogy(it, [max(h["loss"], 1e-300) for h in result.history], "o-", lw=1.0)
    ax_loss.set_ylabel("loss")
    ax_loss.grid(True, which="both", alpha=0.3)
    sims = [h["simulations"] for h in result.history]
    if all(math.isfinite(s) for s in sims):
        top = ax_loss.secondary_xaxis("top", functions=(lambda x: np.interp(x, it, sims), lambda s: np.interp(s, sims, it)))
        top.set_xlabel("simulation-equivalents")
    for name in result.names:
        final = result.parameters[name]
        ratio = [h["parameters"][name] / final if final else h["parameters"][name] for h in result.history]
        ax_par.plot(it, ratio, "o-", lw=1.0, label=name)
    ax_par.axhline(1.0, color="k", lw=0.6)
    ax_par.set_ylabel("value / fitted")
    ax_par.set_xlabel("iteration")
    ax_par.grid(True, alpha=0.3)
    ax_par.legend(fontsize="x-small")
    fig.suptitle(f"calibration ({result.method}): loss {result.loss_initial:.4g} -> {result.loss_final:.4g}")
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_overlays(result, *, channels=None, directory=None) -> list[Path]:
    """One figure per run: measured channels with the model before and after the fit (fitted window shaded)."""
    from ..plots import plot_time_series

    paths = []
    for info in result.runs:
        label = info["label"]
        measured = result.measured[label]
        chosen = channels or overlay_channels(info["channels"])
        traces = [measured.select([c for c in chosen if c in measured.channels])]
        names = ["measured"]
        for tag, pred in (("initial", result.predictions_initial), ("fitted", result.predictions_final)):
            if label in pred:
                traces.append(Run({c: pred[label][c] for c in chosen if c in pred[label]}, {"case": tag}))
                names.append(tag)
        path = None if directory is None else Path(directory) / f"overlay_{_safe(label)}.png"
        fig = plot_time_series(traces, chosen, labels=names, title=f"{label}: measured, initial and fitted model")
        for ax in fig.axes:
            ax.axvspan(*info["window_s"], color="0.9", zorder=-10)
        if path is not None:
            from ..plots import save_figure

            save_figure(fig, path)
            paths.append(path)
    return paths


def write_report(result, directory, *, truth: dict | None = None, extra: dict | None = None) -> dict:
    """Write ``calibration.json``, ``loss_history.png`` and ``overlay_<run>.png`` into ``directory``.

    ``truth``: {name: value} added to the JSON; ``extra``: more JSON entries.  The initial
    model's channels are simulated here when the optimiser did not record them (Adam, L-BFGS).
    Returns {"json": path, "plots": [paths]}.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise CalibrationError(f"report folder {str(directory)!r} is a file. Suggested solution: give a folder name.")
    if not directory.parent.exists():
        raise CalibrationError(f"report folder {str(directory)!r}: its parent {str(directory.parent)!r} does not exist.")
    directory.mkdir(exist_ok=True)
    if not result.predictions_initial and result.problem is not None:
        result.predictions_initial = result.problem.forward(result.problem.x0, count=False)[1]
    data = result.to_dict()
    if truth:
        data["truth"] = {k: float(v) for k, v in truth.items()}
    data.update(extra or {})
    json_path = directory / "calibration.json"
    text = json.dumps(_strict(data), indent=1)
    atomic_write(json_path, lambda tmp: tmp.write_text(text))
    plots = [directory / "loss_history.png"]
    plot_loss_history(result, plots[0])
    plots += plot_overlays(result, directory=directory)
    return {"json": json_path, "plots": plots}
