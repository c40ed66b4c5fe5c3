"""netCDF measured-run files, and the format-blind :func:`read_run` / :func:`write_run`.

Layout written (``shared/spec/measured-data.md``)::

    dimensions:  time (the first body-motion channel's axis, else the most shared one),
                 time_50hz, ... (one per other distinct time vector, named by its
                 rounded rate, made unique with a suffix _2, _3, ...)
    variables:   time(time) [s], time_50hz(time_50hz) [s], ...
                 body1_surge(time) [m], line1_tension(time_50hz) [N], ...
                 each with a ``units`` attribute; other channel attributes as
                 variable attributes (``x``, ``y`` of the wave probe [m])
    global attributes: the run attributes; those netCDF cannot hold natively
                 (bool, None, lists, dicts) as JSON in ``fpvjax_json_attrs``
                 (the same attribute on a variable holds that channel's).

On reading, any 1-D variable named ``time`` or ``time_*`` is a time coordinate; every
other variable must be a known channel on one of them.  ``units`` attributes are
converted to SI (:mod:`fpvjax._units`); ``_FillValue`` / missing values read as NaN.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ._csv import read_csv, write_csv
from .._units import SI_UNITS, UnitError, from_si, to_si
from ._runs import (Run, RunError, RunFileError, atomic_write, channel_quantity, check_usable, is_body_motion,
                    output_units, plain, time_groups)

JSON_ATTR = "fpvjax_json_attrs"
_SIGNATURES = (b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")
_NC_SUFFIXES = (".nc", ".nc4", ".cdf", ".netcdf")


def _is_time(name: str) -> bool:
    return name == "time" or name.startswith("time_")


def _split_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    native = {k: v for k, v in attrs.items() if isinstance(v, (str, float, int)) and not isinstance(v, bool)}
    rest = {k: v for k, v in attrs.items() if k not in native}
    if rest:
        native[JSON_ATTR] = json.dumps(rest)
    return native


def _join_attrs(attrs: Mapping[str, Any], where: str) -> dict[str, Any]:
    out = {k: plain(v, k) for k, v in attrs.items() if k != JSON_ATTR}
    if JSON_ATTR in attrs:
        try:
            extra = json.loads(attrs[JSON_ATTR])
        except (TypeError, ValueError) as exc:
            raise RunError(f"{where}: attribute {JSON_ATTR!r} is not valid JSON ({exc}).") from exc
        if not isinstance(extra, dict):
            raise RunError(f"{where}: attribute {JSON_ATTR!r} must hold a JSON object.")
        out.update(extra)
    return out


def _rate_label(t: np.ndarray) -> str:
    if t.size < 2:
        return "1sample"
    rate = 1.0 / float(np.median(np.diff(t)))
    return f"{round(rate)}hz" if rate >= 1.0 else f"{rate:.3g}hz".replace(".", "p")


def _dim_names(run: Run, groups: list[tuple[np.ndarray, list[str]]]) -> list[str]:
    motion = [i for i, (_, names) in enumerate(groups) if any(is_body_motion(n) for n in names)]
    if motion:
        primary = min(motion, key=lambda i: min(run.names.index(n) for n in groups[i][1] if is_body_motion(n)))
    else:
        primary = max(range(len(groups)), key=lambda i: (len(groups[i][1]), -i))
    dims, taken = [], {"time"}
    for i, (t, _) in enumerate(groups):
        if i == primary:
            dims.append("time")
            continue
        base = name = f"time_{_rate_label(t)}"
        k = 2
        while name in taken:
            name, k = f"{base}_{k}", k + 1
        taken.add(name)
        dims.append(name)
    return dims


def _dump(ds: xr.Dataset, path: Path, encoding: dict[str, dict]) -> None:
    ds.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=encoding)


def write_netcdf(run: Run, path: str | os.PathLike, *, units: Mapping[str, str] | None = None) -> None:
    """Write ``run`` as a netCDF file, atomically (a failed write leaves ``path`` untouched).

    Args:
        run: the run; its values are SI.
        path: destination file.
        units: optional ``{channel or "time": unit}`` to store values in other units
            (e.g. ``{"body1_surge": "mm"}``); the file declares them, the reader converts back.
    """
    check_usable(run, str(path))
    units = output_units(run, units)
    groups = time_groups(run)
    variables: dict[str, xr.Variable] = {}
    encoding: dict[str, dict] = {}
    for dim, (t, names) in zip(_dim_names(run, groups), groups):
        variables[dim] = xr.Variable((dim,), from_si(t, units["time"], "time", dim), {"units": units["time"]})
        encoding[dim] = {"dtype": "float64", "_FillValue": None}
        for name in names:
            attrs = {"units": units[name], **_split_attrs(run.channel_attrs.get(name, {}))}
            values = from_si(run.channels[name][1], units[name], channel_quantity(name), name)
            variables[name] = xr.Variable((dim,), values, attrs)
            encoding[name] = {"dtype": "float64", "_FillValue": np.nan}
    coords = {k: v for k, v in variables.items() if _is_time(k)}
    data = {k: variables[k] for k in run.names}
    ds = xr.Dataset(data, coords=coords, attrs=_split_attrs(run.attrs))
    atomic_write(path, lambda tmp: _dump(ds, tmp, encoding))


def _channels_from(ds: xr.Dataset) -> tuple[dict, dict]:
    names = [n for n in ds.variables if not _is_time(n)]
    for name in names:
        channel_quantity(name)
    times: dict[str, np.ndarray] = {}
    channels, channel_attrs = {}, {}
    for name in names:
        var = ds.variables[name]
        if var.ndim != 1:
            raise RunError(f"channel {name!r} has dimensions {var.dims}; a channel must be 1-D on one time axis.")
        dim = var.dims[0]
        if not _is_time(dim):
            raise RunError(f"channel {name!r} is on dimension {dim!r}; expected 'time' or 'time_<rate>' (e.g. 'time_50hz').")
        if dim not in ds.variables:
            raise RunError(f"channel {name!r}: its dimension {dim!r} has no time coordinate variable {dim!r}.")
        tvar = ds.variables[dim]
        for label, v in ((f"channel {name!r}", var), (f"time coordinate {dim!r}", tvar)):
            if not np.issubdtype(v.dtype, np.number) or np.issubdtype(v.dtype, np.complexfloating):
                raise RunError(f"{label} holds {v.dtype} data; expected real numbers.")
        if tvar.ndim != 1 or tvar.size != var.size:
            raise RunError(
                f"channel {name!r}: mismatched lengths, {var.size} samples but its time coordinate "
                f"{dim!r} has shape {tvar.shape}."
            )
        if dim not in times:
            times[dim] = to_si(tvar.values, str(tvar.attrs.get("units", "s")), "time", dim)
        quantity = channel_quantity(name)
        unit = var.attrs.get("units", SI_UNITS[quantity])
        channels[name] = (times[dim], to_si(var.values, unit, quantity, name))
        attrs = _join_attrs({k: v for k, v in var.attrs.items() if k != "units"}, f"channel {name!r}")
        if attrs:
            channel_attrs[name] = attrs
    return channels, channel_attrs


def read_netcdf(path: str | os.PathLike) -> Run:
    """Read a netCDF run file into a :class:`Run` in SI units.

    Raises:
        RunFileError: unreadable file, unknown channel, a channel off a time axis,
            mismatched lengths, unknown units, a time axis not strictly increasing,
            or no usable channel.  The message names the file and the channel.
    """
    try:
        with xr.open_dataset(path, engine="netcdf4", decode_times=False, decode_timedelta=False) as ds:
            ds = ds.load()
    except Exception as exc:  # netCDF4 / HDF5 / xarray raise many types for a bad file
        raise RunFileError(f"{path}: cannot be read as netCDF ({type(exc).__name__}: {exc}).") from exc
    try:
        channels, channel_attrs = _channels_from(ds)
        run = Run(channels, _join_attrs(dict(ds.attrs), "global attributes"), channel_attrs)
    except (RunError, UnitError) as exc:
        raise RunFileError(f"{path}: {exc}") from exc
    check_usable(run, str(path))
    return run


def read_run(path: str | os.PathLike) -> Run:
    """Read a measured-run file, netCDF or CSV (told apart by the netCDF/HDF5 signature).

    Returns a :class:`Run` in SI units, missing samples NaN.

    Raises:
        RunFileError: the file is unreadable, neither netCDF nor CSV, or breaks the
            measured-data spec (see :func:`read_netcdf` and :func:`fpvjax.io.read_csv`).
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise RunFileError(f"{path}: cannot open the file ({exc.strerror or exc}).") from exc
    if head.startswith(_SIGNATURES):
        return read_netcdf(path)
    if path.suffix.lower() in _NC_SUFFIXES:
        raise RunFileError(f"{path}: named as netCDF but has no netCDF/HDF5 signature; it is damaged or not netCDF.")
    return read_csv(path)


def write_run(run: Run, path: str | os.PathLike, *, units: Mapping[str, str] | None = None) -> None:
    """Write ``run`` atomically: CSV if ``path`` ends in ``.csv`` (one time axis only), else netCDF.

    ``units`` as in :func:`write_netcdf`.
    """
    if Path(path).suffix.lower() == ".csv":
        write_csv(run, path, units=units)
    else:
        write_netcdf(run, path, units=units)
