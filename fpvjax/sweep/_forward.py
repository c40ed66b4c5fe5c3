r"""The batched forward map of a sweep, sharded over the devices of a mesh.

One member is :func:`fpvjax.sim.channels` of the model with the swept leaves set
(:func:`fpvjax.model.set_parameters`, inside JAX, so the same function is
differentiable).  A chunk is ``jax.vmap`` over members.  On one device that is the
whole program.  Over several devices (a one-axis :class:`jax.sharding.Mesh`, axis
``"batch"``; values and batched loads placed with ``NamedSharding(mesh, P("batch"))``,
the model replicated) it runs in two parts: the members' static equilibria (an
optimistix Newton solve with lineax linear solves, which do not trace under
``shard_map``) are solved on the first device (:func:`place_statics`) and split over the
mesh, then the time integration runs under ``jax.shard_map``: one batched solver loop
per device over that device's members, each stopping on its own, with no collective in
the program.  (An SPMD-partitioned loop tests its stopping rule across devices at every
iteration, a collective per step; on CPU host devices that deadlocked, all threads in
futex waits, at 32 members per device.)

Memory of a chunk (per device): the executable's own accounting after compilation
(``Compiled.memory_analysis()``: arguments + outputs + temporaries, the loop carry
and the save buffers included) is the measured figure; before compiling, the chunk
size is chosen from a per-member estimate: the output channels, the solver's saved
states (diffrax saves the whole state at every output time, channels are computed
from those afterwards), twice the output channels (computed, then copied out of the
loop), ``STATE_COPIES`` working copies of the state (Tsit5's seven stages, y0, y1,
the error estimate, controller and save carries, the static Newton solve), and the
member's own load when loads are batched.  The estimate counts every one of these
buffers as live at once, so it bounds the compiled chunk's peak from above and the
first compiled chunk normally fits (``tests/test_sweep.py::test_memory_budget_is_respected``).

Why the compiled figure is the measurement: on the CPU, XLA's buffers are invisible
to ``tracemalloc`` (they come from XLA's C++ allocator) and ``ru_maxrss`` is a
process-wide high-water mark dominated by compilation, so neither isolates a chunk;
the buffer assignment of the executable is the exact peak the chunk holds on the
device.  Where the device reports it (GPUs: ``memory_stats()["peak_bytes_in_use"]``)
the sweep records that too.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from ..array import DOF_NAMES
from ..model import set_parameters
from ..sim import SolverSettings, channels, ensemble_channels
from ..sim._statics import static_solve, static_state

#: Working copies of the solver state per member in the memory estimate (see the module docstring).
STATE_COPIES = 128
BATCH_AXIS = "batch"


@dataclass(frozen=True)
class ForwardConfig:
    """Static description of one member's run (hashable: it keys the compilation cache).

    Attributes:
        names: model leaves set from the member's values, in column order.
        duration: simulated time [s].
        settings: solver settings; max_steps: step limit.
        load_batched: each member has its own load (swept case fields).
        rope_lengths: also return ``<rope>_length`` [m] at the motion times.
        from_rest: start from the static equilibrium solved inside.
        shared_steps: solve a chunk's members as one ensemble with one shared step size
            (:func:`fpvjax.sim.ensemble_channels`: every member meets the tolerances; faster on a CPU,
            where the per-member step bookkeeping of a vmapped solver loop costs more than the members'
            equations) instead of a vmapped solve in which each member keeps its own steps (the
            default: a member's result does not depend on the chunk it is in).
    """

    names: tuple
    duration: float
    settings: SolverSettings
    max_steps: int
    load_batched: bool
    rope_lengths: bool = False
    from_rest: bool = True
    shared_steps: bool = False


def _ropes(model):
    return next((e for e in model.forces if hasattr(e, "rope_names") and hasattr(e, "_geometry")), None)


def _member_model(model, values, config: ForwardConfig):
    return set_parameters(model, {n: values[j] for j, n in enumerate(config.names)}) if config.names else model


def member_static(model, values, config: ForwardConfig):
    """The static state ``(q, element states)`` one member starts from (None when it does not start at rest)."""
    m = _member_model(model, values, config)
    if not (config.from_rest and m.forces):
        return None
    q, elements, _ = static_state(m)
    return q, elements


def member_channels(model, load, values, t_motion, t_tension, q0, v0, config: ForwardConfig, static=None):
    """Channels of one member (dict name -> (nt,)) and its diffrax result code.

    Adds ``wave_elevation`` at the motion times (as :func:`fpvjax.sim.simulate` does) and,
    with ``config.rope_lengths``, the length of every rope from the float motions.  ``static``:
    the member's precomputed :func:`member_static` (else solved here).
    """
    m = _member_model(model, values, config)
    out, result = channels(m, load, t_motion, t_tension, duration=config.duration, settings=config.settings,
                           max_steps=config.max_steps, q0=q0, v0=v0, from_rest=config.from_rest, static=static)
    return _with_extras(m, load, t_motion, out, config, static), result


def _with_extras(m, load, t_motion, out, config: ForwardConfig, static):
    """A member's channels plus ``wave_elevation`` and (``config.rope_lengths``) ``<rope>_length``."""
    out = dict(out)
    if load is not None:
        out["wave_elevation"] = jax.vmap(load.elevation)(t_motion)
    ropes = _ropes(m) if config.rope_lengths else None
    if ropes is not None:
        nb = m.n_bodies
        if not (config.from_rest and m.forces):
            q_static = jnp.zeros((nb, 6))
        else:
            q_static = static[0] if static is not None else static_solve(m)[0]
        rel = jnp.stack([jnp.stack([out[f"body{i + 1}_{d}"] for d in DOF_NAMES], axis=-1) for i in range(nb)], axis=1)
        q = rel + q_static[None]
        lengths = jax.vmap(lambda qi: ropes._geometry(qi, jnp.zeros_like(qi), m)[0])(q)
        for k, name in enumerate(ropes.rope_names):
            out[f"{name}_length"] = lengths[:, k]
    return out


def ensemble_members(model, loads, values, t_motion, t_tension, q0, v0, config: ForwardConfig, statics=None):
    """Channels of a chunk's members solved as one ensemble with a shared step (``config.shared_steps``):
    (dict name -> (n, nt), result codes (n,)), as the vmap of :func:`member_channels` returns them."""
    member = functools.partial(_member_model, config=config)
    if statics is None and config.from_rest and model.forces:
        statics = jax.vmap(lambda v: member_static(model, v, config))(values)
    out, codes = ensemble_channels(model, member, values, loads, t_motion, t_tension, duration=config.duration,
                                   settings=config.settings, max_steps=config.max_steps, q0=q0, v0=v0,
                                   from_rest=config.from_rest, statics=statics, load_batched=config.load_batched)
    extras = lambda v, ld, o, st: _with_extras(member(model, v), ld, t_motion, o, config, st)  # noqa: E731
    out = jax.vmap(extras, in_axes=(0, 0 if config.load_batched else None, 0, None if statics is None else 0))(
        values, loads, out, statics)
    return out, codes


@eqx.filter_jit
def chunk_statics(model, values, config: ForwardConfig):
    """Static states of a chunk's members (vmap of :func:`member_static`)."""
    return jax.vmap(lambda v: member_static(model, v, config))(values)


def place_statics(mesh: Mesh, model, values, config: ForwardConfig):
    """The chunk's static states for a multi-device mesh: solved on the mesh's first device alone, then
    split over the mesh on the batch axis (None for one device, or members that do not start at rest)."""
    if mesh.size == 1 or not (config.from_rest and model.forces):
        return None
    first = mesh.devices.flat[0]
    statics = chunk_statics(model, jax.device_put(np.asarray(values), first), config)
    return jax.device_put(statics, NamedSharding(mesh, P(BATCH_AXIS)))


@eqx.filter_jit
def run_chunk(model, loads, values, t_motion, t_tension, q0, v0, config: ForwardConfig, mesh: Mesh, statics=None):
    """Channels of a chunk of members: vmap over the leading axis of ``values`` (and of ``loads``
    when ``config.load_batched``), that axis split over ``mesh``; the chunk size must be a multiple
    of the mesh size.  On several devices the members' static states come in ``statics``
    (:func:`place_statics`).  Returns (dict name -> (n, nt), result codes (n,))."""
    load_axis = 0 if config.load_batched else None
    if mesh.size == 1:
        if config.shared_steps:
            return ensemble_members(model, loads, values, t_motion, t_tension, q0, v0, config)
        one = lambda load, v: member_channels(model, load, v, t_motion, t_tension, q0, v0, config)  # noqa: E731
        return jax.vmap(one, in_axes=(load_axis, 0))(loads, values)
    batch = NamedSharding(mesh, P(BATCH_AXIS))
    values = jax.lax.with_sharding_constraint(values, batch)
    if config.load_batched:
        loads = jax.lax.with_sharding_constraint(loads, batch)
    # The statics (optimistix Newton with lineax solves, which do not trace under shard_map) come solved
    # (place_statics, on one device: an SPMD-partitioned Newton loop would need a collective per iteration,
    # which deadlocked on CPU host devices); the time integration runs as one loop per device (shard_map),
    # so the program has no collective at all and no device waits for another's members.
    if config.from_rest and model.forces and statics is None:
        raise ValueError("run_chunk on several devices needs the members' static states: pass "
                         "statics=place_statics(mesh, model, values, config).")

    def local(loads_l, values_l, statics_l):
        if config.shared_steps:
            return ensemble_members(model, loads_l, values_l, t_motion, t_tension, q0, v0, config, statics_l)
        one = lambda load, v, st: member_channels(model, load, v, t_motion, t_tension, q0, v0, config,  # noqa: E731
                                                 static=st)
        return jax.vmap(one, in_axes=(load_axis, 0, 0))(loads_l, values_l, statics_l)

    spec = P(BATCH_AXIS)
    sharded = jax.shard_map(local, mesh=mesh, in_specs=(spec if config.load_batched else P(), spec, spec),
                            out_specs=spec, check_vma=False)
    return sharded(loads, values, statics)


def make_mesh(devices=None) -> Mesh:
    """A one-axis mesh (``"batch"``) over ``devices`` (default: every device JAX sees)."""
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices is empty. Suggested solution: pass None (every device) or a list from jax.devices().")
    return Mesh(np.array(devices), (BATCH_AXIS,))


def place(mesh: Mesh, loads, values, config: ForwardConfig):
    """Device placement of a chunk: values (and batched loads) split on the batch axis."""
    batch = NamedSharding(mesh, P(BATCH_AXIS))
    values = jax.device_put(jnp.asarray(values, dtype=float), batch)
    if loads is not None and config.load_batched:
        loads = jax.device_put(loads, batch)
    return loads, values


def _nbytes(tree) -> int:
    return int(sum(np.prod(x.shape, dtype=np.int64) * np.dtype(x.dtype).itemsize
                   for x in jax.tree_util.tree_leaves(tree) if hasattr(x, "shape")))


def member_bytes_estimate(model, load, t_motion, t_tension, config: ForwardConfig) -> int:
    """Bytes one member adds to a chunk (see the module docstring); from shapes only, nothing is run."""
    values = jax.ShapeDtypeStruct((len(config.names),), jnp.float64)
    out = eqx.filter_eval_shape(member_channels, model, load, values, jnp.asarray(t_motion), jnp.asarray(t_tension),
                                None, None, config)
    state = eqx.filter_eval_shape(model.initial_state)
    state_bytes = _nbytes(state)
    saved = state_bytes * (len(t_motion) + len(t_tension))
    own_load = _nbytes(load) if (config.load_batched and load is not None) else 0
    return 2 * _nbytes(out) + saved + STATE_COPIES * state_bytes + own_load


def compile_chunk(model, loads, values, t_motion, t_tension, q0, v0, config: ForwardConfig, mesh: Mesh, statics=None):
    """Compile (or fetch from JAX's cache) the chunk function for these shapes.

    Returns (callable, measured bytes per device: arguments + outputs + temporaries - aliased).
    """
    compiled = run_chunk.lower(model, loads, values, t_motion, t_tension, q0, v0, config, mesh, statics).compile()
    stats = compiled.compiled.memory_analysis()
    if stats is None:
        return compiled, None
    used = stats.argument_size_in_bytes + stats.output_size_in_bytes + stats.temp_size_in_bytes - stats.alias_size_in_bytes
    return compiled, int(used)


def padded(n: int, multiple: int) -> int:
    return -(-n // multiple) * multiple
