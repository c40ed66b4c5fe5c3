"""Sweep chunks as tasks on a Dask distributed cluster.

Why Dask (and not Ray): the work is a few dozen to a few thousand independent,
coarse tasks (one chunk = seconds to minutes of JAX), exactly what
``distributed.Client.submit`` / ``as_completed`` schedule; Dask installs from PyPI
as pure Python (no separate object store, raylet or dashboard services to start),
runs the same code on a laptop ``LocalCluster(processes=True)``, on an HPC queue
(dask-jobqueue) or on Kubernetes, and speaks NumPy and xarray natively.  Ray's
strengths (actors, a shared object store for large tensors, GPU scheduling) are not
needed: a chunk's input is one model and a table of values, its output a list of
small summaries.

Each worker process runs :func:`fpvjax.sweep._execute.execute_chunk` on its own
devices, compiling the chunk program once (JAX's cache keeps it for later chunks of
the same shape).  The job is shipped once per worker (``Client.scatter(...,
broadcast=True)``) with its array leaves as NumPy, so unpickling needs no JAX state
and float64 is kept (importing fpvjax on the worker turns on x64 before any array
is made).
"""

from __future__ import annotations

import sys


def _task(job, start: int, chunk_size: int):
    import distributed
    import jax

    from ._execute import execute_chunk

    result = execute_chunk(job, start, chunk_size)
    return result, [f"{distributed.get_worker().address} {d}" for d in jax.devices()]


def run_on_dask(job, chunk_size: int, client, progress: bool):
    """Run every chunk of ``job`` on the cluster of ``client``; (chunk results in order, device names)."""
    try:
        import distributed
    except ImportError:
        raise ValueError("executor='dask' needs Dask distributed. Suggested solution: pip install 'fpvjax[cluster]'.") from None
    if client is None:
        try:
            client = distributed.get_client()
        except ValueError:
            raise ValueError("executor='dask' needs a cluster. Suggested solution: pass client=distributed.Client(...) "
                             "(e.g. Client(LocalCluster(n_workers=2, processes=True))).") from None
    from tqdm.auto import tqdm

    shipped = client.scatter(job.portable(), broadcast=True)
    starts = list(range(0, job.n_members, chunk_size))
    futures = [client.submit(_task, shipped, s, chunk_size, pure=False) for s in starts]
    results, devices = {}, set()
    with tqdm(total=len(futures), desc="sweep (dask)", unit="chunk", file=sys.stderr, disable=not progress) as bar:
        for future in distributed.as_completed(futures):
            result, names = future.result()
            results[result.start] = result
            devices.update(names)
            bar.update(1)
    return [results[s] for s in starts], sorted(devices)
