"""Time-domain simulation of a :class:`~fpvjax.model.Model` with diffrax.

Solver choice: the default is Tsit5 (explicit 5th-order Runge-Kutta) with a PID
step-size controller.  The linear hydrodynamics with the fitted radiation states
and soft ropes is non-stiff at the time scales that matter (fastest radiation pole
~ 150 rad/s, heave ~ 30 rad/s, rope modes ~ 100 rad/s), so an explicit method with
error control beats an implicit one per unit of accuracy.  Very stiff elements
(lumped-mass lines at their physical EA) can switch to ``solver="kvaerno5"``.

Gradients: reverse mode uses diffrax's ``RecursiveCheckpointAdjoint``
(discretise-then-optimise: the gradient of the computed solution, exact to
round-off, memory O(sqrt(steps)) by checkpointing); ``adjoint="forward"`` uses
``ForwardMode`` for ``jax.jvp``/``jax.jacfwd``: one jvp costs about 1.8 forward
solves and the reverse gradient about 4.7 (of any number of parameters), so forward mode
pays off for up to about three parameters (``jax.jacfwd`` of three measured 0.89-1.04x
the reverse gradient of the same three) and reverse mode beyond (measured in
``benchmarks/time_domain.py``).
"""

from __future__ import annotations

import contextlib
import functools
import sys
import threading
from dataclasses import dataclass

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree
import numpy as np

from ..model._excitation import SampledLoad
from ..model._model import Model, State, with_element_states
from ._errors import (RESULT_NAMES as RESULT_NAMES, STIFF_ADVICE as STIFF_ADVICE, SimulationError as SimulationError,
                      _explain, _failure_site, _first_bad_time as _first_bad_time, _result_name as _result_name)
from ._linearise import ModelLinearisation
from ._rosenbrock import RosenbrockW


SOLVERS = ("tsit5", "dopri5", "dopri8", "bosh3", "kvaerno5", "rosw")
ADJOINTS = ("recursive", "forward", "direct")


def default_solver(mooring: str | None) -> str:
    """The solver for a mooring model (``"lumped"``, ``"quasi-static"``, ``"auto"`` or None): ``"tsit5"`` for all.

    ``"rosw"`` takes steps that the stiff modes do not limit, but its steps inside diffrax's loop still cost far
    more than the sum of their parts on the moored 3x2 (``benchmarks/implicit.py``), so it is not faster yet and
    is not the default for any mooring model."""
    del mooring
    return "tsit5"


def _named_solver(name: str):
    if name == "rosw":
        return RosenbrockW(ModelLinearisation())
    table = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8, "bosh3": diffrax.Bosh3,
             "kvaerno5": diffrax.Kvaerno5}
    if name not in table:
        raise ValueError(f"solver {name!r} is unknown. Suggested solution: use one of {list(SOLVERS)}, or pass a "
                         "diffrax solver object (e.g. diffrax.Dopri5()).")
    return table[name]()


