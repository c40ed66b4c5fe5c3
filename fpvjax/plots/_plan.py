"""Plan view of an array: floats as rectangles, ropes coloured by tension, mooring lines."""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.patches import Rectangle

from ._common import finish, new_figure

_MM = 1.0e3
_KIND_COLORS = {"straight": "C0", "diagonal": "C1"}


def _values(names: list[str], tensions, what: str) -> np.ndarray:
    """Tensions [N] in the order of ``names`` (NaN where none is given)."""
    out = np.full(len(names), np.nan)
    if tensions is None:
        return out
    if hasattr(tensions, "items"):
        index = {n: k for k, n in enumerate(names)}
        for key, value in tensions.items():
            name = str(key).removesuffix("_tension")
            if name not in index:
                raise ValueError(
                    f"{what}_tensions names {key!r}, which the array does not have (it has {names}). "
                    f"Suggested solution: key the tensions by {what} name or channel ('{names[0]}' or "
                    f"'{names[0]}_tension')."
                )
            out[index[name]] = float(value)
        return out
    values = np.asarray(tensions, dtype=float).reshape(-1)
    if values.size != len(names):
        raise ValueError(
            f"{what}_tensions has {values.size} values for the {len(names)} {what}s of the array: "
            f"mismatched lengths. Suggested solution: give one tension per {what}, in definition order, "
            "or a mapping name -> tension."
        )
    return values


def tension_norm(*values) -> Normalize | None:
    """Colour normalisation spanning the finite tensions given [N], None if there are none.

    ``vmin`` and ``vmax`` are the smallest and largest tension; equal ones are widened by
    0.5 % (at least 1e-9 N) either side so that the colour bar has a range.
    """
    finite = np.concatenate([np.asarray(v, float).reshape(-1) for v in values])
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if hi == lo:
        pad = max(5e-3 * abs(lo), 1e-9)
        lo, hi = lo - pad, hi + pad
    return Normalize(vmin=lo, vmax=hi)


