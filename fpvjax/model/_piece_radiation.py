r"""Radiation memory as a sum of small pieces (block-sparse), for large arrays.

Each piece :math:`P` (one float for ``interaction = "none"``; a rectangle of up to
:math:`(R+1)^2` neighbouring floats for ``"neighbourhood"``, see
:mod:`fpvjax.hydro._neighbourhood`) carries its own states, driven by the velocities
of its floats and acting on the same floats:

.. math::
    \dot z_P = A_P z_P + B_P \dot q_P, \qquad F = -\sum_P E_P C_P z_P,

with :math:`A_P` in real modal form (2x2 blocks for pole pairs, 1x1 for real poles),
as :class:`fpvjax.model.Radiation`.  Each piece is a passive fit
(:mod:`fpvjax.model._piece_fit`), so the sum is passive.  Updating all states costs
:math:`\sum_P r_P\,(2\cdot 6 s_P + 2)` multiply-adds, linear in the number of floats,
where one model of the whole coupled kernel costs :math:`\propto n_{dof}^2`.

Pieces are padded to the largest piece (inert states: pole -1 1/s, zero input and
output; missing members: the piece's first float with zero input and output), so
that all pieces update in one vectorised operation.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._model import Radiation
from ._radiation import RadiationFit, real_modal_form


class PieceRadiation(eqx.Module):
    """Radiation states piece by piece (same interface as :class:`Radiation`: ``order``,
    ``state_derivative(z, v)``, ``output(z)``).

    Attributes:
        pair_sigma, pair_omega: (npiece, np) real and imaginary parts of each piece's pole pairs [1/s].
        real_poles: (npiece, nx) real poles [1/s].
        b: (npiece, r, 6 s) input matrices, r = 2 np + nx, s the largest piece's float count;
        c: (npiece, 6 s, r) output matrices.
        members: (npiece, s) float indices of each piece (static).
        n_active: states that are not padding (static).
    """

    pair_sigma: jnp.ndarray
    pair_omega: jnp.ndarray
    real_poles: jnp.ndarray
    b: jnp.ndarray
    c: jnp.ndarray
    members: tuple = eqx.field(static=True)
    n_active: int = eqx.field(static=True)

    @property
    def order(self) -> int:
        return self.b.shape[0] * self.b.shape[1]

    @property
    def n_bodies(self) -> int:
        return 1 + max(max(m) for m in self.members)

    def _single(self) -> bool:
        """One float per piece, each float once, in order: no gather or scatter needed."""
        return len(self.members[0]) == 1 and tuple(m[0] for m in self.members) == tuple(range(len(self.members)))

    def state_derivative(self, z, v):
        npiece, r = self.b.shape[:2]
        npair = self.pair_sigma.shape[1]
        z = z.reshape(npiece, r)
        zr, zi, zx = z[:, :npair], z[:, npair : 2 * npair], z[:, 2 * npair :]
        dz = jnp.concatenate([
            self.pair_sigma * zr + self.pair_omega * zi,
            -self.pair_omega * zr + self.pair_sigma * zi,
            self.real_poles * zx,
        ], axis=1)
        v = v.reshape(-1, 6)
        vp = v if self._single() else v[np.asarray(self.members)]  # (npiece, s, 6)
        return (dz + jnp.einsum("prk,pk->pr", self.b, vp.reshape(npiece, -1))).reshape(-1)

    def output(self, z):
        """C z, shape (6 nb,): the radiation memory force is its negative."""
        npiece, r = self.b.shape[:2]
        contrib = jnp.einsum("pkr,pr->pk", self.c, z.reshape(npiece, r))  # (npiece, 6 s)
        if self._single():
            return contrib.reshape(-1)
        members = np.asarray(self.members)
        out = jnp.zeros((self.n_bodies, 6), dtype=contrib.dtype).at[members].add(contrib.reshape(members.shape + (6,)))
        return out.reshape(-1)

    def multiply_adds(self) -> dict:
        """Multiply-adds of one state update and one output (padding included), by part; deterministic."""
        npiece, r, n_in = self.b.shape
        npair, nx = self.pair_sigma.shape[1], self.real_poles.shape[1]
        out = {"modal": npiece * (4 * npair + nx), "input": npiece * r * n_in, "output": npiece * n_in * r}
        out["total"] = sum(out.values())
        return out

    def to_dense(self) -> Radiation:
        """The same transfer function as one dense :class:`Radiation` (for linear analysis and checks).

        States are reordered as the dense form wants them (all pieces' pair real parts, then
        pair imaginary parts, then real poles)."""
        npiece, r = self.b.shape[:2]
        npair = self.pair_sigma.shape[1]
        nx = r - 2 * npair
        nb = self.n_bodies
        b, c = np.asarray(self.b), np.asarray(self.c)
        local = np.arange(r)
        bd = np.zeros((npiece * r, 6 * nb))
        cd = np.zeros((6 * nb, npiece * r))
        for p, mem in enumerate(self.members):
            idx = np.where(local < npair, p * npair + local,
                           np.where(local < 2 * npair, npiece * npair + p * npair + (local - npair),
                                    2 * npiece * npair + p * nx + (local - 2 * npair)))
            dof = (6 * np.asarray(mem)[:, None] + np.arange(6)[None, :]).reshape(-1)
            np.add.at(bd, (idx[:, None], dof[None, :]), b[p])
            np.add.at(cd, (dof[:, None], idx[None, :]), c[p])
        f64 = lambda x: jnp.asarray(np.asarray(x, dtype=float))  # noqa: E731
        return Radiation(pair_sigma=f64(np.asarray(self.pair_sigma).reshape(-1)),
                         pair_omega=f64(np.asarray(self.pair_omega).reshape(-1)),
                         real_poles=f64(np.asarray(self.real_poles).reshape(-1)), b=f64(bd), c=f64(cd))


def piece_radiation(members, fits: list[RadiationFit]) -> PieceRadiation:
    """Assemble :class:`PieceRadiation` from the pieces' float indices and one fit each
    (fits shared between pieces are transformed to modal form once)."""
    members = [tuple(int(i) for i in m) for m in members]
    if len(fits) != len(members) or not members:
        raise ValueError(f"{len(fits)} fits for {len(members)} pieces: give one fit per piece.")
    modal = {}
    for fit in fits:
        if id(fit) not in modal:
            modal[id(fit)] = real_modal_form(fit.a, fit.b, fit.c)
    np_max = max(m[0].size for m in modal.values())
    nx_max = max(m[2].size for m in modal.values())
    s_max = max(len(m) for m in members)
    npiece, r = len(members), 2 * np_max + nx_max
    sigma, omega = -np.ones((npiece, np_max)), np.zeros((npiece, np_max))
    real = -np.ones((npiece, nx_max))
    b = np.zeros((npiece, r, 6 * s_max))
    c = np.zeros((npiece, 6 * s_max, r))
    padded, active = [], 0
    for p, (fit, mem) in enumerate(zip(fits, members)):
        s_, w_, x_, bm, cm = modal[id(fit)]
        npp, nxp, n_in = s_.size, x_.size, 6 * len(mem)
        if bm.shape != (2 * npp + nxp, n_in) or cm.shape != (n_in, 2 * npp + nxp):
            raise ValueError(f"the fit of piece {p} has {bm.shape[1]} inputs and {cm.shape[0]} outputs; its {len(mem)} "
                             f"floats need {n_in}. Suggested solution: fit each piece's own kernel (piece_fits).")
        idx = np.concatenate([np.arange(npp), np_max + np.arange(npp), 2 * np_max + np.arange(nxp)])
        sigma[p, :npp], omega[p, :npp], real[p, :nxp] = s_, w_, x_
        b[p, idx[:, None], np.arange(n_in)[None, :]] = bm
        c[p, np.arange(n_in)[:, None], idx[None, :]] = cm
        padded.append(mem + (mem[0],) * (s_max - len(mem)))
        active += 2 * npp + nxp
    f64 = lambda x: jnp.asarray(np.asarray(x, dtype=float))  # noqa: E731
    return PieceRadiation(pair_sigma=f64(sigma), pair_omega=f64(omega), real_poles=f64(real), b=f64(b), c=f64(c),
                          members=tuple(padded), n_active=int(active))
