"""The measured run: channels on their own time axes, in SI units, plus run attributes.

A :class:`Run` is what ``shared/spec/measured-data.md`` describes, held in memory:
each channel is a pair ``(t, x)`` of 1-D float64 arrays, ``t`` in seconds (strictly
increasing), ``x`` in SI units (m, rad, N), so motions at 120 Hz and tensions at
50 Hz live side by side without resampling.  Missing samples are NaN and stay NaN;
nothing here fills a gap.
"""

from __future__ import annotations

import math
import os
import re
import secrets
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .._units import SI_UNITS, UnitError, variable_factor


class RunError(ValueError):
    """A run (channels, time axes, attributes) that breaks the measured-data spec."""


class RunFileError(RunError):
    """A measured-run file that cannot be read as a valid run; the message names file, channel and problem."""


_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
_IDX = r"[1-9][0-9]*"
#: Allowed channel names, as regular expressions, with their quantity (see :mod:`fpvjax._units`).
CHANNEL_PATTERNS: tuple[tuple[str, str], ...] = (
    (rf"body{_IDX}_(surge|sway|heave)", "length"),
    (rf"body{_IDX}_(roll|pitch|yaw)", "angle"),
    (rf"line{_IDX}_tension", "force"),
    (rf"line{_IDX}_spring_tension", "force"),  # a lumped-mass line's spring (at the pulley)
    (rf"rope{_IDX}_tension", "force"),
    (r"wave_elevation", "length"),
    # connectors (fpvjax.model: hinges, links, fenders, anchored lines), named as in the array file
    (r"[a-z][a-z0-9]*_force(_[xyz])?", "force"),
    (r"[a-z][a-z0-9]*_moment_[xyz]", "moment"),
    (r"[a-z][a-z0-9]*_gap", "length"),
    (r"[a-z][a-z0-9]*_tension", "force"),
)
_PATTERN_HELP = (
    "body{i}_surge|sway|heave [m], body{i}_roll|pitch|yaw [rad], line{j}_tension [N], line{j}_spring_tension [N], "
    "rope{k}_tension [N], wave_elevation [m] (i, j, k = 1, 2, ...); connector channels <name>_force[_x|y|z] [N], "
    "<name>_moment_x|y|z [N m], <name>_gap [m], <name>_tension [N]"
)
KINDS = ("regular", "irregular", "decay", "calm")
_POSITIVE_ATTRS = {"wave_height": "m", "wave_period": "s", "scale": "-"}


def channel_quantity(name: str) -> str:
    """The quantity (``length``, ``angle``, ``force``) of a channel name; refuses unknown names."""
    for pattern, quantity in CHANNEL_PATTERNS:
        if isinstance(name, str) and re.fullmatch(pattern, name):
            return quantity
    raise RunError(
        f"unknown channel {name!r}. Allowed channel names: {_PATTERN_HELP}. "
        f"Suggested solution: rename the variable or drop it."
    )


def is_body_motion(name: str) -> bool:
    """Whether ``name`` is one of the six rigid-body motion channels of a float."""
    return re.fullmatch(rf"body{_IDX}_({'|'.join(_DOFS)})", name) is not None


def plain(value: Any, where: str) -> Any:
    """``value`` as plain JSON-able Python (numpy scalars and arrays converted); refuses anything else."""
    if isinstance(value, np.generic):
        value = value.item()
    elif isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [plain(v, where) for v in value]
    if isinstance(value, Mapping) and all(isinstance(k, str) for k in value):
        return {k: plain(v, f"{where}.{k}") for k, v in value.items()}
    raise RunError(
        f"attribute {where!r} = {value!r} is not storable. Suggested solution: use str, numbers, bool, "
        f"None, or lists / string-keyed dicts of these."
    )


def _check_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    out = {str(k): plain(v, str(k)) for k, v in attrs.items()}
    for key in ("case", "source"):
        if key in out and not isinstance(out[key], str):
            raise RunError(f"attribute {key!r} must be a string, got {out[key]!r}.")
    if "kind" in out and out["kind"] not in KINDS:
        raise RunError(f"attribute 'kind' must be one of {KINDS}, got {out['kind']!r}.")
    for key in (*_POSITIVE_ATTRS, "heading"):
        if key not in out:
            continue
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise RunError(f"attribute {key!r} must be a finite number, got {v!r}.")
        if key in _POSITIVE_ATTRS and v <= 0:
            raise RunError(f"attribute {key!r} must be positive [{_POSITIVE_ATTRS[key]}], got {v!r}.")
    return out


