r"""Modal analysis of the moored array about its static equilibrium.

The full model is linearised by automatic differentiation at the static equilibrium:
the stiffness :math:`K = -\partial F/\partial q` collects hydrostatics, ropes and
mooring (including the geometric stiffness of the pretensioned lines), and the
undamped generalised eigenproblem

.. math:: K \phi = \omega^2 (M + A) \phi

is solved with the floats' rigid-body mass :math:`M` and an added mass :math:`A`
chosen by ``added_mass``:

* ``"infinite"``: :math:`A_\infty` (what the time-domain model uses for inertia);
* ``"frequency"``: :math:`A(\omega_k)` at each mode's own frequency, by fixed-point
  iteration (mode tracked by its modal assurance criterion), from the database; below
  the database's lowest frequency the lowest-frequency :math:`A` is used and the mode
  says so (``added_mass_clamped``).

Models whose force elements carry their own state (lumped-mass lines) are linearised
in all configuration coordinates (float q, line node positions, pulley pay-out) with
every velocity zero and A_inf; line-dominated modes are named after their line and
direction ("line2 vertical").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from ..array import DOF_NAMES
from ._statics import _has_element_state, static_residual, static_state


@dataclass(frozen=True)
class Mode:
    """One natural mode: ``shape`` is (nbody, 6) [m, rad], unit mass-normalised; ``participation`` the share of
    modal kinetic energy per DOF (surge ... yaw) and per float; ``element_share`` the share in element states."""

    index: int
    omega: float
    period_s: float
    frequency_hz: float
    description: str
    shape: np.ndarray
    participation: dict
    damping_ratio: float = 0.0
    added_mass_clamped: bool = False
    element_share: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"index": self.index, "period_s": self.period_s, "frequency_hz": self.frequency_hz,
                "description": self.description, "participation": self.participation,
                "damping_ratio": self.damping_ratio, "added_mass_clamped": self.added_mass_clamped,
                "element_share": self.element_share}


def stiffness_matrix(model, q_static=None) -> np.ndarray:
    """K = -dF/dq at ``q_static`` (default: the static equilibrium), by forward-mode autodiff, (6nb, 6nb)."""
    if q_static is None:
        q_static, _, _ = static_state(model)
    qf = jnp.asarray(q_static).reshape(-1)
    return -np.asarray(jax.jacfwd(static_residual)(qf, model))


def _rigid_patterns(model) -> dict[str, np.ndarray]:
    """Unit motions of the whole array as one rigid body about its centre (plan), (6nb,) each."""
    pos = np.asarray(model.body_position)
    c = pos.mean(axis=0)
    x, y = pos[:, 0] - c[0], pos[:, 1] - c[1]
    nb = pos.shape[0]
    out = {}
    for j, name in enumerate(("surge", "sway", "heave")):
        p = np.zeros((nb, 6))
        p[:, j] = 1.0
        out[name] = p
    p = np.zeros((nb, 6)); p[:, 0], p[:, 1], p[:, 5] = -y, x, 1.0; out["yaw"] = p            # noqa: E702
    p = np.zeros((nb, 6)); p[:, 2], p[:, 3] = y, 1.0; out["roll"] = p                           # noqa: E702
    p = np.zeros((nb, 6)); p[:, 2], p[:, 4] = -x, 1.0; out["pitch"] = p                         # noqa: E702
    return {k: v.reshape(-1) for k, v in out.items()}


def _mac(a, b, m):
    return float((a @ m @ b) ** 2 / ((a @ m @ a) * (b @ m @ b)))


def _describe(shape: np.ndarray, mass: np.ndarray, patterns: dict, body_names) -> tuple[str, dict]:
    phi = shape.reshape(-1)
    nb = shape.shape[0]
    energy = (phi * (mass @ phi)).reshape(nb, 6)
    total = energy.sum()
    by_dof = {d: float(energy[:, j].sum() / total) for j, d in enumerate(DOF_NAMES)}
    by_body = {b: float(energy[i].sum() / total) for i, b in enumerate(body_names)}
    macs = {k: _mac(phi, p, mass) for k, p in patterns.items()}
    best = max(macs, key=macs.get)
    participation = {"dof": by_dof, "float": by_body, "collective_mac": macs}
    if macs[best] > 0.8 and nb > 1:
        return f"collective {best} of the array", participation
    dof = max(by_dof, key=by_dof.get)
    j = DOF_NAMES.index(dof)
    top = max(by_body, key=by_body.get)
    if by_body[top] > 0.6:
        return f"{dof} of {top}", participation
    amp = shape[:, j]
    big = np.abs(amp) > 0.2 * np.abs(amp).max()
    plus = [body_names[i] for i in range(nb) if big[i] and amp[i] > 0]
    minus = [body_names[i] for i in range(nb) if big[i] and amp[i] < 0]
    if not minus or not plus:
        return f"{dof} of {', '.join(plus or minus)} in phase", participation
    return f"{dof}: {', '.join(plus)} against {', '.join(minus)}", participation


def _eig(k, m):
    """Generalised eigenpairs; A(omega) can make M + A indefinite at some frequencies (interaction between
    floats), so fall back to the general solver and keep the real pairs."""
    try:
        return scipy.linalg.eigh(k, m)
    except np.linalg.LinAlgError:
        w, v = scipy.linalg.eig(k, m)
        keep = np.abs(w.imag) <= 1e-9 * np.maximum(np.abs(w.real), 1e-300)
        return w.real[keep], v[:, keep].real


def _order(modes):
    modes = sorted(modes, key=lambda m: -m.period_s)
    return [Mode(**{**m.__dict__, "index": i + 1}) for i, m in enumerate(modes)]


def modal_analysis(model, *, db=None, added_mass: str = "infinite", n: int | None = None, q_static=None,
                   max_iterations: int = 50, tol: float = 1e-8) -> list[Mode]:
    """Natural modes of ``model`` about its static equilibrium, sorted by decreasing period.

    Args:
        model: assembled model (ropes, mooring, ...).
        db: hydrodynamic database (needed for ``added_mass="frequency"``).
        added_mass: ``"infinite"`` or ``"frequency"`` (see module docstring).
        n: keep the ``n`` longest-period modes (default all).
    """
    if added_mass not in ("infinite", "frequency"):
        raise ValueError(f"added_mass must be 'infinite' or 'frequency', got {added_mass!r}.")
    if added_mass == "frequency" and db is None:
        raise ValueError("added_mass='frequency' needs the hydrodynamic database: pass db=.")
    if _has_element_state(model):
        if added_mass == "frequency":
            raise ValueError("added_mass='frequency' is available for models without element states; "
                             "with lumped-mass lines use added_mass='infinite'.")
        return _order(_first_order_modes(model, n))[: n or None]
    k = stiffness_matrix(model, q_static)
    k = 0.5 * (k + k.T)
    m_rb = np.asarray(model.rigid_body_mass_matrix())
    scale = float(model.added_mass_scale)
    patterns = _rigid_patterns(model)
    omega2, vecs = scipy.linalg.eigh(k, m_rb + scale * np.asarray(model.added_mass_inf))
    modes = []
    for i in range(omega2.size):
        w2, phi, clamped, unconverged = float(omega2[i]), vecs[:, i], False, False
        if added_mass == "frequency" and w2 > 0:
            unconverged = True
            for _ in range(max_iterations):
                w = np.sqrt(w2)
                clamped = w < db.omega[0]
                a = db.interp("added_mass", np.clip(w, db.omega[0], db.omega[-1]))[0]
                mm = m_rb + scale * a
                ws, vs = _eig(k, mm)
                pick = int(np.argmax([_mac(phi, vs[:, c], mm) for c in range(ws.size)]))
                if not ws[pick] > 0:
                    unconverged = True
                    break
                converged = abs(ws[pick] - w2) <= tol * abs(w2)
                w2, phi = float(ws[pick]), vs[:, pick]
                if converged:
                    unconverged = False
                    break
            mass = m_rb + scale * db.interp("added_mass", np.clip(np.sqrt(max(w2, 0)), db.omega[0], db.omega[-1]))[0]
            if unconverged:  # A(omega) indefinite or the iteration wanders: keep the A_inf mode and say so
                w2, phi, clamped = float(omega2[i]), vecs[:, i], False
                mass = m_rb + scale * np.asarray(model.added_mass_inf)
        else:
            mass = m_rb + scale * np.asarray(model.added_mass_inf)
        omega = float(np.sqrt(w2)) if w2 > 0 else 0.0
        shape = (phi / np.sqrt(phi @ mass @ phi)).reshape(model.n_bodies, 6)
        description, participation = _describe(shape, mass, patterns, model.body_names)
        modes.append(Mode(0, omega, 2 * np.pi / omega if omega > 0 else float("inf"),
                          omega / (2 * np.pi), description, shape, participation, added_mass_clamped=bool(clamped),
                          extra={"added_mass_iteration_converged": not unconverged} if added_mass == "frequency" else {}))
    return _order(modes)[: n or None]


def _split(state):
    """(positions, velocities) field names of an element state with second-order structure."""
    pairs = [("position", "velocity"), ("length", "length_rate")]
    return [(x, u) for x, u in pairs if hasattr(state, x) and hasattr(state, u)]


def _first_order_modes(model, n):
    """Undamped modes of the system with element states (lumped-mass lines): the Jacobian of the accelerations
    with respect to all configuration coordinates (float q, line node positions, pulley pay-out) at the static
    state with every velocity zero, A_inf added mass and no radiation memory; eig(A) = -omega^2.  Damping
    terms act on velocities only, so they drop out exactly."""
    from jax.flatten_util import ravel_pytree

    q_static, elements, _ = static_state(model)
    nd = model.n_dofs
    splits = [_split(s) if s is not None else [] for s in elements]
    if any(s is not None and not sp for s, sp in zip(elements, splits)):
        raise ValueError("an element state without position/velocity fields: its modes cannot be formed.")
    config = [{x: getattr(s, x) for x, _ in sp} for s, sp in zip(elements, splits)]
    flat_cfg, unravel = ravel_pytree(config)
    minv = jnp.linalg.inv(model.total_mass_matrix())

    def states(cfg):
        out = []
        for s, sp, c in zip(elements, splits, cfg):
            if s is None:
                out.append(None)
                continue
            for x, u in sp:
                s = eqx.tree_at(lambda st, x=x: getattr(st, x), s, c[x])
                s = eqx.tree_at(lambda st, u=u: getattr(st, u), s, jnp.zeros_like(getattr(s, u)))
            out.append(s)
        return tuple(out)

    def acc(x):
        qf, cfg = x[:nd], unravel(x[nd:])
        q = qf.reshape(-1, 6)
        fe, ds = model.element_forces(0.0, q, jnp.zeros_like(q), states(cfg))
        a_floats = minv @ (-model.hydrostatic_stiffness @ qf + fe.reshape(-1))
        a_el = [{x_: getattr(d, u_) for x_, u_ in sp} for d, sp in zip(ds, splits)]
        return jnp.concatenate([a_floats, ravel_pytree(a_el)[0]])

    x0 = jnp.concatenate([q_static.reshape(-1), flat_cfg])
    jac = np.asarray(jax.jacfwd(acc)(x0))
    lam, vecs = np.linalg.eig(jac)
    mass = np.asarray(model.total_mass_matrix())
    patterns = _rigid_patterns(model)
    modes = []
    for i in np.flatnonzero((lam.real < 0) & (np.abs(lam.imag) <= 1e-6 * np.abs(lam.real))):
        vec = vecs[:, i].real
        wn = float(np.sqrt(-lam[i].real))
        phi = vec[:nd]
        float_disp = float(np.abs(phi).max())
        cfg = unravel(vec[nd:])
        shape = (phi / np.sqrt(max(phi @ mass @ phi, 1e-300))).reshape(model.n_bodies, 6)
        description, participation = _describe(shape, mass, patterns, model.body_names)
        line, line_disp = _line_mode(model, cfg)
        if line is not None and line_disp > 3.0 * float_disp:
            description = line
        modes.append(Mode(0, wn, 2 * np.pi / wn, wn / (2 * np.pi), description, shape, participation,
                          element_share=float(line_disp / (line_disp + float_disp))))
    return modes


def _line_mode(model, cfg):
    """("line j vertical|horizontal|axial", largest node displacement) of a configuration vector, or (None, 0)."""
    best, best_disp = None, 0.0
    for e, c in zip(model.forces, cfg):
        if "position" not in c or not hasattr(e, "line_names"):
            continue
        pos = np.asarray(c["position"])  # (nl, nodes, 3)
        for j, name in enumerate(e.line_names):
            disp = np.linalg.norm(pos[j], axis=-1)
            if disp.max() > best_disp:
                k = int(np.argmax(disp))
                d = pos[j, k]
                axis = np.asarray(e.pulley[j]) - np.asarray(model.body_position[e.body[j]])
                axis = axis / np.linalg.norm(axis)
                axial = abs(d @ axis)
                vertical = abs(d[2])
                horizontal = np.linalg.norm(d - (d @ axis) * axis - d[2] * np.array([0, 0, 1.0]))
                kind = max((("axial", axial), ("vertical", vertical), ("horizontal", horizontal)), key=lambda p: p[1])[0]
                best, best_disp = f"{name} {kind}", float(disp.max())
    return best, best_disp
