r"""Radiation memory as a fitted state-space system (host side, NumPy).

Cummins' radiation force is :math:`-A_\infty \ddot x - \int_0^t K(t-\tau)\dot x(\tau)d\tau`
with the retardation kernel

.. math:: K(t) = \frac{2}{\pi}\int_0^\infty B(\omega)\cos(\omega t)\,d\omega,
   \qquad K(i\omega) = B(\omega) + i\omega\,(A(\omega) - A_\infty).

The convolution is replaced by :math:`\dot z = A_r z + B_r \dot x`,
:math:`F_{mem} = -C_r z`, identified for the whole coupled (6 nb x 6 nb) kernel
at once:

1. :math:`K(t)` is sampled from :math:`B(\omega)` (linear to zero below the first
   database frequency; above the last one a tail :math:`B(\omega_{max})
   (\omega_{max}/\omega)^3`, the decay of the damping of a surface-piercing body,
   up to the Nyquist frequency of the sampling).
2. A minimal MIMO realisation of the sampled kernel is found by the eigensystem
   realisation algorithm (Ho-Kalman / Kung: SVD of the block Hankel matrix;
   Kristiansen & Egeland 2005, Taghipour et al. 2008), the discrete poles are
   mapped to continuous time by the matrix logarithm, and any pole with a
   non-negative real part is reflected into the left half-plane (stability).
3. With the poles fixed, the output matrix :math:`C_r` is re-fitted by linear least
   squares to the database's complex :math:`K(i\omega)` over the database band, so
   the model matches both :math:`B(\omega)` and :math:`A(\omega) - A_\infty` there.

DOFs are scaled by :math:`1/\sqrt{\max_\omega B_{ii}}` before the fit, so that
rotations (rad) and translations (m) weigh alike; the reported errors are relative
Frobenius norms over the band in this scaling.  The order is the smallest of a
ladder of candidate orders that meets ``tolerance`` for both B and A - A_inf and is
passive: where the Hermitian part of the fitted :math:`K(i\omega)` has a negative
eigenvalue anywhere from 0 to 3 omega_max, the smallest diagonal instantaneous
damping D that removes it is added (in the scaled coordinates; typically < 0.5 %
of the largest damping), so energy can only leave the floats through radiation.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class RadiationFit:
    """A fitted radiation state-space model :math:`(A_r, B_r, C_r)` and its quality.

    Attributes:
        a: (nr, nr) state matrix [1/s]; b: (nr, n) input matrix; c: (n, nr) output matrix.
        d: (n, n) diagonal, non-negative instantaneous damping that makes the model
            passive (zero where the fit already is); F_mem = -(C z + D v).
        order: nr.
        error_damping: relative error in B(omega) over the database band.
        error_added_mass: relative error in A(omega) - A_inf over the band.
        max_real_pole: largest real part of the poles [1/s] (< 0: stable).
        passivity_margin: smallest eigenvalue of the Hermitian part of the scaled
            fitted K(i omega) (with D) from 0 to 3 omega_max, relative to the largest
            (>= 0: passive).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    order: int
    error_damping: float
    error_added_mass: float
    max_real_pole: float
    passivity_margin: float

    def transfer(self, omega) -> np.ndarray:
        """Fitted :math:`K(i\\omega)`, shape (n_omega, n, n)."""
        return _transfer(self.a, self.b, self.c, np.atleast_1d(omega)) + self.d[None]

    def summary(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in ("a", "b", "c", "d")}


def _transfer(a, b, c, omega):
    return c[None] @ _resolvent(a, np.asarray(omega, dtype=float)) @ b[None]


