r"""Does the description hold? The learned correction's named terms, simulated on their own.

The regression names what the learned correction learned (:mod:`._regress`, :mod:`._learned_ropes`),
but a term that fits the learned force need not reproduce the records. A term the records hardly
see (a steady heave force only sinks the floats, and the motions are zeroed at the static
equilibrium) can carry a large share of the learned force and none of its gain, while the part the
regression left out carries all of it. So the terms the summary names are put into the model as a
force element of their own, fixed at their regressed coefficients, and the held-out error is taken
with them in place of the learned correction. The description *holds* when it closes at least
:data:`HOLDS` of the gap the learned correction closed; otherwise nothing is named ("the named terms
alone close 3 % of the gap, the learned correction 57 %: the missing effect is not identified").

A description that holds can still carry a term the records do not see: the regression splits the
learned force into terms by their share of it, not by what the records respond to. So each named term
is also dropped in turn; a term without which the others still close all but :data:`SEEN` of the
description's closure is reported as not seen by the records, and is not named (the wind's truth has no
heave, but a steady heave force of 0.4 mN per float only sinks the floats, which the zeroed motion
channels cannot see).

:class:`FloatTerms` carries the per-float generic terms (one coefficient per kind and DOF, the same for
every float, as the regression fits them); :class:`RopeTerms` the per-rope connector terms.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..model import ForceElement
from ..model._ropes import smooth_ramp
from ._drive import WaveDrive

__all__ = ["FLOAT_KINDS", "HOLDS", "LEARNED_MIN", "SEEN", "FloatTerms", "RopeTerms", "float_terms", "rope_terms", "term_parts"]

#: The description holds when it closes at least this fraction of the gap the learned correction closed: the same
#: 80 % as the R^2 the library must explain before it is named (a steady pitch moment standing in for a hysteretic
#: rope damping closed 48 % of the gap where the learned correction closed 67 %).
HOLDS = 0.8
#: The named terms are checked (and can be named) only when the learned correction itself closed at least this
#: fraction of the gap: a correction that closed 6 % has not learned the missing effect, and terms that reproduce it
#: would describe a fraction of it (a steady surge force standing in for a sum-frequency load).
LEARNED_MIN = 0.5
#: A named term is seen by the records when dropping it loses at least this fraction of the description's closure.
SEEN = 0.05
#: The per-float generic kinds, in the order of :class:`FloatTerms`'s coefficient rows.
FLOAT_KINDS = ("constant", "x", "v", "v|v|", "x^3", "tanh(v/v0)", "u_x u_z")
_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


class FloatTerms(ForceElement):
    """Generic per-float loads: F_ij = sum_k c_kj column_k(float i, DOF j) (:data:`FLOAT_KINDS`).

    Attributes: coef (K, 6) [SI]; q_ref (nb, 6) the base static equilibrium; v0 (6,) [m/s, rad/s]; drive.
    """

    coef: jnp.ndarray
    q_ref: jnp.ndarray
    v0: jnp.ndarray
    drive: WaveDrive | None = None

    def __call__(self, t, q, v, state, model):
        nb = model.n_bodies
        dq = q - self.q_ref
        u = self.drive.particle_velocity(t, nb) if self.drive is not None else jnp.zeros((nb, 3))
        uxuz = jnp.broadcast_to((u[:, 0] * u[:, 2])[:, None], (nb, 6))
        cols = (jnp.ones_like(v), dq, v, v * jnp.abs(v), dq**3, jnp.tanh(v / self.v0), uxuz)
        return sum(c[None, :] * col for c, col in zip(self.coef, cols)), None


class RopeTerms(ForceElement):
    """Per-rope extra tension dT_r = sum_k c_kr column_k(rope r) (:data:`fpvjax.discover._learned_ropes.ROPE_KINDS`),
    along the rope on both floats and in the rope's tension channel. Attributes: coef (K, nr) [SI]; v0 [m/s];
    ramp_ref (nr,) [m]: the extension column's value at the static equilibrium, taken off while taut
    (:func:`fpvjax.discover._learned_ropes.rope_columns`)."""

    coef: jnp.ndarray
    v0: jnp.ndarray
    ramp_ref: jnp.ndarray | float = 0.0

    def _parts(self, q, v, model):
        from ._learned_ropes import rope_state

        ropes, x, rate, tension, taut, unit, ra, rb = rope_state(q, v, model)
        cols = (taut, smooth_ramp(x, ropes.smoothing) - self.ramp_ref * taut, rate * taut,
                tension * jnp.tanh(rate / self.v0), 1.0 - taut)
        return ropes, tension, sum(c * col for c, col in zip(self.coef, cols)), unit, ra, rb

    def __call__(self, t, q, v, state, model):
        ropes, _, dt, unit, ra, rb = self._parts(q, v, model)
        return ropes.end_loads(dt[:, None] * unit, ra, rb, model.n_bodies), None

    def outputs(self, t, q, v, state, model):
        ropes, tension, dt, *_ = self._parts(q, v, model)
        return {f"{n}_tension": (tension + dt)[i] for i, n in enumerate(ropes.rope_names)}


def float_terms(terms, q_ref, v0) -> FloatTerms:
    """The element of the generic terms ``terms`` ([{"kind", "dof", "value"}], :func:`._regress.name_force`)."""
    coef = np.zeros((len(FLOAT_KINDS), 6))
    for t in terms:
        coef[FLOAT_KINDS.index(t["kind"]), _DOFS.index(t["dof"])] += t["value"]
    return FloatTerms(name="described", coef=jnp.asarray(coef), q_ref=jnp.asarray(q_ref), v0=jnp.asarray(v0))


def rope_terms(terms, n_ropes: int, v0: float, ramp_ref=0.0) -> RopeTerms:
    """The element of the rope terms ``terms`` ([{"kind", "per_rope"}], :func:`._learned_ropes.name_tension`);
    ``ramp_ref`` as :func:`._learned_ropes.rope_columns` took it."""
    from ._learned_ropes import ROPE_KINDS

    coef = np.zeros((len(ROPE_KINDS), n_ropes))
    for t in terms:
        coef[list(ROPE_KINDS).index(t["kind"])] += np.asarray(t["per_rope"])
    return RopeTerms(name="described.ropes", coef=jnp.asarray(coef), v0=jnp.asarray(float(v0)),
                     ramp_ref=jnp.asarray(ramp_ref, dtype=float))


@eqx.filter_jit
def _simulation(u, kernel, elements):
    from ..sim._pure import channels_from_states, default_max_steps, solve, start_state
    from ._forward import realised_model

    model = realised_model(u, kernel).with_forces(*elements)
    y0, q_static = start_state(model, kernel.q0)
    grid = jnp.minimum(jnp.arange(kernel.grid_n) * kernel.grid_dt, kernel.duration)
    (ys,), result, _ = solve(model, kernel.load, y0, (grid,), kernel.duration, kernel.settings,
                             default_max_steps(kernel.duration, kernel.settings))
    out = channels_from_states(model, grid, ys, ys, q_static)
    return jnp.stack([out[c] for c in kernel.channels]), result


def described_heldout(problem, held, u, make) -> float:
    """Held-out error of the model at ``u`` with the elements ``make(drive)`` added, each run's offset refitted."""
    from ._fit import _offset_gauss_newton

    total = 0.0
    for k in problem.holdout_runs:
        sim, _ = _simulation(u, problem.kernels[k], tuple(make(problem.drives[k])))
        _, r = _offset_gauss_newton(sim, problem.tau(held.x, k), problem.kernels[k])
        total += float(jnp.sum(r * r))
    return math.sqrt(total) if problem.holdout_runs else math.nan


