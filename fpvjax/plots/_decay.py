"""Free-decay plot: the record with its detected peaks, and damping ratio against amplitude."""

from __future__ import annotations

import numpy as np

from ..analysis import decay_analysis
from ._common import as_pair, channel_display, channel_title, display, finish, new_figure

#: Quantity -> (linear, quadratic) damping units in SI.
_DAMPING_UNITS = {"length": ("N s/m", "N s^2/m^2"), "angle": ("N m s/rad", "N m s^2/rad^2")}


def plot_decay(t, x, *, decay=None, fit=None, channel=None, quantity: str = "length", equilibrium: float = 0.0,
               kind: str = "positive", path=None, title=None, dpi: float = 120.0):
    r"""A free decay and its damping: record with peaks, and :math:`\zeta` against amplitude.

    The lower panel shows the per-cycle damping ratios :math:`\zeta_i` against the cycle
    amplitudes :math:`X_i` of :func:`fpvjax.analysis.decay_analysis` and the straight line
    :math:`\zeta = p_0 + p_1 X` (from ``fit``, else a least-squares line through the
    points), whose intercept gives the linear and whose slope the quadratic damping.

    Args:
        t: time [s], shape ``(n,)``.
        x: displacement, shape ``(n,)``, m or rad.
        decay: result of :func:`~fpvjax.analysis.decay_analysis` on ``(t, x)``; computed
            here with ``kind`` and ``equilibrium`` when not given.
        fit: result of :func:`~fpvjax.analysis.fit_linear_quadratic_damping`; its line
            and B_1, B_2 are shown.
        channel: the channel name (``body1_surge``): sets the unit and title.
        quantity: ``"length"`` or ``"angle"`` when no channel is given.
        equilibrium: rest position [m or rad] the peaks are measured from.
        kind: peaks used when ``decay`` is computed here (``"positive"``, ``"negative"``, ``"both"``).
        path: if given, the figure is also saved there.
        title: figure title (default the channel).

    Returns:
        the :class:`matplotlib.figure.Figure` (axes: record, damping ratio).
    """
    t, x = as_pair(t, x, "t", "x")
    x = x.astype(float)
    if channel is not None:
        quantity = channel_display(channel)[2]
    factor, unit = display(quantity)
    if decay is None:
        decay = decay_analysis(t, x, kind=kind, equilibrium=equilibrium)
    fig, axes = new_figure(2, 1, width=8.0, row_height=3.0)
    rec_ax, fit_ax = axes[:, 0]
    rec_ax.plot(t, factor * x, lw=0.9, color="C0", label="record")
    peak_t = np.asarray(decay["peak_time"], float)
    peak_x = np.asarray(decay["peak_value"], float) + float(equilibrium)
    rec_ax.plot(peak_t, factor * peak_x, "o", color="C3", ms=4, label=f"peaks ({peak_t.size})")
    rec_ax.axhline(factor * float(equilibrium), color="0.4", lw=0.7)
    rec_ax.set_xlabel("time [s]")
    rec_ax.set_ylabel(f"{channel_title(channel) if channel else quantity} [{unit}]")
    rec_ax.grid(True, alpha=0.3)
    rec_ax.legend(fontsize="small", loc="upper right")
    rec_ax.set_title(f"T = {decay['period']:.4g} s, mean damping ratio {decay['mean_damping_ratio']:.4g}",
                     fontsize="medium")
    amp, zeta = np.asarray(decay["amplitude"], float), np.asarray(decay["damping_ratio"], float)
    fit_ax.plot(factor * amp, zeta, "o", color="C0", ms=5, label="cycles")
    if fit is not None:
        p0, p1, how = float(fit["intercept"]), float(fit["slope"]), "fit"
    elif amp.size >= 2 and np.ptp(amp) > 0.0:
        (p1, p0), how = np.polyfit(amp, zeta, 1), "least squares"
    else:
        p0 = p1 = how = None
    if how is not None:
        span = np.linspace(0.0, float(np.max(amp)) * 1.05, 50)
        text = rf"$\zeta$ = {p0:.4g} + {p1 / factor:.4g} X/{unit}"
        if fit is not None and quantity in _DAMPING_UNITS:
            b1, b2 = _DAMPING_UNITS[quantity]
            text += f"\nB1 = {fit['linear_damping']:.4g} {b1}, B2 = {fit['quadratic_damping']:.4g} {b2}"
        fit_ax.plot(factor * span, p0 + p1 * span, "-", color="C3", lw=1.2, label=f"{how}: {text}")
    fit_ax.set_xlabel(f"cycle amplitude X [{unit}]")
    fit_ax.set_ylabel(r"damping ratio $\zeta$ [-]")
    fit_ax.set_xlim(left=0.0)
    fit_ax.grid(True, alpha=0.3)
    fit_ax.legend(fontsize="small", loc="best")
    name = title if title is not None else (f"free decay, {channel_title(channel)}" if channel else "free decay")
    fig.suptitle(name)
    return finish(fig, path, dpi)
