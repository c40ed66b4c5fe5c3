r"""First-order wave loads evaluated inside the ODE (pure JAX).

Two forms, both equinox modules:

* :class:`HarmonicLoad` - a sum of harmonics
  :math:`F(t) = r(t)\sum_c \Re(\hat F_c e^{i\omega_c t})`, evaluated exactly
  (regular waves: one harmonic, no interpolation error);
* :class:`SampledLoad` - a precomputed force history on a uniform grid,
  interpolated linearly (irregular and measured waves: the spectral sum or the
  FFT is done once, outside the ODE, so the right-hand side stays cheap).

:math:`r(t)` is the start-up ramp :math:`\tfrac12(1-\cos(\pi t/T_r))` for
:math:`t < T_r`, 1 after.  Both also give the incident elevation at the array
origin, :math:`\eta(t)`, for the output files.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp


def ramp(t, duration):
    """Smooth start-up ramp, 0 at t = 0 and 1 from t = duration on."""
    x = jnp.clip(t / jnp.maximum(duration, 1e-12), 0.0, 1.0)
    return jnp.where(duration > 0, 0.5 * (1.0 - jnp.cos(jnp.pi * x)), 1.0)


class HarmonicLoad(eqx.Module):
    """:math:`F(t) = r(t) \\sum_c (F^{re}_c \\cos\\omega_c t - F^{im}_c \\sin\\omega_c t)`.

    Attributes:
        omega: (nc,) [rad/s]; force_re, force_im: (nc, n) [N, N m];
        eta_re, eta_im: (nc,) elevation amplitudes at the origin [m];
        ramp_duration: [s].
    """

    omega: jnp.ndarray
    force_re: jnp.ndarray
    force_im: jnp.ndarray
    eta_re: jnp.ndarray
    eta_im: jnp.ndarray
    ramp_duration: jnp.ndarray

    def force(self, t):
        c, s = jnp.cos(self.omega * t), jnp.sin(self.omega * t)
        return ramp(t, self.ramp_duration) * (c @ self.force_re - s @ self.force_im)

    def elevation(self, t):
        c, s = jnp.cos(self.omega * t), jnp.sin(self.omega * t)
        return ramp(t, self.ramp_duration) * (c @ self.eta_re - s @ self.eta_im)


class SampledLoad(eqx.Module):
    """A force history on the grid t0 + k dt, linearly interpolated (held beyond the ends).

    Attributes:
        t0, dt: grid start and step [s]; values: (nt, n) [N, N m]; eta: (nt,) [m].
    """

    t0: jnp.ndarray
    dt: jnp.ndarray
    values: jnp.ndarray
    eta: jnp.ndarray

    def _weights(self, t):
        u = (t - self.t0) / self.dt
        i = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, self.values.shape[0] - 2)
        w = jnp.clip(u - i, 0.0, 1.0)
        return i, w

    def force(self, t):
        i, w = self._weights(t)
        return (1.0 - w) * self.values[i] + w * self.values[i + 1]

    def elevation(self, t):
        i, w = self._weights(t)
        return (1.0 - w) * self.eta[i] + w * self.eta[i + 1]

    @property
    def t_end(self):
        return self.t0 + self.dt * (self.values.shape[0] - 1)
