r"""Beyond the library: a learned force inside the ODE, then a sign-constrained sparse regression of it.

When the residual is still not white after the library, a small neural force term (a
universal differential equation, Rackauckas et al. 2020) is added to the current model
and trained *through the simulation* on the training runs:

.. math:: F_i(t) = S \odot \mathrm{MLP}_\theta\bigl((q_i - q_{i,0})/q_s,\ \dot q_i/v_s,\ u_i(t)/u_s,\ e_i\bigr)

per float :math:`i`, in all six DOFs, one network shared by all floats; inputs are the
float's displacement from the *base model's* static equilibrium :math:`q_{i,0}` and its
velocity (six each), the incident wave's particle velocity at its centre (three) and the
float's one-hot index :math:`e_i` (a per-float bias input, so a steady load that differs
between floats is learnable); :math:`S` scales the outputs to 1 mN and 10 uN m.  The last
layer starts at zero, so the term starts exactly neutral.

Why the reference matters: motion channels are recorded relative to the model's static
equilibrium, which the learned force itself moves.  A steady heave force only sinks the
floats and leaves every motion channel (and, for horizontal lines, every tension) unchanged,
so the data cannot see it; with inputs relative to that moving equilibrium and Adam's
per-parameter normalisation, which turns a vanishing gradient into full-size steps, the
network drifted along this invisible direction into a large constant heave force, which the
regression then read as water absorption (a constant heave weight) with a negative uptake.
Inputs relative to the fixed base equilibrium and a small ridge penalty on the learned force
(``ridge``: its mean square over the training trajectories, in units of :math:`S`) pin what
the data cannot see at zero.

Training: Adam (optax) behind gradient-norm clipping on the loss normalised by its
starting value, reverse-mode gradients through diffrax (checkpointed adjoint); the last
``validation`` fraction of every training record is held back and training stops when its
loss has not improved for ``patience`` steps, keeping the best weights on it; a step that
is not finite, or whose training loss exceeds :data:`DIVERGED` times the lowest so far (a
learned force that drives the simulation off: 0.09 -> 118 in three steps at the default
rate on a sum-frequency truth), returns to the best weights at half the learning rate with
its patience renewed.  Base parameters and
time offsets stay at the current fit.  What it learned is then named by
:func:`fpvjax.discover._regress.name_force`, and only by terms that hold with one value in
every training run (:func:`fpvjax.discover._regress.per_run_consistency`).
"""

from __future__ import annotations

import logging
import math
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model import ForceElement
from ._drive import WaveDrive
from ._forward import realised_model, residual
from ._learned_ropes import GAIN_RATE
from ._learned_result import LearnedResult
from ._regress import R2_NAMED, name_force, per_run_consistency, stlsq

__all__ = ["LearnedForce", "LearnedResult", "learned_correction", "learned_force", "stlsq", "R2_NAMED"]

LOG = logging.getLogger("fpvjax.discover")
DOFS = (0, 1, 2, 3, 4, 5)
#: Typical sizes of the inputs: displacement (m, rad), velocity (m/s, rad/s), wave particle velocity (m/s).
INPUT_SCALE = (5e-3, 5e-3, 5e-3, 0.03, 0.03, 0.03, 0.05, 0.05, 0.05, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1)
OUTPUT_SCALE = (1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5)


class LearnedForce(ForceElement):
    """The neural force term (module doc).

    Attributes: mlp; q_ref (nb, 6) base static equilibrium [m, rad]; input_scale (15,); output_scale (6,); log_gain
    (6,), trained (outputs scaled by output_scale exp(GAIN_RATE log_gain)); drive.
    """

    mlp: eqx.nn.MLP
    q_ref: jnp.ndarray
    input_scale: jnp.ndarray
    output_scale: jnp.ndarray
    log_gain: jnp.ndarray
    drive: WaveDrive | None = None

    def features(self, t, q, v, model):
        nb = model.n_bodies
        u = self.drive.particle_velocity(t, nb) if self.drive is not None else jnp.zeros((nb, 3))
        x = jnp.concatenate([q - self.q_ref, v, u], axis=1) / self.input_scale
        return jnp.concatenate([x, jnp.eye(nb)], axis=1)

    def raw(self, t, q, v, model):
        """The learned generalised force (nb, 6) [N, N m]."""
        return jax.vmap(self.mlp)(self.features(t, q, v, model)) * self.output_scale * jnp.exp(GAIN_RATE * self.log_gain)

    def __call__(self, t, q, v, state, model):
        return self.raw(t, q, v, model), None


