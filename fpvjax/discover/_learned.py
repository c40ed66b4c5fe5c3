r"""Beyond the library: a learned force inside the ODE, then a sparse regression of it onto the library.

When no library effect earns its parameters but the residual is not white, a small
neural force term (a universal differential equation, Rackauckas et al. 2020) is added
to the current model and trained *through the simulation* on the training runs:

.. math:: F_i(t) = S \odot \mathrm{MLP}_\theta\bigl(q_i/q_s,\ \dot q_i/v_s,\ u_i(t)/u_s\bigr)

per float :math:`i`, in surge, heave and pitch, one network shared by all floats; inputs
are the float's surge, heave and pitch displacement and velocity and the incident
wave's particle velocity at its centre (horizontal and vertical), each over a typical
size; :math:`S` scales the outputs to 1 mN and 10 uN m.  The last layer starts at zero,
so the term starts exactly neutral.  Training: Adam (optax) on the calibration loss with
reverse-mode gradients through diffrax (checkpointed adjoint); base parameters and time
offsets stay at the current fit.

What it learned is then regressed, along the trained model's trajectories, onto the
library (each candidate's force at its typical size) and onto generic state regressors
per DOF (:math:`v|v|`, :math:`v`, :math:`x^3`, :math:`\tanh(v/v_0)`, a constant, the wave's
:math:`u_x u_z`), by sequentially thresholded least squares (STLSQ, Brunton et al. 2016:
columns normalised, terms below ``threshold`` of the target's norm dropped, refitted).
If the library alone explains at least ``R2_NAMED`` of the learned force and one effect
carries most of it, the report names that effect; otherwise it says honestly that the
missing effect is not in the library and describes its signature.
"""

from __future__ import annotations

import logging
import math
import sys
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model import ForceElement
from ._drive import WaveDrive
from ._forward import realised_model, residual

LOG = logging.getLogger("fpvjax.discover")
DOFS = (0, 2, 4)
INPUT_SCALE = (5e-3, 1e-2, 0.05, 0.03, 0.06, 0.3, 0.1, 0.1)
OUTPUT_SCALE = (1e-3, 1e-3, 1e-5)
#: The library explains the learned force when its R^2 reaches this.
R2_NAMED = 0.8


class LearnedForce(ForceElement):
    """The neural force term (module doc).  Attributes: mlp; drive; input_scale (8,); output_scale (3,)."""

    mlp: eqx.nn.MLP
    input_scale: jnp.ndarray
    output_scale: jnp.ndarray
    drive: WaveDrive | None = None

    def features(self, t, q, v, model):
        idx = jnp.array(DOFS)
        if self.drive is not None:
            u = self.drive.particle_velocity(t, model.n_bodies)[:, jnp.array([0, 2])]
        else:
            u = jnp.zeros((model.n_bodies, 2))
        return jnp.concatenate([q[:, idx], v[:, idx], u], axis=1) / self.input_scale

    def __call__(self, t, q, v, state, model):
        f = jax.vmap(self.mlp)(self.features(t, q, v, model)) * self.output_scale
        return jnp.zeros((model.n_bodies, 6)).at[:, jnp.array(DOFS)].set(f), None


def learned_force(*, width: int = 16, depth: int = 2, seed: int = 0) -> LearnedForce:
    """A neutral learned force (last layer zero)."""
    mlp = eqx.nn.MLP(8, 3, width, depth, activation=jnp.tanh, key=jax.random.PRNGKey(seed))
    last = mlp.layers[-1]
    mlp = eqx.tree_at(lambda m: (m.layers[-1].weight, m.layers[-1].bias), mlp,
                      (jnp.zeros_like(last.weight), jnp.zeros_like(last.bias)))
    return LearnedForce(name="learned", mlp=mlp, input_scale=jnp.asarray(INPUT_SCALE), output_scale=jnp.asarray(OUTPUT_SCALE))


def _with_learned(u, kernel, learned, drive):
    return realised_model(u, kernel).with_forces(eqx.tree_at(lambda e: e.drive, learned, drive, is_leaf=lambda x: x is None))


def _simulate(u, kernel, learned, drive):
    from ..sim import channels

    model = _with_learned(u, kernel, learned, drive)
    grid = jnp.minimum(jnp.arange(kernel.grid_n) * kernel.grid_dt, kernel.duration)
    out, result = channels(model, kernel.load, grid, grid, duration=kernel.duration, settings=kernel.settings, q0=kernel.q0)
    return jnp.stack([out[c] for c in kernel.channels]), result


