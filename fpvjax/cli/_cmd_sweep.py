"""``fpvjax sweep``: run a load case over a grid (or zipped lists) of parameter values in one batched call."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..model import DEFAULT_MOORING, MOORING_MODELS
from ._common import (CliError, add_solver_arguments, add_wave_loads_argument, array_from, emit, parse_params,
                      solver_settings, split_assignment, wave_load_elements_from)


def register(sub):
    p = sub.add_parser("sweep", help="sweep model parameters (vmap-batched) over a load case and summarise every run")
    p.add_argument("--case", required=True, help="load case: WR1-WR10, WIRR1-WIRR3, or one from --cases")
    p.add_argument("--cases", help="TOML file with extra [[case]] definitions")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--mooring", choices=MOORING_MODELS, default=DEFAULT_MOORING)
    p.add_argument("--param", action="append", default=[], metavar="NAME=START:STOP:COUNT",
                   help="swept parameter: COUNT values from START to STOP (SI, or with a unit on each: "
                        "0.05N/mm:0.2N/mm:4), or a list V1,V2,...; repeatable; case.seed sweeps irregular seeds")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="fixed parameter for every run (SI or with a unit); repeatable")
    p.add_argument("--zip", action="store_true", help="pair the i-th values of every --param (default: full grid)")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the case's)")
    p.add_argument("--chunk-size", type=int, help="runs per batched call (default: from --memory-budget)")
    p.add_argument("--memory-budget", type=float, metavar="BYTES", help="memory per device for one chunk (default 2 GiB)")
    p.add_argument("--rtol", type=float, default=1e-6, help="solver relative tolerance (default 1e-6)")
    p.add_argument("--atol", type=float, default=1e-9, help="solver absolute tolerance (default 1e-9)")
    add_solver_arguments(p)
    p.add_argument("--rope-lengths", action="store_true", help="add rope length channels (ropeN_length, m)")
    p.add_argument("--keep-series", action="store_true", help="store every run's time series in --out")
    p.add_argument("--out", help="write the sweep Dataset here (.nc)")
    p.add_argument("--plots", metavar="DIR", help="write PNGs of statistics against the swept values into DIR")
    p.add_argument("--steps", choices=("independent", "shared"), default="independent",
                   help="independent: every run keeps its own adaptive steps (results do not depend on the chunking); "
                        "shared: each chunk is solved as one ensemble with one step size meeting the tolerances for "
                        "every run (about twice the throughput on a CPU)")
    p.add_argument("--host-devices", type=int, metavar="N",
                   help="split the CPU into N JAX devices (e.g. 2 on a 2-core machine) and shard the runs over them")
    p.add_argument("--json", action="store_true")
    add_wave_loads_argument(p)
    p.set_defaults(func=run)


def use_host_devices(n) -> None:
    """Make the CPU N JAX devices (``--xla_force_host_platform_device_count``); only before JAX starts its backend."""
    if n is None:
        return
    if n < 1:
        raise CliError(f"--host-devices must be >= 1, got {n}.")
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():
        raise CliError("--host-devices: JAX has already started its CPU backend in this process. Suggested solution: "
                       "start a new process, or set XLA_FLAGS=--xla_force_host_platform_device_count=N before Python.")
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith("--xla_force_host_platform_device_count")]
    os.environ["XLA_FLAGS"] = " ".join(flags + [f"--xla_force_host_platform_device_count={int(n)}"])


def parse_values(text: str, unit: str, what: str) -> list[float]:
    """``START:STOP:COUNT`` (each bound with an optional unit) or ``V1,V2,...`` -> SI values."""
    from ..model import UnitError, parse_quantity

    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise CliError(f"{what}: write START:STOP:COUNT (e.g. 0.05N/mm:0.2N/mm:4) or V1,V2,...; got {text!r}.")
            start, stop = (parse_quantity(x, unit, what) for x in parts[:2])
            try:
                count = int(parts[2])
            except ValueError:
                raise CliError(f"{what}: COUNT must be a whole number >= 1, got {parts[2]!r}.") from None
            if count < 1:
                raise CliError(f"{what}: COUNT must be >= 1, got {count}.")
            if count == 1 and start != stop:
                raise CliError(f"{what}: COUNT = 1 needs START = STOP (one value), got {text!r}.")
            values = np.linspace(start, stop, count).tolist()
        else:
            values = [parse_quantity(x, unit, what) for x in text.split(",") if x.strip()]
    except UnitError as err:
        raise CliError(str(err)) from None
    if not values:
        raise CliError(f"{what}: no values in {text!r}.")
    if not all(math.isfinite(v) for v in values):
        raise CliError(f"{what}: values must be finite, got {text!r}.")
    return values


def _check_out(out):
    if out is None:
        return None
    path = Path(out)
    if path.suffix.lower() != ".nc":
        raise CliError(f"--out {out!r}: the sweep is written as netCDF; use a file name ending in .nc.")
    if path.is_dir():
        raise CliError(f"--out {out!r} is a folder; give a file name ending in .nc.")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise CliError(f"--out {out!r}: the folder {str(parent)!r} does not exist.")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"--out {out!r}: the folder {str(parent)!r} is not writable.")
    return path


def _write_atomic(ds, path: Path):
    """Write to a temporary file beside ``path`` and move it in place: no partial file on failure."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent if str(path.parent) else ".")
    os.close(fd)
    try:
        ds.to_netcdf(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def run(args):
    from ..cases import load_case
    from ..model import model_parameters
    from ..sim import case_model
    from ..sweep import CASE_FIELDS, dataset_runs, sweep

    use_host_devices(args.host_devices)
    out = _check_out(args.out)
    if args.plots and Path(args.plots).exists() and not Path(args.plots).is_dir():
        raise CliError(f"--plots {args.plots!r} is a file; give a folder.")
    if not args.param:
        raise CliError("give at least one --param NAME=START:STOP:COUNT (`fpvjax params` lists the names).")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError(f"--duration must be > 0 seconds, got {args.duration}.")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise CliError(f"--chunk-size must be >= 1, got {args.chunk_size}.")
    if not (args.rtol > 0 and args.atol > 0):
        raise CliError(f"--rtol and --atol must be > 0, got {args.rtol} and {args.atol}.")
    if args.memory_budget is not None and not args.memory_budget > 0:
        raise CliError(f"--memory-budget must be > 0 bytes, got {args.memory_budget}.")
    array = array_from(args.array)
    case = load_case(args.case, args.cases)
    model, db = case_model(array, case, mooring=args.mooring)
    model = model.with_forces(*wave_load_elements_from(args, array))
    fixed = parse_params(model, args.set, "--set")
    table = model_parameters(model)
    values = {}
    for text in args.param:
        name, spec = split_assignment(text, "--param")
        if name in values:
            raise CliError(f"--param {name} is given twice.")
        if name in CASE_FIELDS:
            unit = CASE_FIELDS[name]
        elif name in table:
            unit = table[name].unit
        else:
            close = [n for n in table if n.split(".")[0] == name.split(".")[0]][:6]
            raise CliError(f"--param: unknown parameter {name!r}. Suggested solution: run `fpvjax params` for the list"
                           + (f"; similar names: {', '.join(close)}" if close else "")
                           + f"; case fields: {', '.join(CASE_FIELDS)}.")
        values[name] = parse_values(spec, unit, f"--param {name}")
    settings = solver_settings(args, args.mooring, rtol=args.rtol, atol=args.atol)
    ds = sweep(model, values, mode="zip" if args.zip else "grid", case=case, duration=args.duration, db=db, array=array,
               params={**case.parameters(), **fixed}, chunk_size=args.chunk_size, memory_budget_bytes=args.memory_budget,
               keep_series=args.keep_series, progress=not args.json, settings=settings, rope_lengths=args.rope_lengths,
               steps=args.steps)
    result = dataset_runs(ds)
    result.update(case=case.name, kind=case.kind, duration_s=ds.attrs["duration_s"],
                  steady_window_s=ds.attrs["steady_window_s"], fixed_parameters={**case.parameters(), **fixed},
                  chunk_size=ds.attrs["chunk_size"], wall_s_including_compile=ds.attrs["wall_s"],
                  steps=args.steps, devices=json.loads(ds.attrs["devices"]), wave_loads=args.wave_loads)
    if out is not None:
        _write_atomic(ds, out)
        result["out"] = str(out)
    if args.plots:
        from ..sweep import plot_sweep

        result["plots"] = [str(p) for p in plot_sweep(ds, args.plots)]
    lines = [f"{case.name}: {len(result['runs'])} runs of {ds.attrs['duration_s']:.4g} s in {ds.attrs['wall_s']:.1f} s "
             f"(chunks of {ds.attrs['chunk_size']}); swept {', '.join(values)}"]
    for r in result["runs"]:
        label = " ".join(f"{n}={r[n]:.4g}" for n in values)
        events = {k: v["events"] for k, v in r["snatch"].items() if v["events"]}
        tmax = max(((k, c["max"]) for k, c in r["channels"].items() if k.endswith("_tension")), key=lambda kv: kv[1])
        lines.append(f"  {label}: largest tension {tmax[0]} {tmax[1]:.4g} N; snatch events {events or 'none'}")
    emit(result, args.json, "\n".join(lines))