def bind(element, drive):
    """``element`` with its wave drive bound (a :class:`FloatTerms`), or as it is."""
    if isinstance(element, FloatTerms):
        return eqx.tree_at(lambda e: e.drive, element, drive, is_leaf=lambda x: x is None)
    return element


def v_scales(vs):
    """Per-DOF ``v0`` (6,) of the generic ``tanh(v/v0)`` term: a tenth of the velocity spread, averaged over runs."""
    return np.mean([0.1 * np.std(np.asarray(v), axis=(0, 1)) + 1e-12 for v in vs], axis=0)


def rate_scale(model, qs, vs):
    """``v0`` of the rope ``T tanh(v/v0)`` term, averaged over runs (:func:`._learned_ropes.rope_columns`)."""
    from ._learned_ropes import rope_signals

    return float(np.mean([0.1 * float(np.std(rope_signals(model, q, v)[1])) + 1e-12 for q, v in zip(qs, vs)]))


def term_parts(terms, closed_of) -> tuple[float, list[float]]:
    """The description's closure and each term's part in it: ``closed_of(all terms)`` and, per term, that minus
    ``closed_of(the others)`` (one simulation per term; none for a single term, whose part is the whole)."""
    closed = float(closed_of(terms))
    if len(terms) < 2:
        return closed, [closed] * len(terms)
    return closed, [closed - float(closed_of([u for j, u in enumerate(terms) if j != i])) for i in range(len(terms))]


