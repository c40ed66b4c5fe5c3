r"""The discovery forward map: one model holding every candidate at its neutral value.

Every candidate effect of a discovery sits in one *candidate model* at its neutral
value (zero force, model unchanged), so that fitting any subset of candidate
parameters, jointly with the base parameters, runs the same compiled solve: no
recompilation per candidate, and the sensitivity of the data to every candidate
comes out of one forward-mode Jacobian at the base optimum (the linearised screening
of :mod:`._workflow`).

The residual is the calibration's (:mod:`fpvjax.calibrate._residuals`): per run
:math:`k`, channel :math:`c`, sample :math:`i`,
:math:`r_{kci} = a_{kci}(\hat x_{kc}(t_{kci} - \tau_k) - y_{kci})` with
:math:`a = m / s_c \sqrt{1/(N_{kc} C_{tot})}` (mask, channel spread, usable samples, channel
count over all runs), so :math:`\sum r^2` is the mean normalised squared error and
:math:`\sqrt{\sum r^2}` the normalised RMS error (0.05 for 5 % noise and a perfect
model).  The model is simulated on a uniform grid and interpolated at the measured
times shifted by the run's time offset (Catmull-Rom, as calibration does).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..calibrate._residuals import catmull_rom
from ..sim import SolverSettings, channels as simulate_channels
from ._drive import bind_drive
from ._library import apply_model_changes


class RunKernel(eqx.Module):
    """One run ready for the compiled residual (S streams of channels sharing their sample times).

    Attributes:
        model: the candidate model of this run (case parameters set, wave drive bound).
        load: its wave load (None: calm water); q0: (nbody, 6) start offset.
        t, y, a: per stream (n_s,) sample times [s], (C_s, n_s) values [SI] and residual weights.
        p_initial, p_scale: (P,) start values and linear scales of the fitted parameters [SI].
        channels, streams, names and log (per fitted parameter: its name, log transform or linear),
        duration, grid_n, grid_dt, settings: static.  Start values are leaves, not static, so fits
        from other starts share the compiled solve.
    """

    model: object
    load: object
    q0: jnp.ndarray
    t: tuple
    y: tuple
    a: tuple
    p_initial: jnp.ndarray
    p_scale: jnp.ndarray
    channels: tuple = eqx.field(static=True)
    streams: tuple = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    log: tuple = eqx.field(static=True)
    duration: float = eqx.field(static=True)
    grid_n: int = eqx.field(static=True)
    grid_dt: float = eqx.field(static=True)
    settings: SolverSettings = eqx.field(static=True)


def realised_model(u, kernel: RunKernel):
    """The run's model at the unconstrained vector ``u``: parameters set, model changes applied (traceable)."""
    from ..model import set_parameters

    values = {name: (kernel.p_initial[i] * jnp.exp(u[i]) if log else kernel.p_initial[i] + kernel.p_scale[i] * u[i])
              for i, (name, log) in enumerate(zip(kernel.names, kernel.log))}
    return apply_model_changes(set_parameters(kernel.model, values))


def simulate_kernel(u, kernel: RunKernel, adjoint: str | None = None):
    """Simulated channels on the grid (C, grid_n) and the solver result code."""
    settings = kernel.settings if adjoint is None else dataclasses.replace(kernel.settings, adjoint=adjoint)
    grid = jnp.minimum(jnp.arange(kernel.grid_n) * kernel.grid_dt, kernel.duration)
    out, result = simulate_channels(realised_model(u, kernel), kernel.load, grid, grid, duration=kernel.duration,
                                    settings=settings, q0=kernel.q0)
    return jnp.stack([out[c] for c in kernel.channels]), result


def predict(sim, tau, kernel: RunKernel) -> tuple:
    """Model values at the measured times minus the offset, per stream (C_s, n_s)."""
    return tuple(catmull_rom(sim[jnp.asarray(idx)], (kernel.t[s] - tau) / kernel.grid_dt)
                 for s, idx in enumerate(kernel.streams))


def residual(sim, tau, kernel: RunKernel):
    pred = predict(sim, tau, kernel)
    return jnp.concatenate([(kernel.a[s] * (pred[s] - kernel.y[s])).ravel() for s in range(len(kernel.streams))])


