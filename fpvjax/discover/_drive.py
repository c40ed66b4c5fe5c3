r"""What the wave does besides the first-order load, for effects that need it: the wave drive.

Some library effects act through the incident wave rather than through the floats'
motion alone: drag on the velocity *relative to the water*, the mean (Newman) drift
force, a wave height at the model that differs from the nominal one.  They read a
:class:`WaveDrive`, bound into them per load case by :func:`bind_drive` (the model
itself never carries the wave; the load is an argument of the solve), so one model
structure serves every case of a fit.

Particle velocity of Airy waves at each float's waterplane centre :math:`(x_i, y_i)`,
at half the draft, :math:`z = -d/2` (convention of ``fpvjax.hydro._convention``:
:math:`\eta = \Re(\hat\eta e^{i(\omega t - k\,\mathbf{e}\cdot\mathbf{x})})`):

.. math::
    \hat u = \hat\eta\,\omega\,\frac{\cosh k(z+h)}{\sinh kh}\,e^{-ik\,\mathbf{e}\cdot\mathbf{x}}\,\mathbf{e},
    \qquad
    \hat w = i\,\hat\eta\,\omega\,\frac{\sinh k(z+h)}{\sinh kh}\,e^{-ik\,\mathbf{e}\cdot\mathbf{x}}

(Dean & Dalrymple 1991, ch. 4), :math:`\mathbf{e} = (\cos\beta, \sin\beta)`; the
depth factors are evaluated in the overflow-free form
:math:`(e^{kz} \pm e^{-k(z+2h)})/(1 - e^{-2kh})`.  Mean drift: the database's per-float
coefficients :math:`D(\omega)` (surge, sway, yaw), :math:`a^2 D` for a regular wave,
Newman's slowly varying approximation for an irregular sea, under the same start-up
ramp as the first-order load (:func:`fpvjax.waves.wave_load` with ``drift=True``
applies the identical formulas).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..model._excitation import HarmonicLoad, SampledLoad
from ..model._excitation import ramp as ramp_fn


class WaveDrive(eqx.Module):
    """The incident wave as effects see it.

    Attributes:
        excitation: the first-order load (the same as the solve's), force (6 nb,) [N, N m].
        drift: mean/slow drift force per float at full potential-flow strength, (6 nb,) [N, N m].
        velocity: particle velocity at the floats' centres, (3 nb,) [m/s] (x, y, z per float).
        incident: the incident wave field at any point (:class:`~fpvjax.model.IncidentWave`), for the
            nonlinear wave loads; froude_krylov: its mean-surface linear Froude-Krylov load on the
            floats' boxes, (6 nb,) (:func:`fpvjax.model.incident_components`).  None where not built.
    """

    excitation: HarmonicLoad | SampledLoad
    drift: HarmonicLoad | SampledLoad
    velocity: HarmonicLoad | SampledLoad
    incident: object = None
    froude_krylov: HarmonicLoad | SampledLoad | None = None

    def particle_velocity(self, t, n_bodies: int):
        return self.velocity.force(t).reshape(n_bodies, 3)


def _depth_factors(k, z, h):
    """cosh k(z+h)/sinh kh and sinh k(z+h)/sinh kh, without overflow (deep water where h is inf)."""
    k = np.asarray(k, dtype=float)
    if np.isinf(h):
        e = np.exp(k * z)
        return e, e
    a, b = np.exp(k * z), np.exp(-k * (z + 2.0 * h))
    den = 1.0 - np.exp(-2.0 * k * h)
    den = np.where(den > 0, den, 1.0)
    return (a + b) / den, (a - b) / den


def velocity_amplitudes(omega, eta_c, positions, depth_below, water_depth, heading_deg, g):
    """Complex particle-velocity amplitudes (nc, 3 nb) [m/s] of components ``eta_c`` (nc,) at ``omega`` (nc,).

    ``positions``: (nb, 2) float centres [m]; ``depth_below``: (nb,) depth of the evaluation point [m] (> 0).
    """
    from ..hydro import wavenumber

    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    eta_c = np.atleast_1d(np.asarray(eta_c, dtype=complex))
    k = wavenumber(omega, water_depth, g)
    beta = np.radians(heading_deg)
    e = np.array([np.cos(beta), np.sin(beta)])
    nb = positions.shape[0]
    out = np.zeros((omega.size, nb, 3), dtype=complex)
    for i in range(nb):
        ch, sh = _depth_factors(k, -float(depth_below[i]), water_depth)
        phase = np.exp(-1j * k * float(positions[i] @ e))
        base = eta_c * omega * phase
        out[:, i, 0] = base * ch * e[0]
        out[:, i, 1] = base * ch * e[1]
        out[:, i, 2] = 1j * base * sh
    return out.reshape(omega.size, 3 * nb)


def _float_geometry(array):
    positions = np.array([[f.x, f.y] for f in array.floats], dtype=float)
    half_draft = np.array([0.5 * array.type_of(i).draft for i in range(array.n_floats)], dtype=float)
    return positions, half_draft


def _incident_parts(wave, db, array, **kw) -> dict:
    """The incident field and the boxes' linear Froude-Krylov load (the nonlinear wave loads' inputs); none
    for floats that are not boxes or an infinitely deep database."""
    from ..model import incident_components

    try:
        incident, fk = incident_components(wave, db, array, **kw)
    except ValueError:
        return {}
    return {"incident": incident, "froude_krylov": fk}


def regular_drive(wave, db, array) -> WaveDrive:
    """The drive of a regular wave (exact harmonics, the first-order load's ramp)."""
    from ..waves import wave_load
    from ..waves._waves import drift_coefficients

    excitation = wave_load(wave, db)
    w = 2 * np.pi / wave.period
    eta = 0.5 * wave.height * np.exp(1j * wave.phase)
    ramp = excitation.ramp_duration
    if db.mean_drift is not None:
        mean = abs(eta) ** 2 * drift_coefficients(db, w, wave.heading_deg)[0]
    else:
        mean = np.zeros(db.n_dofs)
    zero1 = jnp.zeros((1,))
    drift = HarmonicLoad(omega=zero1, force_re=jnp.asarray(mean[None, :]), force_im=jnp.zeros((1, mean.size)),
                         eta_re=zero1, eta_im=zero1, ramp_duration=ramp)
    positions, depth = _float_geometry(array)
    u = velocity_amplitudes(w, eta, positions, depth, db.water_depth, wave.heading_deg, db.g)
    velocity = HarmonicLoad(omega=jnp.asarray([w]), force_re=jnp.asarray(u.real), force_im=jnp.asarray(u.imag),
                            eta_re=zero1, eta_im=zero1, ramp_duration=ramp)
    return WaveDrive(excitation=excitation, drift=drift, velocity=velocity, **_incident_parts(wave, db, array))


def irregular_drive(wave, db, array, duration: float, dt: float | None = None) -> WaveDrive:
    """The drive of an irregular sea: the same realisation as :func:`fpvjax.waves.wave_load`, sampled."""
    from ..waves import irregular_components, wave_load
    from ..waves._waves import drift_coefficients, newman_drift

    excitation = wave_load(wave, db, duration=duration, dt=dt)
    omega, eta_c, _ = irregular_components(wave, db)
    t = np.asarray(excitation.t0) + np.asarray(excitation.dt) * np.arange(excitation.values.shape[0])
    ramp = 2.0 * wave.tp if wave.ramp_duration is None else wave.ramp_duration
    r = np.asarray(ramp_fn(jnp.asarray(t), ramp))
    if db.mean_drift is not None:
        drift = newman_drift(t, omega, eta_c, drift_coefficients(db, omega, wave.heading_deg)) * (r**2)[:, None]
    else:
        drift = np.zeros((t.size, db.n_dofs))
    positions, depth = _float_geometry(array)
    u = velocity_amplitudes(omega, eta_c, positions, depth, db.water_depth, wave.heading_deg, db.g)
    vel = (np.exp(1j * np.outer(t, omega)) @ u).real * r[:, None]
    sampled = lambda v: SampledLoad(t0=excitation.t0, dt=excitation.dt, values=jnp.asarray(v),  # noqa: E731
                                    eta=excitation.eta)
    return WaveDrive(excitation=excitation, drift=sampled(drift), velocity=sampled(vel),
                     **_incident_parts(wave, db, array, duration=duration, dt=float(excitation.dt)))


def case_drive(case, db, array, duration: float) -> WaveDrive | None:
    """The drive of a load case (None in calm water: decay runs)."""
    from ..waves import IrregularWave, RegularWave

    wave = case.wave()
    if wave is None:
        return None
    if isinstance(wave, RegularWave):
        return regular_drive(wave, db, array)
    if isinstance(wave, IrregularWave):
        return irregular_drive(wave, db, array, duration)
    raise TypeError(f"no wave drive for {type(wave).__name__}; use a regular or irregular case.")


def drive_indices(model) -> tuple[int, ...]:
    """Indices of the model's force elements that read a wave drive."""
    return tuple(k for k, e in enumerate(model.forces) if hasattr(e, "drive"))


def bind_drive(model, drive: WaveDrive | None):
    """``model`` with ``drive`` bound into every element that reads one (None: calm water)."""
    for k in drive_indices(model):
        model = eqx.tree_at(lambda m, k_=k: m.forces[k_].drive, model, drive, is_leaf=lambda x: x is None)
    return model
