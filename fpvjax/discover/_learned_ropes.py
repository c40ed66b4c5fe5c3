r"""Beyond the library, between the floats: a learned tension per connecting rope, and its naming.

The per-float learned force (:class:`fpvjax.discover.LearnedForce`) acts on each float from that
float's own state, so it cannot represent a connector's law. A rope-length error or a hysteretic
rope damping acts between two floats along the rope and changes the recorded rope tension itself,
which no force on the floats reproduces: the per-float network then finds the per-float load that
best mimics the records (a steady pitch moment and a negative pitch damping for a hysteresis).
This term is the connector's own correction, a small network shared by all ropes:

.. math:: \Delta T_r = S_T\,\mathrm{MLP}_\phi\bigl(e_r/e_s,\ \dot l_r/v_s,\ T_r/T_s,\ s(e_r),\ \epsilon_r\bigr)

for rope :math:`r`, with :math:`e_r` its extension beyond the unstretched length, :math:`\dot l_r`
its rate, :math:`T_r` the rope law's tension, :math:`s` the law's taut indicator and
:math:`\epsilon_r` the rope's one-hot index (a per-rope bias, so one rope's length error is
learnable); :math:`S_T` = 1 mN; the input scales are the standard deviations along the current
model's training trajectory. :math:`\Delta T_r` acts along the rope on both floats (as the rope's
own tension does) and is added to the rope's tension channel. The last layer starts at zero, so
the term starts exactly neutral.

What it learned is named by a sequentially thresholded least-squares regression per rope onto the
connector's own terms (:data:`ROPE_KINDS`), each with its physical reading: a constant extra tension
while taut is a rope shorter by :math:`\Delta T / k`; an extra tension proportional to the
extension, a stiffness error; to the rate while taut, an axial damping; to
:math:`T \tanh(\dot l / v_0)`, a hysteretic damping that raises the tension while the rope
stretches and lowers it as much while it relaxes. As for the per-float terms, a term is named
only if it holds with one value in every training run.

Two things make the per-rope coefficients of a *steady* term ill-posed, and both are taken out before
runs are compared. First, on a rope taut throughout, the extension is its static value plus a small
oscillation, so a constant column and the extension column are nearly collinear and each run's refit
splits a steady tension between them differently; the extension column is therefore taken about the
rope's static extension (:func:`rope_columns`), and a steady extra tension is the taut term's alone.
Second, the ropes and the mooring lines form a statically indeterminate network: an extra tension in
one rope shifts the floats a fraction of a micrometre, and that shift takes most of it back out of that
rope and puts it into the others. The records see only what is left, :math:`O\,c` (the change of every
rope's recorded tension at the static equilibrium per unit of each rope's coefficient,
:func:`steady_observation`); many per-rope coefficients share it (:math:`O` of the reference 3x2 array
has two singular values near 1, the rest under 0.16). So a steady term's runs are compared on
:math:`O\,c`, and it is named by the tension change the records see, not by which ropes carry it
(three ropes 0.05 mm short, 9.15 mN each, change the recorded tensions by at most 1.3 mN, spread over
sixteen ropes).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model import ForceElement
from ..model._ropes import smooth_ramp, smooth_step
from ._regress import RUN_SPREAD, _si, stlsq

__all__ = ["LearnedRopeTension", "ROPE_KINDS", "learned_rope_tension", "name_tension", "rope_columns", "rope_signals",
           "static_ramp", "steady_observation"]

#: Typical size of the learned extra tension [N].
TENSION_SCALE = 1e-3
#: The learned terms' output gains are exp(GAIN_RATE g) with g trained: one Adam step (about the learning rate,
#: 0.01) changes a gain by 10 %, so a term can reach a load several times its typical size within its training
#: steps, which its last layer alone (weights of order one) does not.
GAIN_RATE = 10.0
#: The connector's terms: kind -> (what it is, coefficient unit).
ROPE_KINDS = {
    "taut": ("a steady extra tension while taut", "N"),
    "extension": ("an extra rope stiffness", "N/m"),
    "rate": ("an axial rope damping", "N s/m"),
    "T tanh(v/v0)": ("a hysteretic rope damping", "-"),
    "slack": ("a steady tension while slack", "N"),
}


def rope_state(q, v, model):
    """(ropes element, extension, rate, law tension, taut indicator, unit vector, arms a, arms b) of every rope."""
    ropes = model.element("ropes")
    length, rate, unit, ra, rb = ropes._geometry(q, v, model)
    x = length - ropes.unstretched_length
    return ropes, x, rate, ropes._law(length, rate), smooth_step(x, ropes.smoothing), unit, ra, rb


class LearnedRopeTension(ForceElement):
    """The learned extra tension of every rope (module doc).

    Attributes: mlp; input_scale (3,) extension [m], rate [m/s], tension [N]; output_scale [N]; log_gain (trained:
    the output is scaled by output_scale exp(GAIN_RATE log_gain)).
    """

    mlp: eqx.nn.MLP
    input_scale: jnp.ndarray
    output_scale: jnp.ndarray
    log_gain: jnp.ndarray

    @property
    def scale(self):
        return self.output_scale * jnp.exp(GAIN_RATE * self.log_gain)

    def features(self, q, v, model):
        _, x, rate, tension, taut, unit, ra, rb = rope_state(q, v, model)
        z = jnp.stack([x, rate, tension], axis=1) / self.input_scale
        feats = jnp.concatenate([z, taut[:, None], jnp.eye(x.shape[0])], axis=1)
        return feats, tension, unit, ra, rb

    def raw(self, t, q, v, model):
        """The learned extra tension (nr,) [N]."""
        return jax.vmap(self.mlp)(self.features(q, v, model)[0])[:, 0] * self.scale

    def __call__(self, t, q, v, state, model):
        feats, _, unit, ra, rb = self.features(q, v, model)
        dt = jax.vmap(self.mlp)(feats)[:, 0] * self.scale
        return model.element("ropes").end_loads(dt[:, None] * unit, ra, rb, model.n_bodies), None

    def outputs(self, t, q, v, state, model):
        ropes = model.element("ropes")
        feats, tension, *_ = self.features(q, v, model)
        total = tension + jax.vmap(self.mlp)(feats)[:, 0] * self.scale
        return {f"{n}_tension": total[i] for i, n in enumerate(ropes.rope_names)}


def rope_signals(model, q, v):
    """(extension, rate, law tension, taut indicator), each (G, nr), of the model's ropes along states (G, nb, 6)."""
    def one(qq, vv):
        return rope_state(qq, vv, model)[1:5]

    return tuple(np.asarray(a) for a in jax.vmap(one)(q, v))


