"""Where a calibration's records are rounded coarser than their noise: the channels, their noise, the kernels' arrays.

The physics and the estimator are in :mod:`fpvjax.fit._rounding`; this module applies them to a
:class:`~._problem.CalibrationProblem` after a first fit (:func:`fpvjax.calibrate.calibrate`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..fit._rounding import DITHERED, expected_rounding, rounding_noise
from ._noise import quantisation_step


def _on_lattice(problem, group, runs):
    """(run position j in the group, stream s, channel position ci, prepared run, channel, step q) of every fitted
    channel of one group whose record sits on a lattice (:func:`~._noise.quantisation_step`)."""
    for j, k in enumerate(runs):
        prep = problem.preps[k]
        for s, idx in enumerate(group.streams):
            for ci, c in enumerate(idx):
                name = group.channels[c]
                q = quantisation_step(prep.y[name][prep.mask[name]])
                if q:
                    yield j, s, ci, prep, name, q


def quantised_channels(problem) -> list[tuple[str, str]]:
    """(run, channel) of every fitted channel of ``problem`` whose record sits on a lattice (a rounding stage may
    follow the first fit: :func:`model_rounding` decides, from the fit's residual, which of them it models)."""
    return [(prep.label, name) for group, runs in zip(problem.groups, problem.group_runs)
            for _, _, _, prep, name, _ in _on_lattice(problem, group, runs)]


def model_rounding(problem, predictions: dict) -> list[dict]:
    """Model the rounding of every channel of ``problem`` recorded in steps coarser than its noise.

    For each channel whose record sits on a lattice (:func:`~._noise.quantisation_step`), the noise under the
    rounding is estimated by interval maximum likelihood given ``predictions`` (a fit's, {run: {channel: (t, x)}});
    where it is below :data:`~fpvjax.fit._rounding.DITHERED` steps the residual then compares the expected
    recorded value.  Sets ``problem.rounding`` and returns it: one entry per rounded channel (run, channel, step,
    noise sigma, relative noise, modelled); the compiled programs are reused (same shapes).
    """
    found = []
    for gi, (group, runs) in enumerate(zip(problem.groups, problem.group_runs)):
        steps = [np.array(x) for x in group.runs.round_step]
        noise = [np.array(x) for x in group.runs.round_noise]
        for j, s, ci, prep, name, q in _on_lattice(problem, group, runs):
            if name not in predictions.get(prep.label, {}):
                continue
            m = prep.mask[name]
            sigma = rounding_noise(prep.y[name][m], predictions[prep.label][name][1][m], q)
            rel = sigma / q
            modelled = bool(np.isfinite(rel) and rel < DITHERED)
            steps[s][j, ci, 0], noise[s][j, ci, 0] = (q, rel) if modelled else (0.0, 0.0)
            found.append({"run": prep.label, "channel": name, "step": q, "noise_sigma": sigma,
                          "relative_noise": rel, "modelled": modelled})
        runs_new = eqx.tree_at(lambda r: (r.round_step, r.round_noise), group.runs,
                               (tuple(jnp.asarray(x) for x in steps), tuple(jnp.asarray(x) for x in noise)))
        problem.groups[gi] = eqx.tree_at(lambda g: g.runs, group, runs_new)
    problem.rounding = found
    return found


def rounding_slopes(problem, predictions: dict) -> np.ndarray:
    """Per residual row of ``problem``, the slope of what its residual compares with respect to the model value there:
    :math:`\\partial E[y \\mid x] / \\partial x` at the ``predictions`` ({run: {channel: (t, x)}}) on a time-loss row of
    a channel whose rounding is modelled, 1 on every other row.  A Jacobian of the residuals without the rounding,
    its rows scaled by these, is the Jacobian with it (to first order: the offsets' projection aside)."""
    import jax

    parts = []
    for group, runs in zip(problem.groups, problem.group_runs):
        for kind, _ in group.losses:
            for s, idx in enumerate(group.streams):
                if kind != "time":
                    width = group.spec_cfg[s][2] if kind == "spectral" else 2
                    parts.append(np.ones(len(runs) * len(idx) * width))
                    continue
                step, noise = np.asarray(group.runs.round_step[s]), np.asarray(group.runs.round_noise[s])
                rows = np.ones((len(runs), len(idx), group.runs.t[s].shape[-1]))
                for j, k in enumerate(runs):
                    for ci, c in enumerate(idx):
                        name = group.channels[c]
                        if step[j, ci, 0] > 0 and noise[j, ci, 0] < DITHERED and name in predictions.get(problem.labels[k], {}):
                            x = jnp.asarray(predictions[problem.labels[k]][name][1])[None, :]
                            _, dx = jax.jvp(lambda v, j=j, ci=ci: expected_rounding(v, jnp.asarray(step[j, ci])[None],
                                                                                    jnp.asarray(noise[j, ci])[None]),
                                            (x,), (jnp.ones_like(x),))
                            rows[j, ci] = np.asarray(dx)[0]
                parts.append(rows.ravel())
    return np.concatenate(parts)
