r"""Weakly nonlinear wave loads on wave-following floats: the force elements and their wave binding.

:class:`NonlinearPressure` replaces the linear hydrostatics :math:`C q` and the linear
Froude-Krylov load by the hydrostatic + incident-wave pressure over each float's instantaneous
wetted surface (:mod:`._nonlinear_box`); diffraction and radiation stay linear.  It is added to
the linear model as the remainder

.. math::
    F_e = s\,\big[F_p(t, q) - F_p^{(0)} + C_p\,q - F_{FK}^{lin}(t)\big],

with :math:`F_p` the pressure-and-weight load, :math:`F_p^{(0)}` its value at rest in calm water
(zero up to round-off for a float whose mass matches its draft), :math:`C_p = -\partial F_p/\partial q`
at rest and :math:`F^{lin}_{FK}` the mean-surface Froude-Krylov load, both from the same quadrature.
The bracket vanishes to first order exactly, so at small amplitude the model *is* the linear
model (database :math:`C` and excitation), and for :math:`s = 1` it is the database's diffraction
plus the nonlinear pressure load, up to the difference between capytaine's and the quadrature's
mean-surface :math:`C` and Froude-Krylov force (measured in the tests).  :math:`s` (``blend``) is a
leaf: 1 for ``wave_loads="nonlinear"``, 0 (neutral) to 1 as the discovery effect.

:class:`SplashDrag` is a Morison strip on the four walls over their instantaneous wetted height
(keel to local surface), on the relative normal velocity at the instantaneous position,

.. math::
    d\mathbf F = \tfrac14\rho\,C_d\,(\mathbf u_r\cdot\mathbf n)|\mathbf u_r\cdot\mathbf n|\,\mathbf n\,dS,
    \qquad \mathbf u_r = \mathbf u_{wave} + \mathbf U - \dot{\mathbf x}_p,

a quarter because each flow direction meets two opposite walls (a box in a uniform stream gets
:math:`\tfrac12\rho C_d A u|u|` on its projected area); :math:`\mathbf U` is a uniform current.
Both elements read the incident wave from the bound :class:`~fpvjax.discover.WaveDrive`
(``drive.incident``, ``drive.froude_krylov``); unbound, they see calm water.
"""

from __future__ import annotations

import logging

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._diffraction_phase import DiffractionPhase, bind_diffraction, diffraction_phase
from ._excitation import HarmonicLoad, SampledLoad
from ._forces import ForceElement, Param
from ._nonlinear_box import (
    DEFAULT_RESOLUTION,
    BoxSurfaces,
    _cross,
    box_surfaces,
    float_pressure_load,
    linear_froude_krylov,
    pressure_loads,
    wet_points_and_field,
    wetting,
)
from ._nonlinear_wave import incident_wave, wave_components

LOG = logging.getLogger(__name__)

#: ``wave_loads`` settings: the mean-position linear model; the nonlinear pressure model; the nonlinear pressure model
#: with the diffraction load at the wave phase of each float's instantaneous position (:mod:`._diffraction_phase`).
WAVE_LOADS = ("linear", "nonlinear", "nonlinear-phase")


def _incident(drive):
    return None if drive is None else getattr(drive, "incident", None)


class NonlinearPressure(ForceElement):
    """Nonlinear hydrostatics and Froude-Krylov as a remainder on the linear model (module doc).

    Attributes:
        blend: s [-], 0 = linear (neutral), 1 = nonlinear.
        surfaces: the floats' faces; stiffness: (nb, 6, 6) C_p; offset: (nb, 6) F_p at rest [N, N m].
        drive: the bound wave drive (None: calm water).
    """

    blend: jnp.ndarray
    surfaces: BoxSurfaces
    stiffness: jnp.ndarray
    offset: jnp.ndarray
    drive: object = None

    def pressure_load(self, t, q, model):
        return pressure_loads(self.surfaces, q, _incident(self.drive), t, model.rho, model.g)

    def __call__(self, t, q, v, state, model):
        nb = q.shape[0]
        lin = jnp.einsum("bij,bj->bi", self.stiffness, q) - self.offset
        fk = getattr(self.drive, "froude_krylov", None) if self.drive is not None else None
        if fk is not None:
            lin = lin - fk.force(t).reshape(nb, 6)
        return self.blend * (self.pressure_load(t, q, model) + lin), None

    def parameters(self):
        return [Param("blend", "-", "nonlinear hydrostatics + Froude-Krylov on the instantaneous wetted surface "
                      "(0 = linear C q and mean-surface excitation, 1 = nonlinear)", lambda e: e.blend, positive=False)]


