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
3. With the poles fixed, :math:`C_r` and :math:`B_r` are re-fitted by alternating
   linear least squares to the database's complex :math:`K(i\omega)` over the band, so
   the model matches both :math:`B(\omega)` and :math:`A(\omega) - A_\infty` there.

DOFs are scaled by :math:`1/\sqrt{\max_\omega B_{ii}}` before the fit, so that
rotations (rad) and translations (m) weigh alike; the reported errors are relative
Frobenius norms over the band in this scaling.  The order is the smallest of a
ladder of candidate orders that meets ``tolerance`` for both B and A - A_inf, and
then made passive: the smallest change of :math:`C_r` (in the data-fit metric)
that makes the Hermitian part of :math:`\hat K(i\omega)` positive semi-definite
from 0 to 3 omega_max (residue perturbation, Gustavsen & Semlyen 2001), so energy
can only leave the floats through radiation.  The database's own margin is
reported beside the fit's, since the BEM's B is itself slightly indefinite.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class RadiationFit:
    """A fitted radiation state-space model :math:`(A_r, B_r, C_r)` and its quality.

    Attributes:
        a: (nr, nr) state matrix [1/s]; b: (nr, n) input matrix; c: (n, nr) output matrix.
        order: nr.
        error_damping: relative error in B(omega) over the database band.
        error_added_mass: relative error in A(omega) - A_inf over the band.
        max_real_pole: largest real part of the poles [1/s] (< 0: stable).
        passivity_margin: smallest eigenvalue of the Hermitian part of the scaled
            fitted K(i omega) from 0 to 3 omega_max, relative to the largest
            (>= 0: passive).
        data_passivity_margin: the same for the database's (symmetrised) B(omega).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    order: int
    error_damping: float
    error_added_mass: float
    max_real_pole: float
    passivity_margin: float
    data_passivity_margin: float

    def transfer(self, omega) -> np.ndarray:
        """Fitted :math:`K(i\\omega)`, shape (n_omega, n, n)."""
        return _transfer(self.a, self.b, self.c, np.atleast_1d(omega))

    def summary(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in ("a", "b", "c")}


def _transfer(a, b, c, omega):
    return c[None] @ _resolvent_times(a, b, np.asarray(omega, dtype=float))


def real_modal_form(a, b, c):
    """The same system in real block-diagonal (modal) coordinates.

    A conjugate pole pair sigma +- i omega with eigenvector v_r +- i v_i becomes the
    2x2 block [[sigma, omega], [-omega, sigma]] on the states (v_r, v_i); a real pole a
    1x1 block.  The transfer function is unchanged and the state update costs O(order)
    instead of O(order^2).

    Returns:
        (pair_sigma (np,), pair_omega (np,), real_poles (nx,), b' (2np + nx, n), c' (n, 2np + nx));
        states are ordered [real parts of the pairs, imaginary parts of the pairs, real poles].
    """
    lam, vec = np.linalg.eig(a)
    pair = lam.imag > 1e-9 * np.abs(lam).max()
    real = np.abs(lam.imag) <= 1e-9 * np.abs(lam).max()
    vp = vec[:, pair]
    # normalise each eigenvector for conditioning (any complex scale is allowed)
    vp = vp / np.linalg.norm(vp, axis=0)
    vx = np.real(vec[:, real])
    vx = vx / np.linalg.norm(vx, axis=0)
    t = np.concatenate([vp.real, vp.imag, vx], axis=1)
    b_m = np.linalg.solve(t, b)
    c_m = c @ t
    return lam[pair].real, lam[pair].imag, lam[real].real, b_m, c_m


def retardation_kernel(omega, damping, t, *, tail_power: float = 3.0, omega_cut: float | None = None):
    r""":math:`K(t) = (2/\pi)\int_0^\infty B(\omega)\cos\omega t\,d\omega` by trapezoidal quadrature.

    Args:
        omega: database frequencies (nw,), increasing [rad/s].
        damping: B(omega), shape (nw, n, n) (or (nw, p, q): a block of the kernel).
        t: times [s], shape (nt,).
        tail_power: B decays as omega^-tail_power beyond the database.
        omega_cut: upper limit of the integral (default 4 omega_max).
    Returns:
        K(t), shape (nt, n, n) (or (nt, p, q)).
    """
    omega = np.asarray(omega, dtype=float)
    wmax = omega[-1]
    omega_cut = omega_cut or 4.0 * wmax
    dw = min(np.min(np.diff(omega)) / 4.0, np.pi / (4.0 * max(t[-1], 1e-9)))
    grid = np.arange(0.0, omega_cut + dw, dw)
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
    return ((2.0 / np.pi) * cos @ bg).reshape((len(t),) + damping.shape[1:])


def _era(h):
    """Ho-Kalman/Kung realisation of Markov parameters h[k] = C Ad^k B, k = 0..2m."""
    nt, n, _ = h.shape
    m = (nt - 1) // 2
    h0 = np.block([[h[i + j] for j in range(m)] for i in range(m)])
    h1 = np.block([[h[i + j + 1] for j in range(m)] for i in range(m)])
    u, s, vt = np.linalg.svd(h0, full_matrices=False)
    return u, s, vt, h1, m


def _realise(u, s, vt, h1, order, n, dt, n_out=None):
    """Order-``order`` realisation with ``n`` inputs and ``n_out`` (default ``n``) outputs."""
    ur, sr, vr = u[:, :order], s[:order], vt[:order]
    si = 1.0 / np.sqrt(sr)
    ad = (si[:, None] * (ur.T @ h1 @ vr.T)) * si[None, :]
    co = np.sqrt(sr)[:, None] * vr
    ob = ur * np.sqrt(sr)[None, :]
    b = co[:, :n]
    c = ob[: n if n_out is None else n_out, :]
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
    return (vec[None] * d[:, None, :]) @ vinv[None]


def _resolvent_times(a, b, omega):
    """(i w I - A)^{-1} B for every w without forming the full resolvent: (nw, nr, n) complex."""
    lam, vec = np.linalg.eig(a)
    vb = np.linalg.solve(vec, b)
    d = 1.0 / (1j * omega[:, None] - lam[None, :])
    return vec[None] @ (d[:, :, None] * vb[None])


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


def _enforce_passivity(a, b, c, omega, check, iterations: int = 60, margin: float = 1e-6):
    """Smallest change of C (in the data-fit metric) that makes Re K(i w) PSD on ``check``.

    Residue perturbation with linearised eigenvalue constraints (Gustavsen & Semlyen
    2001): for every negative eigenpair (lambda, u) of the Hermitian part at a check
    frequency, require Re(u^H dC G u) = -lambda + margin, and pick the dC of least
    sum_w ||dC G(w)||_F^2 over the database band by the minimum-norm formula in that
    metric.  Repeated until no eigenvalue is negative.
    """
    g_band = _resolvent_times(a, b, omega)  # (nw, nr, n)
    gram = np.einsum("wri,wsi->rs", g_band, g_band.conj()).real
    gram += 1e-12 * np.trace(gram) / gram.shape[0] * np.eye(gram.shape[0])
    gram_inv = np.linalg.inv(gram)
    g_check = _resolvent_times(a, b, check)
    for _ in range(iterations):
        k = c[None] @ g_check
        herm = 0.5 * (k + np.conj(np.transpose(k, (0, 2, 1))))
        lam, vec = np.linalg.eigh(herm)
        scale = lam.max()
        rows, rhs = [], []
        # Constrain the negative eigenpairs at the local minima of the smallest
        # eigenvalue over frequency (a few per violation band), not at every grid point.
        low = lam[:, 0]
        minima = np.nonzero((low < margin * scale) & (low <= np.r_[np.inf, low[:-1]]) & (low <= np.r_[low[1:], np.inf]))[0]
        pairs = [(iw, il) for iw in minima for il in np.nonzero(lam[iw] < margin * scale)[0]]
        for iw, il in pairs:
            u = vec[iw, :, il]
            gu = g_check[iw] @ u  # (nr,)
            rows.append(np.real(np.conj(u)[:, None] * gu[None, :]))  # (n, nr): d/dC of u^H C G u
            rhs.append(margin * scale - lam[iw, il])
        if not rows:
            break
        rows = np.array(rows)  # (m, n, nr)
        w = rows @ gram_inv  # N^-1 a_k, as (n, nr) matrices
        mat = np.einsum("kij,lij->kl", rows, w)
        y = np.linalg.lstsq(mat, np.array(rhs), rcond=None)[0]
        c = c + np.einsum("k,kij->ij", y, w)
    return c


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
        orders: candidate orders, tried in increasing order (default: 1 to 10 times n).
        dt: kernel sampling step [s] (default: Nyquist at 3 omega_max).
        duration: length of the sampled kernel [s].
    """
    omega = np.asarray(omega, dtype=float)
    n = added_mass_inf.shape[0]
    scale = 1.0 / np.sqrt(np.maximum(np.max(np.abs(np.diagonal(radiation_damping, axis1=1, axis2=2)), axis=0), 1e-30))
    dmat = scale[:, None] * scale[None, :]
    # Reciprocity (A_ij = A_ji, B_ij = B_ji) holds exactly for the physics; the BEM
    # breaks it by discretisation error, so the symmetric parts are fitted.
    bs = 0.5 * (radiation_damping + np.transpose(radiation_damping, (0, 2, 1))) * dmat
    am = added_mass - added_mass_inf[None]
    as_ = 0.5 * (am + np.transpose(am, (0, 2, 1))) * dmat
    k_data = bs + 1j * omega[:, None, None] * as_
    dt = dt or np.pi / (3.0 * omega[-1])
    nt = int(round(duration / dt)) | 1
    t = np.arange(nt) * dt
    kt = retardation_kernel(omega, bs, t, omega_cut=np.pi / dt)
    # Markov parameters of the sampled system (impulse-invariant: h_k = K(k dt) dt).
    u, s, vt, h1, m = _era(kt * dt)
    if orders is None:
        orders = tuple(f * n for f in (1, 2, 3, 4, 5, 6, 8, 10) if f * n <= len(s))
    check = np.linspace(0.02 * omega[0], 3.0 * omega[-1], 8 * len(omega))
    best = None
    for order in orders:
        a, b, c = _realise(u, s, vt, h1, order, n, dt)
        b, c = _refine(a, b / dt, c, omega, k_data)
        c = _enforce_passivity(a, b, c, omega, check)
        kf = _transfer(a, b, c, omega)
        err_b = np.linalg.norm(kf.real - bs) / np.linalg.norm(bs)
        err_a = np.linalg.norm(kf.imag / omega[:, None, None] - as_) / np.linalg.norm(as_)
        herm = np.array([np.linalg.eigvalsh(0.5 * (x + x.conj().T)) for x in _transfer(a, b, c, check)])
        data_herm = np.array([np.linalg.eigvalsh(x) for x in bs])
        fit = RadiationFit(
            a=a,
            b=b / scale[None, :],
            c=c / scale[:, None],
            order=order,
            error_damping=float(err_b),
            error_added_mass=float(err_a),
            max_real_pole=float(np.linalg.eigvals(a).real.max()),
            passivity_margin=float(herm.min() / herm.max()),
            data_passivity_margin=float(data_herm.min() / data_herm.max()),
        )
        LOG.info("radiation fit order %d: err B %.4f, err A %.4f, passivity margin %.2e", order, err_b, err_a, fit.passivity_margin)
        if best is None or max(err_b, err_a) < max(best.error_damping, best.error_added_mass):
            best = fit
        if err_b < tolerance and err_a < tolerance:
            return fit
    LOG.warning(
        "radiation fit did not reach tolerance %.3g (best order %d: B error %.4f, A error %.4f, passivity %.2e)",
        tolerance, best.order, best.error_damping, best.error_added_mass, best.passivity_margin,
    )
    return best
