"""CSV measured-run files: one time axis, comma-separated, optional ``#`` header lines.

Syntax (UTF-8 text, a byte-order mark is skipped)::

    # any comment line
    # units: time=ms, body1_surge=mm, body1_pitch=deg, line1_tension=kN
    # attrs: {"case": "WR3", "kind": "regular", "wave_height": 0.045}
    # channel_attrs: {"wave_elevation": {"x": -1.0, "y": 0.0}}
    time,body1_surge,body1_pitch,line1_tension,wave_elevation
    0.0,1.25,0.5,,3.0
    0.00833,1.5,nan,0.245,3.5

- Lines starting with ``#`` may only precede the header row.  The directives
  ``units:``, ``attrs:`` and ``channel_attrs:`` (key case-insensitive) are read; any
  other ``#`` line is a comment.  ``units`` is a comma-separated list of
  ``name=unit`` (spaces ignored) for the ``time`` column and any channel column;
  an undeclared column is SI (s, m, rad, N).  ``attrs`` and ``channel_attrs``
  are one-line JSON objects (the run and per-channel attributes).
- The header row names the columns: exactly one ``time`` [s] and known channel
  names; every data row has one field per column.
- A missing sample is an empty field or ``nan`` (any case); it reads as NaN.
- Blank lines are skipped.  Values are written with Python's shortest exact
  ``repr``, so a written file reads back bit for bit.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._units import SI_UNITS, UnitError, from_si, to_si
from ._runs import (Run, RunError, RunFileError, atomic_write, channel_quantity, check_usable, output_units,
                    time_groups)

_DIRECTIVES = ("units", "attrs", "channel_attrs")


def _dumps_json(value: object) -> str:
    return json.dumps(value, separators=(", ", ": "))


def _parse_units(text: str, lineno: int) -> dict[str, str]:
    units: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, unit = (s.strip() for s in item.partition("="))
        if not sep or not name or not unit:
            raise RunError(f"line {lineno}: units item {item!r} is not 'name=unit' (e.g. 'body1_surge=mm').")
        if name in units:
            raise RunError(f"line {lineno}: units declared twice for {name!r}.")
        units[name] = unit
    return units


def _parse_json(text: str, key: str, lineno: int) -> dict:
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise RunError(f"line {lineno}: '{key}:' is not valid one-line JSON ({exc}).") from exc
    if not isinstance(value, dict):
        raise RunError(f"line {lineno}: '{key}:' must be a JSON object, got {value!r}.")
    return value


def _parse_value(field: str, column: str, row: int, lineno: int) -> float:
    field = field.strip()
    if not field:
        return np.nan
    try:
        return float(field)
    except ValueError:
        raise RunError(f"channel {column!r}: value {field!r} in data row {row} (line {lineno}) is not a number.") from None


def _parse(text: str) -> Run:
    lines = text.splitlines()
    directives: dict[str, object] = {"units": {}, "attrs": {}, "channel_attrs": {}}
    k = 0
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        body = lines[k].lstrip()[1:].strip() if lines[k].strip() else ""
        key, sep, rest = body.partition(":")
        key = key.strip().lower()
        if sep and key in _DIRECTIVES:
            if key == "units":
                new = _parse_units(rest, k + 1)
                twice = sorted(set(new) & set(directives["units"]))
                if twice:
                    raise RunError(f"line {k + 1}: units declared twice for {twice}.")
                directives["units"].update(new)
            else:
                directives[key].update(_parse_json(rest, key, k + 1))
        k += 1
    if k == len(lines):
        raise RunError("no header row: the file holds only comments or nothing. Expected 'time,<channel>,...'.")
    header = [h.strip() for h in next(csv.reader([lines[k]]))]
    header_line = k + 1
    if header.count("time") != 1:
        raise RunError(f"the header row (line {header_line}) must have exactly one 'time' column, got {header}.")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise RunError(f"column(s) {dup} appear more than once in the header row (line {header_line}).")
    for name in header:
        if name != "time":
            channel_quantity(name)
    units = directives["units"]
    extra = sorted(set(units) - set(header))
    if extra:
        raise RunError(f"units declared for {extra}, which are not columns (the header has {header}).")

    rows: list[list[float]] = []
    body = [(i + 1, s) for i, s in enumerate(lines) if i >= header_line and s.strip()]
    for row, ((lineno, _), fields) in enumerate(zip(body, csv.reader(s for _, s in body)), start=1):
        if fields and fields[0].lstrip().startswith("#"):
            raise RunError(f"line {lineno}: comment lines are only allowed before the header row.")
        if len(fields) != len(header):
            what = (
                f"no value for channel(s) {header[len(fields):]}"
                if len(fields) < len(header)
                else f"{len(fields) - len(header)} field(s) beyond the last column {header[-1]!r}"
            )
            raise RunError(
                f"mismatched lengths: data row {row} (line {lineno}) has {len(fields)} fields but the header "
                f"has {len(header)}: {what}."
            )
        rows.append([_parse_value(f, c, row, lineno) for f, c in zip(fields, header)])
    if not rows:
        raise RunError(f"no usable channel: no data rows after the header (line {header_line}).")
    table = np.array(rows, dtype=np.float64)
    t = to_si(table[:, header.index("time")], units.get("time", "s"), "time", "time")
    channels = {}
    for j, name in enumerate(header):
        if name != "time":
            quantity = channel_quantity(name)
            channels[name] = (t, to_si(table[:, j], units.get(name, SI_UNITS[quantity]), quantity, name))
    return Run(channels, directives["attrs"], directives["channel_attrs"])


def read_csv(path: str | os.PathLike) -> Run:
    """Read a CSV run file (syntax in this module's docstring) into a :class:`Run` in SI units.

    Raises:
        RunFileError: unreadable or non-text file, unknown channel, ragged rows
            (mismatched lengths), unknown units, a bad number, a time axis not
            strictly increasing, or no usable channel; the message names the file.
    """
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise RunFileError(f"{path}: cannot open the file ({exc.strerror or exc}).") from exc
    except UnicodeDecodeError as exc:
        raise RunFileError(f"{path}: neither netCDF (no netCDF/HDF5 signature) nor CSV (not UTF-8 text).") from exc
    try:
        run = _parse(text)
    except (RunError, UnitError) as exc:
        raise RunFileError(f"{path}: {exc}") from exc
    check_usable(run, str(path))
    return run


def write_csv(run: Run, path: str | os.PathLike, *, units: Mapping[str, str] | None = None) -> None:
    """Write ``run`` as CSV, atomically; all its channels must share one time vector.

    Args:
        run: the run; its values are SI.
        path: destination file.
        units: optional ``{channel or "time": unit}``, declared in the ``# units:`` line.

    Raises:
        RunError: the channels are on more than one time axis (CSV holds one rate).
    """
    check_usable(run, str(path))
    units = output_units(run, units)
    groups = time_groups(run)
    if len(groups) > 1:
        axes = "; ".join(f"{', '.join(names)} ({t.size} samples)" for t, names in groups)
        raise RunError(
            f"CSV holds one time axis, but the run's channels are on {len(groups)}: {axes}. "
            f"Suggested solution: write netCDF, or resample the channels onto one time vector first."
        )
    t = from_si(groups[0][0], units["time"], "time", "time")
    columns = [t] + [from_si(run.channels[n][1], units[n], channel_quantity(n), n) for n in run.names]
    lines = [
        "# fpvjax measured run (shared/spec/measured-data.md); empty or nan = missing sample",
        "# units: " + ", ".join(f"{n}={units[n]}" for n in ("time", *run.names)),
    ]
    if run.attrs:
        lines.append("# attrs: " + _dumps_json(dict(run.attrs)))
    if run.channel_attrs:
        lines.append("# channel_attrs: " + _dumps_json({k: dict(v) for k, v in run.channel_attrs.items()}))
    lines.append(",".join(("time", *run.names)))
    table = np.column_stack(columns).tolist()
    lines.extend(",".join(map(repr, row)) for row in table)
    text = "\n".join(lines) + "\n"
    atomic_write(path, lambda tmp: _dump(text, tmp))


def _dump(text: str, path: Path) -> None:
    path.write_text(text, encoding="utf-8")
