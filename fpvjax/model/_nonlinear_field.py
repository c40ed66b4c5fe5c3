r"""The incident field near each float as a short Chebyshev series: the many-component wave at the cost of a few.

The nonlinear wave loads evaluate the incident field at a few hundred points on every float, several
times per right-hand side.  Summed directly (:class:`~._nonlinear_wave.IncidentWave`) that is a
cosine, a sine and an exponential per point and per component: for an irregular sea of 256
components it costs a hundred times the rest of the model.  All those points lie within a distance
:math:`R` of their float's reference point (the half-diagonal of the box, whatever its rotation), and
every component is a plane wave along :math:`\xi = \mathbf x\cdot\mathbf e`, so with
:math:`\xi = \xi_b + R s`, :math:`s\in[-1, 1]`, the Jacobi-Anger expansion

.. math::
    e^{-i k R s} = J_0(kR) + 2\sum_{m\ge1}(-i)^m J_m(kR)\,T_m(s)

and a Chebyshev interpolant of each depth profile on :math:`z' \in [-Z, 0]`,
:math:`f_c(z') = \sum_n F_{c n} T_n(1 + 2z'/Z)`, give every field as a double Chebyshev series

.. math::
    \phi(\xi_b + R s, z', t) = \sum_{m<M}\sum_{n<N} T_m(s)\,T_n(u)\;
    \Re\Big[\sum_c r(t)\,a_c\,e^{i(\omega_c t - k_c\xi_b)}\,\varepsilon_m (-i)^m J_m(k_c R)\,F_{c n}\Big],

(:math:`\varepsilon_0 = 1`, else 2).  Per float and time the bracket is a real product of the
components' phasors, (nb, 2 nc) by (2 nc, M N); those maps are smooth in :math:`k_c`, so one shared
basis of rank :math:`r \ll M N` (a truncated SVD, computed once) carries them all, and the product
becomes (nb, 2 nc) by (2 nc, r), then (r, M N) per field.  The phasors' sines and cosines are
polynomials (:func:`sincos`); per point the field is :math:`M N` multiply-adds, with no
transcendental function.  The ramp, the stretching (:math:`z'` from :math:`\eta` at the point) and
the clamp :math:`z' \le 0` are those of the direct sum.  Points deeper than :math:`z' = -Z` take
the profile at :math:`-Z`; :func:`~._nonlinear_loads.field_extent` sets :math:`R` and :math:`Z`
for the array's boxes.

:math:`M` and :math:`N` are the smallest that meet ``tolerance`` against :math:`\sum_c |a_c|`, the
largest elevation the components can make (the tail bound :math:`\sum_c |a_c|\,2\sum_{m\ge M}|J_m(k_c R)|`
for the horizontal series, the measured interpolation error on a fine grid for the profiles, the
Frobenius bound of :func:`_low_rank` for the basis); ``tests/test_nonlinear_field.py`` compares the
series with the direct sum point by point.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._excitation import ramp

#: Relative accuracy of the expansion against the components' summed amplitudes.
DEFAULT_TOLERANCE = 1e-6
_MAX_TERMS = 48


def chebyshev(x, n: int):
    """T_0(x) ... T_{n-1}(x) stacked on a new last axis (three-term recurrence: smooth gradients at |x| = 1)."""
    out = [jnp.ones_like(x), x]
    for _ in range(2, n):
        out.append(2.0 * x * out[-1] - out[-2])
    return jnp.stack(out[:n], axis=-1)


def along_heading(direction, x):
    """Coordinate along the heading ``direction`` (2,) of points or vectors x (..., >= 2)."""
    return x[..., 0] * direction[0] + x[..., 1] * direction[1]


def depth_profiles(k, h, z):
    """cosh k(z'+h)/cosh kh, cosh k(z'+h)/sinh kh, sinh k(z'+h)/sinh kh (pressure, horizontal and vertical
    velocity) at z' (...) for wavenumbers k (nc,) -> three (..., nc) arrays.  z' is clamped at 0 (every point in
    the water has z' <= 0; it guards the exponential), and e^{-k(z'+2h)} = e^{-2kh} / e^{kz'} costs one
    exponential per point and component."""
    a = jnp.exp(k * jnp.minimum(z, 0.0)[..., None])
    e2 = jnp.exp(-2.0 * k * h)
    b = e2 / a
    return (a + b) / (1.0 + e2), (a + b) / (1.0 - e2), (a - b) / (1.0 - e2)


def _profiles(k, h, z):
    """:func:`depth_profiles` on the host: three (nc, nz) numpy arrays for z' (nz,)."""
    return [np.asarray(f).T for f in depth_profiles(jnp.asarray(k), h, jnp.asarray(z))]


def _cheb_coefficients(values):
    """Chebyshev coefficients (..., n) of the interpolant through values (..., n) at the first-kind nodes."""
    n = values.shape[-1]
    j = np.arange(n)
    theta = np.pi * (j + 0.5) / n
    c = (2.0 / n) * values @ np.cos(np.outer(theta, j))
    c[..., 0] *= 0.5
    return c


def _depth_terms(k, h, depth, weight, tolerance):
    """(N, coefficients (3, nc, N)) of the three profiles on z' in [-depth, 0], N the smallest meeting ``tolerance``."""
    u_fine = np.linspace(-1.0, 1.0, 257)
    z_fine = 0.5 * depth * (u_fine - 1.0)
    exact = _profiles(k, h, z_fine)
    scale = [np.sum(weight * np.abs(f).max(axis=1)) for f in exact]
    for n in range(2, _MAX_TERMS + 1):
        u_nodes = np.cos(np.pi * (np.arange(n) + 0.5) / n)
        coef = [_cheb_coefficients(f) for f in _profiles(k, h, 0.5 * depth * (u_nodes - 1.0))]
        errors = [np.sum(weight * np.abs(np.polynomial.chebyshev.chebval(u_fine, c.T) - f).max(axis=1)) / s
                  for c, f, s in zip(coef, exact, scale)]
        if max(errors) <= tolerance:
            return n, np.stack(coef)
    raise ValueError(f"the depth profiles need more than {_MAX_TERMS} Chebyshev terms for tolerance {tolerance:g}. "
                     "Suggested solution: loosen the tolerance (incident_wave(tolerance=...)), or sum the components directly "
                     "(incident_wave without radius and depth).")


def _horizontal_terms(kr, weight, tolerance):
    """(M, complex Jacobi-Anger coefficients (nc, M)) of exp(-i k R s), M the smallest meeting ``tolerance``."""
    from scipy.special import jv

    m = np.arange(_MAX_TERMS + 30)
    j = jv(m[None, :], kr[:, None])  # (nc, m)
    tail = 2.0 * np.cumsum(np.abs(j[:, ::-1]), axis=1)[:, ::-1]  # sum_{m' >= m} 2 |J_m'|
    bound = (weight @ tail) / np.sum(weight)
    ok = np.nonzero(bound[: _MAX_TERMS + 1] <= tolerance)[0]
    if ok.size == 0:
        raise ValueError(f"k R = {kr.max():.3g} needs more than {_MAX_TERMS} Chebyshev terms across the float for "
                         f"tolerance {tolerance:g}. Suggested solution: sum the components directly (incident_wave without "
                         "radius and depth).")
    n = max(int(ok[0]), 1)
    eps = np.where(m[:n] == 0, 1.0, 2.0)
    return n, eps * (-1j) ** m[:n] * j[:, :n]


def _taylor(first):
    return [(-1) ** j / math.factorial(first + 2 * j) for j in range(9)]


_SIN, _COS = _taylor(1), _taylor(0)
#: pi/2 in three parts, the first two of 33 bits (fdlibm's pio2_1, pio2_2, pio2_2t): n C1 and n C2 are exact.
_PIO2 = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624879595063154e-21)


