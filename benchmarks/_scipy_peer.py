"""NumPy/SciPy peer of :meth:`fpvjax.model.Model.vector_field` for ``benchmarks/time_domain.py``.

The same equations as fpvjax (Cummins' equation with the fitted radiation
state-space model, hydrostatics, linear + quadratic "other" damping and a
harmonic excitation with the same start-up ramp), written the way a careful
engineer would write them for ``scipy.integrate.solve_ivp``:

* every matrix is taken from the assembled :class:`~fpvjax.model.Model` and the
  :class:`~fpvjax.model.HarmonicLoad` (``np.asarray`` of the leaves), so the
  equations are identical, not re-derived;
* :math:`(M + s_A A_\\infty)^{-1}` is computed once;
* the right-hand side is vectorised (a handful of BLAS matrix-vector products per
  call), writes into preallocated buffers (``out=``) and allocates only the
  returned derivative (``solve_ivp`` keeps a reference to it, so it must be fresh);
* ``solve_ivp(method="RK45")`` (Dormand-Prince 5(4), the same family and order as
  Tsit5) with the same ``rtol``/``atol`` and ``t_eval`` at the output rate.

State vector: ``y = [q (n), v (n), z (nr)]`` with n = 6 nb, q and v ordered float
by float (as ``State.q.reshape(-1)``), z the radiation states.

Force elements (ropes, lines) are not implemented: :func:`from_model` refuses a
model that has any, so that the peer never silently solves different equations.

``fused=True`` is a second, also legitimate, way of writing it: the whole linear
part is folded into one (2n + nr)^2 matrix ahead of time, so a call is one
matrix-vector product plus the damping and the load.  It is reported beside the
direct form so that the comparison does not hinge on one style.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp


@dataclass
class PeerModel:
    """The NumPy model.  All arrays float64, SI units.

    Attributes:
        minv: (n, n) inverse total mass matrix.
        k: (n, n) hydrostatic stiffness.
        ar, br, cr: (nr, nr), (nr, n), (n, nr) radiation state-space matrices.
        b1, b2: (n,) linear and quadratic damping, flattened float by float.
        omega, f_re, f_im: (nc,), (nc, n), (nc, n) harmonic load; ramp: ramp duration [s].
    """

    minv: np.ndarray
    k: np.ndarray
    ar: np.ndarray
    br: np.ndarray
    cr: np.ndarray
    b1: np.ndarray
    b2: np.ndarray
    omega: np.ndarray
    f_re: np.ndarray
    f_im: np.ndarray
    ramp: float
    fused: bool = False
    n_calls: int = 0
    _buf: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        n, nr = self.k.shape[0], self.ar.shape[0]
        self.n, self.nr = n, nr
        b = self._buf
        for name, size in (("force", n), ("tmp", n), ("damp", n), ("ztmp", nr), ("c", self.omega.size), ("s", self.omega.size)):
            b[name] = np.empty(size)
        if self.fused:
            # d/dt [q; v; z] = L [q; v; z] + [0; Minv (F(t) - D(v)); 0]
            lin = np.zeros((2 * n + nr, 2 * n + nr))
            lin[:n, n:2 * n] = np.eye(n)
            lin[n:2 * n, :n] = -self.minv @ self.k
            lin[n:2 * n, 2 * n:] = -self.minv @ self.cr
            lin[2 * n:, n:2 * n] = self.br
            lin[2 * n:, 2 * n:] = self.ar
            self.lin = lin
            self.minv_f_re = self.f_re @ self.minv.T  # Minv applied to each harmonic's force, (nc, n)
            self.minv_f_im = self.f_im @ self.minv.T

    @property
    def size(self) -> int:
        return 2 * self.n + self.nr

    def ramp_factor(self, t: float) -> float:
        if self.ramp <= 0.0:
            return 1.0
        x = min(max(t / self.ramp, 0.0), 1.0)
        return 0.5 * (1.0 - np.cos(np.pi * x))

    def rhs(self, t, y):
        """dy/dt, the same terms as ``Model.vector_field``."""
        self.n_calls += 1
        n = self.n
        q, v, z = y[:n], y[n:2 * n], y[2 * n:]
        b = self._buf
        r = self.ramp_factor(t)
        np.cos(self.omega * t, out=b["c"])
        np.sin(self.omega * t, out=b["s"])
        # damping b1 v + b2 v|v|
        damp = b["damp"]
        np.abs(v, out=damp)
        damp *= self.b2
        damp += self.b1
        damp *= v
        dy = np.empty(self.size)
        if self.fused:
            np.dot(self.lin, y, out=dy)
            acc = dy[n:2 * n]
            acc += r * (b["c"] @ self.minv_f_re - b["s"] @ self.minv_f_im)
            acc -= np.dot(self.minv, damp, out=b["tmp"])
            return dy
        force = b["force"]
        np.dot(b["c"], self.f_re, out=force)
        force -= np.dot(b["s"], self.f_im, out=b["tmp"])
        force *= r
        force -= np.dot(self.k, q, out=b["tmp"])
        force -= np.dot(self.cr, z, out=b["tmp"])
        force -= damp
        dy[:n] = v
        np.dot(self.minv, force, out=dy[n:2 * n])
        dz = dy[2 * n:]
        np.dot(self.ar, z, out=dz)
        dz += np.dot(self.br, v, out=b["ztmp"])
        return dy

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.size)

    def simulate(self, t_eval: np.ndarray, duration: float, *, rtol: float, atol: float):
        """Integrate from rest.  Returns (q (nt, nb, 6), info dict with wall time, nfev, steps)."""
        self.n_calls = 0
        t0 = time.perf_counter()
        sol = solve_ivp(self.rhs, (0.0, duration), self.initial_state(), method="RK45",
                        t_eval=t_eval, rtol=rtol, atol=atol)
        wall = time.perf_counter() - t0
        if not sol.success:
            raise RuntimeError(f"scipy peer failed: {sol.message}")
        q = sol.y[: self.n].T.reshape(len(t_eval), -1, 6)
        # RK45 uses 6 new evaluations per step (FSAL), plus 2 for the initial step choice.
        return q, {"wall_s": wall, "nfev": int(sol.nfev), "n_steps_est": int(round((sol.nfev - 2) / 6)),
                   "rhs_calls": self.n_calls}


def from_model(model, load, *, fused: bool = False) -> PeerModel:
    """The peer of an assembled fpvjax ``model`` under a ``HarmonicLoad`` ``load``."""
    if model.forces:
        raise ValueError(f"the scipy peer has no force elements; the model has {[e.name for e in model.forces]}")
    if not hasattr(load, "omega"):
        raise TypeError("the scipy peer implements the harmonic (regular-wave) load only")
    a = lambda x: np.array(np.asarray(x), dtype=float)  # noqa: E731
    return PeerModel(
        minv=np.linalg.inv(a(model.total_mass_matrix())),
        k=a(model.hydrostatic_stiffness),
        ar=a(model.radiation.a), br=a(model.radiation.b), cr=a(model.radiation.c),
        b1=a(model.damping_linear).reshape(-1), b2=a(model.damping_quadratic).reshape(-1),
        omega=a(load.omega), f_re=a(load.force_re), f_im=a(load.force_im),
        ramp=float(np.asarray(load.ramp_duration)), fused=fused,
    )