@dataclass(frozen=True)
class SolverSettings:
    """Static solver settings.

    Attributes:
        solver: a diffrax solver object (any ``diffrax.AbstractSolver``), or a shorthand: ``"tsit5"``,
            ``"dopri5"``, ``"dopri8"``, ``"bosh3"`` (explicit), ``"kvaerno5"`` (implicit, dense Newton) or
            ``"rosw"``: the Rosenbrock-W method of :mod:`fpvjax.sim._rosenbrock` with the model's structured
            linearisation (:class:`~fpvjax.sim.ModelLinearisation`), for stiff ropes and lumped-mass lines.
        rtol, atol: relative and absolute tolerances of the step-size controller.
        controller: a diffrax step-size controller object instead of the PID controller built from
            rtol/atol (None: that PID controller, or a constant step when ``step`` is set).
        dt0: first step [s] (None: chosen by the solver).
        step: constant step [s] instead of the adaptive controller (None: adaptive).  For
            lumped-mass lines at their physical EA, whose axial modes are undamped and reach
            ~1e4 rad/s, an explicit step is bounded by stability, not accuracy; ``solver="rosw"``
            is not (``benchmarks/implicit.py``).
        max_steps: step limit (None: :func:`fpvjax.sim._pure.default_max_steps`, 2000 per simulated
            second at rtol 1e-6, raised as (1e-6 / rtol)^(1/5) for tighter tolerances, at least 4096).
        adjoint: a diffrax adjoint object, or ``"recursive"`` (reverse mode, checkpointed), ``"forward"``
            (forward mode) or ``"direct"``.
        checkpoints: checkpoints of the reverse pass.  None: 250 per simulated second
            (about the step count of the reference cases, so the reverse pass recomputes
            few steps; each checkpoint holds one state; ``benchmarks/time_domain.py`` measures
            the gradient's cost against a forward).
    """

    solver: str | diffrax.AbstractSolver = "tsit5"
    rtol: float = 1e-6
    atol: float = 1e-9
    dt0: float | None = None
    step: float | None = None
    max_steps: int | None = None
    adjoint: str | diffrax.AbstractAdjoint = "recursive"
    checkpoints: int | None = None
    progress: bool = False
    controller: diffrax.AbstractStepSizeController | None = None

    def __post_init__(self):
        if isinstance(self.solver, str):
            if self.solver not in SOLVERS:
                _named_solver(self.solver)
        elif not isinstance(self.solver, diffrax.AbstractSolver):
            raise TypeError(f"solver must be a name or a diffrax solver object, got {type(self.solver).__name__}. "
                            f"Suggested solution: one of {list(SOLVERS)} or e.g. diffrax.Tsit5().")
        if isinstance(self.adjoint, str):
            if self.adjoint not in ADJOINTS:
                raise ValueError(f"adjoint {self.adjoint!r} is unknown. Suggested solution: one of {list(ADJOINTS)}, "
                                 "or a diffrax adjoint object.")
        elif not isinstance(self.adjoint, diffrax.AbstractAdjoint):
            raise TypeError(f"adjoint must be a name or a diffrax adjoint object, got {type(self.adjoint).__name__}. "
                            "Suggested solution: 'recursive', 'forward', 'direct' or e.g. diffrax.ForwardMode().")
        if self.controller is not None and not isinstance(self.controller, diffrax.AbstractStepSizeController):
            raise TypeError(f"controller must be a diffrax step-size controller, got {type(self.controller).__name__}. "
                            "Suggested solution: e.g. diffrax.PIDController(rtol=1e-6, atol=1e-9), or None.")
        if self.max_steps is not None and (isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int)
                                           or self.max_steps < 1):
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}.")

    @property
    def solver_name(self) -> str:
        """The shorthand, or the diffrax class name of a solver object (for reports and ``--json``)."""
        return self.solver if isinstance(self.solver, str) else type(self.solver).__name__

    @property
    def is_implicit(self) -> bool:
        """A solver that factors a dense Jacobian of the whole state (diffrax's implicit Runge-Kutta methods)."""
        return isinstance(self.make_solver(), diffrax.AbstractImplicitSolver)

    def make_progress_meter(self):
        """A tqdm bar on stderr over simulated time when ``progress`` is set (diffrax's meter)."""
        return diffrax.TqdmProgressMeter(refresh_steps=200) if self.progress else diffrax.NoProgressMeter()

    def make_solver(self):
        return _named_solver(self.solver) if isinstance(self.solver, str) else self.solver

    def make_controller(self, norm=None):
        """The controller object if given; else PID step-size control with rtol/atol (error ``norm``: None for
        diffrax's RMS norm), or a constant step when ``step`` is set."""
        if self.controller is not None:
            return self.controller
        if self.step is not None:
            if not self.step > 0:
                raise ValueError(f"step must be a positive time step in seconds, got {self.step!r}.")
            return diffrax.ConstantStepSize()
        return diffrax.PIDController(rtol=self.rtol, atol=self.atol, **({} if norm is None else {"norm": norm}))

    def make_adjoint(self, duration=None):
        if not isinstance(self.adjoint, str):
            return self.adjoint
        if self.adjoint == "recursive":
            checkpoints = self.checkpoints
            if checkpoints is None and isinstance(duration, (int, float)):
                checkpoints = int(250 * duration) + 64
            return diffrax.RecursiveCheckpointAdjoint(checkpoints=checkpoints)
        if self.adjoint == "forward":
            return diffrax.ForwardMode()
        return diffrax.DirectAdjoint()


def _vector_field(t, y, args):
    model, load, minv, unravel = args
    return ravel_pytree(model.vector_field(t, unravel(y), (load, minv)))[0]


