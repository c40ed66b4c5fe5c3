r"""Beyond the library, fitted directly: the generic terms chosen one at a time through the simulation.

The learned network must learn a load before its regression can name it, and within its training
steps it does not learn every kind: on a sum-frequency surge force :math:`c\,\rho A\,u_x u_z` it
closed 6 % of the held-out gap after 40 steps. The generic terms themselves
(:data:`~._described.FLOAT_KINDS` in each DOF, one coefficient each, the same for every float:
:class:`~._described.FloatTerms`) can be fitted to the records directly. They are linear in their
coefficients, and for the small loads sought here the records are nearly linear in them too,

.. math:: r(c) \approx r_0 + J\,c,

with :math:`J` the forward-mode sensitivity of every training run's residual (at the current fit and
time offsets) to every coefficient: one tangent per kind and DOF, 42 per run. Terms are then added
one at a time (forward selection): the one that lowers the training misfit most among those whose
coefficients, refitted on each training run alone, keep one sign and agree within
:data:`~._regress.RUN_SPREAD` in every run (a physical load has one value in every run); selection
stops when the best such term lowers the misfit by less than :data:`MIN_DROP` of the training gap to
the noise floor, or at :data:`MAX_TERMS`. The chosen terms, simulated (not linearised), are then
judged on the held-out runs like the learned parts (:func:`fpvjax.discover.learned_correction`).
On the sum-frequency truth the first term is the surge :math:`u_x u_z` term at 1.11 N/(m/s)^2
(the truth's :math:`c\,\rho A` is 1.13) and the next lowers the misfit by 0.2 % of the gap.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..fit._kernel import residual
from ._described import _DOFS, FLOAT_KINDS, FloatTerms, _simulation, bind
from ._regress import RUN_SPREAD, describe_term

__all__ = ["MAX_TERMS", "MIN_DROP", "direct_terms", "select_terms"]

#: A term is added only while it lowers the training misfit by at least this fraction of its gap to the noise floor.
MIN_DROP = 0.05
#: At most this many terms are chosen.
MAX_TERMS = 4


def select_terms(jacobians, residuals, floor_rss: float, *, min_drop: float = MIN_DROP, max_terms: int = MAX_TERMS,
                 spread: float = RUN_SPREAD):
    """Forward selection of columns (module doc).

    Args:
        jacobians, residuals: per training run J_i (n_i, K) and r_i (n_i,).
        floor_rss: the training misfit (sum of squares) the noise alone would leave.
    Returns ``(chosen column indices, joint coefficients (len chosen,), per-run coefficients [(len chosen,)],
    misfits [rss before, after each term])``.
    """
    J, r = np.concatenate(jacobians), np.concatenate(residuals)
    norm = np.linalg.norm(J, axis=0)
    usable = np.flatnonzero(norm > 1e-12 * max(float(norm.max()), 1e-300))
    rss = [float(r @ r)]
    gap = rss[0] - floor_rss
    chosen, coef, per_run = [], np.zeros(0), []

    def fit(cols):
        return np.linalg.lstsq(J[:, cols] / norm[cols], -r, rcond=None)[0] / norm[cols]

    def runs_agree(cols, joint):
        values = [np.linalg.lstsq(Ji[:, cols], -ri, rcond=None)[0] for Ji, ri in zip(jacobians, residuals)]
        ok = len(values) < 2 or all(bool(np.all((np.sign(v) == np.sign(joint)) & (np.abs(v - joint) <= spread * np.abs(joint))))
                                    for v in values)
        return ok, values

    while len(chosen) < max_terms and gap > 0:
        trials = []
        for j in usable:
            if j in chosen:
                continue
            cols = chosen + [int(j)]
            c = fit(cols)
            res = r + J[:, cols] @ c
            trials.append((float(res @ res), cols, c))
        for value, cols, c in sorted(trials, key=lambda x: x[0]):
            if rss[-1] - value < min_drop * gap:
                return chosen, coef, per_run, rss
            ok, values = runs_agree(cols, c)
            if ok:
                chosen, coef, per_run = cols, c, values
                rss.append(value)
                break
        else:
            break
    return chosen, coef, per_run, rss


def _coef_matrix(chosen, values):
    c = np.zeros(len(FLOAT_KINDS) * 6)
    c[list(chosen)] = values
    return c.reshape(len(FLOAT_KINDS), 6)


def _element(coef, drive, q_ref, v0):
    return bind(FloatTerms(name="described", coef=coef, q_ref=jnp.asarray(q_ref), v0=jnp.asarray(v0)), drive)


@eqx.filter_jit
def _sensitivity(u, kernel, tau, drive, q_ref, v0):
    """(J (n, K, 6) of the run's residual to every generic coefficient, the residual (n,) at zero), one pass."""
    def residual_of(coef):
        sim, _ = _simulation(u, kernel, (_element(coef, drive, q_ref, v0),))
        r = residual(sim, tau, kernel)
        return r, r

    return jax.jacfwd(residual_of, has_aux=True)(jnp.zeros((len(FLOAT_KINDS), 6)))


def direct_terms(problem, current, held, u, q_ref, v0, floor: float) -> dict:
    """The generic terms fitted directly (module doc): ``{"terms": [{"kind", "dof", "value", "per_run", "share",
    "consistent", "words"}], "misfit": [training rss before, after each term], "element": callable drive ->
    FloatTerms}``; ``floor`` is the held-out noise floor (an error: root of a sum of squares), scaled to the
    training runs by their number of residuals."""
    jacobians, residuals = [], []
    for k in problem.train_runs:
        kernel = problem.kernels[k]
        kernel = dataclasses.replace(kernel, settings=dataclasses.replace(kernel.settings, adjoint="forward"))
        jac, r0 = _sensitivity(u, kernel, problem.tau(current.x, k), problem.drives[k], q_ref, v0)
        residuals.append(np.asarray(r0))
        jacobians.append(np.asarray(jac).reshape(r0.size, -1))
    n_held = sum(np.size(r) for r in held.residuals.values()) if held is not None else 0
    n_train = sum(r.size for r in residuals)
    floor_rss = (floor**2 * n_train / n_held) if math.isfinite(floor) and n_held else 0.0
    chosen, coef, per_run, rss = select_terms(jacobians, residuals, floor_rss)
    terms = []
    for i, j in enumerate(chosen):
        kind, dof = FLOAT_KINDS[j // 6], j % 6
        terms.append({"kind": kind, "dof": _DOFS[dof], "value": float(coef[i]), "per_run": [float(v[i]) for v in per_run],
                      "share": (rss[i] - rss[i + 1]) / max(rss[0], 1e-300), "consistent": True,
                      "words": describe_term(kind, dof, float(coef[i]))})
    matrix = jnp.asarray(_coef_matrix(chosen, coef))
    return {"terms": terms, "misfit": rss, "element": lambda drive: _element(matrix, drive, q_ref, v0)}


def direct_part(problem, current, held, u, q_ref, floor: float, states) -> dict:
    """:func:`direct_terms` at the base model's own velocity scales, with the chosen terms simulated on the held-out
    runs: its dict plus ``after`` (held-out error with them), ``qs``, ``vs`` (the training runs' base states
    ``states`` [(q, v)], for the description check's ``v0``)."""
    from ._described import described_heldout, v_scales

    qs, vs = [q for q, _ in states], [v for _, v in states]
    out = direct_terms(problem, current, held, u, q_ref, v_scales(vs), floor)
    after = described_heldout(problem, held, u, lambda drive: (out["element"](drive),)) if out["terms"] else held.error
    return {**out, "after": after, "qs": qs, "vs": vs}