@eqx.filter_jit
def _loss_and_grad(params, static, u, tau, kernel, drive):
    def loss(p):
        sim, _ = _simulate(u, kernel, eqx.combine(p, static), drive)
        r = residual(sim, tau, kernel)
        return jnp.sum(r * r)

    return eqx.filter_value_and_grad(loss)(params)


@eqx.filter_jit
def _heldout_sim(u, kernel, learned, drive):
    return _simulate(u, kernel, learned, drive)


@eqx.filter_jit
def _trajectory(u, kernel, learned, drive):
    """States (q, v) on the grid of the model with the learned force, and the learned force there (G, nb, 3)."""
    from ..model._model import with_element_states
    from ..sim import SolverSettings, solve, static_state
    from ..sim._pure import default_max_steps

    model = _with_learned(u, kernel, learned, drive)
    q_static, elements, _ = static_state(model)
    y0 = with_element_states(model.initial_state(q_static + kernel.q0), elements)
    grid = jnp.minimum(jnp.arange(kernel.grid_n) * kernel.grid_dt, kernel.duration)
    settings = kernel.settings or SolverSettings()
    (ys,), _, _ = solve(model, kernel.load, y0, (grid,), kernel.duration, settings, default_max_steps(kernel.duration))
    element = model.forces[-1]
    force = jax.vmap(lambda t, q, v: element(t, q, v, None, model)[0][:, jnp.array(DOFS)])(grid, ys.q, ys.v)
    return grid, ys.q, ys.v, q_static, force, model


def _regressors(problem, x, kernel, grid, q, v, q_static, model):
    """Columns {label: (G, nb, 3)}: every candidate's force at its typical size, and generic terms per DOF."""
    from ..model import set_parameters

    cols = {}
    for name in problem.candidates:
        for i in problem.candidate_index[name]:
            p = problem.params[i]
            m = set_parameters(model, {p.name: p.scale})
            e = m.element(f"effect.{name}")
            cols[f"{name} ({p.name.rsplit('.', 1)[1]} = {p.scale:g} {p.unit})"] = np.asarray(
                jax.vmap(lambda t, qq, vv: e(t, qq, vv, None, m)[0][:, jnp.array(DOFS)])(grid, q, v))
    dq = np.asarray(q - q_static[None])[:, :, list(DOFS)]
    vv = np.asarray(v)[:, :, list(DOFS)]
    drive = next((e.drive for e in model.forces if getattr(e, "drive", None) is not None), None)
    uxuz = (np.asarray(jax.vmap(lambda t: drive.particle_velocity(t, model.n_bodies))(grid)) if drive is not None
            else np.zeros(q.shape[:2] + (3,)))
    generic = {"v|v|": vv * np.abs(vv), "v": vv, "x^3": dq**3, "tanh(v/v0)": np.tanh(vv / (0.1 * np.std(vv, axis=(0, 1)) + 1e-12)),
               "constant": np.ones_like(vv), "u_x u_z": np.repeat((uxuz[:, :, 0] * uxuz[:, :, 2])[:, :, None], 3, axis=2)}
    names = ("surge", "heave", "pitch")
    for label, arr in generic.items():
        for j, dof in enumerate(names):
            col = np.zeros_like(arr)
            col[:, :, j] = arr[:, :, j]
            cols[f"{label} ({dof})"] = col
    return cols


def stlsq(X, y, threshold: float = 0.05, iterations: int = 8):
    """Sequentially thresholded least squares: coefficients (k,) with small terms zeroed (module doc)."""
    norms = np.linalg.norm(X, axis=0)
    live = norms > 0
    coef = np.zeros(X.shape[1])
    ynorm = max(float(np.linalg.norm(y)), 1e-300)
    for _ in range(iterations):
        if not live.any():
            break
        c = np.linalg.lstsq(X[:, live] / norms[live], y, rcond=None)[0] / norms[live]
        coef[:] = 0.0
        coef[live] = c
        small = np.abs(coef) * norms < threshold * ynorm
        if not (small & live).any():
            break
        live &= ~small
    return coef


def _r2(X, coef, y) -> float:
    return 1.0 - float(np.sum((y - X @ coef) ** 2)) / max(float(np.sum((y - y.mean()) ** 2)), 1e-300)


@dataclass
class LearnedResult:
    heldout_error_before: float
    heldout_error_after: float
    training_loss: list
    library_r2: float
    full_r2: float
    terms: dict
    named: str | None
    summary: str

    def to_dict(self) -> dict:
        return {"heldout_error_before": self.heldout_error_before, "heldout_error_after": self.heldout_error_after,
                "training_loss": self.training_loss, "library_r2": self.library_r2, "full_r2": self.full_r2,
                "terms": self.terms, "named": self.named, "summary": self.summary}


