"""Shared pieces of the plots: Agg figures, display units, atomic saving, input checks.

Figures are built as bare :class:`matplotlib.figure.Figure` objects on an Agg canvas,
never through ``pyplot``: nothing is registered with pyplot's figure manager (no leak
across many calls, no global state, no GUI backend picked up from the environment), and
nothing can ``show``. Data arrive in SI; the axes show mm, deg and N, which read better
at model scale.
"""

from __future__ import annotations

import math
import os
import re
import secrets
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io import channel_quantity

#: Quantity -> (factor from SI to the displayed unit, displayed unit).
DISPLAY = {"length": (1.0e3, "mm"), "angle": (180.0 / math.pi, "deg"), "force": (1.0, "N")}
_LABEL = re.compile(r"(body|rope|line)([0-9]+)_(\w+)")


def new_figure(n_rows: int = 1, n_cols: int = 1, *, width: float = 8.0, row_height: float = 2.4,
               sharex: bool = False, squeeze: bool = False):
    """A figure on an Agg canvas and its axes grid, shape ``(n_rows, n_cols)``."""
    fig = Figure(figsize=(width, max(2.5, row_height * n_rows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_rows, n_cols, sharex=sharex, squeeze=squeeze)
    return fig, axes


def display(quantity: str) -> tuple[float, str]:
    """(factor, unit) that turn an SI ``quantity`` into its displayed unit."""
    try:
        return DISPLAY[quantity]
    except KeyError:
        raise ValueError(
            f"unknown quantity {quantity!r}. Suggested solution: use one of {sorted(DISPLAY)}."
        ) from None


def channel_display(channel: str) -> tuple[float, str, str]:
    """(factor, unit, quantity) of a channel of the measured-run format; refuses unknown names."""
    quantity = channel_quantity(channel)
    factor, unit = DISPLAY[quantity]
    return factor, unit, quantity


def channel_title(channel: str) -> str:
    """A readable name: ``body1_surge`` -> ``body 1 surge``, ``rope3_tension`` -> ``rope 3 tension``."""
    match = _LABEL.fullmatch(channel)
    if match is None:
        return channel.replace("_", " ")
    return f"{match[1]} {match[2]} {match[3].replace('_', ' ')}"


def as_pair(x, y, name_x: str, name_y: str, *, allow_nan: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Two 1-D float arrays of the same length, or a ValueError that says what to fix."""
    x, y = np.asarray(x, dtype=float), np.asarray(y)
    if x.ndim != 1 or y.ndim != 1:
        raise ValueError(
            f"{name_x} and {name_y} must be 1-D, got shapes {x.shape} and {y.shape}. "
            "Suggested solution: pass one record at a time."
        )
    if x.size != y.size:
        raise ValueError(
            f"{name_x} and {name_y} have mismatched lengths ({x.size} and {y.size}). "
            f"Suggested solution: pass {name_y} sampled at the values of {name_x}."
        )
    if x.size == 0:
        raise ValueError(f"{name_x} is empty. Suggested solution: pass a record with data.")
    if not allow_nan and not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{name_x} or {name_y} holds NaN or inf. Suggested solution: drop those samples.")
    return x, y


def labelled(items, labels, what: str) -> list[tuple[str, object]]:
    """``items`` (one item, or a list or tuple of them) paired with labels, ``[(label, item)]``."""
    seq = list(items) if isinstance(items, (list, tuple)) else [items]
    if not seq:
        raise ValueError(f"no {what} to plot. Suggested solution: pass at least one.")
    if labels is None:
        labels = [f"{what} {k + 1}" for k in range(len(seq))] if len(seq) > 1 else [what]
    labels = [labels] if isinstance(labels, str) else list(labels)
    if len(labels) != len(seq):
        raise ValueError(
            f"{len(labels)} labels for {len(seq)} {what}s: mismatched lengths. "
            f"Suggested solution: give one label per {what}, or none."
        )
    return [(str(label), item) for label, item in zip(labels, seq)]


def save_figure(fig: Figure, path, *, dpi: float = 120.0) -> Path:
    """Write ``fig`` to ``path`` (format from its suffix) through a temporary file.

    The image appears at ``path`` complete or not at all: it is rendered beside it under
    a hidden temporary name and moved into place; on error the temporary file is removed
    and an existing ``path`` is left untouched.
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if not fmt:
        raise ValueError(f"cannot tell the image format of {str(path)!r}. Suggested solution: end the name in .png, .pdf or .svg.")
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        fig.savefig(tmp, format=fmt, dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def finish(fig: Figure, path, dpi: float = 120.0) -> Figure:
    """Save ``fig`` when a path is given; return it either way."""
    if path is not None:
        save_figure(fig, path, dpi=dpi)
    return fig