def learned_force(n_bodies: int = 6, q_ref=None, *, width: int = 16, depth: int = 2, seed: int = 0) -> LearnedForce:
    """A neutral learned force (last layer zero) for ``n_bodies`` floats about the equilibrium ``q_ref``."""
    mlp = eqx.nn.MLP(len(INPUT_SCALE) + n_bodies, 6, width, depth, activation=jnp.tanh, key=jax.random.PRNGKey(seed))
    last = mlp.layers[-1]
    mlp = eqx.tree_at(lambda m: (m.layers[-1].weight, m.layers[-1].bias), mlp,
                      (jnp.zeros_like(last.weight), jnp.zeros_like(last.bias)))
    q_ref = jnp.zeros((n_bodies, 6)) if q_ref is None else jnp.asarray(q_ref)
    return LearnedForce(name="learned", mlp=mlp, q_ref=q_ref, input_scale=jnp.asarray(INPUT_SCALE),
                        output_scale=jnp.asarray(OUTPUT_SCALE), log_gain=jnp.zeros(6))


def _with_learned(u, kernel, learned, drive):
    """The realised model with the learned terms ``(floats, ropes or None)``, the float term's wave drive bound."""
    body, ropes = learned
    bound = eqx.tree_at(lambda e: e.drive, body, drive, is_leaf=lambda x: x is None)
    return realised_model(u, kernel).with_forces(bound, *(() if ropes is None else (ropes,)))


def _silenced(part):
    """``part`` with its last layer zero: exactly neutral, with the same structure (nothing recompiles)."""
    return eqx.tree_at(lambda m: (m.mlp.layers[-1].weight, m.mlp.layers[-1].bias), part,
                       (jnp.zeros_like(part.mlp.layers[-1].weight), jnp.zeros_like(part.mlp.layers[-1].bias)))


def _learned_forces(model, grid, ys):
    """Along the states on the grid: the float term's force (G, nb, 6) and the rope term's tension (G, nr) or None."""
    bound = model.element("learned")  # the force as the ODE sees it, wave drive bound
    force = jax.vmap(lambda t, q, v: bound.raw(t, q, v, model))(grid, ys.q, ys.v)
    if not any(e.name == "learned.ropes" for e in model.forces):
        return force, None
    ropes = model.element("learned.ropes")
    return force, jax.vmap(lambda t, q, v: ropes.raw(t, q, v, model))(grid, ys.q, ys.v)


def _grid(kernel):
    return jnp.minimum(jnp.arange(kernel.grid_n) * kernel.grid_dt, kernel.duration)


@eqx.filter_jit
def _base_equilibrium(u, kernel):
    from ..sim import static_state

    return static_state(realised_model(u, kernel))[0]


@eqx.filter_jit
def _states(u, kernel, learned, drive):
    """(grid simulation (C, G), result, states on the grid) of the model with the learned force."""
    from ..sim._pure import channels_from_states, default_max_steps, solve, start_state

    model = _with_learned(u, kernel, learned, drive)
    y0, q_static = start_state(model, kernel.q0)
    grid = _grid(kernel)
    (ys,), result, _ = solve(model, kernel.load, y0, (grid,), kernel.duration, kernel.settings,
                             default_max_steps(kernel.duration, kernel.settings))
    out = channels_from_states(model, grid, ys, ys, q_static)
    return jnp.stack([out[c] for c in kernel.channels]), result, ys


