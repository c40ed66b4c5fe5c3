r"""The calibration residual in JAX: simulate a batch of runs, compare with the measured channels.

A :class:`Group` holds runs that share their shapes (simulated time, channel set,
samples per channel): their :class:`~fpvjax.fit.RunKernel` s are stacked and simulated
with ``jax.vmap`` in one compiled solve.  The time residual is the shared kernel's
(:mod:`fpvjax.fit._kernel`): for the fitted vector :math:`u` and the runs' time offsets
:math:`\tau_k`, the residual of run :math:`k`, channel :math:`c`, sample :math:`i` is

.. math::
    r_{kci} = a_{kci}\,\bigl(\hat x_{kc}(t_{kci} - \tau_k) - y_{kci}\bigr),
    \qquad a_{kci} = \frac{m_{kci}}{s_{kc}} \sqrt{\frac{w_c}{N_{kc} W}},

with :math:`\hat x` the simulation on a uniform grid interpolated by Catmull-Rom
cubic convolution.  The default grid is 400 Hz: the floats' yaw carries rope-mode content
near 16 Hz, which a 200 Hz grid interpolates 12 % wrong (a normalised misfit of 0.014
on that channel in a noise-free surge decay, enough to bias a fit); at 400 Hz the
worst channel's misfit is 1e-4, at 800 Hz 1e-6; :math:`y` the measured value, :math:`m` the mask (finite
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

import equinox as eqx
import jax
import jax.numpy as jnp

from ..fit import RunKernel, best_offset, columns, map_runs, predict, sensitivity, simulate, stream_residuals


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
    """Runs simulated together (their shapes agree): R runs, C channels in S streams.

    Attributes:
        runs: the runs' :class:`~fpvjax.fit.RunKernel` s stacked leaf by leaf along axis 0
            (per stream t (R, n_s), y and a (R, C_s, n_s); a: the time residual's row weights, 0 masked).
        spec_end: per stream (R, C_s) index one past the spectral window; spec_ref: (R, C_s, K_s)
            measured amplitude spectra; spec_a: (R, C_s) row weights.
        stat_ref: per stream (R, C_s, 2) measured mean and standard deviation; stat_a: (R, C_s) weights.
        losses: (loss, weight) pairs (static); spec_cfg: per stream (n_window, nperseg, n_bins, rate [Hz])
            of the spectral loss (static).
    """

    runs: RunKernel
    spec_end: tuple
    spec_ref: tuple
    spec_a: tuple
    stat_ref: tuple
    stat_a: tuple
    losses: tuple = eqx.field(static=True)
    spec_cfg: tuple = eqx.field(static=True)

    @property
    def n_runs(self) -> int:
        return self.runs.q0.shape[0]

    @property
    def streams(self) -> tuple:
        return self.runs.streams

    @property
    def channels(self) -> tuple:
        return self.runs.channels


def simulate_group(u, group: Group, adjoint: str | None = None):
    """Simulated channels on the grid, (R, C, grid_n), and the solver result codes (R,)."""
    return map_runs(lambda uu, k: simulate(uu, k, adjoint), (u,), (group.runs,))


def predictions(sim, taus, group: Group) -> tuple:
    """Model values at the measured times shifted by the offsets: per stream (R, C_s, n_s)."""
    return jax.vmap(predict)(sim, taus, group.runs)


def residual_group(sim, taus, group: Group):
    """(flat residual vector, predictions per stream) of a group: per loss, per stream, (R, C_s, n) flattened."""
    pred = predictions(sim, taus, group)
    time_rows = jax.vmap(stream_residuals)(pred, group.runs)
    parts = []
    for kind, weight in group.losses:
        root = jnp.sqrt(weight)
        for s in range(len(group.streams)):
            if kind == "time":
                parts.append((root * time_rows[s]).ravel())
            elif kind == "spectral":
                n_win, nperseg, n_bins, rate = group.spec_cfg[s]

                def amp(x, end, n_win=n_win, nperseg=nperseg, n_bins=n_bins, rate=rate):
                    return welch_amplitude(jax.lax.dynamic_slice(x, (end - n_win,), (n_win,)), nperseg, n_bins, rate)

                model_amp = jax.vmap(jax.vmap(amp))(pred[s], group.spec_end[s])
                parts.append(root * (group.spec_a[s][..., None] * (model_amp - group.spec_ref[s])).ravel())
            else:
                m = (group.runs.a[s] > 0).astype(pred[s].dtype)
                n = jnp.maximum(jnp.sum(m, axis=-1), 1.0)
                mean = jnp.sum(m * pred[s], axis=-1) / n
                std = jnp.sqrt(jnp.sum(m * (pred[s] - mean[..., None]) ** 2, axis=-1) / n + 1e-30)
                stats = jnp.stack([mean, std], axis=-1)
                parts.append(root * (group.stat_a[s][..., None] * (stats - group.stat_ref[s])).ravel())
    return jnp.concatenate(parts), pred


def best_offsets(sim, group: Group, limit: float, n_grid: int):
    r"""Each run's time offset minimising its time misfit over :math:`[-\text{limit}, \text{limit}]`, (R,)
    (:func:`fpvjax.fit.best_offset`: a grid, then Gauss-Newton on the interpolation; no solve)."""
    # Run after run (lax.map): under vmap the runs' batched sample times make every interpolation gather a batched
    # one, which runs about ten times slower on a CPU.
    return jax.lax.map(lambda sk: best_offset(sk[0], sk[1], 0.0, limit, n_grid), (sim, group.runs))


def _profiled(sim, taus, group: Group, profile):
    """The offsets to use: ``taus``, or with ``profile = (limit, n_grid, on)`` and ``on`` true each run's best."""
    if profile is None:
        return taus
    limit, n_grid, on = profile
    return jax.lax.cond(on, lambda: best_offsets(sim, group, limit, n_grid).astype(taus.dtype), lambda: taus)


@eqx.filter_jit
def group_forward(u, taus, group: Group, profile=None):
    """(residuals, predictions, result codes, offsets) of a group.

    ``profile``: None (the offsets ``taus`` as given) or ``(limit, n_grid, on)``: where ``on`` (a traced
    boolean, so one program serves both) is true, each run's offset is replaced by its best value for
    this simulation (:func:`best_offsets`, variable projection).
    """
    sim, result = simulate_group(u, group)
    taus = _profiled(sim, taus, group, profile)
    r, pred = residual_group(sim, taus, group)
    return r, pred, result, taus


@eqx.filter_jit
def group_jacobian(u, taus, group: Group, profile=None):
    """(residuals, d r/d u, d r/d taus, predictions, result codes, offsets); ``profile`` as in :func:`group_forward`.

    The simulation is differentiated in forward mode (one tangent per fitted parameter,
    :func:`fpvjax.fit.sensitivity`); the offsets enter only the interpolation, so their columns
    cost no extra solve.  With ``profile`` the Jacobian is the full one at the best offsets (the
    optimiser projects the offset columns out).
    """
    basis = jnp.eye(u.shape[0])
    s, dsim, result = map_runs(sensitivity, (u, basis), (group.runs,))
    taus = _profiled(s, taus, group, profile)
    r, pred = residual_group(s, taus, group)
    ju = columns(lambda x: residual_group(x, taus, group)[0], s, dsim)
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