def learned_correction(problem, current, held, *, width: int = 16, depth: int = 2, steps: int = 80,
                       learning_rate: float = 1e-2, seed: int = 0, progress: bool = False) -> LearnedResult:
    """Train the learned force on the training runs at the current fit, evaluate it held out, and name it
    by sparse regression onto the library (module doc)."""
    import optax
    from tqdm import tqdm

    from ._fit import _offset_gauss_newton

    u = jnp.asarray(current.x[: problem.n_params])
    learned = learned_force(width=width, depth=depth, seed=seed)
    params, static = eqx.partition(learned, eqx.is_inexact_array)
    opt = optax.adam(learning_rate)
    state = opt.init(params)
    history, best, best_params = [], math.inf, params
    for it in tqdm(range(steps), desc="learned correction", file=sys.stderr, disable=not progress, leave=False):
        total, grads = 0.0, None
        try:
            for k in problem.train_runs:
                value, g = _loss_and_grad(params, static, u, problem.tau(current.x, k), problem.kernels[k],
                                          problem.drives[k])
                total += float(value)
                grads = g if grads is None else jax.tree.map(jnp.add, grads, g)
        except eqx.EquinoxRuntimeError:  # a non-finite state reached a linear solve (the statics)
            total = math.nan
        history.append(total)
        if not math.isfinite(total) or not all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(grads)):
            # An Adam step took the network where the model blows up: back to the best weights, half the rate.
            if learning_rate < 1e-5 or not math.isfinite(best):
                break
            learning_rate *= 0.5
            LOG.info("learned correction: step %d not finite; back to the best weights, learning rate %.3g", it,
                     learning_rate)
            params, opt = best_params, optax.adam(learning_rate)
            state = opt.init(params)
            continue
        if total < best:
            best, best_params = total, params
        updates, state = opt.update(grads, state, params)
        params = eqx.apply_updates(params, updates)
        LOG.info("learned correction: step %d, loss %.6g", it, total)
    learned = eqx.combine(best_params, static)
    after, before = 0.0, held.error if held is not None else math.nan
    for k in problem.holdout_runs:
        sim, _ = _heldout_sim(u, problem.kernels[k], learned, problem.drives[k])
        _, r = _offset_gauss_newton(sim, problem.tau(held.x, k), problem.kernels[k])
        after += float(jnp.sum(r * r))
    after = math.sqrt(after) if problem.holdout_runs else math.nan
    ys, cols = [], {}
    for k in problem.train_runs:
        grid, q, v, qs, force, model = _trajectory(u, problem.kernels[k], learned, problem.drives[k])
        ys.append(np.asarray(force).ravel())
        for label, c in _regressors(problem, current.x, problem.kernels[k], grid, q, v, qs, model).items():
            cols.setdefault(label, []).append(c.ravel())
    y = np.concatenate(ys)
    labels = list(cols)
    X = np.stack([np.concatenate(cols[lab]) for lab in labels], axis=1)
    lib = [i for i, lab in enumerate(labels) if lab.split(" (")[0] in problem.candidates]
    c_lib = stlsq(X[:, lib], y)
    c_all = stlsq(X, y)
    r2_lib, r2_all = _r2(X[:, lib], c_lib, y), _r2(X, c_all, y)
    terms = {labels[i]: float(c) for i, c in enumerate(c_all) if c != 0}
    share = {labels[i]: float(np.sum((X[:, i] * c) ** 2)) for i, c in zip(lib, c_lib) if c != 0}
    named = None
    if r2_lib >= R2_NAMED and share:
        top = max(share, key=share.get)
        if share[top] >= 0.7 * sum(share.values()):
            named = top.split(" (")[0]
    gain = f"held-out error {before:.4g} -> {after:.4g}" if held is not None else "no held-out runs"
    if named:
        summary = (f"The learned correction ({gain}) is explained by the library: {named} (R^2 = {r2_lib:.2f}); "
                   "add it and rerun the workflow.")
    else:
        top = sorted(terms, key=lambda n: -abs(terms[n]) * float(np.linalg.norm(X[:, labels.index(n)])))[:3]
        summary = (f"The missing effect is not in the library: the learned correction reduces the gap ({gain}), but "
                   f"the library explains only R^2 = {r2_lib:.2f} of the learned force (with generic regressors "
                   f"R^2 = {r2_all:.2f}; strongest terms: {', '.join(top) or 'none'}).")
    return LearnedResult(before, after, history, r2_lib, r2_all, terms, named, summary)
