r"""The calibration residual in JAX: simulate a batch of runs, compare with the measured channels.

A :class:`Group` holds runs that share their shapes (simulated time, channel set,
samples per channel): their models are stacked and simulated with ``jax.vmap`` in one
compiled solve.  For the fitted vector :math:`u` (parameters) and the runs' time
offsets :math:`\tau_k`, the residual of run :math:`k`, channel :math:`c`, sample
:math:`i` is

.. math::
    r_{kci} = a_{kci}\,\bigl(\hat x_{kc}(t_{kci} - \tau_k) - y_{kci}\bigr),
    \qquad a_{kci} = \frac{m_{kci}}{s_{kc}} \sqrt{\frac{w_c}{N_{kc} W}},

with :math:`\hat x` the simulation on a uniform grid interpolated by Catmull-Rom
cubic convolution (Keys 1981, :math:`a = -1/2`; :math:`O(h^3)`, :math:`C^1` in
:math:`\tau`).  The default grid is 400 Hz: the floats' yaw carries rope-mode content
near 16 Hz, which a 200 Hz grid interpolates 12 % wrong (a normalised misfit of 0.014
on that channel in a noise-free surge decay, enough to bias a fit); at 400 Hz the
worst channel's misfit is 1e-4, at 800 Hz 1e-6, :math:`y` the measured value, :math:`m` the mask (finite
sample inside the window), :math:`s` the channel's spread, :math:`w_c` its weight,
:math:`N` its usable samples and :math:`W` the sum of the weights, so that
:math:`\sum r^2` is the weighted mean over channels of the normalised mean squared
error (0.0025 for 5 % noise and a perfect model).

The spectral residual compares Welch amplitude spectra
:math:`A(f_j) = \sqrt{S(f_j)\,\Delta f}` (Hann, 50 % overlap, segments of a quarter of
the window, mean removed, bins up to ``max_frequency``) of the last ``n_window``
samples of each channel's window, normalised like the time residual; the statistics
residual compares the mean and the standard deviation in the window.  Both ignore
the time offset.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp

from ..sim import SolverSettings, channels as simulate_channels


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


def welch_amplitude(x, nperseg: int, n_bins: int, rate: float):
    """Welch amplitude spectrum :math:`\\sqrt{S \\Delta f}` (bins 1..n_bins) of ``x`` (n,) sampled at ``rate`` [Hz]."""
    n = x.shape[0]
    hop = max(1, nperseg // 2)
    nseg = 1 + (n - nperseg) // hop
    idx = jnp.arange(nseg)[:, None] * hop + jnp.arange(nperseg)[None, :]
    seg = x[idx]
    seg = seg - jnp.mean(seg, axis=1, keepdims=True)
    window = 0.5 - 0.5 * jnp.cos(2 * jnp.pi * jnp.arange(nperseg) / nperseg)
    spec = jnp.fft.rfft(seg * window, axis=1)[:, 1 : n_bins + 1]
    power = jnp.mean(spec.real**2 + spec.imag**2, axis=0) * 2.0 / (rate * jnp.sum(window**2))
    return jnp.sqrt(power * rate / nperseg + 1e-30)


class Group(eqx.Module):
    """Runs simulated together (their shapes agree).  R runs, C channels in S streams.

    A stream is the channels that share their sample times (motions at 120 Hz, tensions at
    50 Hz), so that the interpolation and the spectra are done once per stream.

    Attributes:
        model: the runs' models stacked leaf by leaf along axis 0 (one run: its model).
        load: the runs' wave loads stacked (None: calm water).
        q0: (R, nbody, 6) start offsets [m, rad].
        t: per stream (R, n_s) sample times [s]; y, a: per stream (R, C_s, n_s) values [SI] and
            row weights of the time residual (0: masked).
        spec_end: per stream (R, C_s) index one past the spectral window; spec_ref: (R, C_s, K_s)
            measured amplitude spectra; spec_a: (R, C_s) row weights.
        stat_ref: per stream (R, C_s, 2) measured mean and standard deviation; stat_a: (R, C_s) weights.
        channels: simulated channel names (static); streams: per stream the indices into ``channels``.
        params, losses: fit parameters and (loss, weight) pairs (static).
        duration, grid_n, grid_dt: simulated time [s], grid size and step [s] (static).
        spec_cfg: per stream (n_window, nperseg, n_bins, rate [Hz]) of the spectral loss (static).
        settings: solver settings (static).
    """

    model: object
    load: object
    q0: jnp.ndarray
    t: tuple
    y: tuple
    a: tuple
    spec_end: tuple
    spec_ref: tuple
    spec_a: tuple
    stat_ref: tuple
    stat_a: tuple
    channels: tuple = eqx.field(static=True)
    streams: tuple = eqx.field(static=True)
    params: tuple = eqx.field(static=True)
    losses: tuple = eqx.field(static=True)
    duration: float = eqx.field(static=True)
    grid_n: int = eqx.field(static=True)
    grid_dt: float = eqx.field(static=True)
    spec_cfg: tuple = eqx.field(static=True)
    settings: SolverSettings = eqx.field(static=True)

    @property
    def n_runs(self) -> int:
        return self.q0.shape[0]


def physical_values(u, params) -> dict:
    """{name: value} of the fitted parameters for the unconstrained vector ``u`` (traceable)."""
    return {p.name: p.to_physical(u[k]) for k, p in enumerate(params)}


def simulate_group(u, group: Group, adjoint: str | None = None):
    """Simulated channels on the grid, (R, C, grid_n), and the solver result codes (R,)."""
    from ..model import set_parameters

    settings = group.settings if adjoint is None else dataclasses.replace(group.settings, adjoint=adjoint)
    values = physical_values(u, group.params)
    grid = jnp.arange(group.grid_n) * group.grid_dt

    def one(model, load, q0):
        model = set_parameters(model, values)
        out, result = simulate_channels(model, load, grid, grid, duration=group.duration, settings=settings, q0=q0)
        return jnp.stack([out[c] for c in group.channels]), result

    if group.n_runs == 1:  # no batching: a plain solve compiles and runs faster
        first = jax.tree.map(lambda x: x[0], (group.load, group.q0))
        sim, result = one(group.model, *first)
        return sim[None], jax.tree.map(lambda x: x[None], result)
    return jax.vmap(one)(group.model, group.load, group.q0)


def predictions(sim, taus, group: Group) -> tuple:
    """Model values at the measured times shifted by the offsets: per stream (R, C_s, n_s)."""
    out = []
    for s, idx in enumerate(group.streams):
        u = (group.t[s] - taus[:, None]) / group.grid_dt
        out.append(jax.vmap(catmull_rom)(sim[:, jnp.asarray(idx), :], u))
    return tuple(out)


def _time_part(pred, s: int, weight, group: Group):
    """Time-loss residual of stream ``s``, (R, C_s, n)."""
    return jnp.sqrt(weight) * (group.a[s] * (pred[s] - group.y[s]))


def residual_group(sim, taus, group: Group):
    """(flat residual vector, predictions per stream) of a group: per loss, per stream, (R, C_s, n) flattened."""
    pred = predictions(sim, taus, group)
    parts = []
    for kind, weight in group.losses:
        root = jnp.sqrt(weight)
        for s in range(len(group.streams)):
            if kind == "time":
                parts.append(_time_part(pred, s, weight, group).ravel())
            elif kind == "spectral":
                n_win, nperseg, n_bins, rate = group.spec_cfg[s]

                def amp(x, end, n_win=n_win, nperseg=nperseg, n_bins=n_bins, rate=rate):
                    return welch_amplitude(jax.lax.dynamic_slice(x, (end - n_win,), (n_win,)), nperseg, n_bins, rate)

                model_amp = jax.vmap(jax.vmap(amp))(pred[s], group.spec_end[s])
                parts.append(root * (group.spec_a[s][..., None] * (model_amp - group.spec_ref[s])).ravel())
            else:
                m = (group.a[s] > 0).astype(pred[s].dtype)
                n = jnp.maximum(jnp.sum(m, axis=-1), 1.0)
                mean = jnp.sum(m * pred[s], axis=-1) / n
                std = jnp.sqrt(jnp.sum(m * (pred[s] - mean[..., None]) ** 2, axis=-1) / n + 1e-30)
                stats = jnp.stack([mean, std], axis=-1)
                parts.append(root * (group.stat_a[s][..., None] * (stats - group.stat_ref[s])).ravel())
    return jnp.concatenate(parts), pred


def _time_rows(sim, taus, group: Group) -> list:
    """The time-loss residuals per (loss, stream), each (R, C_s, n): run k's rows depend on tau_k alone."""
    pred = predictions(sim, taus, group)
    return [_time_part(pred, s, weight, group) for kind, weight in group.losses if kind == "time"
            for s in range(len(group.streams))]


