r"""Snatch (snap) loads: a rope or line that goes slack and then re-tensions abruptly.

An event is a slack spell, :math:`T(t) < f_s T_s` (``slack_fraction`` :math:`f_s` of the
static tension :math:`T_s`), ended by re-tensioning, :math:`T \ge f_r T_s`
(``retension_fraction``; :math:`f_r > f_s` adds hysteresis so that noise around the
threshold is not counted as many events). How hard: the peak tension after re-tensioning
and the largest rate of rise dT/dt on the way up to it (compare DNV-RP-H103, sec. 4.7,
on snap forces in slings and hoist lines).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._text import plain_text
from ._stats import _as_time, _same_length


@dataclasses.dataclass(frozen=True)
class SnatchEvent:
    """One slack-then-retension event of one line.

    Attributes:
        index: sample index at which the line re-tensions (first sample at or above the
            re-tension threshold).
        t_slack_start: time [s] the tension fell below the slack threshold (linear
            interpolation between samples; the record start if it began slack).
        t_retension: time [s] the tension rose through the re-tension threshold (interpolated).
        peak_tension: largest tension [N] after re-tensioning, before the next slack
            spell (or within ``peak_window`` of re-tensioning).
        t_peak: time [s] of ``peak_tension``.
        max_rise_rate: largest dT/dt [N/s] (forward differences) from the last slack
            sample to the peak.
        line: column of the tension array the event belongs to (0 for a 1-D record).
    """

    index: int
    t_slack_start: float
    t_retension: float
    peak_tension: float
    t_peak: float
    max_rise_rate: float
    line: int = 0

    @property
    def slack_duration(self) -> float:
        """Time [s] spent slack."""
        return self.t_retension - self.t_slack_start


def _crossing_time(t: np.ndarray, y: np.ndarray, i: int, level: float) -> float:
    """Time where the segment from sample i-1 to i crosses ``level`` (linear interpolation)."""
    if i == 0 or y[i] == y[i - 1]:
        return float(t[i])
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def _events_one_line(t, tension, static, slack_fraction, retension_fraction, peak_window, min_slack_duration, line):
    low, high = slack_fraction * static, retension_fraction * static
    rate = np.diff(tension) / np.diff(t)
    events, n, i = [], tension.size, 0
    while True:
        below = np.flatnonzero(tension[i:] < low)
        if below.size == 0:
            break
        i_slack = i + int(below[0])
        above = np.flatnonzero(tension[i_slack:] >= high)
        if above.size == 0:
            break  # still slack at the end of the record: no re-tension observed
        i_ret = i_slack + int(above[0])
        t_slack = _crossing_time(t, tension, i_slack, low)
        t_ret = _crossing_time(t, tension, i_ret, high)
        # The peak belongs to this event until the line next goes slack.
        nxt = np.flatnonzero(tension[i_ret:] < low)
        i_end = n if nxt.size == 0 else i_ret + int(nxt[0])
        if peak_window is not None:
            i_end = min(i_end, int(np.searchsorted(t, t_ret + peak_window, side="right")))
        i_end = max(i_end, i_ret + 1)
        i_peak = i_ret + int(np.argmax(tension[i_ret:i_end]))
        if t_ret - t_slack >= min_slack_duration:
            i_last_slack = i_ret - 1
            rise = rate[i_last_slack:i_peak] if i_peak > i_last_slack else rate[i_last_slack : i_last_slack + 1]
            events.append(SnatchEvent(
                index=i_ret,
                t_slack_start=t_slack,
                t_retension=t_ret,
                peak_tension=float(tension[i_peak]),
                t_peak=float(t[i_peak]),
                max_rise_rate=float(np.max(rise)),
                line=line,
            ))
        i = i_end
        if i >= n:
            break
    return events


def detect_snatch(t, tension, *, static_tension=None, slack_fraction: float = 0.01, retension_fraction=None,
                  peak_window=None, min_slack_duration: float = 0.0) -> list[SnatchEvent]:
    r"""Find slack-then-retension (snatch) events in tension records.

    Args:
        t: time [s], shape ``(n,)``, strictly increasing.
        tension: line tension [N], shape ``(n,)`` or ``(n, n_lines)`` (one column per line).
        static_tension: static (pretension) level T_s [N], scalar or one per line; default
            the median of each record, which stays at the taut level as long as the line is
            slack less than half the time (pass the pretension otherwise).
        slack_fraction: slack threshold as a fraction of T_s.
        retension_fraction: re-tension threshold as a fraction of T_s (default
            ``slack_fraction``, no hysteresis); must be >= ``slack_fraction``.
        peak_window: if given, the peak is looked for only within this time [s] after
            re-tensioning (default: until the next slack spell or the end of the record).
        min_slack_duration: shorter slack spells [s] are not reported.

    Returns:
        list of :class:`SnatchEvent`, sorted by line then time. A spell still slack at the
        end of the record is not an event (its re-tension was not observed).
    """
    t = _as_time(t)
    tension = np.asarray(tension, dtype=float)
    if tension.ndim not in (1, 2):
        raise ValueError(f"tension must have shape (n,) or (n, n_lines), got {tension.shape}.")
    columns = tension[:, None] if tension.ndim == 1 else tension
    _same_length(t, columns, "t", "tension")
    if not np.all(np.isfinite(columns)):
        raise ValueError("tension contains NaN or inf values. Suggested solution: interpolate the gaps first.")
    if retension_fraction is None:
        retension_fraction = slack_fraction
    if not 0.0 < slack_fraction <= retension_fraction:
        raise ValueError(
            f"need 0 < slack_fraction <= retension_fraction, got {plain_text(slack_fraction)} and {plain_text(retension_fraction)}."
        )
    if static_tension is None:
        statics = np.median(columns, axis=0)
    else:
        statics = np.asarray(static_tension, dtype=float).reshape(-1)
        if statics.size == 1:
            statics = np.full(columns.shape[1], statics[0])
        elif statics.size != columns.shape[1]:
            raise ValueError(
                f"static_tension has {statics.size} values for {columns.shape[1]} lines. "
                "Suggested solution: pass one value, or one per column of tension."
            )
    if np.any(~np.isfinite(statics) | (statics <= 0.0)):
        raise ValueError(
            f"static tension must be positive, got {plain_text(statics)}. Suggested solution: pass "
            "static_tension= (e.g. the pretension) for a line that is slack most of the record."
        )
    events = []
    for k in range(columns.shape[1]):
        events += _events_one_line(t, columns[:, k], float(statics[k]), float(slack_fraction),
                                   float(retension_fraction), peak_window, float(min_slack_duration), k)
    return events


def snatch_summary(events) -> dict:
    """How often and how hard: counts and extremes of a list of :class:`SnatchEvent`.

    Returns:
        dict: ``events`` (count), ``max_peak_N`` [N] and ``max_rise_N_per_s`` [N/s] (NaN
        when there are no events), and ``events_per_line`` {line: count}.
    """
    events = list(events)
    per_line: dict[int, int] = {}
    for e in events:
        per_line[e.line] = per_line.get(e.line, 0) + 1
    return {
        "events": len(events),
        "max_peak_N": max((e.peak_tension for e in events), default=float("nan")),
        "max_rise_N_per_s": max((e.max_rise_rate for e in events), default=float("nan")),
        "events_per_line": per_line,
    }
