"""Mode shapes of the moored array: plan view (surge, sway, yaw) and side view (heave, pitch)."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Polygon

from ..model import rotation_matrix
from ._common import finish, new_figure

_MM = 1.0e3


def _outline(flt, ftype, q):
    """Corners (4, 3) [m] of the float's waterplane rectangle displaced by q (6,)."""
    hx, hy = 0.5 * ftype.length, 0.5 * ftype.width
    local = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
    r = np.asarray(rotation_matrix(np.asarray(q[3:], float)))
    return np.array([flt.x, flt.y, 0.0]) + q[:3] + local @ r.T


def plot_mode_shape(array, mode, *, amplitude: float | None = None, path=None, title=None, dpi: float = 120.0):
    """Plan and side views of ``mode`` (a :class:`fpvjax.sim.Mode`) on ``array``, rest shapes dashed.

    ``amplitude`` [m]: the largest displacement of a float corner in the drawing (default
    a quarter of a float length).
    """
    shape = np.asarray(mode.shape, float)
    if shape.shape != (len(array.floats), 6):
        raise ValueError(f"the mode has shape {shape.shape} but the array has {len(array.floats)} floats: "
                         "pass a mode computed for this array.")
    types = [array.type_of(i) for i in range(len(array.floats))]
    zero = np.zeros(6)
    corner = max(np.abs(_outline(f, t, s) - _outline(f, t, zero)).max() for f, t, s in zip(array.floats, types, shape))
    target = amplitude if amplitude is not None else 0.25 * max(t.length for t in types)
    scale = target / corner if corner > 0 else 1.0
    fig, axes = new_figure(1, 2, width=11.0, row_height=4.5)
    plan, side = axes[0]
    for f, t, s in zip(array.floats, types, shape):
        rest, moved = _outline(f, t, zero), _outline(f, t, scale * s)
        plan.add_patch(Polygon(rest[:, :2] * _MM, closed=True, fill=False, ls="--", ec="0.6"))
        plan.add_patch(Polygon(moved[:, :2] * _MM, closed=True, fill=True, alpha=0.5, ec="C0", fc="C0"))
        plan.annotate(f.name, (f.x * _MM, f.y * _MM), ha="center", va="center", fontsize=8)
        for pts, style in ((rest, dict(ls="--", color="0.6")), (moved, dict(color="C3"))):
            xs = pts[[0, 1], 0] * _MM
            side.plot(xs, pts[[0, 1], 2] * _MM, **style)
    plan.set_aspect("equal")
    plan.autoscale_view()
    plan.set_xlabel("x [mm]")
    plan.set_ylabel("y [mm]")
    plan.set_title("plan (surge, sway, yaw)")
    side.set_xlabel("x [mm]")
    side.set_ylabel("z [mm] (heave, pitch; all floats)")
    side.set_title("side view")
    fig.suptitle(title or f"mode {mode.index}: T = {mode.period_s:.4g} s, {mode.description} (x{scale:.3g})")
    return finish(fig, path, dpi)
