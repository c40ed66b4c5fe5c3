r"""The discovery forward map: one model holding every candidate at its neutral value.

Every candidate effect of a discovery sits in one *candidate model* at its neutral
value (zero force, model unchanged), so that fitting any subset of candidate
parameters, jointly with the base parameters, runs the same compiled solve: no
recompilation per candidate, and the sensitivity of the data to every candidate
comes out of one forward-mode Jacobian at the base optimum (the linearised screening
of :mod:`._workflow`).

Each run is a :class:`fpvjax.fit.RunKernel`, the residual kernel calibration uses too
(:mod:`fpvjax.fit._kernel`): per run :math:`k`, channel :math:`c`, sample :math:`i`,
:math:`r_{kci} = a_{kci}(\hat x_{kc}(t_{kci} - \tau_k) - y_{kci})` with
:math:`a = m / s_c \sqrt{1/(N_{kc} C_{tot})}` (mask, channel spread, usable samples, channel
count over all runs), so :math:`\sum r^2` is the mean normalised squared error and
:math:`\sqrt{\sum r^2}` the normalised RMS error (0.05 for 5 % noise and a perfect
model).  The fitted vector maps to values by calibration's transforms
(:class:`fpvjax.fit.ParameterMap`), and the library's model changes
(:func:`._library.apply_model_changes`) are applied after the parameters are set.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..fit import DEFAULT_GRID_RATE, ParameterMap, RunKernel, predict, realised_model, residual, residual_jacobian, sensitivity
from ..sim import SolverSettings
from ._drive import bind_drive
from ._library import apply_model_changes

__all__ = ["RunKernel", "build_kernel", "kernel_sensitivity", "predict", "realised_model", "residual", "residual_jacobian"]

#: The sensitivity of one run's simulation along the columns of a basis (compiled): see :func:`fpvjax.fit.sensitivity`.
kernel_sensitivity = eqx.filter_jit(sensitivity)
residual_jacobian = eqx.filter_jit(residual_jacobian)


def build_kernel(prep, model, load, drive, params, total_channels: int, all_channels, *, grid_rate: float = DEFAULT_GRID_RATE,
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
                     params=ParameterMap.of(params), channels=tuple(order),
                     streams=tuple(tuple(index[c] for c in chans) for chans in streams.values()),
                     duration=float((grid_n - 1) / grid_rate), grid_n=grid_n, grid_dt=1.0 / grid_rate,
                     settings=settings or SolverSettings(), model_changes=apply_model_changes)