def _check_channel(name: str, t: Any, x: Any, shared: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    channel_quantity(name)
    t_in, t = t, shared.get(id(t))
    if t is None:  # channels given one time array keep sharing one (read-only) copy
        t = np.array(t_in, dtype=np.float64)
    x = np.array(x, dtype=np.float64)
    if t.ndim != 1 or x.ndim != 1:
        raise RunError(f"channel {name!r}: time and values must be 1-D, got shapes {t.shape} and {x.shape}.")
    if t.size != x.size:
        raise RunError(
            f"channel {name!r}: mismatched lengths, {x.size} values but {t.size} time samples. "
            f"Suggested solution: give one time per value."
        )
    if t.size == 0:
        raise RunError(f"channel {name!r} has no samples.")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise RunError(f"channel {name!r}: time axis has a missing or infinite value at sample {i} ({t[i]}).")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise RunError(
            f"channel {name!r}: time axis is not strictly increasing at sample {i} "
            f"(t[{i}] = {float(t[i])!r} s, t[{i + 1}] = {float(t[i + 1])!r} s). "
            f"Suggested solution: sort the samples by time and drop duplicates."
        )
    if np.any(np.isinf(x)):
        i = int(np.flatnonzero(np.isinf(x))[0])
        raise RunError(
            f"channel {name!r}: infinite value at sample {i} (t = {float(t[i])!r} s). "
            f"Suggested solution: mark a bad sample as missing (NaN)."
        )
    t.flags.writeable = False
    x.flags.writeable = False
    shared[id(t_in)] = t
    return t, x


@dataclass(frozen=True, eq=False)
class Run:
    """One run (load case) of a tank test or synthetic experiment, in SI units.

    Attributes:
        channels: name -> ``(t, x)``; ``t`` [s] strictly increasing, ``x`` [m, rad or N]
            (NaN = missing sample), both 1-D float64 and read-only.  Order is kept.
        attrs: run attributes: ``case``, ``kind`` (``regular``, ``irregular``, ``decay``),
            ``wave_height`` [m], ``wave_period`` [s], ``heading`` [deg], ``scale``,
            ``source``, and free extras (str, numbers, bool, None, lists, dicts).
        channel_attrs: name -> attributes of that channel, e.g. the probe position
            ``{"wave_elevation": {"x": -1.0, "y": 0.0}}`` [m].

    Raises:
        RunError: an unknown channel name, mismatched lengths, a time axis that is not
            strictly increasing, an infinite value or a bad attribute.
    """

    channels: Mapping[str, tuple[np.ndarray, np.ndarray]]
    attrs: Mapping[str, Any] = field(default_factory=dict)
    channel_attrs: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        shared: dict[int, np.ndarray] = {}
        channels = {name: _check_channel(name, t, x, shared) for name, (t, x) in self.channels.items()}
        extra = sorted(set(self.channel_attrs) - set(channels))
        if extra:
            raise RunError(f"channel_attrs given for {extra}, which are not channels of the run.")
        channel_attrs = {}
        for name, a in self.channel_attrs.items():
            a = {str(k): plain(v, f"{name}.{k}") for k, v in a.items()}
            for key in ("x", "y") if name == "wave_elevation" else ():
                v = a.get(key, 0.0)  # the probe position is optional
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise RunError(f"channel 'wave_elevation': probe position {key!r} must be a finite number [m], got {v!r}.")
            if a:
                channel_attrs[name] = MappingProxyType(a)
        object.__setattr__(self, "channels", MappingProxyType(channels))
        object.__setattr__(self, "attrs", MappingProxyType(_check_attrs(self.attrs)))
        object.__setattr__(self, "channel_attrs", MappingProxyType(channel_attrs))

    def __reduce__(self):
        return (Run, (dict(self.channels), dict(self.attrs), {k: dict(v) for k, v in self.channel_attrs.items()}))

    def __repr__(self) -> str:
        parts = []
        for name, (t, _) in self.channels.items():
            rate = f" @ {1.0 / float(np.median(np.diff(t))):.4g} Hz" if t.size > 1 else ""
            parts.append(f"{name} [{t.size}{rate}]")
        head = ", ".join(f"{k}={self.attrs[k]!r}" for k in ("case", "kind") if k in self.attrs)
        return f"Run({head}{'; ' if head else ''}channels: {', '.join(parts) or 'none'})"

    @property
    def names(self) -> tuple[str, ...]:
        """Channel names, in order."""
        return tuple(self.channels)

    def channel(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(t, x)`` of one channel: time [s] and values [SI], both of shape ``(n,)``."""
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"no channel {name!r} in this run; it has {list(self.channels)}.") from None

    def with_channel(self, name: str, t: Any, x: Any, attrs: Mapping[str, Any] | None = None) -> Run:
        """A new run with channel ``name`` added (at the end) or replaced (in place).

        ``attrs`` replaces the channel's attributes; ``None`` keeps those it had.
        """
        channels = dict(self.channels)
        channels[name] = (t, x)
        channel_attrs = {k: dict(v) for k, v in self.channel_attrs.items()}
        if attrs is not None:
            channel_attrs[name] = dict(attrs)
        return Run(channels, dict(self.attrs), channel_attrs)

    def select(self, names: Iterable[str]) -> Run:
        """A new run holding only ``names``, in that order (same attributes)."""
        names = list(names)
        missing = [n for n in names if n not in self.channels]
        if missing:
            raise KeyError(f"no channel(s) {missing} in this run; it has {list(self.channels)}.")
        return Run(
            {n: self.channels[n] for n in names},
            dict(self.attrs),
            {n: dict(self.channel_attrs[n]) for n in names if n in self.channel_attrs},
        )

    def resample(self, name: str, t_new: Any) -> np.ndarray:
        r"""Values of channel ``name`` at times ``t_new`` [s] by linear interpolation.

        Between samples :math:`t_i \le \tau \le t_{i+1}`,
        :math:`x(\tau) = x_i + (\tau - t_i)\,(x_{i+1} - x_i)/(t_{i+1} - t_i)`; a time that
        hits a sample exactly returns that sample.  The result is NaN outside
        :math:`[t_0, t_{n-1}]` and wherever a sample it would use is NaN: gaps are
        never filled.  Returns an array of the shape of ``t_new`` [SI].
        """
        t, x = self.channel(name)
        tau = np.asarray(t_new, dtype=np.float64)
        out = np.full(tau.shape, np.nan)
        inside = (tau >= t[0]) & (tau <= t[-1])
        if t.size == 1:
            out[inside] = x[0]
            return out
        tq = tau[inside]
        i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
        t0, t1, x0, x1 = t[i], t[i + 1], x[i], x[i + 1]
        interp = x0 + (tq - t0) * ((x1 - x0) / (t1 - t0))
        out[inside] = np.where(tq == t0, x0, np.where(tq == t1, x1, interp))
        return out

    def window(self, t0: float, t1: float) -> Run:
        """A new run with the samples of every channel in ``t0 <= t <= t1`` [s] (times unchanged)."""
        if not t0 < t1:
            raise RunError(f"window needs t0 < t1, got t0 = {t0!r} s, t1 = {t1!r} s.")
        channels = {}
        for name, (t, x) in self.channels.items():
            keep = (t >= t0) & (t <= t1)
            if not np.any(keep):
                raise RunError(f"channel {name!r} has no samples in [{t0}, {t1}] s (it spans [{t[0]}, {t[-1]}] s).")
            channels[name] = (t[keep], x[keep])
        return Run(channels, dict(self.attrs), {k: dict(v) for k, v in self.channel_attrs.items()})


def check_usable(run: Run, where: str) -> None:
    """Refuse a run without any finite sample (``where`` names the file)."""
    if not run.channels:
        raise RunFileError(f"{where}: no usable channel, the file has no channels. Allowed channels: {_PATTERN_HELP}.")
    if not any(np.any(np.isfinite(x)) for _, x in run.channels.values()):
        raise RunFileError(f"{where}: no usable channel, every channel is entirely NaN ({', '.join(run.channels)}).")


def time_groups(run: Run) -> list[tuple[np.ndarray, list[str]]]:
    """Channels grouped by identical time vectors, groups and members in channel order."""
    groups: list[tuple[np.ndarray, list[str]]] = []
    for name, (t, _) in run.channels.items():
        for t_group, members in groups:
            if t_group is t or np.array_equal(t_group, t):
                members.append(name)
                break
        else:
            groups.append((t, [name]))
    return groups


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a fresh file beside ``path``, then move it onto ``path``.

    On any error the temporary file is removed and ``path`` is untouched, so a reader
    never sees a half-written run.  The file gets the usual ``0o666 & ~umask`` mode.
    """
    path = Path(path)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def output_units(run: Run, units: Mapping[str, str] | None) -> dict[str, str]:
    """Units to write each channel (and ``"time"``) in: SI unless ``units`` says otherwise.

    Args:
        run: the run to be written.
        units: optional ``{name: unit}``; keys are channel names of ``run`` or ``"time"``
            (all time axes of the file).

    Raises:
        UnitError: a key that is not a channel of ``run``, or a unit unknown for its quantity.
    """
    units = dict(units or {})
    extra = sorted(set(units) - set(run.names) - {"time"})
    if extra:
        raise UnitError(f"units given for {extra}, which are not channels of the run (it has {list(run.names)}).")
    out = {"time": units.get("time", "s")}
    variable_factor(out["time"], "time", "time")
    for name in run.names:
        quantity = channel_quantity(name)
        out[name] = units.get(name, SI_UNITS[quantity])
        variable_factor(out[name], quantity, name)
    return out
