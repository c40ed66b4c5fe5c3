"""RAO curves against wave period: amplitude and phase, optionally against a reference curve."""

from __future__ import annotations

import math

import numpy as np

from .._text import plain_text
from ._common import as_pair, channel_display, channel_title, display, finish, new_figure

#: Quantity -> (factor from SI per metre of wave amplitude, displayed RAO unit).
_RAO_UNIT = {"length": (1.0, "m/m"), "angle": (180.0 / math.pi, "deg/m"), "force": (1.0, "N/m")}


def _complex_curve(periods, rao, name: str):
    periods, rao = as_pair(periods, rao, f"{name} periods", f"{name} RAO")
    rao = rao.astype(complex)
    if np.any(~np.isfinite(periods)) or np.any(periods <= 0.0):
        raise ValueError(f"{name} periods must be positive seconds, got {plain_text(periods)}.")
    order = np.argsort(periods, kind="stable")
    return periods[order], rao[order]


def plot_rao(periods, rao, *, channel=None, quantity: str = "length", reference=None, label: str = "RAO",
             reference_label: str = "reference", path=None, title=None, dpi: float = 120.0):
    r"""Amplitude and phase of a response amplitude operator against wave period.

    Args:
        periods: wave periods [s], shape ``(n,)``.
        rao: complex RAO per metre of wave amplitude, shape ``(n,)`` (e.g. from
            :func:`fpvjax.analysis.rao_curve`): m/m, rad/m or N/m.
        channel: the response channel (``body1_heave``); sets the unit and the title.
        quantity: ``"length"``, ``"angle"`` or ``"force"`` when no channel is given.
        reference: optional ``(periods, rao)`` curve [s], complex, e.g. from
            :func:`fpvjax.hydro.body_rao` on the hydrodynamic database, drawn as a line.
        label, reference_label: legend labels.
        path: if given, the figure is also saved there.
        title: figure title (default the channel).

    The amplitude axis is m/m, deg/m or N/m; the phase axis is :math:`\arg\mathrm{RAO}` in
    degrees, (-180, 180], the lead of the response over the wave.

    Returns:
        the :class:`matplotlib.figure.Figure` (axes: amplitude, phase).
    """
    if channel is not None:
        quantity = channel_display(channel)[2]
    display(quantity)  # refuses an unknown quantity
    factor, unit = _RAO_UNIT[quantity]
    periods, rao = _complex_curve(periods, rao, "measured")
    fig, axes = new_figure(2, 1, sharex=True, width=7.0, row_height=2.6)
    amp_ax, phase_ax = axes[:, 0]
    if reference is not None:
        if len(reference) != 2:
            raise ValueError("reference must be a (periods, rao) pair. Suggested solution: pass (T [s], complex RAO).")
        t_ref, r_ref = _complex_curve(*reference, "reference")
        amp_ax.plot(t_ref, factor * np.abs(r_ref), "-", color="0.35", lw=1.2, label=reference_label)
        phase_ax.plot(t_ref, np.degrees(np.angle(r_ref)), "-", color="0.35", lw=1.2, label=reference_label)
    amp_ax.plot(periods, factor * np.abs(rao), "o-", color="C0", ms=5, label=label)
    phase_ax.plot(periods, np.degrees(np.angle(rao)), "o-", color="C0", ms=5, label=label)
    amp_ax.set_ylabel(f"amplitude [{unit}]")
    amp_ax.set_ylim(bottom=0.0)
    phase_ax.set_ylabel("phase [deg]")
    phase_ax.set_ylim(-180.0, 180.0)
    phase_ax.set_yticks(np.arange(-180, 181, 90))
    phase_ax.set_xlabel("wave period [s]")
    for ax in (amp_ax, phase_ax):
        ax.grid(True, alpha=0.3)
    amp_ax.legend(fontsize="small")
    name = title if title is not None else (f"RAO, {channel_title(channel)}" if channel else None)
    if name:
        fig.suptitle(name)
    return finish(fig, path, dpi)
