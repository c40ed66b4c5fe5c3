r"""The structured linearisation of an fpvjax model for the Rosenbrock-W solver (:mod:`fpvjax.sim._rosenbrock`).

The state is :math:`y = (q, v, z, s)`: float coordinates and velocities, radiation states and
element states.  Its Jacobian has the second-order shape

.. math::
    J = \begin{pmatrix} 0 & I & 0 & 0\\ K_{ff} & D_{ff} & E & K_{fl}, D_{fl}\\ 0 & B_r & A_r & 0\\
        K_{lf}, D_{lf} & & 0 & \text{per line } (0, I; K_{ll}, D_{ll})\end{pmatrix},

with :math:`K_{ff} = M^{-1}(\partial F/\partial q)`, :math:`D_{ff} = M^{-1}(\partial F/\partial\dot q)`
(hydrostatics, linear and quadratic damping, every force element at fixed element states:
``jax.jacfwd`` over the 12 nb float coordinates and velocities), :math:`E = -M^{-1}C_r` and
:math:`(A_r, B_r)` the radiation model (:math:`A_r` in modal 2x2 blocks), and for each
lumped-mass line its own coordinates :math:`p_l` (interior nodes and the paid-out length) and
velocities :math:`w_l`, coupled to the float of its fairlead only (per-line ``jax.jacfwd`` of the
line kernel, ``vmap`` over the lines: every line's Jacobian at the cost of one).  Elements with
other states are left out of :math:`J` (integrated explicitly inside the W-method, which
keeps its order for any :math:`J`).

The solve of :math:`(I - gJ)u = r` eliminates what is cheap to eliminate and never factors the
whole state: :math:`u_q = r_q + g u_v`, :math:`u_p = r_p + g u_w`, the radiation states by the
2x2-block resolvent :math:`R = (I - gA_r)^{-1}`, each line's velocities by its own
(3 (N-1) + 1)-square factorisation, leaving the float velocities' Schur complement
(6 nb square):

.. math::
    \bigl[I - gD_{ff} - g^2K_{ff} - g^2 E R B_r - \textstyle\sum_l S_{fl} S_{ll}^{-1} S_{lf}\bigr] u_v
    = r_v + gK_{ff}r_q + gER\,r_z + \textstyle\sum_l (gK_{fl} r_{p_l} - S_{fl}S_{ll}^{-1} b_l),

:math:`S_{ll} = I - gD_{ll} - g^2K_{ll}`, :math:`S_{lf} = -(gD_{lf} + g^2K_{lf})`,
:math:`S_{fl} = -(gD_{fl} + g^2K_{fl})`, :math:`b_l = r_{w_l} + g(K_{lf}r_q + K_{ll}r_{p_l})`.  The
cost per step is one 6 nb factorisation and one small factorisation per line, linear in
the number of lines.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from ..model._kinematics import float_points
from ..model._line import line_dynamics
from ..model._model import Radiation, State
from ..model._mooring_lm import LineState, LumpedMassMooring
from ..model._piece_radiation import PieceRadiation
from ._rosenbrock import AbstractLinearisation


def _apply_minv(minv, x):
    """M^{-1} x for x (n, ...) with the dense (n, n) inverse or its float blocks (nb, 6, 6)."""
    if minv.ndim == 2:
        return jnp.tensordot(minv, x, axes=1)
    nb = minv.shape[0]
    return jnp.einsum("bij,bj...->bi...", minv, x.reshape((nb, 6) + x.shape[1:])).reshape(x.shape)


def _minv_columns(minv, body):
    """The columns of M^{-1} of float ``body``'s six DOFs (n, 6)."""
    if minv.ndim == 2:
        return minv[:, 6 * body: 6 * body + 6]
    nb = minv.shape[0]
    return jnp.zeros((nb, 6, 6), minv.dtype).at[body].set(minv[body]).reshape(6 * nb, 6)