def plot_array_plan(array, *, rope_tensions=None, line_tensions=None, line_display_length=None,
                    cmap: str = "viridis", path=None, title=None, dpi: float = 120.0):
    """Plan view (x along the waves, y to port) of an array at rest, in mm.

    Floats are rectangles at their rest positions, ropes straight lines between their
    holes, coloured by tension when tensions are given (one colour scale for ropes and
    mooring lines, colour bar in N; a rope without a value is grey); mooring lines run
    from their fairlead towards their pulley, drawn ``line_display_length`` long when the
    pulley is farther (the tank-scale lines are ten times the array), with the distance
    to the pulley written at the end.

    Args:
        array: :class:`fpvjax.array.ArrayDefinition`.
        rope_tensions: [N], a mapping rope name (``rope3`` or ``rope3_tension``) -> value,
            or one value per rope in definition order (e.g. the max of each record).
        line_tensions: [N], the same for the mooring lines.
        line_display_length: drawn length [m] of a mooring line; default 0.6 times the
            array's larger plan extent.
        cmap: matplotlib colour map for the tensions.
        path: if given, the figure is also saved there.
        title: figure title (default the array's name).

    Returns:
        the :class:`matplotlib.figure.Figure`; its first axes holds the float
        rectangles, a :class:`~matplotlib.collections.LineCollection` labelled ``"ropes"``
        (one segment per rope, in definition order) and one labelled ``"mooring lines"``.

    Raises:
        ValueError: tensions of a rope or line the array lacks, or of the wrong count.
    """
    rope_names = [r.name for r in array.ropes]
    line_names = [m.name for m in array.mooring_lines]
    rope_t = _values(rope_names, rope_tensions, "rope")
    line_t = _values(line_names, line_tensions, "line")
    norm = tension_norm(rope_t, line_t)
    colormap = mpl.colormaps[cmap].with_extremes(bad="0.65")
    fig, axes = new_figure(1, 1, width=7.5, row_height=6.0)
    ax = axes[0, 0]
    corners = []
    for flt in array.floats:
        ftype = array.float_type(flt.type)
        x0, y0 = (flt.x - 0.5 * ftype.length) * _MM, (flt.y - 0.5 * ftype.width) * _MM
        ax.add_patch(Rectangle((x0, y0), ftype.length * _MM, ftype.width * _MM, facecolor="#d6e6f2",
                               edgecolor="0.25", lw=1.0, label=flt.name, zorder=1))
        ax.text(flt.x * _MM, flt.y * _MM, flt.name, ha="center", va="center", fontsize="small", color="0.2")
        corners += [(x0, y0), (x0 + ftype.length * _MM, y0 + ftype.width * _MM)]
        holes = np.array([h.position[:2] for h in ftype.holes]) if ftype.holes else np.empty((0, 2))
        ax.plot((flt.x + holes[:, 0]) * _MM, (flt.y + holes[:, 1]) * _MM, ".", color="0.2", ms=3, zorder=3)
    corners = np.asarray(corners)
    extent = float(np.max(corners.max(axis=0) - corners.min(axis=0)))
    segments = [[array.hole_global_position(r.a)[:2], array.hole_global_position(r.b)[:2]] for r in array.ropes]
    ropes = LineCollection(np.asarray(segments).reshape(-1, 2, 2) * _MM, linewidths=2.2, label="ropes", zorder=2)
    if norm is not None:
        ropes.set_cmap(colormap)
        ropes.set_norm(norm)
        ropes.set_array(np.ma.masked_invalid(rope_t))
    else:
        ropes.set_color([_KIND_COLORS.get(r.kind, "0.4") for r in array.ropes])
    ax.add_collection(ropes)
    shown = 0.6 * extent / _MM if line_display_length is None else float(line_display_length)
    if not shown > 0.0:
        raise ValueError(f"line_display_length must be a positive length [m], got {line_display_length!r}.")
    line_segments = []
    for m in array.mooring_lines:
        start = np.asarray(array.hole_global_position(m.fairlead)[:2])
        pulley = np.asarray(m.pulley[:2], dtype=float)
        span = float(np.hypot(*(pulley - start)))
        end = start + (pulley - start) * min(1.0, shown / span) if span > 0.0 else start
        line_segments.append([start * _MM, end * _MM])
        note = f"{m.name}\n{span * _MM:.0f} mm to pulley" if span > shown else m.name
        ax.annotate(note, end * _MM, fontsize="x-small", ha="center", va="center", color="0.2",
                    xytext=(0.0, -10.0 if end[1] < start[1] else 10.0), textcoords="offset points")
        if span <= shown:
            ax.plot(*(pulley * _MM), "^", color="0.2", ms=6)
    lines = LineCollection(np.asarray(line_segments).reshape(-1, 2, 2), linewidths=1.6, label="mooring lines", zorder=2)
    if norm is not None and np.any(np.isfinite(line_t)):
        lines.set_cmap(colormap)
        lines.set_norm(norm)
        lines.set_array(np.ma.masked_invalid(line_t))
    else:
        lines.set_color("0.45")
        lines.set_linestyle("--")
    ax.add_collection(lines)
    if norm is not None:
        mappable = mpl.cm.ScalarMappable(norm=norm, cmap=colormap)
        fig.colorbar(mappable, ax=ax, label="tension [N]", shrink=0.8)
    every = np.concatenate([corners, np.asarray(line_segments).reshape(-1, 2)]) if line_segments else corners
    pad = 0.08 * extent
    ax.set_xlim(every[:, 0].min() - pad, every[:, 0].max() + pad)
    ax.set_ylim(every[:, 1].min() - pad, every[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm] (waves travel +x at heading 0 deg)")
    ax.set_ylabel("y [mm]")
    ax.grid(True, alpha=0.25)
    fig.suptitle(title if title is not None else f"{array.name}: plan view")
    return finish(fig, path, dpi)