def _per_run(rows) -> jnp.ndarray:
    return sum(jnp.sum(x.reshape(x.shape[0], -1), axis=1) for x in rows)


def best_offsets(sim, group: Group, limit: float, n_grid: int, steps: int = 3):
    r"""Each run's time offset minimising its time misfit over :math:`[-\text{limit}, \text{limit}]`, (R,).

    A grid search (``n_grid`` points) finds the basin - the misfit is multimodal in the
    offset (the rope tensions ring at ~15 Hz) - and ``steps`` Gauss-Newton steps on the
    interpolation alone polish it; no simulation is repeated.
    """
    sim = jax.lax.stop_gradient(sim)
    R = sim.shape[0]
    grid = jnp.linspace(-limit, limit, n_grid)
    misfit = jax.vmap(lambda d: _per_run([x**2 for x in _time_rows(sim, jnp.full((R,), d), group)]))(grid)
    taus = grid[jnp.argmin(misfit, axis=0)]
    h = 2.0 * limit / max(n_grid - 1, 1)
    for _ in range(steps):
        rows, drows = jax.jvp(lambda tt: _time_rows(sim, tt, group), (taus,), (jnp.ones_like(taus),))
        g = _per_run([a * b for a, b in zip(rows, drows)])
        curv = _per_run([b * b for b in drows])
        taus = jnp.clip(taus - jnp.clip(g / jnp.maximum(curv, 1e-300), -h, h), -limit, limit)
    return taus


