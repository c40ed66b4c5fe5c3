"""The differentiable forward map behind calibration, sweeps and sensitivities.

:func:`channels` is pure JAX: model leaves in, the run's channels out (measured-run
names, motions relative to the static position solved inside, tensions at the float
ends), so ``jax.grad``, ``jax.jacfwd`` and ``jax.vmap`` go straight through the
static solve (implicit function theorem) and the time integration (diffrax).  It
returns the solver's result code instead of raising, because a ``vmap``-ed batch
cannot raise per member; :func:`check_result` turns codes into errors on the host.
"""

from __future__ import annotations

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from ..analysis._design import CONNECTOR_SUFFIXES
from ..array import DOF_NAMES
from ..model._model import with_element_states
from ._simulate import RESULT_NAMES, SimulationError, SolverSettings, _explain, solve, solve_ensemble
from ._statics import static_state


def default_max_steps(duration: float, settings: SolverSettings | None = None) -> int:
    r"""The step budget of a ``duration`` [s] solve: 2000 steps per second at rtol 1e-6 (at least 4096).

    A tighter ``settings.rtol`` raises it as an explicit 5th-order method's step count grows,
    :math:`(10^{-6} / \mathrm{rtol})^{1/5}` (4x at 1e-9, 6.3x at 1e-10).
    """
    rtol = getattr(settings, "rtol", None) or 1e-6
    return max(4096, int(2000 * duration * max(1.0, (1e-6 / rtol) ** 0.2)))


def channels(model, load, t_motion, t_tension, *, duration: float, settings: SolverSettings | None = None,
             max_steps: int | None = None, q0=None, v0=None, from_rest: bool = True, static=None):
    """Channels of one simulated run, pure and differentiable.

    Args:
        model: the assembled model (any leaves may be traced).
        load: wave load (or None for calm water).
        t_motion, t_tension: output times [s] of motions and tensions.
        duration: end time [s] (a Python float).
        q0, v0: offsets from the static position and initial velocities (nbody, 6).
        from_rest: start from the static equilibrium (solved inside, differentiably).
        static: with ``from_rest``, a precomputed ``(q_static, element states)`` of this model
            (:func:`fpvjax.sim._statics.static_state`), used instead of solving inside (lets a caller
            solve the statics of a batch apart from its time integration).
    Returns:
        (dict name -> (nt,) array, diffrax result code).
    """
    settings = settings or SolverSettings()
    max_steps = max_steps or settings.max_steps or default_max_steps(duration, settings)
    y0, q_static = start_state(model, q0, v0, from_rest, static)
    (motion, tension), result, _ = solve(model, load, y0, (jnp.asarray(t_motion), jnp.asarray(t_tension)),
                                         float(duration), settings, max_steps)
    return channels_from_states(model, t_tension, motion, tension, q_static), result


def start_state(model, q0=None, v0=None, from_rest: bool = True, static=None):
    """(initial state, static float positions (nbody, 6)) of a run (see :func:`channels`)."""
    nb = model.n_bodies
    q_static, elements = jnp.zeros((nb, 6)), None
    if from_rest and model.forces:
        q_static, elements = static if static is not None else static_state(model)[:2]
    q_start = q_static + (0.0 if q0 is None else jnp.asarray(q0))
    return with_element_states(model.initial_state(q_start, v0), elements), q_static


def channels_from_states(model, t_tension, motion, tension, q_static) -> dict:
    """The run's channels (name -> (nt,)) from the saved states at the motion and tension times."""
    out = {}
    rel = motion.q - q_static[None]
    for i in range(model.n_bodies):
        for j, dof in enumerate(DOF_NAMES):
            out[f"body{i + 1}_{dof}"] = rel[:, i, j]
    if model.forces:
        def at(t, y):
            o = {}
            for e, s in zip(model.forces, y.elements):
                o.update(e.outputs(t, y.q, y.v, s, model))
            return o

        out.update({k: v for k, v in jax.vmap(at)(jnp.asarray(t_tension), tension).items() if k.endswith(CONNECTOR_SUFFIXES)})
    for e in model.forces:  # measurement models (a sensor's gain, offset, lag) rewrite what the channels record
        if hasattr(e, "measure"):
            out = e.measure(out, t_tension, motion, model)
    return out


def ensemble_channels(model, member, values, loads, t_motion, t_tension, *, duration: float,
                      settings: SolverSettings | None = None, max_steps: int | None = None, q0=None, v0=None,
                      from_rest: bool = True, statics=None, load_batched: bool = False):
    """:func:`channels` of a batch of members solved as one ensemble with a shared step size
    (:func:`fpvjax.sim.solve_ensemble`): every member meets the tolerances, each takes the ensemble's steps.

    Args:
        member: static callable (model, value row) -> the member's model; values: (B, k).
        loads: one load for all members, or a batched load (``load_batched``).
        statics: the members' precomputed static states (batched), or None to solve them here.
    Returns:
        (dict name -> (B, nt), result codes (B,): every member has the ensemble's code).
    """
    settings = settings or SolverSettings()
    max_steps = max_steps or settings.max_steps or default_max_steps(duration, settings)
    y0s, q_statics = jax.vmap(lambda v, st: start_state(member(model, v), q0, v0, from_rest, st),
                              in_axes=(0, None if statics is None else 0))(values, statics)
    (motion, tension), result, _ = solve_ensemble(model, member, values, loads, y0s,
                                                  (jnp.asarray(t_motion), jnp.asarray(t_tension)), float(duration),
                                                  settings, max_steps, load_batched)
    out = jax.vmap(lambda v, mo, te, qs: channels_from_states(member(model, v), t_tension, mo, te, qs))(
        values, motion, tension, q_statics)
    # the ensemble's one result code, as a member-batched code (the type a vmap of channels returns)
    return out, jax.tree_util.tree_map(lambda c: jnp.broadcast_to(c, (values.shape[0],)), result)


def _code(item) -> np.ndarray:
    return np.atleast_1d(np.asarray(item._value if hasattr(item, "_value") else item))


def _result_item(code: int):
    """The diffrax result item of an integer code (the real one: not every failure is ``singular``)."""
    for name in RESULT_NAMES:
        item = getattr(diffrax.RESULTS, name, None)
        if item is not None and int(_code(item)[0]) == code:
            return item
    return diffrax.RESULTS.internal_error


def check_result(result, settings: SolverSettings | None = None, max_steps: int | None = None, values=None) -> None:
    """Raise :class:`SimulationError` (with advice) for failed or non-finite members of a (batched) solve."""
    settings = settings or SolverSettings()
    codes = _code(result)
    bad = np.flatnonzero(codes != _code(diffrax.RESULTS.successful)[0])
    if bad.size:
        first = int(codes[bad[0]])
        item = _result_item(first)
        raise SimulationError(f"{bad.size} of {codes.size} simulations failed (first: member {int(bad[0])}): "
                              + _explain(item, settings, max_steps or 0))
    for name, x in (values or {}).items():
        if not np.all(np.isfinite(np.asarray(x))):
            raise SimulationError(f"channel {name} became non-finite. Suggested solution: check for unphysical "
                                  "parameters (negative mass or stiffness) or tighten rtol/atol.")