@jax.custom_jvp
def sincos(x):
    """(sin x, cos x) within 2.3e-16 for |x| < 1e5: Cody-Waite reduction to [-pi/4, pi/4] and Taylor
    polynomials, multiply-adds only (in float64 on the CPU ``jnp.sin`` and ``jnp.cos`` are a library call
    per element, three times the cost)."""
    n = jnp.round(x * (2.0 / np.pi))
    r = ((x - n * _PIO2[0]) - n * _PIO2[1]) - n * _PIO2[2]
    r2 = r * r
    s, c = _SIN[-1], _COS[-1]
    for a, b in zip(_SIN[-2::-1], _COS[-2::-1]):
        s, c = s * r2 + a, c * r2 + b
    s = s * r
    k = jnp.remainder(n, 4.0)
    sin = jnp.where(k == 0, s, jnp.where(k == 1, c, jnp.where(k == 2, -s, -c)))
    cos = jnp.where(k == 0, c, jnp.where(k == 1, -s, jnp.where(k == 2, -c, s)))
    return sin, cos


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def _low_rank(blocks, weight, tolerance):
    """A shared basis for the maps from the phasors to every field's coefficients.

    ``blocks``: per field a complex (nc, K_f) map G_f, all scaled to the same size per unit amplitude; the
    coefficients are Re(B G_f) = [B_re, B_im] H_f with H_f = [Re G_f; -Im G_f].  The SVD of W H (W the
    components' |a_c|, H all H_f side by side) truncated at rank r gives H ~ P V_r^T; with |B_c| <= |a_c|
    the error of a field is at most sqrt(2 nc K) ||E||_F (K the widest block, E the discarded part), and r is
    the smallest rank that keeps that within ``tolerance`` of sum |a_c|.  Returns (P (2, nc, r), [V_f (r, K_f)]).
    """
    h = np.concatenate([np.concatenate([g.real, -g.imag], axis=0) for g in blocks], axis=1)  # (2 nc, K)
    nc = weight.size
    w = np.maximum(np.concatenate([weight, weight]), 1e-12 * max(weight.max(), 1e-300))[:, None]
    u, sv, vt = np.linalg.svd(w * h, full_matrices=False)
    tail = np.sqrt(np.append(np.cumsum((sv**2)[::-1])[::-1], 0.0))  # ||E||_F at rank 0, 1, ...
    widest = max(g.shape[1] for g in blocks)
    r = max(int(np.argmax(np.sqrt(2 * nc * widest) * tail <= tolerance * weight.sum())), 1)
    basis = (u[:, :r] * sv[:r]) / w
    edges = np.cumsum([0] + [g.shape[1] for g in blocks])
    return basis.reshape(2, nc, r), [vt[:r, i:j] for i, j in zip(edges[:-1], edges[1:])]


