"""Bad input refused before any fit: runs of different arrays, runs too short for their cases, missing channels.

Each refusal names the run and the fix.  (Channels the model does not produce, a constant
channel and an empty window are refused later, where the runs are prepared:
:func:`fpvjax.calibrate._data.prepare_run`.)
"""

from __future__ import annotations

import re

import numpy as np

from ..calibrate._data import as_runs

#: A fitted window must hold at least this many wave periods (the screen's bands and the offsets need them).
MIN_PERIODS = 2.0


class DiscoveryInputError(ValueError):
    """Runs a discovery cannot use; the message names the run and the fix."""


def _n_bodies(run) -> int:
    return max((int(m.group(1)) for n in run.names if (m := re.fullmatch(r"body(\d+)_\w+", n))), default=0)


def _span(run) -> float:
    spans = [float(t[-1] - t[0]) for t, _ in (run.channel(n) for n in run.names if n != "wave_elevation") if len(t) > 1]
    return min(spans) if spans else 0.0


def check_runs(train, holdout=(), *, channels=None, t_start=None) -> None:
    """Refuse runs of different arrays, runs too short for their wave periods and runs that miss ``channels``."""
    runs = as_runs(train) + (as_runs(holdout) if holdout else [])
    arrays = {}
    for label, run in runs:
        truth = run.attrs.get("truth") if isinstance(run.attrs.get("truth"), dict) else {}
        key = (run.attrs.get("array") or truth.get("array"), truth.get("n_bodies") or _n_bodies(run))
        arrays.setdefault(key, []).append(label)
    if len(arrays) > 1:
        desc = "; ".join(f"{', '.join(v)}: array {k[0] or '?'} with {k[1]} floats" for k, v in arrays.items())
        raise DiscoveryInputError(f"the runs come from different arrays ({desc}). Suggested solution: discover on the "
                                  "runs of one array at a time.")
    for label, run in runs:
        period = run.attrs.get("wave_period")
        if isinstance(period, (int, float)) and period > 0:
            t0 = float(period) if t_start is None else float(t_start)
            usable = _span(run) - t0
            if usable < MIN_PERIODS * period:
                raise DiscoveryInputError(
                    f"run {label!r} is too short for its case: {usable:.3g} s after the window start ({t0:.3g} s) hold "
                    f"{usable / period:.2g} wave periods of {period:g} s; at least {MIN_PERIODS:g} are needed. "
                    f"Suggested solution: record at least {t0 + MIN_PERIODS * period:.3g} s, or start the window earlier "
                    "(t_start).")
        if channels is not None:
            missing = [c for c in channels if c not in run.names]
            if missing:
                raise DiscoveryInputError(f"run {label!r} has no channel(s) {missing} (it has {sorted(run.names)}). "
                                          "Suggested solution: drop them from channels=, or give runs that record them.")
            empty = [c for c in channels if not np.isfinite(run.channel(c)[1]).any()]
            if empty:
                raise DiscoveryInputError(f"run {label!r}: channel(s) {empty} hold no finite sample. Suggested "
                                          "solution: drop them from channels=.")