def retardation_kernel(omega, damping, t, *, tail_power: float = 3.0, omega_cut: float | None = None):
    r""":math:`K(t) = (2/\pi)\int_0^\infty B(\omega)\cos\omega t\,d\omega` by trapezoidal quadrature.

    Args:
        omega: database frequencies (nw,), increasing [rad/s].
        damping: B(omega), shape (nw, n, n).
        t: times [s], shape (nt,).
        tail_power: B decays as omega^-tail_power beyond the database.
        omega_cut: upper limit of the integral (default 4 omega_max).
    Returns:
        K(t), shape (nt, n, n).
    """
    omega = np.asarray(omega, dtype=float)
    wmax = omega[-1]
    omega_cut = omega_cut or 4.0 * wmax
    dw = min(np.min(np.diff(omega)) / 4.0, np.pi / (4.0 * max(t[-1], 1e-9)))
    grid = np.arange(0.0, omega_cut + dw, dw)
    n = damping.shape[1]
    flat = damping.reshape(len(omega), -1)
    inside = grid <= wmax
    bg = np.empty((grid.size, flat.shape[1]))
    w_ext = np.concatenate([[0.0], omega])
    for j in range(flat.shape[1]):
        bg[inside, j] = np.interp(grid[inside], w_ext, np.concatenate([[0.0], flat[:, j]]))
    bg[~inside] = flat[-1][None, :] * (wmax / grid[~inside, None]) ** tail_power
    weights = np.full(grid.size, dw)
    weights[0] = weights[-1] = 0.5 * dw
    cos = np.cos(np.outer(t, grid)) * weights[None, :]
    return ((2.0 / np.pi) * cos @ bg).reshape(len(t), n, n)


def _era(h, order):
    """Ho-Kalman/Kung realisation of Markov parameters h[k] = C Ad^k B, k = 0..2m."""
    nt, n, _ = h.shape
    m = (nt - 1) // 2
    h0 = np.block([[h[i + j] for j in range(m)] for i in range(m)])
    h1 = np.block([[h[i + j + 1] for j in range(m)] for i in range(m)])
    u, s, vt = np.linalg.svd(h0, full_matrices=False)
    return u, s, vt, h1, m


def _realise(u, s, vt, h1, order, n, dt):
    ur, sr, vr = u[:, :order], s[:order], vt[:order]
    si = 1.0 / np.sqrt(sr)
    ad = (si[:, None] * (ur.T @ h1 @ vr.T)) * si[None, :]
    co = np.sqrt(sr)[:, None] * vr
    ob = ur * np.sqrt(sr)[None, :]
    b = co[:, :n]
    c = ob[:n, :]
    lam, vec = np.linalg.eig(ad)
    # Continuous poles; discrete poles on the negative real axis have no real log:
    # treat them as heavily damped (they stem from Nyquist-level content).
    lam = np.where(np.abs(lam) < 1e-12, 1e-12, lam)
    s_c = np.log(lam.astype(complex)) / dt
    s_c = np.where(s_c.real >= -1e-6, -np.abs(s_c.real) - 1e-3, s_c.real) + 1j * s_c.imag
    a = (vec @ np.diag(s_c) @ np.linalg.inv(vec)).real
    # Input matrix of the continuous model: h_k = C e^{A k dt} B directly, so B is kept.
    return a, b, c


def _resolvent(a, omega):
    """(i w I - A)^{-1} for every w, via one eigendecomposition of A: (nw, nr, nr) complex."""
    lam, vec = np.linalg.eig(a)
    vinv = np.linalg.inv(vec)
    d = 1.0 / (1j * omega[:, None] - lam[None, :])
    return np.einsum("ik,wk,kj->wij", vec, d, vinv)


def _lstsq_real(design, target):
    """Real X minimising sum_w ||design_w X - target_w||_F^2 (complex design and target)."""
    lhs = np.einsum("wki,wkj->ij", design.conj(), design).real
    rhs = np.einsum("wki,wkj->ij", design.conj(), target).real
    lhs += 1e-12 * np.trace(lhs) / lhs.shape[0] * np.eye(lhs.shape[0])
    return np.linalg.solve(lhs, rhs)