class SplashDrag(ForceElement):
    """Splash-zone Morison drag on the walls' instantaneous wetted height (module doc).

    Attributes:
        drag_coefficient: C_d [-] (neutral 0); current_speed: U [m/s] along ``current_heading_deg`` (static).
        surfaces: the floats' four walls; drive: the bound wave drive (None: calm water).
    """

    drag_coefficient: jnp.ndarray
    current_speed: jnp.ndarray
    surfaces: BoxSurfaces
    drive: object = None
    current_heading_deg: float = eqx.field(static=True, default=0.0)

    def __call__(self, t, q, v, state, model):
        wave = _incident(self.drive)
        points, area, normal, origin, _, field = wet_points_and_field(self.surfaces, q, wave, t)
        lever = points - origin[:, None, None, :]
        body = v[:, None, None, :3] + _cross(v[:, None, None, 3:], lever)
        beta = np.radians(self.current_heading_deg)
        current = self.current_speed * jnp.array([np.cos(beta), np.sin(beta), 0.0])
        fluid = current + (0.0 if field is None else field.velocity(points))
        un = jnp.sum((fluid - body) * normal[..., None, :], axis=-1)
        df = (0.25 * model.rho * self.drag_coefficient) * (un * jnp.abs(un) * area)[..., None] * normal[..., None, :]
        return jnp.concatenate([jnp.sum(df, axis=(1, 2)), jnp.sum(_cross(lever, df), axis=(1, 2))], axis=-1), None

    def parameters(self):
        return [Param("drag_coefficient", "-", "splash-zone Morison drag coefficient on the walls' instantaneous "
                      "wetted height (relative velocity at the instantaneous position)", lambda e: e.drag_coefficient,
                      positive=False),
                Param("current_speed", "m/s", f"uniform current towards {self.current_heading_deg:g} deg seen by the "
                      "splash-zone drag", lambda e: e.current_speed, positive=False)]


def nonlinear_pressure(array, *, blend: float = 1.0, name: str = "wave_loads.pressure", rho=None, g=None,
                       resolution=DEFAULT_RESOLUTION) -> NonlinearPressure:
    """The :class:`NonlinearPressure` element of ``array`` (its linearisation at rest computed once here)."""
    env = array.environment
    rho = float(env.rho if rho is None else rho)
    g = float(env.g if g is None else g)
    surfaces = box_surfaces(array, resolution)
    nb = array.n_floats

    def static(i, qi):
        return float_pressure_load(surfaces, i, qi, None, 0.0, rho, g)

    offset = jnp.stack([static(i, jnp.zeros(6)) for i in range(nb)])
    stiffness = jnp.stack([-jax.jacfwd(lambda qi, i=i: static(i, qi))(jnp.zeros(6)) for i in range(nb)])
    return NonlinearPressure(name=name, blend=jnp.asarray(float(blend)), surfaces=surfaces, stiffness=stiffness,
                             offset=offset)


def splash_drag(array, *, drag_coefficient: float = 0.0, current_speed: float = 0.0, current_heading_deg: float = 0.0,
                name: str = "wave_loads.splash", resolution=DEFAULT_RESOLUTION) -> SplashDrag:
    s = box_surfaces(array, resolution)
    walls = np.array(s.face) == "wall"
    walls_only = BoxSurfaces(start=s.start[:, walls], direction=s.direction[:, walls], normal=s.normal[:, walls],
                             width=s.width[:, walls], rest_position=s.rest_position, mass=s.mass, com=s.com,
                             face=tuple(str(f) for f in np.array(s.face)[walls]), node=s.node, weight=s.weight)
    return SplashDrag(name=name, drag_coefficient=jnp.asarray(float(drag_coefficient)),
                      current_speed=jnp.asarray(float(current_speed)), surfaces=walls_only,
                      current_heading_deg=float(current_heading_deg))


def wave_load_elements(array, wave_loads: str = "linear") -> tuple:
    """The force elements of the ``wave_loads`` setting: none for ``"linear"``; the nonlinear pressure
    (blend 1) for ``"nonlinear"``, and with it the diffraction at the floats' instantaneous phase
    (:class:`~._diffraction_phase.DiffractionPhase`, unbound until :func:`bind_wave_field`) for
    ``"nonlinear-phase"`` (the splash-zone drag is a library effect, ``splash_drag``: its coefficient is a
    model parameter to calibrate or discover, not a default)."""
    if wave_loads not in WAVE_LOADS:
        raise ValueError(f"wave_loads = {wave_loads!r} is unknown. Suggested solution: use one of {WAVE_LOADS}.")
    if wave_loads == "linear":
        return ()
    return (nonlinear_pressure(array),) + ((diffraction_phase(),) if wave_loads == "nonlinear-phase" else ())


def field_extent(array, amplitude) -> tuple[float, float]:
    """(R, Z) of the local field series (:mod:`._nonlinear_field`): the largest distance of a box point from its
    float's reference point under any rotation (half-diagonal with the farther of keel and deck), and the
    stretched depth it covers: R plus the box's height plus four standard deviations of the elevation
    (a box can sit that far under a crest or, without Wheeler stretching, in a trough)."""
    radius, height = 0.0, 0.0
    for i in range(array.n_floats):
        t = array.type_of(i)
        radius = max(radius, float(np.sqrt((t.length / 2) ** 2 + (t.width / 2) ** 2 + max(t.draft, t.height - t.draft) ** 2)))
        height = max(height, float(t.height))
    sigma = float(np.sqrt(0.5 * np.sum(np.abs(np.asarray(amplitude)) ** 2)))
    return radius, radius + height + 4.0 * sigma


