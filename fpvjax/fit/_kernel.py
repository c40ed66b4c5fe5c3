r"""The residual kernel shared by calibration and discovery: simulate a run, compare with its record.

A :class:`RunKernel` is one measured run ready for a compiled residual.  For the
unconstrained vector :math:`u` (mapped to physical values by a
:class:`~._transforms.ParameterMap`) and the run's time offset :math:`\tau`, the
residual of channel :math:`c`, sample :math:`i` is

.. math::
    r_{ci} = a_{ci}\,\bigl(\hat x_c(t_{ci} - \tau) - y_{ci}\bigr),

with :math:`\hat x` the simulation on a uniform grid (step ``grid_dt``) interpolated by
Catmull-Rom cubic convolution (Keys 1981, :math:`a = -1/2`; :math:`O(h^3)`, :math:`C^1`
in :math:`\tau`), :math:`y` the measured value and :math:`a` the row weight the caller
chose (0 masks a sample; calibration and discovery both use
:math:`m / s_c \sqrt{w_c / (N_c W)}`: mask, channel spread, channel weight, usable
samples and total weight, so that :math:`\sum r^2` is a weighted mean normalised
squared error).  Channels are grouped in *streams*, the channels that share their
sample times (motions at 120 Hz, tensions at 50 Hz), so that each stream is
interpolated once.

The functions here act on one run; calibration stacks the runs of one shape leaf by
leaf (:func:`stack_runs`) and maps them with :func:`map_runs` (``jax.vmap``, or a plain
call for a single run, which compiles and runs faster).  The time offset does not enter
the simulation, so the forward-mode sensitivity of one simulation serves every offset
(:func:`sensitivity`, :func:`residual_jacobian`), and the best offset of a simulation is
found on the interpolation alone (:func:`best_offset`, variable projection).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp

from ..sim import SolverSettings, channels as simulate_channels
from ._rounding import DITHERED, expected_rounding
from ._transforms import ParameterMap

#: The simulation grid rate [Hz] calibration and discovery interpolate from when none is given.  The
#: floats' yaw and the rope tensions carry rope-mode content near 15 Hz; Catmull-Rom interpolation's
#: error falls as the fourth power of the grid step, and from a 200 Hz grid it is a few per cent on
#: ringing rope tensions (docs/discovery-honesty.md, "Discovery's grid rate").  The rate does not change
#: the solver's steps, only the points saved.
DEFAULT_GRID_RATE = 400.0


class RunKernel(eqx.Module):
    """One run ready for the compiled residual (S streams of channels sharing their sample times).

    Attributes:
        model: the run's model (case parameters set; calibration stacks several along axis 0).
        load: its wave load (None: calm water); q0: (nbody, 6) start offset [m, rad].
        t, y, a: per stream (n_s,) sample times [s], (C_s, n_s) measured values [SI] and row weights.
        params: the fitted parameters' transforms (leaves: fits from other starts share the compiled solve).
        channels: simulated channel names; streams: per stream the indices into ``channels`` (static).
        duration, grid_n, grid_dt: simulated time [s], grid size and step [s] (static).
        settings: solver settings (static).
        model_changes: (static) None, or a function applied to the model after the parameters are set
            (discovery's :func:`fpvjax.discover.apply_model_changes`).
        round_step, round_noise: None, or per stream (C_s, 1) the step each channel is recorded in [SI] (0: not
            rounded) and its noise under the rounding in steps (:mod:`._rounding`); the model is then compared with
            the expected recorded value.
    """

    model: object
    load: object
    q0: jnp.ndarray
    t: tuple
    y: tuple
    a: tuple
    params: ParameterMap
    channels: tuple = eqx.field(static=True)
    streams: tuple = eqx.field(static=True)
    duration: float = eqx.field(static=True)
    grid_n: int = eqx.field(static=True)
    grid_dt: float = eqx.field(static=True)
    settings: SolverSettings = eqx.field(static=True)
    model_changes: object = eqx.field(static=True, default=None)
    round_step: tuple | None = None
    round_noise: tuple | None = None


def catmull_rom(values, u):
    """Cubic-convolution interpolation of ``values`` (C, n) at fractional indices ``u`` (m,), held at the ends -> (C, m)."""
    n = values.shape[-1]
    u = jnp.clip(u, 0.0, n - 1.0)
    i = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, n - 2)
    s = (u - i)[:, None]
    idx = jnp.clip(i[:, None] + jnp.arange(-1, 3)[None, :], 0, n - 1)
    s2, s3 = s * s, s * s * s
    w = jnp.concatenate([(-s3 + 2 * s2 - s) / 2, (3 * s3 - 5 * s2 + 2) / 2, (-3 * s3 + 4 * s2 + s) / 2, (s3 - s2) / 2], axis=1)
    return jnp.einsum("cmk,mk->cm", values[:, idx], w)


def realised_model(u, kernel: RunKernel):
    """The run's model at the unconstrained vector ``u`` (P,): parameters set, model changes applied (traceable)."""
    from ..model import set_parameters

    model = set_parameters(kernel.model, kernel.params.values(u))
    return model if kernel.model_changes is None else kernel.model_changes(model)


def simulate(u, kernel: RunKernel, adjoint: str | None = None):
    """Simulated channels on the grid, (C, grid_n), and the solver result code."""
    settings = kernel.settings if adjoint is None else dataclasses.replace(kernel.settings, adjoint=adjoint)
    grid = jnp.minimum(jnp.arange(kernel.grid_n) * kernel.grid_dt, kernel.duration)
    out, result = simulate_channels(realised_model(u, kernel), kernel.load, grid, grid, duration=kernel.duration,
                                    settings=settings, q0=kernel.q0)
    return jnp.stack([out[c] for c in kernel.channels]), result


def predict(sim, tau, kernel: RunKernel) -> tuple:
    """Model values at the measured times minus the offset ``tau`` [s], per stream (C_s, n_s)."""
    return tuple(catmull_rom(sim[jnp.asarray(idx)], (kernel.t[s] - tau) / kernel.grid_dt)
                 for s, idx in enumerate(kernel.streams))


def stream_residuals(pred, kernel: RunKernel, rounding: bool = True) -> tuple:
    """The weighted time residuals :math:`a (\\hat x - y)` per stream (C_s, n_s) of predictions ``pred``; a rounded
    channel compares its expected recorded value (:func:`~._rounding.expected_rounding`) instead of :math:`\\hat x`
    (``rounding=False``: every channel its model value)."""
    if kernel.round_step is None or not rounding:
        return tuple(kernel.a[s] * (pred[s] - kernel.y[s]) for s in range(len(kernel.streams)))
    return tuple(kernel.a[s] * (recorded(pred[s], kernel.round_step[s], kernel.round_noise[s]) - kernel.y[s])
                 for s in range(len(kernel.streams)))


def recorded(x, step, s):
    """The value a sensor records for the model value ``x`` (C, n): the expected rounding where ``step`` (C, 1) says a
    channel is rounded coarser than its noise, ``x`` itself otherwise.  A stream with no such channel skips the
    rounding's normal integrals under ``lax.cond``."""
    on = jnp.any((step > 0) & (s < DITHERED))
    return jax.lax.cond(on, lambda: expected_rounding(x, step, s), lambda: x)


def residual(sim, tau, kernel: RunKernel, rounding: bool = True):
    """The run's time residual vector (stream by stream, channel by channel, in time order); ``rounding`` as in
    :func:`stream_residuals`."""
    return jnp.concatenate([x.ravel() for x in stream_residuals(predict(sim, tau, kernel), kernel, rounding)])


def best_offset(sim, kernel: RunKernel, center, span: float, n_grid: int, steps: int = 4):
    r"""The time offset minimising the run's time misfit over :math:`[\text{center} \pm \text{span}]` [s].

    A grid search (``n_grid`` points) finds the basin - the misfit is multimodal in the
    offset (the rope tensions ring at ~15 Hz) - and ``steps`` Gauss-Newton steps on the
    interpolation alone (each at most one grid spacing) polish it; no simulation is repeated.  The grid compares
    the model values themselves: a channel's rounding (:func:`recorded`) moves the misfit by far less than a basin's
    depth, and its normal integrals at every grid point would cost more than the interpolation; the polish is on
    the full residual.
    """
    sim = jax.lax.stop_gradient(sim)
    grid = center + jnp.linspace(-span, span, n_grid)
    # One grid point after another (lax.map): vmapped, the interpolation's gathers for every point at once run
    # several times slower on a CPU than the loop.
    misfit = jax.lax.map(lambda d: jnp.sum(residual(sim, d, kernel, rounding=False) ** 2), grid)
    tau = grid[jnp.argmin(misfit)]
    h = 2.0 * span / max(n_grid - 1, 1)
    for _ in range(steps):
        r, jt = jax.jvp(lambda tt: residual(sim, tt, kernel), (tau,), (jnp.ones_like(tau),))
        tau = tau - jnp.clip(jnp.vdot(jt, r) / jnp.maximum(jnp.vdot(jt, jt), 1e-300), -h, h)
        tau = jnp.clip(tau, center - span, center + span)
    return tau


def sensitivity(u, basis, kernel: RunKernel):
    """(grid simulation (C, G), its derivative along the m columns of ``basis`` (P, m): (C, G, m), result code).

    Forward mode (one tangent per column); the time offset does not enter the simulation,
    so one sensitivity serves every offset.
    """
    def along(c):
        s, result = simulate(u + basis @ c, kernel, adjoint="forward")
        return s, (s, result)

    dsim, (sim, result) = jax.jacfwd(along, has_aux=True)(jnp.zeros(basis.shape[1]))
    return sim, dsim, result


def columns(fn, sim, dsim):
    """The Jacobian columns of ``fn(sim)`` along each trailing slice of the sensitivity ``dsim`` (interpolation only)."""
    return jax.vmap(lambda d: jax.jvp(fn, (sim,), (d,))[1], in_axes=-1, out_axes=-1)(dsim)


def residual_jacobian(sim, dsim, tau, kernel: RunKernel):
    """(residuals (n,), d r / d u along the sensitivity's columns (n, m), d r / d tau (n,))."""
    r = residual(sim, tau, kernel)
    ju = columns(lambda x: residual(x, tau, kernel), sim, dsim)
    jt = jax.jvp(lambda tt: residual(sim, tt, kernel), (tau,), (jnp.ones_like(tau),))[1]
    return r, ju, jt


def stack_runs(trees):
    """The trees (kernels of one shape) stacked leaf by leaf along a new axis 0.

    Every leaf is stacked, also those equal in all runs: batching only the leaves that
    differ trips optimistix's implicit Newton under ``jacfwd(vmap(...))`` when a batched
    leaf does not enter the static residual (a per-case damping), seen with optimistix 0.1.
    """
    return jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *trees)


def map_runs(fn, shared: tuple, batched: tuple):
    """``fn(*shared, *b)`` for every run's slice ``b`` of the stacked ``batched`` (axis 0), outputs stacked.

    One run is called without ``vmap`` (a plain solve compiles and runs faster).
    """
    n = jax.tree.leaves(batched)[0].shape[0]
    if n == 1:
        one = jax.tree.map(lambda x: x[0], batched)
        return jax.tree.map(lambda x: x[None], fn(*shared, *one))
    return jax.vmap(lambda *b: fn(*shared, *b))(*batched)