@eqx.filter_jit
def kernel_sensitivity(u, basis, kernel: RunKernel):
    """(grid simulation (C, G), its derivative along the m columns of ``basis`` (C, G, m), result code).

    Forward mode along the columns of ``basis`` (P, m) only.  The time offset does not enter
    the simulation, so one sensitivity serves every offset (:func:`residual_jacobian`).
    """
    def sim_along(c):
        s, result = simulate_kernel(u + basis @ c, kernel, adjoint="forward")
        return s, (s, result)

    dsim, (sim, result) = jax.jacfwd(sim_along, has_aux=True)(jnp.zeros(basis.shape[1]))
    return sim, dsim, result


@eqx.filter_jit
def residual_jacobian(sim, dsim, tau, kernel: RunKernel):
    """(residuals, d r / d u @ basis (n, m), d r / d tau (n,)) from a sensitivity (cheap: interpolation only)."""
    r = residual(sim, tau, kernel)

    def column(d):
        return jax.jvp(lambda x: residual(x, tau, kernel), (sim,), (d,))[1]

    ju = jax.vmap(column, in_axes=-1, out_axes=-1)(dsim)
    jt = jax.jvp(lambda tt: residual(sim, tt, kernel), (tau,), (jnp.ones_like(tau),))[1]
    return r, ju, jt


def build_kernel(prep, model, load, drive, params, total_channels: int, all_channels, *, grid_rate: float = 200.0,
                 settings: SolverSettings | None = None) -> RunKernel:
    """The :class:`RunKernel` of a prepared run (:func:`fpvjax.calibrate._data.prepare_run`).

    Every channel of ``all_channels`` (all the model produces) is simulated; those the run does
    not fit get zero weight.  So the compiled residual depends on the model and the record
    length only, not on which channels a run happens to fit.
    """
    axes = {}
    for c in all_channels:
        if c in prep.t:
            axes[c] = prep.t[c]
        elif c in prep.run.channels:
            axes[c] = prep.run.channel(c)[0]
    for c in all_channels:
        if c not in axes:
            kin = "tension" if c.endswith("_tension") else "motion"
            same = [axes[o] for o in axes if (o.endswith("_tension")) == (kin == "tension")]
            if not same:
                raise ValueError(f"run {prep.label!r} has no {kin} channel to place {c!r} on. Suggested solution: "
                                 "give runs that record at least one motion and one tension channel, or pass channels=.")
            axes[c] = same[0]
    streams: dict = {}
    for c in all_channels:
        streams.setdefault((axes[c].size, float(axes[c][0]), float(axes[c][-1])), []).append(c)
    order = [c for chans in streams.values() for c in chans]
    index = {c: i for i, c in enumerate(order)}
    t, y, a = [], [], []
    for chans in streams.values():
        t.append(jnp.asarray(axes[chans[0]]))
        ys, ws = [], []
        for c in chans:
            if c in prep.channels:
                ys.append(prep.y[c])
                ws.append(prep.mask[c] / prep.scale[c] * math.sqrt(1.0 / (prep.mask[c].sum() * total_channels)))
            else:
                ys.append(np.zeros(axes[c].size))
                ws.append(np.zeros(axes[c].size))
        y.append(jnp.asarray(np.stack(ys)))
        a.append(jnp.asarray(np.stack(ws)))
    grid_n = int(math.floor(prep.duration * grid_rate + 1e-9)) + 1
    return RunKernel(model=bind_drive(model, drive), load=load, q0=jnp.asarray(prep.q0), t=tuple(t), y=tuple(y), a=tuple(a),
                     channels=tuple(order), streams=tuple(tuple(index[c] for c in chans) for chans in streams.values()),
                     p_initial=jnp.asarray([p.initial for p in params], dtype=float),
                     p_scale=jnp.asarray([p.scale for p in params], dtype=float),
                     names=tuple(p.name for p in params), log=tuple(p.transform == "log" for p in params),
                     duration=float((grid_n - 1) / grid_rate), grid_n=grid_n, grid_dt=1.0 / grid_rate,
                     settings=settings or SolverSettings())