def learned_rope_tension(n_ropes: int, scales, *, width: int = 16, depth: int = 2, seed: int = 1) -> LearnedRopeTension:
    """A neutral learned rope tension (last layer zero) for ``n_ropes`` ropes, inputs divided by ``scales``
    (extension [m], rate [m/s], tension [N])."""
    mlp = eqx.nn.MLP(4 + n_ropes, 1, width, depth, activation=jnp.tanh, key=jax.random.PRNGKey(seed))
    last = mlp.layers[-1]
    mlp = eqx.tree_at(lambda m: (m.layers[-1].weight, m.layers[-1].bias), mlp,
                      (jnp.zeros_like(last.weight), jnp.zeros_like(last.bias)))
    return LearnedRopeTension(name="learned.ropes", mlp=mlp, input_scale=jnp.asarray(scales, dtype=float),
                              output_scale=jnp.asarray(TENSION_SCALE), log_gain=jnp.asarray(0.0))


def trajectory_scales(model, q, v):
    """Input scales (extension, rate, tension) from the ropes' signals along a trajectory: their standard deviations."""
    x, rate, tension, _ = rope_signals(model, q, v)
    return [max(float(np.std(x)), 1e-9), max(float(np.std(rate)), 1e-9), max(float(np.std(tension)), 1e-6)]


def static_ramp(model, q_ref):
    """(nr,) the extension column's value (the smoothed extension beyond the unstretched length) at coordinates
    q_ref (nb, 6), the static equilibrium [m]."""
    ropes, x = rope_state(jnp.asarray(q_ref), jnp.zeros_like(jnp.asarray(q_ref)), model)[:2]
    return np.asarray(smooth_ramp(x, ropes.smoothing))


