"""Where a calibration's records are rounded coarser than their noise: the channels, their noise, the kernels' arrays.

The physics and the estimator are in :mod:`fpvjax.fit._rounding`; this module applies them to a
:class:`~._problem.CalibrationProblem` after a first fit (:func:`fpvjax.calibrate.calibrate`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..fit._rounding import DITHERED, rounding_noise
from ._noise import quantisation_step


def quantised_channels(problem) -> list[tuple[str, str]]:
    """(run, channel) of every fitted channel of ``problem`` whose record sits on a lattice (a rounding stage may
    follow the first fit: :func:`model_rounding` decides, from the fit's residual, which of them it models)."""
    out = []
    for group, runs in zip(problem.groups, problem.group_runs):
        for k in runs:
            prep = problem.preps[k]
            for idx in group.streams:
                for c in idx:
                    name = group.channels[c]
                    if quantisation_step(prep.y[name][prep.mask[name]]):
                        out.append((prep.label, name))
    return out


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
        for j, k in enumerate(runs):
            prep = problem.preps[k]
            for s, idx in enumerate(group.streams):
                for ci, c in enumerate(idx):
                    name = group.channels[c]
                    m = prep.mask[name]
                    q = quantisation_step(prep.y[name][m])
                    if not q or name not in predictions.get(prep.label, {}):
                        continue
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