@eqx.filter_jit
def group_forward(u, taus, group: Group, profile=None):
    """(residuals, predictions, result codes, offsets) of a group.

    ``profile``: None (the offsets ``taus`` as given) or ``(limit, n_grid)``: each run's offset is
    replaced by its best value for this simulation (:func:`best_offsets`, variable projection).
    """
    sim, result = simulate_group(u, group)
    if profile is not None:
        taus = best_offsets(sim, group, *profile)
    r, pred = residual_group(sim, taus, group)
    return r, pred, result, taus


@eqx.filter_jit
def group_jacobian(u, taus, group: Group, profile=None):
    """(residuals, d r/d u, d r/d taus, predictions, result codes, offsets); ``profile`` as in :func:`group_forward`.

    The simulation is differentiated in forward mode (one tangent per fitted parameter,
    ``jax.jacfwd``); the offsets enter only the interpolation, so their columns cost no
    extra solve.  With ``profile`` the Jacobian is the full one at the best offsets (the
    optimiser projects the offset columns out).
    """
    def sim(x):
        s, result = simulate_group(x, group, adjoint="forward")
        return s, (s, result)

    dsim, (s, result) = jax.jacfwd(sim, has_aux=True)(u)
    if profile is not None:
        taus = best_offsets(s, group, *profile)
    r, pred = residual_group(s, taus, group)

    def column(d):
        return jax.jvp(lambda x: residual_group(x, taus, group)[0], (s,), (d,))[1]

    ju = jax.vmap(column, in_axes=-1, out_axes=-1)(dsim)
    jt = jax.jacfwd(lambda tt: residual_group(s, tt, group)[0])(taus)
    return r, ju, jt, pred, result, taus


@eqx.filter_jit
def group_value_and_grad(u, taus, group: Group):
    """(sum of squared residuals, d/du, d/dtaus, result codes) by reverse mode (checkpointed adjoint)."""
    def loss(x, tt):
        s, result = simulate_group(x, group)
        r, _ = residual_group(s, tt, group)
        return jnp.sum(r**2), result

    (value, result), (gu, gt) = jax.value_and_grad(loss, argnums=(0, 1), has_aux=True)(u, taus)
    return value, gu, gt, result