def _saved_layout(y0: State):
    """(keep, unravel_saved): the saved states leave out the radiation states (z), which no output needs.

    The flat state is [q, v, z, element states]; a save buffer of the rest is a fifth of the size for the
    3x2 array (order 288 of 360 states), which is what the save loop writes at every output time.
    """
    n_qv = y0.q.size + y0.v.size
    n_z = y0.z.size
    _, unravel_saved = ravel_pytree(State(q=y0.q, v=y0.v, z=jnp.zeros((0,), y0.z.dtype), elements=y0.elements))

    def keep(t, y, args):
        return jnp.concatenate([y[..., :n_qv], y[..., n_qv + n_z:]], axis=-1)

    return keep, unravel_saved


_NAN_CHECKS = threading.Lock()
_NAN_DEPTH = [0]


@contextlib.contextmanager
def checks_as_nan():
    """Trace the run-time checks of equinox (``eqx.error_if``) inside fpvjax's solves as NaN, not as host callbacks.

    diffrax checks its ``SaveAt`` times at run time (``saveat.ts must be increasing``); with
    equinox's default ``EQX_ON_ERROR=raise`` each check is a host callback, and JAX does not keep
    a program with host callbacks in its persistent compilation cache, so the command line's
    cache (:mod:`fpvjax._compile_cache`) missed every simulation, sensitivity and fit program: the
    largest ones.  fpvjax builds those times itself (increasing, inside the solve), solves with
    ``throw=False`` and checks every result code and every output for NaN
    (:func:`check_result`), so a check that fails still ends in a :class:`SimulationError` with
    advice.  The setting holds while fpvjax traces its own solves only (the user's code keeps
    equinox's); the value is read by equinox when a check is traced, and equinox keeps one trace of a check
    per shape, so a check of the same shape first traced outside (a user's own diffrax solve on the same
    save times) stays a callback there.
    """
    errors = sys.modules.get("equinox._errors")
    with _NAN_CHECKS:  # nested or concurrent solves (a background compilation) share one switch
        # another equinox layout, or a user's own choice (nan, off, breakpoint), is left as it is
        owned = _NAN_DEPTH[0] > 0 or getattr(errors, "EQX_ON_ERROR", None) == "raise"
        if owned:
            _NAN_DEPTH[0] += 1
            errors.EQX_ON_ERROR = "nan"
    try:
        yield
    finally:
        if owned:
            with _NAN_CHECKS:
                _NAN_DEPTH[0] -= 1
                if _NAN_DEPTH[0] == 0:
                    errors.EQX_ON_ERROR = "raise"


def _diffeqsolve(field, flat0, args, keep, t_save, t1, settings: SolverSettings, max_steps: int, norm=None):
    saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts, fn=keep) for ts in t_save])
    with checks_as_nan():
        return _diffeqsolve_checked(field, flat0, args, saveat, t1, settings, max_steps, norm)


def _diffeqsolve_checked(field, flat0, args, saveat, t1, settings: SolverSettings, max_steps: int, norm):
    return diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        settings.make_solver(),
        t0=0.0,
        t1=t1,
        dt0=settings.step if settings.step is not None else settings.dt0,
        y0=flat0,
        args=args,
        saveat=saveat,
        stepsize_controller=settings.make_controller(norm),
        max_steps=max_steps if settings.step is None or not isinstance(t1, (int, float))
        else max(max_steps, int(t1 / settings.step) + 16),
        progress_meter=settings.make_progress_meter(),
        adjoint=settings.make_adjoint(t1),
        throw=False,
    )


@eqx.filter_jit
def solve(model: Model, load, y0: State, t_save: tuple, t1, settings: SolverSettings, max_steps: int):
    """Pure, jit-able, differentiable solve.  Returns (states at each of ``t_save``, result code, number of steps);
    the saved states have no radiation states (``z`` of length 0).

    The solver works on the state flattened into one vector (``ravel_pytree``): the same equations and the same
    RMS error norm as on the :class:`State` pytree, with less per-step bookkeeping in diffrax.
    """
    minv = model.inverse_mass_matrix()
    flat0, unravel = ravel_pytree(y0)
    keep, unravel_saved = _saved_layout(y0)
    sol = _diffeqsolve(_vector_field, flat0, (model, load, minv, unravel), keep, t_save, t1, settings, max_steps)
    ys = type(sol.ys)(jax.vmap(unravel_saved)(y) for y in sol.ys)
    return ys, sol.result, sol.stats["num_steps"]