def _resolvent(radiation, g, x):
    """(I - g A_r)^{-1} x for the modal state matrix A_r (x: (order,) or (order, k))."""
    if isinstance(radiation, Radiation):
        sigma, omega, real = radiation.pair_sigma, radiation.pair_omega, radiation.real_poles
        xs = x.reshape((1,) + x.shape)
    else:
        sigma, omega, real = radiation.pair_sigma, radiation.pair_omega, radiation.real_poles
        xs = x.reshape((sigma.shape[0], -1) + x.shape[1:])
    npair = sigma.shape[-1]
    extra = (None,) * (xs.ndim - 2)
    s_, w_, r_ = (jnp.atleast_2d(a)[(Ellipsis,) + extra] for a in (sigma, omega, real))
    xr, xi, xx = xs[:, :npair], xs[:, npair:2 * npair], xs[:, 2 * npair:]
    diag = 1.0 - g * s_
    det = diag * diag + (g * w_) ** 2
    yr = (diag * xr + g * w_ * xi) / det
    yi = (-g * w_ * xr + diag * xi) / det
    return jnp.concatenate([yr, yi, xx / (1.0 - g * r_)], axis=1).reshape(x.shape)


def _radiation_block(radiation, g, n):
    """C_r R B_r (n, n): the radiation memory's implicit contribution to the float block."""
    if isinstance(radiation, Radiation):
        return radiation.c @ _resolvent(radiation, g, radiation.b)
    rb = jax.vmap(lambda s, w, x, b: _resolvent(Radiation(s, w, x, b, b.T), g, b))(
        radiation.pair_sigma, radiation.pair_omega, radiation.real_poles, radiation.b)
    blocks = jnp.einsum("pkr,prj->pkj", radiation.c, rb)  # (npiece, 6 s, 6 s)
    idx = jnp.asarray([[6 * m + k for m in mem for k in range(6)] for mem in radiation.members])
    out = jnp.zeros((n, n), blocks.dtype)
    return out.at[idx[:, :, None], idx[:, None, :]].add(blocks)


def _line_local(line, pulley, fpos, fvel, p, w):
    """One line's accelerations of (nodes, paid-out length) and force on the fairlead, from its ends and state."""
    npos, nvel = p[:-1].reshape(-1, 3), w[:-1].reshape(-1, 3)
    acc, length_acc, force, _ = line_dynamics(line, npos, nvel, p[-1], w[-1], fpos, fvel, pulley)
    return jnp.concatenate([acc.reshape(-1), length_acc[None]]), force


def _line_coordinates(s: LineState):
    nl = s.length.shape[0]
    return (jnp.concatenate([s.position.reshape(nl, -1), s.length[:, None]], axis=1),
            jnp.concatenate([s.velocity.reshape(nl, -1), s.length_rate[:, None]], axis=1))


def _line_state(p, w, like: LineState):
    return LineState(position=p[:, :-1].reshape(like.position.shape), velocity=w[:, :-1].reshape(like.velocity.shape),
                     length=p[:, -1], length_rate=w[:, -1])


def _skew_times(lever, x):
    """lever x columns of x: (nl, 3) x (nl, 3, k) -> (nl, 3, k)."""
    return jnp.cross(lever[:, :, None], x, axis=1)


class _LineJacobian(eqx.Module):
    body: tuple = eqx.field(static=True)
    kll: jnp.ndarray   # (nl, m, m)  d(line acc)/d p
    dll: jnp.ndarray   # (nl, m, m)  d(line acc)/d w
    klf: jnp.ndarray   # (nl, m, 6)  d(line acc)/d q_b
    dlf: jnp.ndarray   # (nl, m, 6)  d(line acc)/d v_b
    gp: jnp.ndarray    # (nl, 6, m)  d(load on float b)/d p
    gw: jnp.ndarray    # (nl, 6, m)  d(load on float b)/d w


