"""Froude scaling of whole runs (model <-> full scale), with the sea-water density correction."""

from __future__ import annotations

from ..analysis import froude_factor
from ..io import Run, channel_quantity

_ATTR_QUANTITY = {"wave_height": "length", "wave_period": "time", "duration_s": "time"}


def scale_run(run: Run, alpha: float, *, direction: str = "to_full", density_ratio: float = 1.0) -> Run:
    """``run`` at full scale (``direction="to_full"``) or back at model scale (``"to_model"``).

    Times scale by alpha^0.5, lengths by alpha, angles by 1, forces by
    ``density_ratio`` * alpha^3 (``density_ratio`` = rho_full / rho_model, 1025/1000 for
    sea water against a fresh-water tank).  The run's ``scale`` attribute records the
    result (alpha at full scale, 1 at model scale), so scaling twice is refused.
    """
    if direction not in ("to_full", "to_model"):
        raise ValueError(f"direction must be 'to_full' or 'to_model', got {direction!r}.")
    current = float(run.attrs.get("scale", 1.0))
    want_from = 1.0 if direction == "to_full" else float(alpha)
    if abs(current - want_from) > 1e-9 * max(1.0, want_from):
        raise ValueError(f"the run is at scale {current:g}, not {want_from:g}: it cannot be scaled {direction.replace('_', ' ')} "
                         f"with alpha = {alpha:g}. Suggested solution: check the run's 'scale' attribute.")

    def factor(quantity):
        f = froude_factor(quantity, alpha, density_ratio=density_ratio)
        return f if direction == "to_full" else 1.0 / f

    ft = factor("time")
    channels = {name: (t * ft, x * factor(channel_quantity(name))) for name, (t, x) in run.channels.items()}
    attrs = dict(run.attrs)
    for key, quantity in _ATTR_QUANTITY.items():
        if isinstance(attrs.get(key), (int, float)):
            attrs[key] = float(attrs[key]) * factor(quantity)
    attrs["scale"] = float(alpha) if direction == "to_full" else 1.0
    attrs["density_ratio"] = float(density_ratio) if direction == "to_full" else 1.0
    channel_attrs = {k: dict(v) for k, v in run.channel_attrs.items()}
    for a in channel_attrs.values():
        for key in ("x", "y"):
            if key in a:
                a[key] = float(a[key]) * factor("length")
    return Run(channels=channels, attrs=attrs, channel_attrs=channel_attrs)
