r"""The incident wave field at arbitrary points and times (pure JAX), for loads on the instantaneous wetted surface.

A sum of long-crested Airy components travelling along :math:`\mathbf e = (\cos\beta, \sin\beta)`
(convention of ``fpvjax.hydro._convention``):

.. math::
    \eta(x, y, t) = r(t)\,\Re\sum_c a_c\, e^{i(\omega_c t - k_c\,\xi)}, \qquad \xi = x\cos\beta + y\sin\beta,

    p_d(x, y, z, t) = \rho g\, r(t)\,\Re\sum_c a_c\, \frac{\cosh k_c(z' + h)}{\cosh k_c h}\, e^{i(\omega_c t - k_c\xi)},

    \mathbf u_h = r(t)\,\Re\sum_c a_c\,\omega_c \frac{\cosh k_c(z'+h)}{\sinh k_c h} e^{i(\cdot)}\,\mathbf e, \qquad
    w = r(t)\,\Re\sum_c i\,a_c\,\omega_c \frac{\sinh k_c(z'+h)}{\sinh k_c h} e^{i(\cdot)}

(Dean & Dalrymple 1991, ch. 4), with :math:`r(t)` the start-up ramp of the first-order load and
:math:`z'` the depth at which the linear profiles are evaluated:

* ``"wheeler"`` (default): Wheeler stretching, :math:`z' = h\,(z - \eta)/(h + \eta)`, which maps the
  instantaneous water column :math:`[-h, \eta]` onto :math:`[-h, 0]`; the total pressure
  :math:`-\rho g z + p_d` is then exactly zero at the instantaneous free surface, and the velocity
  there is the linear velocity at :math:`z = 0` (Wheeler 1970);
* ``"extrapolation"``: linear theory below :math:`z = 0` (:math:`z' = z`) and the dynamic pressure and
  velocity of :math:`z = 0` held above it (:math:`z' = \min(z, 0)`), so the total pressure is
  hydrostatic, :math:`\rho g (\eta - z)`, in a crest (zero at the crest) - the usual "linear
  extrapolation" of the pressure above the mean water level.

Both agree to second order in the wave amplitude; they differ at third.  The depth factors use the
overflow-free forms :math:`(e^{kz'} \pm e^{-k(z' + 2h)})/(1 \pm e^{-2kh})`.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._excitation import ramp
from ._nonlinear_field import (
    DEFAULT_TOLERANCE,
    DirectField,
    along_heading,
    build_expansion,
    depth_profiles,
    local_field,
)

STRETCHING = ("wheeler", "extrapolation")


def _csum(x, a):
    """sum_c x[..., c] a[c]: elementwise for a few components (XLA's CPU dot is slow on tiny shapes), else a matmul."""
    return jnp.sum(x * a, axis=-1) if a.shape[0] <= 8 else x @ a


class IncidentWave(eqx.Module):
    """Long-crested incident wave as a sum of components (module doc).

    Attributes:
        omega: (nc,) [rad/s]; wavenumber: (nc,) [rad/m];
        amplitude_re, amplitude_im: (nc,) complex elevation amplitudes at the origin [m];
        direction: (2,) unit vector of propagation (cos beta, sin beta);
        water_depth: h [m] (finite);
        ramp_duration: [s], the first-order load's start-up ramp;
        stretching: ``"wheeler"`` or ``"extrapolation"`` (static);
        expansion: the local Chebyshev series of the field near the floats
            (:class:`~._nonlinear_field.FieldExpansion`), or None to sum the components directly.
    """

    omega: jnp.ndarray
    wavenumber: jnp.ndarray
    amplitude_re: jnp.ndarray
    amplitude_im: jnp.ndarray
    direction: jnp.ndarray
    water_depth: jnp.ndarray
    ramp_duration: jnp.ndarray
    stretching: str = eqx.field(static=True, default="wheeler")
    expansion: object = None

    def near(self, t, centres):
        """The field at time t for points near the reference points ``centres`` (nb, 3), one per float: a
        :class:`~._nonlinear_field.LocalField` with an expansion, else the direct sum (same interface)."""
        if self.expansion is None:
            return DirectField(self, jnp.asarray(t))
        return local_field(self, t, centres)

    def _amplitudes(self, t):
        """r(t) a_c e^{i omega_c t} as (re, im), each (nc,)."""
        c, s = jnp.cos(self.omega * t), jnp.sin(self.omega * t)
        r = ramp(t, self.ramp_duration)
        return r * (self.amplitude_re * c - self.amplitude_im * s), r * (self.amplitude_re * s + self.amplitude_im * c)

    def _phases(self, xy):
        """cos and sin of k_c xi for points (..., 2) -> (..., nc) each."""
        kx = along_heading(self.direction, xy)[..., None] * self.wavenumber
        return jnp.cos(kx), jnp.sin(kx)

    def elevation(self, t, xy):
        """eta at horizontal points xy (..., 2) [m] -> (...) [m]."""
        ar, ai = self._amplitudes(t)
        c, s = self._phases(xy)
        return _csum(c, ar) + _csum(s, ai)

    def _depth(self, z, eta):
        h = self.water_depth
        if self.stretching == "wheeler":
            return h * (z - eta) / (h + eta)
        return jnp.minimum(z, 0.0)

    def _profiles(self, zs):
        """The depth profiles (:func:`~._nonlinear_field.depth_profiles`) at z' (...) -> three (..., nc)."""
        return depth_profiles(self.wavenumber, self.water_depth, zs)

    def pressure(self, t, points):
        """Dynamic pressure divided by rho g, p_d / (rho g) [m], at points (..., 3) -> (...)."""
        ar, ai = self._amplitudes(t)
        c, s = self._phases(points[..., :2])
        eta = _csum(c, ar) + _csum(s, ai)
        f, _, _ = self._profiles(self._depth(points[..., 2], eta))
        return _csum(f * c, ar) + _csum(f * s, ai)

    def velocity(self, t, points):
        """Particle velocity (..., 3) [m/s] at points (..., 3)."""
        ar, ai = self._amplitudes(t)
        c, s = self._phases(points[..., :2])
        eta = _csum(c, ar) + _csum(s, ai)
        _, fh, fv = self._profiles(self._depth(points[..., 2], eta))
        w = self.omega
        uh = _csum(fh * c, w * ar) + _csum(fh * s, w * ai)
        # Re(i A e^{-i k xi}) = Re(i (ar + i ai)(c - i s)) = ar s - ai c
        uz = _csum(fv * s, w * ar) - _csum(fv * c, w * ai)
        return jnp.stack([uh * self.direction[0], uh * self.direction[1], uz], axis=-1)


def incident_wave(omega, amplitude, *, heading_deg: float, water_depth: float, g: float, ramp_duration: float,
                  stretching: str = "wheeler", radius: float | None = None, depth: float | None = None,
                  tolerance: float = DEFAULT_TOLERANCE) -> IncidentWave:
    """Host-side constructor: component frequencies (nc,) [rad/s] and complex amplitudes (nc,) [m] at the origin.

    ``radius`` and ``depth`` (both [m]): the field is evaluated through a local Chebyshev series
    (:mod:`._nonlinear_field`) for points within ``radius`` of a float's reference point down to stretched
    depth ``-depth``, to ``tolerance`` of the summed amplitudes; without them it is summed directly.
    """
    from ..hydro import wavenumber

    if stretching not in STRETCHING:
        raise ValueError(f"stretching = {stretching!r} is unknown. Suggested solution: use one of {STRETCHING}.")
    if not np.isfinite(water_depth):
        raise ValueError("the nonlinear wave loads need a finite water depth (Wheeler stretching uses h). "
                         "Suggested solution: give the array's environment a water_depth (any h > lambda/2 is deep).")
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    amplitude = np.atleast_1d(np.asarray(amplitude, dtype=complex))
    beta = np.radians(heading_deg)
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    k = wavenumber(omega, water_depth, g)
    expansion = None
    if radius is not None:
        if depth is None:
            raise ValueError("incident_wave: radius is given without depth. Suggested solution: give both, or neither "
                             "to sum the components directly.")
        expansion = build_expansion(omega, k, amplitude, water_depth=water_depth, radius=radius, depth=depth,
                                    tolerance=tolerance)
    return IncidentWave(omega=f64(omega), wavenumber=f64(k),
                        amplitude_re=f64(amplitude.real), amplitude_im=f64(amplitude.imag),
                        direction=f64([np.cos(beta), np.sin(beta)]), water_depth=f64(water_depth),
                        ramp_duration=f64(ramp_duration), stretching=stretching, expansion=expansion)


def wave_components(wave, db, needs: str = "nonlinear wave loads"):
    """(omega (nc,), complex amplitudes at the origin (nc,), start-up ramp duration [s]) of a regular or irregular
    wave, as the first-order load builds them; ``needs`` names the caller in the error for any other wave."""
    from ..waves import IrregularWave, RegularWave, irregular_components

    if isinstance(wave, RegularWave):
        omega = np.array([2 * np.pi / wave.period])
        amp = np.array([0.5 * wave.height * np.exp(1j * wave.phase)])
        return omega, amp, 3.0 * wave.period if wave.ramp_duration is None else wave.ramp_duration
    if isinstance(wave, IrregularWave):
        omega, amp, _ = irregular_components(wave, db)
        return omega, amp, 2.0 * wave.tp if wave.ramp_duration is None else wave.ramp_duration
    raise TypeError(f"{needs} need a RegularWave or an IrregularWave, got {type(wave).__name__}. Suggested solution: "
                    "describe a measured record as an IrregularWave, or use wave_loads='linear'.")