def rope_columns(model, q, v, q_ref=None):
    """{kind: (G, nr)} of the connector's terms along states (G, nb, 6) (module doc); ``v0`` is a tenth of the
    rate's standard deviation, as for the per-float ``tanh(v/v0)`` term. A constant splits into its taut and slack
    parts (a constant column beside the taut one would be collinear with it on a rope that never goes slack). With
    ``q_ref`` (the static equilibrium), the extension column is taken about its value there while taut, so that a
    steady extra tension is the taut term's alone (module doc)."""
    ropes = model.element("ropes")
    x, rate, tension, taut = rope_signals(model, q, v)
    v0 = 0.1 * float(np.std(rate)) + 1e-12
    ref = 0.0 if q_ref is None else static_ramp(model, q_ref)
    return {"taut": taut, "extension": np.asarray(smooth_ramp(jnp.asarray(x), ropes.smoothing)) - ref * taut,
            "rate": rate * taut, "T tanh(v/v0)": tension * np.tanh(rate / v0), "slack": 1.0 - taut}


def steady_observation(model, q_ref) -> dict:
    """{kind: O (nr, nr)} for the steady kinds (``taut``, ``slack``): O[i, r] is the change of rope i's recorded
    tension at the static equilibrium per newton of rope r's coefficient (module doc). The floats' shift is the
    implicit function theorem's, K^-1 E c, with K the whole system's static stiffness at ``q_ref``
    (:func:`fpvjax.sim.stiffness_matrix`) and E the rope's end loads per unit extra tension."""
    from ..sim import stiffness_matrix

    ropes, nb = model.element("ropes"), model.n_bodies
    q = jnp.asarray(q_ref)
    _, _, _, _, taut, unit, ra, rb = rope_state(q, jnp.zeros_like(q), model)
    stiffness = jnp.asarray(stiffness_matrix(model, q))
    tension_q = jax.jacfwd(lambda qf: rope_state(qf.reshape(nb, 6), jnp.zeros_like(q), model)[3])(q.reshape(-1))
    ends = jax.jacfwd(lambda dt: ropes.end_loads(dt[:, None] * unit, ra, rb, nb).reshape(-1))(jnp.zeros_like(taut))
    out = {}
    for kind, on in (("taut", taut), ("slack", 1.0 - taut)):
        shift = jnp.linalg.solve(stiffness, ends * on[None, :])
        out[kind] = np.asarray(jnp.diag(on) + tension_q @ shift)
    return out


def _design(columns, kinds, nr):
    """Design matrix (G nr, len(kinds) nr) with one column per (kind, rope), zero outside that rope's rows."""
    g = next(iter(columns.values())).shape[0]
    X = np.zeros((g, nr, len(kinds) * nr))
    for a, kind in enumerate(kinds):
        for r in range(nr):
            X[:, r, a * nr + r] = columns[kind][:, r]
    return X.reshape(g * nr, -1)


def _words(kind, coef, stiffness, names):
    """The kind's reading in words, over the ropes that carry it (|c| >= 30 % of the largest)."""
    text, unit = ROPE_KINDS[kind]
    big = np.abs(coef) >= 0.3 * np.max(np.abs(coef))
    which = [names[r] for r in np.flatnonzero(big)]
    where = "in every rope" if len(which) == len(names) else "in " + ", ".join(which)
    mean = float(np.mean(coef[big]))
    if kind == "T tanh(v/v0)":
        sign = "up" if mean > 0 else "down"
        return (f"{text} {where}: the tension {sign} by {100 * abs(mean):.3g} % of the rope's tension while it stretches, "
                f"{'down' if mean > 0 else 'up'} as much while it relaxes")
    words = f"{text} {where} of {_si(mean, unit)}" + (" on average" if big.sum() > 1 else "")
    if kind == "taut":
        short = mean / float(np.mean(np.asarray(stiffness)[big]))
        words += f" (as if {'shorter' if short > 0 else 'longer'} by {abs(short) * 1e3:.3g} mm)"
    return words


