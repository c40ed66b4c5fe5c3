"""One chunk of a sweep, from member values to member summaries: the unit of work of every executor.

The same :func:`execute_chunk` runs in the calling process (``executor="local"``)
and on Dask workers (``executor="dask"``), on chunks of the same size padded the same
way, so both compile the same program and return the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax
import numpy as np

from ..sim import check_result
from ._forward import ForwardConfig, compile_chunk, make_mesh, padded, place, place_statics
from ._results import member_summary


@dataclass(frozen=True)
class SweepJob:
    """Everything a chunk needs (host data; picklable for a cluster).

    Attributes:
        model: the base model (array leaves as NumPy arrays once :meth:`portable`).
        loads: the load (one for all), a stacked batch of distinct loads, or None (calm water).
        load_index: (n_members,) which of the stacked loads each member uses (None: one load for all).
        table: (n_members, n_model_names) values of the swept model leaves [SI].
        t_motion, t_tension: output times [s]; q0, v0: initial offsets / velocities (or None).
        config: the static description of a member's run.
        cases: the load case of every member (None for a model without a case).
        body_names: float names; keep_series: also return the channels themselves.
    """

    model: object
    loads: object
    load_index: np.ndarray | None
    table: np.ndarray
    t_motion: np.ndarray
    t_tension: np.ndarray
    q0: np.ndarray | None
    v0: np.ndarray | None
    config: ForwardConfig
    cases: tuple
    body_names: tuple
    keep_series: bool

    @property
    def n_members(self) -> int:
        return int(self.table.shape[0])

    def portable(self) -> "SweepJob":
        """The job with every array leaf as NumPy (pickles without JAX state; float64 kept)."""
        to_np = lambda tree: jax.tree_util.tree_map(lambda x: np.asarray(x) if eqx.is_array(x) else x, tree)  # noqa: E731
        return SweepJob(**{**self.__dict__, "model": to_np(self.model), "loads": to_np(self.loads)})


@dataclass(frozen=True)
class ChunkResult:
    """Summaries (and optionally channels) of the members ``start .. start + len(summaries) - 1``."""

    start: int
    summaries: list
    series: list | None
    peak_bytes: int | None
    device_peak_bytes: int | None = None


def chunk_inputs(job: SweepJob, start: int, chunk_size: int, n_devices: int):
    """Values and loads of members ``start .. start + chunk_size - 1``, padded (by repeating the last
    member) to ``chunk_size`` rounded up to a multiple of ``n_devices``; and the number of real members."""
    stop = min(start + chunk_size, job.n_members)
    size = padded(chunk_size, n_devices)
    idx = np.arange(start, stop)
    idx = np.concatenate([idx, np.full(size - idx.size, stop - 1)])
    values = job.table[idx]
    loads = job.loads
    if job.load_index is not None:
        pick = job.load_index[idx]
        loads = jax.tree_util.tree_map(lambda x: np.asarray(x)[pick], job.loads)
    return loads, values, stop - start


def prepare(job: SweepJob, start: int, chunk_size: int, mesh):
    """(compiled chunk function, its arguments, real members, measured bytes per device)."""
    loads, values, real = chunk_inputs(job, start, chunk_size, mesh.size)
    loads, values = place(mesh, loads, values, job.config)
    statics = place_statics(mesh, job.model, values, job.config)
    args = (job.model, loads, values, np.asarray(job.t_motion), np.asarray(job.t_tension), job.q0, job.v0,
            job.config, mesh, statics)
    fn, used = compile_chunk(*args)
    return fn, args, real, used


def launch_chunk(job: SweepJob, start: int, chunk_size: int, devices=None):
    """Start one chunk on ``devices`` (default every local device); JAX dispatch is asynchronous, so this
    returns while the devices compute.  Pass the result to :func:`finish_chunk`."""
    mesh = make_mesh(devices)
    fn, args, real, used = prepare(job, start, chunk_size, mesh)
    return start, real, used, mesh, fn(*args)


def finish_chunk(job: SweepJob, launched) -> ChunkResult:
    """Wait for a launched chunk and summarise its members on the host.

    Raises:
        SimulationError: a member's solve failed or became non-finite (index in the whole sweep).
    """
    start, real, used, mesh, (out, result) = launched
    out = {k: np.asarray(v)[:real] for k, v in out.items()}
    codes = np.asarray(result._value if hasattr(result, "_value") else result)[:real]
    try:
        check_result(codes, job.config.settings, job.config.max_steps, values=out)
    except Exception as err:
        shared = (" These members share one step size (steps='shared'), so one failing member fails them all. "
                  "Suggested solution: rerun with steps='independent' to find the member.") if job.config.shared_steps else ""
        raise type(err)(f"sweep members {start}-{start + real - 1}: {err}{shared}") from None
    summaries, series = [], [] if job.keep_series else None
    for i in range(real):
        member = {k: v[i] for k, v in out.items()}
        summaries.append(member_summary(member, job.t_motion, job.t_tension, job.cases[start + i], job.body_names))
        if series is not None:
            series.append(member)
    stats = mesh.devices.flat[0].memory_stats() or {}
    return ChunkResult(start=start, summaries=summaries, series=series, peak_bytes=used,
                       device_peak_bytes=stats.get("peak_bytes_in_use"))


def execute_chunk(job: SweepJob, start: int, chunk_size: int, devices=None) -> ChunkResult:
    """Run one chunk and summarise it (:func:`launch_chunk` then :func:`finish_chunk`)."""
    return finish_chunk(job, launch_chunk(job, start, chunk_size, devices))