def _split_losses(r, kernel, t_split):
    """(training part, validation part) of sum r^2: samples after ``t_split`` [s] are the validation part."""
    row, train, val = 0, 0.0, 0.0
    for s in range(len(kernel.streams)):
        n = kernel.t[s].size
        c = len(kernel.streams[s])
        rr = r[row: row + n * c].reshape(c, n)
        late = kernel.t[s] > t_split
        train = train + jnp.sum(jnp.where(late[None], 0.0, rr * rr))
        val = val + jnp.sum(jnp.where(late[None], rr * rr, 0.0))
        row += n * c
    return train, val


@eqx.filter_jit
def _loss_and_grad(params, static, u, tau, kernel, drive, t_split, ridge, norm):
    def loss(p):
        learned = eqx.combine(p, static)
        sim, _, ys = _states(u, kernel, learned, drive)
        train, val = _split_losses(residual(sim, tau, kernel), kernel, t_split)
        model = _with_learned(u, kernel, learned, drive)
        f, dt = _learned_forces(model, _grid(kernel), ys)
        penalty = ridge * jnp.mean((f / learned[0].output_scale) ** 2)
        if dt is not None:
            penalty = penalty + ridge * jnp.mean((dt / learned[1].output_scale) ** 2)
        return (train + penalty) / norm, (train, val)

    (value, aux), grads = eqx.filter_value_and_grad(loss, has_aux=True)(params)
    return value, aux, grads


def _trajectory(u, kernel, learned, drive):
    """Grid, states, the learned force (G, nb, 6), the learned rope tension (G, nr) or None, and the model, along
    the trained model's trajectory."""
    sim, _, ys = _states(u, kernel, learned, drive)
    model = _with_learned(u, kernel, learned, drive)
    grid = _grid(kernel)
    force, dt = _learned_forces(model, grid, ys)
    return grid, ys.q, ys.v, force, dt, model


def _columns(problem, kernel_index, grid, q, v, q_ref, model):
    """Library columns {label: ((G, nb, 6), (lower, upper) coefficient range)} and generic {(kind, dof): (G, nb, 6)}."""
    from ..model import set_parameters
    from ._library import admissible_range

    library = {}
    for name in problem.candidates:
        if name.startswith("sensor."):
            continue  # a sensor artifact changes no force
        for i in problem.candidate_index[name]:
            p = problem.params[i]
            m = set_parameters(model, {p.name: p.scale})
            e = m.element(f"effect.{name}")
            col = np.asarray(jax.vmap(lambda t, qq, vv, e=e, m=m: e(t, qq, vv, None, m)[0])(grid, q, v))
            lo, hi = admissible_range(p.name, problem.array)
            library[f"{name} ({p.name.rsplit('.', 1)[1]} = {p.scale:g} {p.unit})"] = (col, (lo / p.scale, hi / p.scale))
    dq = np.asarray(q - q_ref[None])
    vv = np.asarray(v)
    drive = problem.drives[kernel_index]
    uu = (np.asarray(jax.vmap(lambda t: drive.particle_velocity(t, model.n_bodies))(grid)) if drive is not None
          else np.zeros(q.shape[:2] + (3,)))
    v0 = 0.1 * np.std(vv, axis=(0, 1)) + 1e-12
    kinds = {"constant": np.ones_like(vv), "x": dq, "v": vv, "v|v|": vv * np.abs(vv), "x^3": dq**3,
             "tanh(v/v0)": np.tanh(vv / v0), "u_x u_z": np.repeat((uu[:, :, 0] * uu[:, :, 2])[:, :, None], 6, axis=2)}
    generic = {}
    for kind, arr in kinds.items():
        for j in range(6):
            col = np.zeros_like(arr)
            col[:, :, j] = arr[:, :, j]
            generic[(kind, j)] = col
    return library, generic


#: A training loss this many times the lowest so far is a diverging step (module doc).
DIVERGED = 10.0


def _trainable(learned, parts=(0, 1)):
    """Filter spec of the learned terms ``parts`` (0: floats, 1: ropes): only their networks' weights and biases and
    their output gains train. The float term's reference equilibrium and both terms' input and output scales are
    arrays too, and Adam's unit-size steps would move them by centimetres and flip their signs."""
    spec = jax.tree.map(lambda _: False, learned)
    for i, part in enumerate(learned):
        if part is not None and i in parts:
            spec = eqx.tree_at(lambda s, i=i: (s[i].mlp, s[i].log_gain), spec,
                               (jax.tree.map(eqx.is_inexact_array, part.mlp), True))
    return spec