def _seen_words(seen, names):
    """A steady extra tension named by what the records see (module doc): the largest changes, strongest first."""
    order = [r for r in np.argsort(-np.abs(seen)) if abs(seen[r]) >= 0.3 * np.max(np.abs(seen))]
    listed = ", ".join(f"{_si(float(seen[r]), 'N')} in {names[r]}" for r in order[:6])
    more = f" and {len(order) - 6} more ropes" if len(order) > 6 else ""
    return (f"{ROPE_KINDS['taut'][0]} (rope lengths other than the model's), which changes the recorded tensions by "
            f"{listed}{more}; the ropes and lines are statically indeterminate, so which ropes carry it is not "
            f"determined")


def name_tension(runs, stiffness, names, *, threshold: float = 0.05, spread: float = RUN_SPREAD,
                 observe: dict | None = None) -> list:
    """Name the learned extra tension: terms (strongest first) of a per-rope regression onto :data:`ROPE_KINDS`.

    Args:
        runs: per training run ``(dT (G, nr), {kind: (G, nr)})``, from :meth:`LearnedRopeTension.raw` and
            :func:`rope_columns` along the trained model's trajectory.
        stiffness: (nr,) the ropes' spring rates [N/m] (to read a steady extra tension as a length error).
        observe: {kind: O (nr, nr)} of :func:`steady_observation`: a steady kind's runs are compared on what the
            records see of it, O c, and the taut term is named by it (module doc).
    Returns ``[{"kind", "dof": "rope", "value", "per_rope", "share", "per_run", "consistent", "words"}]``, each
    term's share of the learned tension's square sum, ``value`` its mean over the ropes that carry it, and
    ``consistent`` when every training run's own refit gives each of those ropes' coefficients the joint sign
    within ``spread`` of the joint value. A term compared on O c has ``seen`` (nr,) [N], and ``value`` and
    ``per_run`` are its largest change.
    """
    nr = len(names)
    kinds = list(ROPE_KINDS)
    y = np.concatenate([r[0].ravel() for r in runs]) / TENSION_SCALE
    X = np.concatenate([_design(r[1], kinds, nr) for r in runs]) / TENSION_SCALE
    coef = stlsq(X, y, threshold)
    total = max(float(np.sum(y**2)), 1e-300)
    live = np.flatnonzero(coef)
    per_run = []
    for dt, cols in runs:
        Xr = _design(cols, kinds, nr)[:, live] / TENSION_SCALE
        c = np.zeros_like(coef)
        if live.size:
            c[live] = np.linalg.lstsq(Xr, dt.ravel() / TENSION_SCALE, rcond=None)[0]
        per_run.append(c)
    terms = []
    for a, kind in enumerate(kinds):
        block = coef[a * nr:(a + 1) * nr]
        if not np.any(block):
            continue
        share = float(np.sum((X[:, a * nr:(a + 1) * nr] @ block) ** 2)) / total
        seen_map = (observe or {}).get(kind)
        joint = block if seen_map is None else seen_map @ block
        runs_all = [c[a * nr:(a + 1) * nr] if seen_map is None else seen_map @ c[a * nr:(a + 1) * nr] for c in per_run]
        big = np.abs(joint) >= 0.3 * np.max(np.abs(joint))
        consistent = all(bool(np.all((np.sign(c[big]) == np.sign(joint[big]))
                                     & (np.abs(c[big] - joint[big]) <= spread * np.abs(joint[big])))) for c in runs_all)
        term = {"kind": kind, "dof": "rope", "value": float(np.mean(block[big])), "per_rope": block.tolist(),
                "share": share, "per_run": [float(np.mean(c[big])) for c in runs_all], "consistent": consistent,
                "words": _words(kind, block, stiffness, names)}
        if seen_map is not None:
            top = int(np.argmax(np.abs(joint)))
            term.update(seen=joint.tolist(), value=float(joint[top]), per_run=[float(c[top]) for c in runs_all])
            if kind == "taut":
                term["words"] = _seen_words(joint, names)
        terms.append(term)
    return sorted(terms, key=lambda t: -t["share"])


def rope_part(problem, base, *, width, depth, seed):
    """The neutral rope term, its inputs scaled by the ropes' signals along ``base`` (states q, v and the model of
    the current model's first training run); None when the model has no ropes."""
    if not any(e.name == "ropes" for e in problem.base_model.forces):
        return None
    q, v, model = base
    scales = trajectory_scales(model, q, v)
    return learned_rope_tension(len(model.element("ropes").rope_names), scales, width=width, depth=depth, seed=seed + 1)
