r"""One mooring line on its own, with a prescribed fairlead motion (validation, line studies).

The line is a :class:`~fpvjax.model.LumpedLine` (MoorDyn's lumped-mass formulation,
:mod:`fpvjax.model._line`) from a fairlead that follows ``motion(t) -> (3,)`` [m] to a
fixed far end (an anchor, or a pulley with its wire and spring).  It starts at its
static shape for the fairlead's position at t = 0, at rest.  The fairlead velocity
is the time derivative of the motion (forward-mode autodiff), so any JAX-traceable
function of t will do; :class:`SinusoidalMotion` is the common case.

:func:`line_solve` is pure: ``jax.jit`` it, ``jax.vmap`` it over a batch of lines
(every leaf of the ``LumpedLine`` with a leading axis) or motions, differentiate it.
:func:`simulate_line` is the host-side wrapper that checks the input, raises on a failed
solve and returns NumPy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from ..model._line import LumpedLine, line_dynamics, static_shape
from ..model._mooring_lm import LineState
from ._simulate import SimulationError, checks_as_nan

_SOLVERS = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8, "bosh3": diffrax.Bosh3,
            "kvaerno5": diffrax.Kvaerno5}


class SinusoidalMotion(eqx.Module):
    r"""Fairlead position :math:`p(t) = c + a\,[\sin(\omega t + \varphi) - \sin\varphi]`, :math:`\omega = 2\pi/T`.

    Attributes:
        center: (3,) position at t = 0 [m]; amplitude: (3,) [m]; period: T [s];
        phase: :math:`\varphi` [rad] (default pi/2: the motion starts at rest, with zero velocity).
    """

    center: jnp.ndarray
    amplitude: jnp.ndarray
    period: jnp.ndarray
    phase: jnp.ndarray

    def __init__(self, center, amplitude, period, phase=0.5 * np.pi):
        self.center = jnp.asarray(center, dtype=float)
        self.amplitude = jnp.asarray(amplitude, dtype=float)
        self.period = jnp.asarray(period, dtype=float)
        self.phase = jnp.asarray(phase, dtype=float)

    def __call__(self, t):
        omega = 2.0 * jnp.pi / self.period
        return self.center + self.amplitude * (jnp.sin(omega * t + self.phase) - jnp.sin(self.phase))


def _fairlead(motion, t):
    return jax.jvp(motion, (t,), (jnp.ones_like(t),))


def _derivative(t, y, args):
    line, motion, far_end, unravel = args
    s = unravel(y)
    p, v = _fairlead(motion, jnp.asarray(t, dtype=float))
    acc, length_acc, _, _ = line_dynamics(line, s.position, s.velocity, s.length, s.length_rate, p, v, far_end)
    rate = s.length_rate if line.far_end == "pulley" else jnp.zeros_like(s.length_rate)
    return ravel_pytree(LineState(s.velocity, acc, rate, length_acc))[0]


def _channels(t, y, args):
    line, motion, far_end, unravel = args
    s = unravel(y)
    p, v = _fairlead(motion, jnp.asarray(t, dtype=float))
    _, _, force, tension = line_dynamics(line, s.position, s.velocity, s.length, s.length_rate, p, v, far_end)
    return {"fairlead_tension": jnp.linalg.norm(force), "far_end_tension": tension[-1], "length": s.length}


def line_solve(line: LumpedLine, motion, far_end, ts, duration, *, dt=None, solver: str = "tsit5",
               rtol: float = 1e-6, atol: float = 1e-9, max_steps: int = 1_000_000, adjoint: str = "recursive"):
    """Pure solve of one line (jit-, vmap- and grad-able).

    Args:
        line: the line (leaves scalars; ``vmap`` over a leading axis for a batch).
        motion: fairlead position ``motion(t) -> (3,)`` [m] (a pytree such as :class:`SinusoidalMotion`
            or any traceable function).
        far_end: (3,) the fixed end [m] (anchor or pulley).
        ts: (nt,) output times [s]; duration: end time [s].
        dt: constant step [s] (None: adaptive steps with rtol/atol and a PID controller).
        solver: ``"tsit5"``, ``"dopri5"``, ``"dopri8"``, ``"bosh3"`` or ``"kvaerno5"``.
        adjoint: ``"recursive"`` (reverse mode, checkpointed) or ``"forward"`` (``jax.jvp``/``jax.jacfwd``:
            cheaper for one or two parameters).
    Returns:
        (channels at ts: ``fairlead_tension`` [N] (magnitude of the force on the fairlead),
        ``far_end_tension`` [N] (last segment), ``length`` [m] (unstretched length between the ends);
        diffrax result code; number of steps).
    """
    if solver not in _SOLVERS:
        raise ValueError(f"solver {solver!r} is unknown. Suggested solution: use one of {sorted(_SOLVERS)}.")
    adjoints = {"recursive": diffrax.RecursiveCheckpointAdjoint, "forward": diffrax.ForwardMode}
    if adjoint not in adjoints:
        raise ValueError(f"adjoint {adjoint!r} is unknown. Suggested solution: 'recursive' or 'forward'.")
    far_end = jnp.asarray(far_end, dtype=float)
    p0 = motion(jnp.asarray(0.0))
    nodes, length = static_shape(line, p0, far_end)
    flat0, unravel = ravel_pytree(LineState(nodes, jnp.zeros_like(nodes), length, jnp.zeros_like(length)))
    controller = diffrax.ConstantStepSize() if dt is not None else diffrax.PIDController(rtol=rtol, atol=atol)
    with checks_as_nan():  # cacheable: see checks_as_nan
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(_derivative), _SOLVERS[solver](), t0=0.0, t1=duration, dt0=dt, y0=flat0,
            args=(line, motion, far_end, unravel), saveat=diffrax.SaveAt(ts=ts, fn=_channels),
            stepsize_controller=controller, max_steps=max_steps, adjoint=adjoints[adjoint](), throw=False)
    return sol.ys, sol.result, sol.stats["num_steps"]


@dataclass(frozen=True)
class LineSimulation:
    """Result of :func:`simulate_line` (NumPy, SI): t [s]; fairlead_tension, far_end_tension [N];
    length [m] (unstretched length between the ends: the pay-out over a pulley); num_steps."""

    t: np.ndarray
    fairlead_tension: np.ndarray
    far_end_tension: np.ndarray
    length: np.ndarray
    num_steps: int


_solve_jit = eqx.filter_jit(line_solve)


def simulate_line(line: LumpedLine, motion, duration: float, *, far_end, rate: float = 50.0, ts=None, dt=None,
                  solver: str = "tsit5", rtol: float = 1e-6, atol: float = 1e-9, max_steps: int = 1_000_000) -> LineSimulation:
    """Simulate one line with a prescribed fairlead motion for ``duration`` seconds.

    Args: as :func:`line_solve`; ``rate`` [Hz] sets the output times when ``ts`` is None.
    Raises:
        ValueError: bad duration, times or line batch; SimulationError: the solve failed.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}.")
    if np.ndim(np.asarray(line.ea)) != 0:
        raise ValueError("simulate_line runs one line; this LumpedLine holds a batch. "
                         "Suggested solution: jax.vmap(line_solve) over the batch.")
    t = np.asarray(ts, dtype=float) if ts is not None else np.arange(0.0, duration + 1e-12, 1.0 / rate)
    if t.size == 0 or t[0] < 0 or t[-1] > duration + 1e-12 or np.any(np.diff(t) <= 0):
        raise ValueError("output times must be increasing and lie within [0, duration].")
    if dt is not None and not dt > 0:
        raise ValueError(f"dt must be a positive step in seconds, got {dt!r}.")
    # Times as arrays: one compilation serves every duration and step size.
    ys, result, steps = _solve_jit(line, motion, jnp.asarray(far_end, dtype=float), jnp.asarray(t),
                                   jnp.asarray(float(duration)), dt=None if dt is None else jnp.asarray(float(dt)),
                                   solver=solver, rtol=rtol, atol=atol, max_steps=max_steps)
    if result != diffrax.RESULTS.successful:
        raise SimulationError(
            f"the line solve failed ({result}). Suggested solution: with a constant step, lower dt below ~2/omega_max "
            "(omega_max = 2 N/L sqrt(EA/mu)); otherwise raise max_steps or loosen rtol/atol.")
    out = {k: np.asarray(v) for k, v in ys.items()}
    if not np.all(np.isfinite(out["fairlead_tension"])):
        raise SimulationError("the line solution became non-finite. Suggested solution: lower dt or check the line's parameters.")
    return LineSimulation(t=t, fairlead_tension=out["fairlead_tension"], far_end_tension=out["far_end_tension"],
                          length=out["length"], num_steps=int(steps))