def _train(problem, current, learned, *, steps, learning_rate, clip, ridge, validation, patience, progress, parts=(0, 1)):
    """Adam behind clipping, early-stopped on the held-back end of every training record (module doc); only the
    terms ``parts`` train."""
    import optax
    from tqdm import tqdm

    u = jnp.asarray(current.x[: problem.n_params])
    params, static = eqx.partition(learned, _trainable(learned, parts))
    splits = {k: float(problem.kernels[k].duration) * (1.0 - validation) for k in problem.train_runs}
    make = lambda lr: optax.chain(optax.clip_by_global_norm(clip), optax.adam(lr))  # noqa: E731
    opt = make(learning_rate)
    state = opt.init(params)
    norm = {}
    history, vhistory, best, best_params, since, stopped = [], [], math.inf, params, 0, "step limit"
    for it in tqdm(range(steps), desc="learned correction", file=sys.stderr, disable=not progress, leave=False):
        total, val, grads = 0.0, 0.0, None
        try:
            for k in problem.train_runs:
                # Numbers as arrays, not Python floats: filter_jit would make floats static and compile per value.
                args = (u, problem.tau(current.x, k), problem.kernels[k], problem.drives[k], jnp.asarray(splits[k]),
                        jnp.asarray(float(ridge)))
                if k not in norm:  # the loss in units of its starting value: the same step sizes for any data
                    _, (t0, _), _ = _loss_and_grad(params, static, *args, jnp.asarray(1.0))
                    norm[k] = max(float(t0), 1e-300) * len(problem.train_runs)
                value, (tr, va), g = _loss_and_grad(params, static, *args, jnp.asarray(norm[k]))
                total += float(tr)
                val += float(va)
                grads = g if grads is None else jax.tree.map(jnp.add, grads, g)
        except eqx.EquinoxRuntimeError:  # a non-finite state reached a linear solve (the statics)
            total = math.nan
        finite = math.isfinite(total) and math.isfinite(val) and all(
            bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(grads))
        diverged = finite and bool(history) and total > DIVERGED * min(history)
        if not finite or diverged:
            if learning_rate < 1e-5 or not math.isfinite(best):
                stopped = f"{'not finite' if not finite else 'diverging'} at the smallest learning rate"
                break
            learning_rate *= 0.5
            LOG.info("learned correction: step %d %s; back to the best weights, learning rate %.3g", it,
                     "not finite" if not finite else f"diverging (training loss {total:.3g})", learning_rate)
            params, opt, since = best_params, make(learning_rate), 0
            state = opt.init(params)
            continue
        history.append(total)
        vhistory.append(val)
        if val < best:
            best, best_params, since = val, params, 0
        else:
            since += 1
            if since >= patience:
                stopped = f"early stop: validation loss not improved for {patience} steps"
                break
        updates, state = opt.update(grads, state, params)
        params = eqx.apply_updates(params, updates)
        LOG.info("learned correction: step %d, training loss %.6g, validation %.6g", it, total, val)
    return eqx.combine(best_params, static), history, vhistory, stopped


def _heldout(problem, held, u, learned):
    """The held-out error of the model with the learned terms, each run's offset refitted (nan without held-out runs)."""
    from ._fit import _offset_gauss_newton

    total = 0.0
    for k in problem.holdout_runs:
        sim, _, _ = _states(u, problem.kernels[k], learned, problem.drives[k])
        _, r = _offset_gauss_newton(sim, problem.tau(held.x, k), problem.kernels[k])
        total += float(jnp.sum(r * r))
    return math.sqrt(total) if problem.holdout_runs else math.nan