def check_description(problem, held, u, terms, *, ropes: bool, q_ref, model, qs, vs, gap_of, gap: float) -> dict:
    """Simulate the named ``terms`` alone and each dropped in turn (module doc):
    ``{"terms": [words], "gap_closed", "holds", "parts": [per term], "unseen": [words]}``; nothing is simulated
    (``gap_closed`` NaN, ``learned_short``) when the learned correction closed less than :data:`LEARNED_MIN`.

    Args:
        terms: the named terms (per-float generic ones, or rope ones when ``ropes``); model, qs, vs: a trained
            model and the training runs' states (for the terms' ``v0``); gap_of: held-out error -> fraction of the
            gap closed; gap: the learned correction's own fraction.
    """
    words = [t["words"] for t in terms]
    if not terms or held is None or not gap >= LEARNED_MIN:
        return {"terms": words, "gap_closed": math.nan, "holds": False, "parts": [], "unseen": [],
                "learned_short": bool(terms and held is not None)}
    if ropes:
        from ._learned_ropes import static_ramp

        nr, v0 = len(model.element("ropes").rope_names), rate_scale(model, qs, vs)
        ramp_ref = static_ramp(model, q_ref)

        def element(some):
            return rope_terms(some, nr, v0, ramp_ref)
    else:
        v0 = v_scales(vs)

        def element(some):
            return float_terms(some, q_ref, v0)

    def closed_of(some):
        e = element(some)
        return gap_of(described_heldout(problem, held, u, lambda drive: (bind(e, drive),)))

    closed, parts = term_parts(terms, closed_of)
    holds = bool(gap > 0 and closed >= HOLDS * gap)
    unseen = [w for w, p in zip(words, parts) if holds and p < SEEN * closed]
    return {"terms": words, "gap_closed": closed, "holds": holds, "parts": parts, "unseen": unseen}


def description_sentence(d: dict, gap: float) -> str:
    """The summary's sentence on the check (empty when nothing was named)."""
    if d.get("learned_short"):
        return (f" The learned correction closes {100 * gap:.0f} % of the gap, less than {100 * LEARNED_MIN:.0f} %: it has "
                f"not learned the missing effect, so its terms are not named and the missing effect is not identified.")
    if not d["terms"] or not math.isfinite(d["gap_closed"]):
        return ""
    if d["holds"]:
        text = f" Simulated alone, the named terms close {100 * d['gap_closed']:.0f} % of the gap."
        if d.get("unseen"):
            text += (f" The records do not see {' or '.join(d['unseen'])} (the others close as much without it), "
                     f"so it is not named.")
        return text
    return (f" Simulated alone, the named terms close {100 * d['gap_closed']:.0f} % of the gap (the learned correction "
            f"{100 * gap:.0f} %), so they do not describe it: the missing effect is not identified.")