def _ensemble_field(t, y, args, *, member, load_batched):
    model, values, loads, minvs, unravel = args

    # The member's model is set inside the right-hand side (a few scalar updates of the swept leaves), so
    # the unswept matrices stay shared by all members: a vmap-built batch of models would copy every leaf
    # per member and turn the radiation matrix-vector products into memory-bound batched ones.
    def one(v, load, minv, yi):
        return ravel_pytree(member(model, v).vector_field(t, unravel(yi), (load, minv)))[0]

    return jax.vmap(one, in_axes=(0, 0 if load_batched else None, 0, 0))(values, loads, minvs, y)


def member_rms_max_norm(scaled_error):
    """Error norm of an ensemble (members along the leading axis): the largest of the members' RMS norms, so
    every member meets rtol/atol as it would in a solve of its own (diffrax's default norm is the RMS)."""
    return jnp.max(jnp.sqrt(jnp.mean(scaled_error ** 2, axis=-1)))


@eqx.filter_jit
def solve_ensemble(model: Model, member, values, loads, y0s: State, t_save: tuple, t1, settings: SolverSettings,
                   max_steps: int, load_batched: bool = False):
    """Solve a batch of members as one ODE with one shared step size.

    A ``vmap`` of :func:`solve` runs one batched solver loop in which every member keeps its own step; the
    loop's bookkeeping (step control, acceptance, dense output, saving) is then done per member under
    ``vmap``, which costs more than the members' right-hand sides for the 3x2 array on a CPU.  Here the
    members are stacked into one state (B, n); the right-hand side is the ``vmap`` of the members'
    equations, and the step is accepted when every member meets the tolerances
    (:func:`member_rms_max_norm`), so each member is solved at least as accurately as on its own; a member
    then takes the smallest step of the ensemble, not its own.

    Args:
        model: the base model; ``member(model, values[i])`` is member i's model (e.g. set swept leaves).
        member: static callable (model, value row) -> model.
        values: (B, k) member values; loads: one load (shared) or, with ``load_batched``, a batched load.
        y0s: the members' initial states, stacked on a leading axis.
    Returns:
        (states at each of ``t_save``, each (B, nt, ...) without radiation states, result code (one for the
        ensemble), number of steps).
    """
    solver = settings.make_solver()
    if isinstance(solver, (diffrax.AbstractImplicitSolver, RosenbrockW)):
        raise ValueError(f"an ensemble with shared steps cannot use the implicit solver {settings.solver_name!r}: its "
                         "linear solves would couple all members' states in one system. Suggested solution: "
                         "steps='independent' (each member its own implicit solve, vmap-ed), or an explicit solver.")
    minvs = jax.vmap(lambda v: member(model, v).inverse_mass_matrix())(values)
    y_one = jax.tree_util.tree_map(lambda x: x[0], y0s)
    flat0 = jax.vmap(lambda y: ravel_pytree(y)[0])(y0s)
    _, unravel = ravel_pytree(y_one)
    keep, unravel_saved = _saved_layout(y_one)
    field = functools.partial(_ensemble_field, member=member, load_batched=load_batched)
    sol = _diffeqsolve(field, flat0, (model, values, loads, minvs, unravel), keep, t_save, t1, settings, max_steps,
                       norm=member_rms_max_norm)
    # diffrax saves (nt, B, n'): members first, then time
    ys = type(sol.ys)(jax.vmap(jax.vmap(unravel_saved))(jnp.swapaxes(y, 0, 1)) for y in sol.ys)
    return ys, sol.result, sol.stats["num_steps"]


