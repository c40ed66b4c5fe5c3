r"""Parameter sweeps: one batched, chunked, sharded call over a grid or list of leaf values.

:func:`sweep` runs the model of a load case (or a given model) for every member of
the sweep (:mod:`._plan`), in chunks of members that are ``vmap``-ed and sharded
over the devices (:mod:`._forward`), and reports every member's statistics exactly
as ``fpvjax simulate`` does (:mod:`._results`).  Irregular-sea Monte Carlo: sweep
``case.seed``; each member's load is built on the host and the loads are stacked into
a batched pytree that the vmap runs over.

Chunk size: given (``chunk_size``), or the largest multiple of the device count whose
estimated memory per device fits ``memory_budget_bytes`` (default
:data:`DEFAULT_MEMORY_BUDGET`); after compiling, the executable's measured memory
(``memory_analysis``) is checked against the budget and the chunk is shrunk and
recompiled if the estimate was low.  The measured figure is in ``ds.attrs``.

Executors: ``"local"`` (this process, every local device) or ``"dask"`` (chunks as
tasks on a Dask distributed cluster, :mod:`._dask`).
"""

from __future__ import annotations

import math
import sys
import time

import jax
import numpy as np

from .._text import plain_text
from ..cases import LoadCase, load_case
from ..model import DEFAULT_MOORING
from ._execute import SweepJob, finish_chunk, launch_chunk, prepare
from ._forward import ForwardConfig, make_mesh, member_bytes_estimate, padded
from ._plan import make_plan
from ._results import build_dataset

#: Memory per device a chunk may use when neither ``chunk_size`` nor ``memory_budget_bytes`` is given [bytes].
DEFAULT_MEMORY_BUDGET = 2 * 1024**3
EXECUTORS = ("local", "dask")
STEP_MODES = ("independent", "shared")
MOTION_RATE, TENSION_RATE = 120.0, 50.0


def _model_and_case(target, case, array, db, params, mooring):
    from ..model import Model, set_parameters
    from ..sim import case_model

    if isinstance(target, (str, LoadCase)):
        if case is not None:
            raise ValueError("give the load case once: sweep('WR10', ...) or sweep(model, ..., case='WR10').")
        case = load_case(target)
        model, db = case_model(array, case, params=params, db=db, mooring=mooring)
        return model, case, db
    if not isinstance(target, Model):
        raise TypeError(f"sweep needs a load case (name or LoadCase) or an assembled Model, got {type(target).__name__}.")
    case = load_case(case) if case is not None else None
    model = set_parameters(target, params) if params else target
    if case is not None and case.is_wave and db is None:
        from ..array import default_array
        from ..hydro import load_database

        db = load_database(array or default_array())
    return model, case, db


def bind_case_field(model, plan, case, db, array, duration: float):
    """``model`` with the case's incident field bound into its nonlinear wave-load elements (one wave for every
    member; :func:`fpvjax.model.bind_wave_field`); unchanged for the linear model and in calm water."""
    from ..array import default_array
    from ..model._nonlinear_loads import bind_wave_field, unbound_wave_elements

    unbound = unbound_wave_elements(model)
    if not unbound or case is None or not case.is_wave:
        return model
    if plan is not None and plan.case_names:
        raise ValueError(f"the nonlinear wave loads {unbound} read one incident field, and this sweep varies the wave "
                         f"({', '.join(plan.case_names)}). Suggested solution: run one sweep per wave, or sweep the wave "
                         "with the linear wave loads.")
    array = array or default_array()
    if len(array.floats) != model.n_bodies:
        raise ValueError(f"the model has {model.n_bodies} floats and the array {len(array.floats)}: the nonlinear wave "
                         "loads' incident field is built on the array's floats. Suggested solution: pass array= of the "
                         "model's array.")
    return bind_wave_field(model, case.wave(), db, array, duration + 1.0)


def _loads(plan, case, db, duration):
    """(loads, load_index): one load for all members, or the distinct loads stacked with each member's index."""
    from ..waves import wave_load

    if case is None or not case.is_wave:
        return None, None
    if not plan.case_names:
        return wave_load(case.wave(), db, duration=duration), None
    keys = [tuple(plan.member_values(i)[n] for n in plan.case_names) for i in range(plan.n_members)]
    distinct = list(dict.fromkeys(keys))
    built = [wave_load(plan.member_case(case, keys.index(k)).wave(), db, duration=duration) for k in distinct]
    shapes = {tuple(x.shape for x in jax.tree_util.tree_leaves(b)) for b in built}
    if len(shapes) > 1:  # irregular seas of different Tp pick different load steps: use the finest for all
        dt = min(float(b.dt) for b in built)
        built = [wave_load(plan.member_case(case, keys.index(k)).wave(), db, duration=duration, dt=dt) for k in distinct]
    stacked = jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *built)
    return stacked, np.array([distinct.index(k) for k in keys])