class FieldExpansion(eqx.Module):
    """The maps from the components to the local series' coefficients (module doc), computed once per wave.

    The components' phasors (nb, nc) reach every field's coefficients through one low-rank basis
    (:func:`_low_rank`): per float and time a (2 nc, r) product, then (r, M N) per field.

    Attributes:
        basis: (2, nc, r), for the real and the imaginary parts of the phasors;
        eta: (r, M), the elevation; pressure, horizontal, vertical: (r, M, N), p_d / (rho g), the
            horizontal velocity along the heading and the vertical velocity;
        radius: R [m]; depth: Z [m].
    """

    basis: jnp.ndarray
    eta: jnp.ndarray
    pressure: jnp.ndarray
    horizontal: jnp.ndarray
    vertical: jnp.ndarray
    radius: jnp.ndarray
    depth: jnp.ndarray

    @property
    def terms(self) -> tuple[int, int]:
        return self.pressure.shape[-2], self.pressure.shape[-1]

    @property
    def rank(self) -> int:
        return self.basis.shape[-1]


def build_expansion(omega, wavenumber, amplitude, *, water_depth: float, radius: float, depth: float,
                    tolerance: float = DEFAULT_TOLERANCE) -> FieldExpansion:
    """Host side: the :class:`FieldExpansion` of components (nc,) for points within ``radius`` of a float's
    reference point and stretched depths down to ``-depth`` (module doc)."""
    omega, k = np.asarray(omega, dtype=float), np.asarray(wavenumber, dtype=float)
    weight = np.abs(np.asarray(amplitude, dtype=complex))
    m, horizontal = _horizontal_terms(k * radius, weight, tolerance)
    _, (fp, fh, fv) = _depth_terms(k, float(water_depth), float(depth), weight, tolerance)
    n = fp.shape[-1]
    double = horizontal[:, :, None]
    scale = 1.0 / omega.max()  # the velocities' maps at the size of the others

    def flat(x):
        return x.reshape(-1, m * n)

    blocks = [horizontal, flat(double * fp[:, None, :]), flat(double * (scale * omega[:, None] * fh)[:, None, :]),
              flat(1j * double * (scale * omega[:, None] * fv)[:, None, :])]
    basis, (ve, vp, vh, vv) = _low_rank(blocks, weight, tolerance)
    r = basis.shape[-1]

    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))

    return FieldExpansion(basis=f64(basis), eta=f64(ve), pressure=f64(vp.reshape(r, m, n)),
                          horizontal=f64(vh.reshape(r, m, n) / scale), vertical=f64(vv.reshape(r, m, n) / scale),
                          radius=f64(radius), depth=f64(depth))