def learned_correction(problem, current, held, *, width: int = 16, depth: int = 2, steps: int = 80,
                       learning_rate: float = 1e-2, clip: float = 1.0, ridge: float = 1e-4, validation: float = 0.25,
                       patience: int = 10, seed: int = 0, noise_floor: float | None = None, connectors: bool = True,
                       direct_fit: bool = True, progress: bool = False) -> LearnedResult:
    """Train the learned terms on the training runs at the current fit, evaluate them held out, and name them
    (module doc).

    The terms are the per-float force and, when the model has ropes and ``connectors``, the per-rope extra tension
    (:mod:`fpvjax.discover._learned_ropes`), each trained alone with the other neutral and evaluated held out: the
    one that closes more of the gap is the learned correction, and the one named (``primary``); ``part_gap``
    gives each term's own fraction of the gap closed.

    Args:
        clip: gradient global-norm limit (on the normalised loss).
        ridge: weight of the force penalty.
        validation: fraction at the end of every training record held back for early stopping.
        patience: steps without a better validation loss before stopping.
        noise_floor: for the gap closed.
        connectors: add the per-rope term.
        direct_fit: also fit the generic terms directly (:mod:`fpvjax.discover._direct`), named when they close
            more of the held-out gap than the learned terms.
    """
    from ._described import check_description, description_sentence
    from ._learned_ropes import name_tension, rope_columns, rope_part, steady_observation

    u = jnp.asarray(current.x[: problem.n_params])
    k0 = problem.train_runs[0]
    q_ref = _base_equilibrium(u, problem.kernels[k0])
    body = learned_force(problem.base_model.n_bodies, q_ref, width=width, depth=depth, seed=seed)
    base = [_trajectory(u, problem.kernels[k], (body, None), problem.drives[k]) for k in problem.train_runs]  # neutral
    ropes = rope_part(problem, (base[0][1], base[0][2], base[0][5]), width=width, depth=depth, seed=seed) \
        if connectors else None
    kw = dict(steps=steps, learning_rate=learning_rate, clip=clip, ridge=ridge, validation=validation,
              patience=patience, progress=progress)
    # Each term trained alone, the other neutral: trained together, the rope term took part of the steady wind's
    # gain and the float term found a fifth of its load (31 % of the gap closed, against 99 % alone).
    learned, history, vhistory, stopped = _train(problem, current, (body, None if ropes is None else _silenced(ropes)),
                                                 parts=(0,), **kw)
    before = held.error if held is not None else math.nan
    after = _heldout(problem, held, u, learned) if held is not None else math.nan
    floor = math.nan if noise_floor is None else float(noise_floor)

    def gap_of(err):
        return (before - err) / (before - floor) if math.isfinite(floor) and before > floor else 0.0

    part_gap, primary = {}, "floats"
    if ropes is not None and held is not None:
        alone, h2, v2, s2 = _train(problem, current, (_silenced(body), ropes), parts=(1,), **kw)
        after_ropes = _heldout(problem, held, u, alone)
        part_gap = {"floats": gap_of(after), "ropes": gap_of(after_ropes)}
        if part_gap["ropes"] > part_gap["floats"]:
            primary, learned, after, history, vhistory, stopped = "ropes", alone, after_ropes, h2, v2, s2
    direct = None
    if direct_fit and held is not None:  # the generic terms fitted directly through the simulation (._direct)
        from ._direct import direct_part

        direct = direct_part(problem, current, held, u, q_ref, floor, [(b[1], b[2]) for b in base])
        part_gap = {"floats": gap_of(after), **part_gap, "terms": gap_of(direct["after"])}
        if direct["terms"] and part_gap["terms"] > gap_of(after):
            primary, after = "terms", direct["after"]
    per_run, rope_runs = [], []  # per training run: (force, library, generic, DOF of each row); (dT, rope columns)
    qs, vs = [], []  # the training runs' states
    for k in problem.train_runs:
        grid, q, v, force, dt, model = _trajectory(u, problem.kernels[k], learned, problem.drives[k])
        qs, vs = qs + [q], vs + [v]
        library, generic = _columns(problem, k, grid, q, v, q_ref, model)
        per_run.append((np.asarray(force).ravel(), {label: (col.ravel(), rng) for label, (col, rng) in library.items()},
                        {key: col.ravel() for key, col in generic.items()},
                        np.broadcast_to(np.arange(6), force.shape).ravel()))
        if dt is not None:
            rope_runs.append((np.asarray(dt), rope_columns(model, q, v, q_ref)))
    joined_library = {label: (np.concatenate([r[1][label][0] for r in per_run]), rng)
                      for label, (_, rng) in per_run[0][1].items()}
    joined_generic = {key: np.concatenate([r[2][key] for r in per_run]) for key in per_run[0][2]}
    named = name_force(np.concatenate([r[0] for r in per_run]), joined_library, joined_generic,
                       np.concatenate([r[3] for r in per_run]), OUTPUT_SCALE)
    named = per_run_consistency(named, per_run, OUTPUT_SCALE)
    rope_terms = []
    if rope_runs:
        rm = problem.base_model.element("ropes")
        observe = steady_observation(realised_model(u, problem.kernels[k0]), q_ref)
        rope_terms = name_tension(rope_runs, np.asarray(rm.stiffness), rm.rope_names, observe=observe)
    gap = gap_of(after)
    text = f"held-out error {before:.4g} -> {after:.4g}" if held is not None else "no held-out runs"
    if math.isfinite(floor):
        text += f", {100 * gap:.0f} % of the gap to the noise floor {floor:.3g} closed"
    if "ropes" in part_gap:
        text += (f"; trained alone, the rope term closes {100 * part_gap['ropes']:.0f} % and the float term "
                 f"{100 * part_gap['floats']:.0f} %")
    if "terms" in part_gap:
        text += f"; the generic terms fitted directly close {100 * part_gap['terms']:.0f} %"
    if named["named"] and primary == "floats":
        summary = (f"The learned correction ({text}) is explained by the library: {named['named'].split(' (')[0]} "
                   f"(R^2 = {named['library_r2']:.2f}, coefficients inside their physical ranges); add it and rerun.")
    elif primary == "terms":
        chosen = direct["terms"]
        qs, vs = direct["qs"], direct["vs"]
        summary = (f"The missing effect is not in the library: fitted directly through the simulation ({text}), it is "
                   f"{', with '.join(t['words'] for t in chosen)}.")
    elif primary == "ropes":
        strong = [t for t in rope_terms if t["share"] >= 0.02]
        chosen = [t for t in strong if t["consistent"]][:2]
        words = "; ".join(t["words"] for t in chosen) if chosen else "no rope term that holds in every training run"
        bad = [t["words"] for t in strong if not t["consistent"]][:1]
        if bad:
            words += "; run-dependent, so not named: " + bad[0]
        summary = (f"The missing effect is not in the library: the learned correction ({text}) acts between the floats, "
                   f"along the ropes: {words}.")
    else:
        chosen = named["named_terms"]
        summary = (f"The missing effect is not in the library: the learned correction ({text}) is "
                   f"{named['summary_terms']} (generic terms R^2 = {named['full_r2']:.2f}; the library with physical "
                   f"signs explains R^2 = {named['library_r2']:.2f}).")
        if named["library_r2"] >= R2_NAMED and not named["library_consistent"]:
            summary += " The library's coefficients differ between the training runs, so it is not named."
    library_named = bool(named["named"]) and primary == "floats"
    description = {"terms": [], "gap_closed": math.nan, "holds": False, "parts": [], "unseen": []}
    if not library_named:  # the named terms, simulated alone (module doc of ._described)
        description = check_description(problem, held, u, chosen, ropes=primary == "ropes", q_ref=q_ref, model=model,
                                        qs=qs, vs=vs, gap_of=gap_of, gap=gap)
        summary += description_sentence(description, gap)
    terms = {f"{t['kind']} ({t['dof']})": t["value"] for t in named["generic_terms"]}
    return LearnedResult(before, after, history, vhistory, named["library_r2"], named["full_r2"], terms,
                         named["named"] if library_named else None, summary, floor, gap, named["generic_terms"],
                         named["library_terms"], stopped, rope_terms, primary, part_gap, description,
                         [] if direct is None else direct["terms"])