def _check_members(model, plan):
    """Refuse members whose mass matrix is not positive definite (before any compilation)."""
    from ..model import set_parameters
    from ..sim._simulate import check_model

    if not any("mass" in n for n in plan.model_names):
        check_model(model)
        return
    table = plan.model_table()
    for i in range(plan.n_members):
        try:
            check_model(set_parameters(model, dict(zip(plan.model_names, table[i]))))
        except ValueError as err:
            raise ValueError(f"sweep member {i} ({plan.member_values(i)}): {err}") from None


def _chunk_plan(job, n_devices, chunk_size, memory_budget_bytes, one_load):
    if chunk_size is not None:
        if not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
            raise ValueError(f"chunk_size must be a whole number >= 1, got {plain_text(chunk_size)}.")
        return min(int(chunk_size), padded(job.n_members, n_devices)), None
    budget = DEFAULT_MEMORY_BUDGET if memory_budget_bytes is None else memory_budget_bytes
    if not (isinstance(budget, (int, float, np.integer, np.floating)) and budget > 0):
        raise ValueError(f"memory_budget_bytes must be a positive number of bytes, got {plain_text(memory_budget_bytes)}.")
    per_member = member_bytes_estimate(job.model, one_load, job.t_motion, job.t_tension, job.config)
    fits = int(budget // per_member) * n_devices
    if fits < n_devices:
        raise ValueError(f"one member needs about {per_member / 1e6:.3g} MB, more than memory_budget_bytes = "
                         f"{budget / 1e6:.3g} MB. Suggested solution: raise the budget or shorten the duration.")
    return min(fits - fits % n_devices, padded(job.n_members, n_devices)), float(budget)


def sweep(model_or_case, values: dict, *, mode: str = "grid", case=None, duration: float | None = None,
          chunk_size: int | None = None, memory_budget_bytes: float | None = None, keep_series: bool = False,
          devices=None, progress: bool = True, executor: str = "local", client=None, settings=None,
          max_steps: int | None = None, params: dict | None = None, array=None, db=None, mooring: str = DEFAULT_MOORING,
          rope_lengths: bool = False, q0=None, v0=None, steps: str = "independent"):
    """Run a model over a grid (or zipped lists) of leaf values and return every member's statistics.

    Args:
        model_or_case: a load case (``"WR10"`` or a :class:`~fpvjax.cases.LoadCase`: its model
            on ``array`` with its reference damping) or an assembled model (then ``case=``).
        values: {name: values}: leaves as ``fpvjax params`` names them, SI values; also
            ``case.seed`` (irregular-sea Monte Carlo), ``case.wave_height`` [m], ``case.wave_period`` [s].
        mode: ``"grid"`` (every combination) or ``"zip"`` (i-th values together).
        case: the load case when ``model_or_case`` is a model (None: calm water; pass q0/v0).
        duration: simulated time [s] (default the case's).
        chunk_size: members per batched call (rounded up to a multiple of the device count).
        memory_budget_bytes: memory per device a chunk may use [bytes] (when chunk_size is None).
        keep_series: also store every channel's time series.
        devices: JAX devices to shard the batch over (default all); local executor only.
        progress: tqdm bar over chunks on stderr.
        executor: ``"local"`` or ``"dask"`` (with ``client``, a ``distributed.Client``).
        settings, max_steps: solver settings (:class:`fpvjax.sim.SolverSettings`) and step limit.
        params: fixed leaf values [SI] applied before the sweep; array, db, mooring: as :func:`fpvjax.sim.case_model`.
        rope_lengths: add ``<rope>_length`` channels [m] (rope length from the float motions).
        q0, v0: (nbody, 6) initial offsets from the static position / velocities for every member.
        steps: ``"independent"`` (each member keeps its own adaptive steps in a vmapped solve: a member's
            result does not depend on the chunk it is in) or ``"shared"`` (a chunk is solved as one
            ensemble with one step size that meets the tolerances for every member; about twice the
            throughput on a CPU; members agree with their own solves to the solver tolerance).
    Returns:
        ``xarray.Dataset``: dims = the swept names (grid; coordinates their values) or ``run``
        (zip; the names as coordinates along it); ``statistics`` (..., channel, statistic)
        with statistic in max, min, mean, std, rms, mean_peak, significant (+ amplitude,
        phase_deg for a regular wave); ``snatch_events``, ``snatch_max_peak`` [N],
        ``snatch_max_rise`` [N/s] (..., element); with ``keep_series`` ``motion_series``
        (..., motion_channel, t_motion) and ``tension_series`` (..., tension_channel, t_tension).
        ``attrs``: case, duration, steady window, chunk size, measured memory, wall time.
        :func:`fpvjax.sweep.dataset_runs` gives the ``fpvjax sweep --json`` form.
    Raises:
        ValueError: bad names, values, options; SimulationError: a member failed (with advice).
    """
    from ..model import model_parameters

    _check_options(executor, steps, devices)
    model, case, db = _model_and_case(model_or_case, case, array, db, params, mooring)
    plan = make_plan(values, mode=mode, parameters=model_parameters(model), case=case)
    duration = _sweep_duration(duration, case, plan)
    _check_members(model, plan)
    model = bind_case_field(model, plan, case, db, array, duration)
    job, one_load = _make_job(model, plan, case, db, duration, settings=settings, max_steps=max_steps,
                              rope_lengths=rope_lengths, steps=steps, q0=q0, v0=v0, keep_series=keep_series)
    t_start = time.perf_counter()
    results, chunk, budget, measured, device_names = _execute(job, one_load, executor=executor, devices=devices,
                                                              client=client, chunk_size=chunk_size,
                                                              memory_budget_bytes=memory_budget_bytes, progress=progress)
    wall = time.perf_counter() - t_start
    summaries = [s for r in results for s in r.summaries]
    series = [s for r in results for s in r.series] if keep_series else None
    fixed = {**(case.parameters() if (case is not None and isinstance(model_or_case, (str, LoadCase))) else {}),
             **{k: float(v) for k, v in (params or {}).items()}}
    attrs = _sweep_attrs(job, case, results, one_load, chunk=chunk, budget=budget, measured=measured, wall=wall,
                         executor=executor, device_names=device_names, steps=steps, fixed=fixed)
    return build_dataset(plan, summaries, series=series, t_motion=job.t_motion, t_tension=job.t_tension, attrs=attrs)


def _check_options(executor: str, steps: str, devices) -> None:
    """Stage 1: refuse unknown executors and step modes before any model is built."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}.")
    if steps not in STEP_MODES:
        raise ValueError(f"steps must be one of {STEP_MODES}, got {steps!r}. Suggested solution: 'shared' for "
                         "throughput, 'independent' for results that do not depend on the chunking.")
    if executor == "dask" and devices is not None:
        raise ValueError("devices= applies to executor='local'; Dask workers use their own devices.")


def _sweep_duration(duration, case, plan) -> float:
    """Stage 2: the simulated time [s] (default the case's), at least one wave period of every member."""
    if duration is None:
        if case is None:
            raise ValueError("a sweep without a load case needs duration= [s].")
        duration = case.duration
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}.")
    if case is not None and case.kind == "regular":
        periods = [plan.member_case(case, i).wave_period for i in range(plan.n_members)]
        if duration < max(periods):
            raise ValueError(f"duration {duration} s is shorter than the wave period {max(periods)} s: the statistics "
                             "need at least one wave period. Suggested solution: simulate at least one wave period "
                             "(the case's default is 30).")
    return duration


def _make_job(model, plan, case, db, duration: float, *, settings, max_steps, rope_lengths, steps, q0, v0,
              keep_series) -> tuple[SweepJob, object]:
    """Stage 3: the members' job (model, loads, parameter table, output clocks, solver) and one member's load."""
    from ..sim import SolverSettings, default_max_steps

    settings = settings or SolverSettings()
    t_motion = np.arange(0.0, duration + 1e-12, 1.0 / MOTION_RATE)
    t_tension = np.arange(0.0, duration + 1e-12, 1.0 / TENSION_RATE)
    loads, load_index = _loads(plan, case, db, duration)
    config = ForwardConfig(names=plan.model_names, duration=duration, settings=settings,
                           max_steps=int(max_steps or settings.max_steps or default_max_steps(duration, settings)),
                           load_batched=load_index is not None, rope_lengths=bool(rope_lengths),
                           shared_steps=steps == "shared")
    cases = tuple(plan.member_case(case, i) for i in range(plan.n_members))
    job = SweepJob(model=model, loads=loads, load_index=load_index, table=plan.model_table(), t_motion=t_motion,
                   t_tension=t_tension, q0=None if q0 is None else np.asarray(q0, float),
                   v0=None if v0 is None else np.asarray(v0, float), config=config, cases=cases,
                   body_names=tuple(model.body_names), keep_series=bool(keep_series))
    one_load = loads if load_index is None else jax.tree_util.tree_map(lambda x: x[0], loads)
    return job, one_load


def _execute(job, one_load, *, executor, devices, client, chunk_size, memory_budget_bytes, progress):
    """Stage 4: run every chunk, locally (sharded over ``devices``) or on Dask:
    (chunk results, chunk size, memory budget, measured chunk memory, device names)."""
    if executor != "local":
        from ._dask import run_on_dask

        chunk, budget = _chunk_plan(job, 1, chunk_size, memory_budget_bytes, one_load)
        results, device_names = run_on_dask(job, chunk, client, progress)
        return results, chunk, budget, None, device_names
    mesh = make_mesh(devices)
    n_dev = mesh.size
    chunk, budget = _chunk_plan(job, n_dev, chunk_size, memory_budget_bytes, one_load)
    measured = None
    for _ in range(6):  # shrink until the compiled chunk fits the budget
        _, _, _, measured = prepare(job, 0, chunk, mesh)
        if budget is None or measured is None or measured <= budget or chunk <= n_dev:
            break
        chunk = max(n_dev, int(chunk * budget / measured) // n_dev * n_dev)
    if budget is not None and measured is not None and measured > budget:
        raise ValueError(f"even a chunk of {chunk} member(s) needs {measured / 1e6:.3g} MB per device, over "
                         f"memory_budget_bytes = {budget / 1e6:.3g} MB. Suggested solution: raise the budget.")
    results = _run_local(job, chunk, devices, progress)
    return results, chunk, budget, measured, [str(d) for d in mesh.devices.ravel()]


def _sweep_attrs(job, case, results, one_load, *, chunk, budget, measured, wall, executor, device_names, steps,
                 fixed) -> dict:
    """Stage 5: the dataset's attributes: case, clocks, chunking, memory, wall time, solver, fixed parameters."""
    model, config, settings = job.model, job.config, job.config.settings
    duration = config.duration
    peaks = [r.peak_bytes for r in results if r.peak_bytes is not None]
    device_peaks = [r.device_peak_bytes for r in results if r.device_peak_bytes is not None]
    return {
        "case": case.name if case is not None else "none",
        "kind": case.kind if case is not None else "calm",
        "duration_s": duration,
        "steady_window_s": list(case.steady_window(float(job.t_motion[-1]))) if case is not None else [0.0, duration],
        "chunk_size": int(chunk),
        "n_chunks": len(results),
        "executor": executor,
        "devices": device_names,
        "memory_budget_bytes": budget,
        "chunk_peak_bytes": int(max(peaks)) if peaks else measured,
        "device_peak_bytes": int(max(device_peaks)) if device_peaks else None,
        "member_bytes_estimate": int(member_bytes_estimate(model, one_load, job.t_motion, job.t_tension, config)),
        "wall_s": wall,
        "rope_kinds": {n: k for e in model.forces if hasattr(e, "rope_kind") for n, k in zip(e.rope_names, e.rope_kind)},
        "solver": {"solver": settings.solver_name, "rtol": settings.rtol, "atol": settings.atol, "max_steps": config.max_steps,
                   "steps": steps},
        "fixed_parameters": fixed,
    }


def _run_local(job, chunk, devices, progress):
    from tqdm import tqdm  # the text bar on stderr (tqdm.auto warns in a notebook without ipywidgets, even disabled)

    # The next chunk is launched before the current one is summarised: JAX dispatches asynchronously, so
    # the host statistics (about 35 ms per member) overlap the devices' work on the next chunk.
    starts = list(range(0, job.n_members, chunk))
    out = []
    with tqdm(total=len(starts), desc="sweep", unit="chunk", file=sys.stderr, disable=not progress) as bar:
        pending = launch_chunk(job, starts[0], chunk, devices)
        for s in starts[1:] + [None]:
            following = launch_chunk(job, s, chunk, devices) if s is not None else None
            out.append(finish_chunk(job, pending))
            bar.update(1)
            pending = following
    return out
