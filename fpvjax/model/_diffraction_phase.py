r"""The diffraction load at the wave phase of each float's instantaneous position (``wave_loads="nonlinear-phase"``).

The linear model evaluates the whole first-order excitation :math:`X = F_{FK} + F_D` at the floats' mean
positions.  The nonlinear wave loads (:mod:`._nonlinear_loads`) replace its Froude-Krylov part by the pressure
on the instantaneous wetted surface, which sees the wave where the float is; the diffraction part stays at the
mean position.  A float that surges by :math:`\Delta x` meets the incident wave's phase shifted by
:math:`k\,\Delta x\cos\beta`: in WR10 (surge +-170 mm, :math:`\lambda` = 3.75 m) that is 0.28 rad.  This
element moves the diffraction part with it: per wave component :math:`c` (frequency :math:`\omega_c`,
wavenumber :math:`k_c`, heading :math:`\beta`) and float :math:`b`,

.. math::
    F_b(t) = r(t)\,\mathrm{Re}\sum_c D_{c,b}\,e^{i\omega_c t}\big(e^{-i k_c\,\boldsymbol\Delta_b\cdot\mathbf e_\beta} - 1\big),
    \qquad D = a_c\,(X - X_{FK}),

with :math:`a_c` the component's complex amplitude, :math:`X` the database's excitation per unit amplitude,
:math:`X_{FK}` the box quadrature's mean-surface Froude-Krylov load (the one
:class:`~._nonlinear_loads.NonlinearPressure` subtracts, so the two elements together carry the diffraction
once), :math:`\boldsymbol\Delta_b` the float's horizontal displacement (surge, sway) and :math:`r(t)` the
first-order load's start-up ramp.  It is a remainder on the linear model: zero at the mean position, of
first order in :math:`k\Delta` times the wave amplitude, so the small-amplitude limit is the linear model.
Rotations do not move a float's reference point and are not in the phase; the diffraction coefficients
themselves stay those of the mean geometry (a weakly nonlinear, not a body-exact, model).

The element holds its components (regular and irregular waves alike, :func:`diffraction_components`); it is
built unbound (no components: no load) by :func:`~._nonlinear_loads.wave_load_elements` and bound to the
run's wave by :func:`~._nonlinear_loads.bind_wave_field`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ._excitation import ramp
from ._forces import ForceElement, Param


class DiffractionPhase(ForceElement):
    """Diffraction at each float's instantaneous horizontal position, as a remainder (module doc).

    Attributes:
        blend: 1 = the diffraction follows the floats, 0 = at the mean positions (neutral).
        omega, wavenumber: (nc,) [rad/s, rad/m]; direction: (2,) unit vector of propagation;
        d_re, d_im: (nc, nb, 6) the components' diffraction loads :math:`D` [N, N m]; ramp_duration: [s].
        None (unbound): no load.
    """

    blend: jnp.ndarray
    omega: jnp.ndarray | None = None
    wavenumber: jnp.ndarray | None = None
    direction: jnp.ndarray | None = None
    d_re: jnp.ndarray | None = None
    d_im: jnp.ndarray | None = None
    ramp_duration: jnp.ndarray | None = None

    @property
    def bound(self) -> bool:
        return self.omega is not None

    def __call__(self, t, q, v, state, model):
        if not self.bound:
            return jnp.zeros_like(q), None
        shift = q[:, :2] @ self.direction  # (nb,) displacement along the propagation
        wt = self.omega * t  # (nc,)
        moved = wt[:, None] - self.wavenumber[:, None] * shift[None, :]  # (nc, nb)
        dc = (jnp.cos(moved) - jnp.cos(wt)[:, None])[..., None]
        ds = (jnp.sin(moved) - jnp.sin(wt)[:, None])[..., None]
        force = jnp.sum(self.d_re * dc - self.d_im * ds, axis=0)  # (nb, 6)
        return self.blend * ramp(t, self.ramp_duration) * force, None

    def parameters(self):
        return [Param("blend", "-", "diffraction load at the wave phase of each float's instantaneous horizontal position "
                      "(0 = at the mean positions, 1 = following the floats)", lambda e: e.blend, positive=False)]


def diffraction_phase(*, blend: float = 1.0, name: str = "wave_loads.diffraction_phase") -> DiffractionPhase:
    """An unbound :class:`DiffractionPhase` (no load until :func:`bind_diffraction` gives it a wave)."""
    return DiffractionPhase(name=name, blend=jnp.asarray(float(blend)))


def diffraction_components(wave, db, array):
    """(omega (nc,), wavenumber (nc,), direction (2,), D (nc, nb, 6) complex, ramp duration) of a regular or
    irregular wave: the database's excitation minus the box quadrature's mean-surface Froude-Krylov load, times
    each component's complex amplitude (module doc)."""
    from ..hydro import wavenumber
    from ._nonlinear_box import box_surfaces, linear_froude_krylov
    from ._nonlinear_wave import wave_components

    omega, amp, duration = wave_components(wave, db, "the diffraction at the floats' instantaneous phase")
    env = array.environment
    k = np.asarray(wavenumber(omega, db.water_depth, env.g), dtype=float)
    beta = np.radians(wave.heading_deg)
    direction = np.array([np.cos(beta), np.sin(beta)])
    nb = array.n_floats
    x = db.excitation_at(omega, wave.heading_deg).reshape(omega.size, nb, 6)
    fk = np.asarray(linear_froude_krylov(box_surfaces(array), omega, k, direction, db.water_depth, env.rho, env.g))
    return omega, k, direction, amp[:, None, None] * (x - fk.reshape(omega.size, nb, 6)), float(duration)


def bind_diffraction(element: DiffractionPhase, wave, db, array) -> DiffractionPhase:
    """``element`` with the components of ``wave`` (:func:`diffraction_components`)."""
    omega, k, direction, d, duration = diffraction_components(wave, db, array)
    return DiffractionPhase(name=element.name, blend=element.blend, omega=jnp.asarray(omega), wavenumber=jnp.asarray(k),
                            direction=jnp.asarray(direction), d_re=jnp.asarray(d.real), d_im=jnp.asarray(d.imag),
                            ramp_duration=jnp.asarray(duration))