def _line_jacobian(e: LumpedMassMooring, model, q, v, s: LineState) -> _LineJacobian:
    fpos, fvel, lever = float_points(model.body_position, q, v, e.body, e.fairlead)
    p, w = _line_coordinates(s)
    jac = jax.vmap(jax.jacfwd(_line_local, argnums=(2, 3, 4, 5)))(e.line, e.pulley, fpos, fvel, p, w)
    (a_fp, a_fv, a_p, a_w), (f_fp, f_fv, f_p, f_w) = jac
    del f_fp, f_fv  # the force's dependence on the floats is in the float block (jacfwd over q, v)
    kin = jax.jacfwd(lambda q_, v_: float_points(model.body_position, q_, v_, e.body, e.fairlead)[:2], argnums=(0, 1))
    (dpos_dq, _), (dvel_dq, dvel_dv) = kin(q, v)
    rows = jnp.arange(len(e.body))

    def pick(x):  # (nl, 3, nb, 6) -> (nl, 3, 6): each line's own float
        return x[rows, :, jnp.asarray(e.body), :]

    dpos_dq, dvel_dq, dvel_dv = pick(dpos_dq), pick(dvel_dq), pick(dvel_dv)
    klf = a_fp @ dpos_dq + a_fv @ dvel_dq
    dlf = a_fv @ dvel_dv
    gp = jnp.concatenate([f_p, _skew_times(lever, f_p)], axis=1)
    gw = jnp.concatenate([f_w, _skew_times(lever, f_w)], axis=1)
    return _LineJacobian(body=e.body, kll=a_p, dll=a_w, klf=klf, dlf=dlf, gp=gp, gw=gw)


def float_jacobian(model, t, state: State):
    """d(generalised force)/d(q, v) (n, 2n) at fixed radiation and element states: hydrostatics and damping in
    closed form, each force element by its own :meth:`~fpvjax.model.ForceElement.jacobian` (a rope touches two
    floats, a mooring line one), and ``jax.jacfwd`` over the 12 nb coordinates and velocities only for the
    elements that give none."""
    nb, n = model.n_bodies, model.n_dofs
    q, v = state.q, state.v
    kq = -jnp.asarray(model.hydrostatic_stiffness)
    kv = -jnp.diag((model.damping_linear + 2.0 * model.damping_quadratic * jnp.abs(v)).reshape(-1))
    rest = []
    for e, s in zip(model.forces, state.elements or (None,) * len(model.forces)):
        own = e.jacobian(t, q, v, s, model)
        if own is None:
            rest.append((e, s))
        else:
            kq, kv = kq + own[0].reshape(n, n), kv + own[1].reshape(n, n)
    out = jnp.concatenate([kq, kv], axis=1)
    if rest:
        def force(x):
            q_, v_ = x[:n].reshape(nb, 6), x[n:].reshape(nb, 6)
            return sum(e(t, q_, v_, s, model)[0] for e, s in rest).reshape(-1)

        out = out + jax.jacfwd(force)(jnp.concatenate([q.reshape(-1), v.reshape(-1)]))
    return out


class ModelJacobian(eqx.Module):
    kff: jnp.ndarray
    dff: jnp.ndarray
    lines: tuple  # per element: _LineJacobian or None