class LocalField(eqx.Module):
    """The incident field near every float at one time (module doc): ``elevation``, ``pressure`` and ``velocity``
    at points (nb, ..., 3) whose leading axis is the float; ``elevation_xi`` and ``pressure_xi`` take the
    points' coordinate along the heading, xi, and their height z (nb, ...) instead (the field depends on
    nothing else)."""

    wave: object
    centre: jnp.ndarray  # (nb,) xi of each float's reference point [m]
    latent: jnp.ndarray  # (nb, r): the phasors in the expansion's basis
    eta_coef: jnp.ndarray  # (nb, M)

    @property
    def expansion(self) -> FieldExpansion:
        return self.wave.expansion

    def _xi(self, points):
        return along_heading(self.wave.direction, points)

    def _chebyshev_s(self, xi, n):
        centre = self.centre.reshape(self.centre.shape + (1,) * (xi.ndim - 1))
        ts = chebyshev((xi - centre) / self.expansion.radius, n)
        return ts.reshape(ts.shape[0], -1, n)  # (nb, points, n)

    def elevation_xi(self, xi):
        ts = self._chebyshev_s(xi, self.eta_coef.shape[-1])
        return jnp.einsum("bpm,bm->bp", ts, self.eta_coef).reshape(xi.shape)

    def _series(self, xi, z, g):
        """The field of map g at (xi, z) (nb, ...), with z' from the elevation there."""
        m, n = self.expansion.terms
        ts = self._chebyshev_s(xi, m)
        eta = jnp.einsum("bpm,bm->bp", ts, self.eta_coef).reshape(xi.shape)
        zs = jnp.clip(self.wave._depth(z, eta), -self.expansion.depth, 0.0)
        tu = chebyshev(1.0 + 2.0 * zs / self.expansion.depth, n).reshape(ts.shape[:2] + (n,))
        coef = jnp.einsum("br,rmn->bmn", self.latent, g)
        return jnp.einsum("bpm,bmn,bpn->bp", ts, coef, tu).reshape(xi.shape)

    def pressure_xi(self, xi, z):
        """p_d / (rho g) [m] at (xi, z) (nb, ...)."""
        return self._series(xi, z, self.expansion.pressure)

    def elevation(self, points):
        return self.elevation_xi(self._xi(points))

    def pressure(self, points):
        """p_d / (rho g) [m] at points (nb, ..., 3)."""
        return self.pressure_xi(self._xi(points), points[..., 2])

    def velocity(self, points):
        """Particle velocity (nb, ..., 3) [m/s]."""
        xi, z = self._xi(points), points[..., 2]
        uh = self._series(xi, z, self.expansion.horizontal)
        uz = self._series(xi, z, self.expansion.vertical)
        d = self.wave.direction
        return jnp.stack([uh * d[0], uh * d[1], uz], axis=-1)


class DirectField(eqx.Module):
    """The incident field summed component by component at one time (the same interface as :class:`LocalField`)."""

    wave: object
    t: jnp.ndarray

    def _xy(self, xi):
        return xi[..., None] * self.wave.direction  # a point with that xi (the field depends on nothing else)

    def elevation_xi(self, xi):
        return self.wave.elevation(self.t, self._xy(xi))

    def pressure_xi(self, xi, z):
        return self.wave.pressure(self.t, jnp.concatenate([self._xy(xi), z[..., None]], axis=-1))

    def elevation(self, points):
        return self.wave.elevation(self.t, points[..., :2])

    def pressure(self, points):
        return self.wave.pressure(self.t, points)

    def velocity(self, points):
        return self.wave.velocity(self.t, points)


def local_field(wave, t, centres) -> LocalField:
    """The :class:`LocalField` of ``wave`` (with an expansion) at time t around reference points (nb, 3)."""
    xi = along_heading(wave.direction, centres)
    s, c = sincos(wave.omega * t - xi[:, None] * wave.wavenumber)  # (nb, nc)
    r = ramp(t, wave.ramp_duration)
    ar, ai = r * wave.amplitude_re, r * wave.amplitude_im
    basis = wave.expansion.basis
    latent = (ar * c - ai * s) @ basis[0] + (ar * s + ai * c) @ basis[1]
    return LocalField(wave=wave, centre=xi, latent=latent, eta_coef=latent @ wave.expansion.eta)