def _refine(a, b, c, omega, k_data, iterations=4):
    """Alternating least squares on C then B with the poles (A) fixed."""
    res = _resolvent(a, omega)
    for _ in range(iterations):
        g = res @ b  # (nw, nr, n): K = C g
        c = _lstsq_real(np.transpose(g, (0, 2, 1)), np.transpose(k_data, (0, 2, 1))).T
        h = c[None] @ res  # (nw, n, nr): K = h B
        b = _lstsq_real(h, k_data)
    return b, c


def fit_radiation(
    omega,
    added_mass,
    radiation_damping,
    added_mass_inf,
    *,
    tolerance: float = 0.03,
    orders: tuple[int, ...] | None = None,
    dt: float | None = None,
    duration: float = 3.0,
) -> RadiationFit:
    """Identify the radiation state-space model of the coupled floats.

    Args:
        omega: (nw,) database frequencies [rad/s].
        added_mass, radiation_damping: (nw, n, n).
        added_mass_inf: (n, n).
        tolerance: required relative error in both B and A - A_inf.
        orders: candidate orders, tried in increasing order.
        dt: kernel sampling step [s] (default: Nyquist at 5 omega_max).
        duration: length of the sampled kernel [s].
    """
    omega = np.asarray(omega, dtype=float)
    n = added_mass_inf.shape[0]
    scale = 1.0 / np.sqrt(np.maximum(np.max(np.abs(np.diagonal(radiation_damping, axis1=1, axis2=2)), axis=0), 1e-30))
    dmat = scale[:, None] * scale[None, :]
    bs = radiation_damping * dmat
    as_ = (added_mass - added_mass_inf[None]) * dmat
    k_data = bs + 1j * omega[:, None, None] * as_
    dt = dt or np.pi / (5.0 * omega[-1])
    nt = int(round(duration / dt)) | 1
    t = np.arange(nt) * dt
    kt = retardation_kernel(omega, bs, t, omega_cut=np.pi / dt)
    # Markov parameters of the sampled system (impulse-invariant: h_k = K(k dt) dt).
    u, s, vt, h1, m = _era(kt * dt, None)
    if orders is None:
        orders = tuple(o for o in (6, 12, 18, 24, 30, 36, 48, 60, 72, 90, 108, 126, 150, 180, 216) if o <= min(len(s), 6 * n))
    check = np.linspace(0.05 * omega[0], 3.0 * omega[-1], 8 * len(omega))
    best = None
    for order in orders:
        a, b, c = _realise(u, s, vt, h1, order, n, dt)
        b, c = _refine(a, b / dt, c, omega, k_data)
        # Passivity: the Hermitian part of K(i w) must be PSD at every frequency.
        herm = np.array([np.linalg.eigvalsh(0.5 * (x + x.conj().T)) for x in _transfer(a, b, c, check)])
        violation = max(0.0, -float(herm.min()))
        d_scaled = 1.01 * violation * np.eye(n)
        kf = _transfer(a, b, c, omega) + d_scaled[None]
        err_b = np.linalg.norm(kf.real - bs) / np.linalg.norm(bs)
        err_a = np.linalg.norm(kf.imag / omega[:, None, None] - as_) / np.linalg.norm(as_)
        fit = RadiationFit(
            a=a,
            b=b / scale[None, :],
            c=c / scale[:, None],
            d=d_scaled / dmat,
            order=order,
            error_damping=float(err_b),
            error_added_mass=float(err_a),
            max_real_pole=float(np.linalg.eigvals(a).real.max()),
            passivity_margin=float((herm.min() + 1.01 * violation) / herm.max()),
        )
        LOG.info("radiation fit order %d: err B %.4f, err A %.4f, feedthrough %.2e", order, err_b, err_a, violation)
        if best is None or max(err_b, err_a) < max(best.error_damping, best.error_added_mass):
            best = fit
        if err_b < tolerance and err_a < tolerance:
            return fit
    LOG.warning(
        "radiation fit did not reach tolerance %.3g (best order %d: B error %.4f, A error %.4f, passivity %.2e)",
        tolerance, best.order, best.error_damping, best.error_added_mass, best.passivity_margin,
    )
    return best