class ModelLinearisation(AbstractLinearisation):
    """The structured Jacobian and solve above, for ``fpvjax.sim.solve``'s flat state and its
    ``args = (model, load, inverse mass matrix, unravel)``.

    Attributes:
        radiation: put the radiation memory (A_r, B_r, C_r) into J (True), or integrate it explicitly inside
            the W-method (False: cheaper steps; its poles, up to ~150 rad/s, then bound the step by stability).

    The factorisations are explicit inverses (one matrix-vector product per stage instead of two triangular
    solves: on these small, well-conditioned matrices, I - gJ with g J of order 10, the inverse loses nothing
    measurable and the stages cost less).
    """

    radiation: bool = eqx.field(static=True, default=True)

    def linearise(self, fun, t, y, args):
        model, _, minv, unravel = args
        state = unravel(y)
        jac = float_jacobian(model, t, state)
        dfdx = _apply_minv(minv, jac)
        nb = model.n_bodies
        lines = tuple(_line_jacobian(e, model, state.q, state.v, s) if isinstance(e, LumpedMassMooring) else None
                      for e, s in zip(model.forces, state.elements or ()))
        return ModelJacobian(kff=dfdx[:, : 6 * nb], dff=dfdx[:, 6 * nb:], lines=lines)

    def factor(self, jac, g, args):
        model, _, minv, _ = args
        n = model.n_dofs
        s_ff = jnp.eye(n) - g * jac.dff - g * g * jac.kff
        if self._implicit_radiation(model):
            s_ff = s_ff + g * g * _apply_minv(minv, _radiation_block(model.radiation, g, n))
        per_line = []
        for lj in jac.lines:
            if lj is None:
                per_line.append(None)
                continue
            m = lj.kll.shape[-1]
            s_ll = jnp.eye(m) - g * lj.dll - g * g * lj.kll
            lu = jnp.linalg.inv(s_ll)
            x = lu @ -(g * lj.dlf + g * g * lj.klf)  # S_ll^-1 S_lf (nl, m, 6)
            s_fl = -jnp.stack([_minv_columns(minv, b) for b in lj.body]) @ (g * lj.gw + g * g * lj.gp)  # (nl, n, m)
            cols = jnp.asarray([[6 * b + k for k in range(6)] for b in lj.body]).reshape(-1)
            s_ff = s_ff.at[:, cols].add(-jnp.concatenate(list(s_fl @ x), axis=1))
            per_line.append((lu, x, s_fl))
        return g, jnp.linalg.inv(s_ff), tuple(per_line), jac

    def solve(self, factored, r, args):
        g, lu_ff, per_line, jac = factored
        model, _, minv, unravel = args
        nb = model.n_bodies
        rs = unravel(r)
        rq, rv = rs.q.reshape(-1), rs.v.reshape(-1)
        has_rad = self._implicit_radiation(model)
        rz = _resolvent(model.radiation, g, rs.z) if has_rad else rs.z
        bv = rv + g * (jac.kff @ rq)
        if has_rad:
            bv = bv - g * _apply_minv(minv, model.radiation.output(rz))
        solved = []
        for lj, pl, rsl in zip(jac.lines, per_line, rs.elements or ()):
            if lj is None:
                solved.append(None)
                continue
            lu, x, s_fl = pl
            rp, rw = _line_coordinates(rsl)
            rq_b = rs.q[jnp.asarray(lj.body)]
            b = rw + g * (jnp.einsum("lmk,lk->lm", lj.klf, rq_b) + jnp.einsum("lmk,lk->lm", lj.kll, rp))
            xw = jnp.einsum("lmk,lk->lm", lu, b)
            kfl_rp = jnp.einsum("lnk,lk->n", jnp.stack([_minv_columns(minv, bb) for bb in lj.body]),
                                jnp.einsum("lkm,lm->lk", lj.gp, rp))
            bv = bv + g * kfl_rp - jnp.einsum("lnm,lm->n", s_fl, xw)
            solved.append((x, xw, rp))
        uv = lu_ff @ bv
        uv_b = uv.reshape(nb, 6)
        elements = []
        for lj, sol, rsl in zip(jac.lines, solved, rs.elements or ()):
            if lj is None:
                elements.append(rsl)
                continue
            x, xw, rp = sol
            uw = xw - jnp.einsum("lmk,lk->lm", x, uv_b[jnp.asarray(lj.body)])
            elements.append(_line_state(rp + g * uw, uw, rsl))
        uz = _resolvent(model.radiation, g, rs.z + g * model.radiation.state_derivative(jnp.zeros_like(rs.z), uv)) \
            if has_rad else rs.z
        out = State(q=(rq + g * uv).reshape(nb, 6), v=uv_b, z=uz, elements=tuple(elements) if rs.elements is not None else None)
        return ravel_pytree(out)[0]

    def is_finite(self, factored):
        _, lu_ff, per_line, _ = factored
        return jnp.all(jnp.isfinite(lu_ff)) & jnp.all(jnp.asarray(
            [jnp.all(jnp.isfinite(p[0])) for p in per_line if p is not None] or [True]))

    def _implicit_radiation(self, model) -> bool:
        return self.radiation and isinstance(model.radiation, (Radiation, PieceRadiation)) and model.radiation.order > 0