def incident_components(wave, db, array, *, stretching: str = "wheeler", duration=None, dt=None):
    """(IncidentWave, linear Froude-Krylov load of the box quadrature) of a regular or irregular wave.

    The load is a :class:`HarmonicLoad` (regular) or a :class:`SampledLoad` on the irregular load's
    grid; both under the first-order load's ramp.
    """
    from ..waves import RegularWave
    from ._excitation import ramp as ramp_fn

    env = array.environment
    omega, amp, ramp = wave_components(wave, db)
    radius, depth = field_extent(array, amp)
    inc = incident_wave(omega, amp, heading_deg=wave.heading_deg, water_depth=db.water_depth, g=env.g,
                        ramp_duration=ramp, stretching=stretching, radius=radius, depth=depth)
    x = linear_froude_krylov(box_surfaces(array), omega, np.asarray(inc.wavenumber), np.asarray(inc.direction),
                             db.water_depth, env.rho, env.g).reshape(omega.size, -1)
    f = amp[:, None] * x  # (nc, 6 nb)
    if isinstance(wave, RegularWave):
        zero = jnp.zeros((1,))
        fk = HarmonicLoad(omega=jnp.asarray(omega), force_re=jnp.asarray(f.real), force_im=jnp.asarray(f.imag),
                          eta_re=zero, eta_im=zero, ramp_duration=jnp.asarray(float(ramp)))
        return inc, fk
    dt = dt or min(0.005, 2 * np.pi / omega.max() / 20)
    t = np.arange(0.0, float(duration) + 2 * dt, dt)
    r = np.asarray(ramp_fn(jnp.asarray(t), ramp))
    values = (np.exp(1j * np.outer(t, omega)) @ f).real * r[:, None]
    fk = SampledLoad(t0=jnp.asarray(0.0), dt=jnp.asarray(dt), values=jnp.asarray(values), eta=jnp.zeros(t.size))
    return inc, fk


class WaveField(eqx.Module):
    """What the nonlinear elements read from a drive: the incident field and the boxes' linear Froude-Krylov load
    (a :class:`~fpvjax.discover.WaveDrive` carries the same two attributes)."""

    incident: object
    froude_krylov: HarmonicLoad | SampledLoad


def bind_wave_field(model, wave, db, array, duration=None):
    """``model`` with the field of ``wave`` bound into its nonlinear elements that have none bound yet, and the
    wave's diffraction components into an unbound :class:`~._diffraction_phase.DiffractionPhase` (calm water,
    ``wave=None``: unchanged)."""
    if wave is None:
        return model
    field = None
    for k, e in enumerate(model.forces):
        if isinstance(e, (NonlinearPressure, SplashDrag)) and e.drive is None:
            if field is None:
                field = WaveField(*incident_components(wave, db, array, duration=duration))
            model = eqx.tree_at(lambda m, k_=k: m.forces[k_].drive, model, field, is_leaf=lambda x: x is None)
        elif isinstance(e, DiffractionPhase) and not e.bound:
            model = eqx.tree_at(lambda m, k_=k: m.forces[k_], model, bind_diffraction(e, wave, db, array))
    return model


def unbound_wave_elements(model) -> list[str]:
    """Names of the model's nonlinear wave-load elements that have no wave field bound (they would see calm water)."""
    return [e.name for e in model.forces if (isinstance(e, (NonlinearPressure, SplashDrag)) and e.drive is None)
            or (isinstance(e, DiffractionPhase) and not e.bound)]


def warn_wetting(model, t, q, *, deck_threshold: float = 0.01, keel_threshold: float = 0.99):
    """Log a warning naming the float and the first time its deck is overtopped (deck wet fraction above
    ``deck_threshold``) or its keel leaves the water (keel wet fraction below ``keel_threshold``).

    ``t``: (nt,) [s]; ``q``: (nt, nb, 6) from a simulation of ``model``.  Returns the events found
    ``[(float, what, first time, samples)]``; the loads stay defined either way.
    """
    elements = [e for e in model.forces if isinstance(e, NonlinearPressure)]
    if not elements:
        return []
    e = elements[0]
    wave = _incident(e.drive)
    deck, keel, _ = jax.vmap(lambda ti, qi: wetting(e.surfaces, qi, wave, ti))(jnp.asarray(t), jnp.asarray(q))
    deck, keel = np.asarray(deck), np.asarray(keel)
    events = []
    for j, name in enumerate(model.body_names):
        for what, hit in (("deck overtopped", deck[:, j] > deck_threshold), ("keel out of the water", keel[:, j] < keel_threshold)):
            if hit.any():
                first = float(np.asarray(t)[np.argmax(hit)])
                events.append((name, what, first, int(hit.sum())))
                LOG.warning("%s: %s at t = %.3f s (%d of %d samples); the nonlinear pressure load there is the "
                            "integral over the wetted part only", name, what, first, int(hit.sum()), hit.size)
    return events
