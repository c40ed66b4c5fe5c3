"""The per-channel summary of a run that ``fpvjax simulate``, sweeps and reports print.

For every channel: the statistics of :func:`statistics` over the steady window and,
for a regular wave, the first-harmonic ``amplitude`` at the wave period over a whole
number of periods in that window.  For every tension channel: snatch events
(slack below ``slack_fraction`` of the static tension, then re-tensioning).  NaN
values (no peaks, no events) become None so the result is strict JSON.
"""

from __future__ import annotations

import math

import numpy as np

from .._text import plain_text
from ._harmonic import first_harmonic
from ._snatch import detect_snatch, snatch_summary
from ._stats import statistics

_KEYS = ("max", "min", "mean", "std", "rms", "mean_peak", "significant")


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def channel_summary(t, x, *, window=None, period=None) -> dict:
    """Statistics of one channel in ``window`` (t0, t1) [s], plus its first-harmonic amplitude at ``period``."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    mask = np.ones(t.shape, bool) if window is None else (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if not np.any(np.isfinite(x[mask])):
        raise ValueError(f"the channel has no finite samples in the window {plain_text(window)}. Suggested solution: widen the window.")
    st = statistics(x[mask])
    out = {k: st[k] for k in _KEYS}
    if period:
        good = np.isfinite(x)
        amp, phase = first_harmonic(t[good], x[good], float(period), window=window)
        out["amplitude"] = float(amp)
        out["phase_deg"] = float(np.degrees(phase))
    return out


def run_summary(run, *, window=None, period=None, static_tensions: dict | None = None,
                slack_fraction: float = 0.01) -> dict:
    """``{"channels": {name: {...}}, "snatch": {"rope10": {"events", "max_peak_N", "max_rise_N_per_s"}}}`` of a run.

    Args:
        run: a :class:`fpvjax.io.Run` (simulated or measured).
        window: (t0, t1) steady window [s]; default the whole record.
        period: wave period [s] of a regular run (adds ``amplitude``); default the run's
            ``wave_period`` attribute when its kind is ``regular``.
        static_tensions: name (``rope10``) -> static tension [N]; default the median of each record.
        slack_fraction: slack threshold as a fraction of the static tension.
    """
    if period is None and run.attrs.get("kind") == "regular":
        period = run.attrs.get("wave_period")
    channels, snatch = {}, {}
    for name in run.names:
        t, x = run.channel(name)
        channels[name] = channel_summary(t, x, window=window, period=period)
        if name.endswith("_tension"):
            element = name[: -len("_tension")]
            good = np.isfinite(x)
            static = (static_tensions or {}).get(element)
            if static is None or not static > 0:
                static = float(np.median(x[good]))
            if static > 0:
                s = snatch_summary(detect_snatch(t[good], x[good], static_tension=static, slack_fraction=slack_fraction))
                snatch[element] = {k: s[k] for k in ("events", "max_peak_N", "max_rise_N_per_s")}
            else:
                snatch[element] = {"events": 0, "max_peak_N": None, "max_rise_N_per_s": None}
    from ._design import run_design_statistics

    design = run_design_statistics(run, window=window)
    return _clean({"channels": channels, "snatch": snatch, **({"design": design} if design else {})})