@dataclass(frozen=True)
class Simulation:
    """Result of :func:`simulate` (NumPy arrays, SI units).

    Attributes:
        t: motion sample times [s] (nt,); q, v: (nt, nbody, 6) coordinates and velocities.
        t_tension: tension sample times [s]; outputs: element channels at those times (name -> (nt2,)).
        elevation: incident elevation at the array origin at ``t`` [m] (zeros in calm water).
        num_steps: solver steps taken.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    t_tension: np.ndarray
    outputs: dict
    elevation: np.ndarray
    num_steps: int
    body_names: tuple


def check_model(model: Model) -> None:
    """Refuse models that cannot describe floats: a mass matrix that is not positive definite."""
    eig = np.linalg.eigvalsh(np.asarray(model.total_mass_matrix()))
    if not np.all(np.isfinite(eig)):
        raise ValueError("the mass matrix has NaN or inf entries. Suggested solution: check the mass, inertia and added-mass parameters.")
    if eig.min() <= 0:
        raise ValueError(
            f"the total mass matrix (rigid body + added mass) is not positive definite (smallest eigenvalue {eig.min():.3g}). "
            "Suggested solution: check body.mass, the inertias and added_mass.scale (all must be positive)."
        )


def check_times(duration, load, ts_list):
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}.")
    if isinstance(load, SampledLoad) and duration > float(load.t_end) + 1e-9:
        raise ValueError(
            f"duration {duration} s is longer than the wave record ({float(load.t_end):.6g} s). "
            "Suggested solution: shorten the simulation or give a longer record."
        )
    for ts in ts_list:
        if ts.size and (ts[0] < 0 or ts[-1] > duration + 1e-12 or np.any(np.diff(ts) <= 0)):
            raise ValueError("output times must be increasing and lie within [0, duration].")


def simulate(
    model: Model,
    load=None,
    *,
    duration: float,
    q0=None,
    v0=None,
    motion_rate: float = 120.0,
    tension_rate: float = 50.0,
    ts=None,
    settings: SolverSettings | None = None,
    elements0=None,
) -> Simulation:
    """Simulate ``model`` under ``load`` (None: calm water, e.g. free decay) for ``duration`` seconds.

    Args:
        model: the assembled model.
        load: a wave load from :func:`fpvjax.waves.wave_load`, or None.
        duration: [s].
        q0, v0: initial offsets and velocities (nbody, 6) (free decay).
        motion_rate, tension_rate: output rates [Hz] (the tank's: 120 and 50).
        ts: explicit motion output times (overrides ``motion_rate``).
        settings: solver settings.
        elements0: initial element states (e.g. the lines' static shapes from
            ``static_equilibrium(model, with_elements=True)``); None: each element's own.
    Raises:
        SimulationError: the solve failed or produced non-finite values.
    """
    settings = settings or SolverSettings()
    t_motion = np.asarray(ts, dtype=float) if ts is not None else np.arange(0.0, duration + 1e-12, 1.0 / motion_rate)
    t_tension = np.arange(0.0, duration + 1e-12, 1.0 / tension_rate)
    check_times(duration, load, [t_motion, t_tension])
    check_model(model)
    max_steps = settings.max_steps or max(4096, int(2000 * duration))
    y0 = with_element_states(model.initial_state(q0, v0), elements0)
    ys, result, steps = solve(model, load, y0, (jnp.asarray(t_motion), jnp.asarray(t_tension)), float(duration), settings, max_steps)
    motion, tension = ys
    if result != diffrax.RESULTS.successful:
        raise SimulationError(_explain(result, settings, max_steps, _failure_site(model, t_tension, tension)))
    q, v = np.asarray(motion.q), np.asarray(motion.v)
    t_bad = _first_bad_time(t_motion, [q, v])
    t_bad_tension = _first_bad_time(t_tension, [tension.q, tension.v] + jax.tree_util.tree_leaves(tension.elements))
    if t_bad is not None or t_bad_tension is not None:
        t_first = min(t for t in (t_bad, t_bad_tension) if t is not None)
        raise SimulationError(
            f"the solution became non-finite near t = {t_first:.4g} s (coordinates, velocities or element states). "
            "Suggested solution: check for unphysical parameters (negative mass or stiffness), a wave load outside "
            "the database, or tighten rtol/atol."
        )
    outputs = element_outputs(model, jnp.asarray(t_tension), tension)
    for e in model.forces:
        problem = e.check_outputs(t_tension, outputs)
        if problem:
            raise SimulationError(problem)
    eta = np.asarray(jax.vmap(load.elevation)(jnp.asarray(t_motion))) if load is not None else np.zeros_like(t_motion)
    return Simulation(t=t_motion, q=q, v=v, t_tension=t_tension, outputs=outputs, elevation=eta,
                      num_steps=int(steps), body_names=model.body_names)


def element_outputs(model: Model, ts, states: State) -> dict:
    """Output channels of every element (e.g. tensions) at the saved states."""

    def at(t, y):
        out = {}
        for e, s in zip(model.forces, y.elements):
            out.update(e.outputs(t, y.q, y.v, s, model))
        return out

    if not model.forces:
        return {}
    return {k: np.asarray(v) for k, v in jax.vmap(at)(ts, states).items()}
