r"""Library effects that act through the water: viscous drag, mean wave drift, current, wave height.

Each is a :class:`~fpvjax.model.ForceElement` named ``effect.<name>`` whose parameters
are exactly neutral at 0 (the force is identically zero), so an effect can sit in a
model at its initial value without changing a single number.

* :class:`ViscousDrag` - Morison-type quadratic drag in one DOF of every float,
  :math:`F_j = -\tfrac12\rho\,C_d\,A_j\,|v_r|\,v_r`.  Translations use the velocity
  relative to the water, :math:`v_r = \dot q_j - u_j`, with :math:`u` the incident
  wave's particle velocity at the float's centre (:mod:`._drive`); rotations use the
  body's angular rate (the wave's rotation rate is not modelled).  Reference sizes per
  float from its box: surge :math:`A = W d`, sway :math:`L d`, heave :math:`L W`; strip
  integration of the same law over the box gives roll :math:`L W^4/32`, pitch
  :math:`W L^4/32` and yaw :math:`d (L^4 + W^4)/16` [m^5].
* :class:`MeanDrift` - :math:`F = s\,F_{drift}(t)`: the database's potential-flow mean
  drift (Newman) times a scale ``s`` (1 = full potential-flow drift).
* :class:`SteadyCurrent` - a uniform current :math:`U` along ``heading_deg``, drag on the
  relative velocity minus the same law without current,
  :math:`F = \tfrac12\rho C_d A[(U - v)|U - v| + v|v|]` per horizontal direction
  (:math:`C_d = 1`, frontal areas as for the drag), so it is zero at :math:`U = 0` and
  carries the current's damping cross-term :math:`\rho C_d A |U| v` too.
* :class:`WaveHeightScaling` - the wave at the model is :math:`(1 + g)` times the
  nominal one: :math:`F = g\,F_{wave}(t)` on top of the first-order load (drift and
  particle velocities are not rescaled).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..array import DOF_NAMES
from ..model import ForceElement, Param
from ._drive import WaveDrive

_DRAG_UNITS = ("m^2", "m^2", "m^2", "m^5", "m^5", "m^5")


def drag_reference(array, dof: int) -> np.ndarray:
    """Reference size of each float for drag in ``dof`` (nb,): area [m^2] or strip-integrated m^5."""
    out = []
    for i in range(array.n_floats):
        t = array.type_of(i)
        length, width, draft = t.length, t.width, t.draft
        out.append((width * draft, length * draft, length * width, length * width**4 / 32.0,
                    width * length**4 / 32.0, draft * (length**4 + width**4) / 16.0)[dof])
    return np.asarray(out, dtype=float)


class ViscousDrag(ForceElement):
    """Quadratic drag in DOF ``dof`` of every float (module doc).

    Attributes:
        dof: DOF index 0-5 (static).
        drag_coefficient: C_d [-] (neutral 0).
        reference: (nb,) reference size [m^2 or m^5].
        drive: the wave drive (None: still water, v_r = body velocity).
    """

    dof: int = eqx.field(static=True)
    drag_coefficient: jnp.ndarray
    reference: jnp.ndarray
    drive: WaveDrive | None = None

    def relative_velocity(self, t, v, model):
        vr = v[:, self.dof]
        if self.dof < 3 and self.drive is not None:
            vr = vr - self.drive.particle_velocity(t, model.n_bodies)[:, self.dof]
        return vr

    def __call__(self, t, q, v, state, model):
        vr = self.relative_velocity(t, v, model)
        f = -0.5 * model.rho * self.drag_coefficient * self.reference * jnp.abs(vr) * vr
        return jnp.zeros((model.n_bodies, 6)).at[:, self.dof].set(f), None

    def parameters(self):
        dof = DOF_NAMES[self.dof]
        what = "velocity relative to the wave's particle velocity" if self.dof < 3 else "angular rate"
        return [Param("drag_coefficient", "-", f"quadratic drag coefficient in {dof} on the {what}, every float",
                      lambda e: e.drag_coefficient, positive=False)]


class MeanDrift(ForceElement):
    """Attributes: scale [-] on the database's mean drift (neutral 0); drive."""

    scale: jnp.ndarray
    drive: WaveDrive | None = None

    def __call__(self, t, q, v, state, model):
        if self.drive is None:
            return jnp.zeros((model.n_bodies, 6)), None
        return (self.scale * self.drive.drift.force(t)).reshape(model.n_bodies, 6), None

    def parameters(self):
        return [Param("scale", "-", "multiplier on the potential-flow mean wave drift (Newman; 1 = full)",
                      lambda e: e.scale, positive=False)]


class SteadyCurrent(ForceElement):
    """Attributes: speed U [m/s] (neutral 0); heading_deg (static); drag_coefficient (static) [-];
    area_x, area_y: (nb,) frontal areas [m^2]; rho from the model."""

    speed: jnp.ndarray
    area_x: jnp.ndarray
    area_y: jnp.ndarray
    heading_deg: float = eqx.field(static=True, default=0.0)
    drag_coefficient: float = eqx.field(static=True, default=1.0)

    def __call__(self, t, q, v, state, model):
        beta = np.radians(self.heading_deg)
        out = jnp.zeros((model.n_bodies, 6))
        for j, (c, area) in enumerate(((np.cos(beta), self.area_x), (np.sin(beta), self.area_y))):
            if abs(c) < 1e-12:
                continue
            u = self.speed * c
            rel = u - v[:, j]
            f = 0.5 * model.rho * self.drag_coefficient * area * (rel * jnp.abs(rel) + v[:, j] * jnp.abs(v[:, j]))
            out = out.at[:, j].set(f)
        return out, None

    def parameters(self):
        return [Param("speed", "m/s", f"uniform current towards {self.heading_deg:g} deg (drag C_d = "
                      f"{self.drag_coefficient:g} on the floats' frontal areas)", lambda e: e.speed, positive=False)]


class WaveHeightScaling(ForceElement):
    """Attributes: gain g [-] (neutral 0): the wave at the model is (1 + g) x nominal; drive."""

    gain: jnp.ndarray
    drive: WaveDrive | None = None

    def __call__(self, t, q, v, state, model):
        if self.drive is None:
            return jnp.zeros((model.n_bodies, 6)), None
        return (self.gain * self.drive.excitation.force(t)).reshape(model.n_bodies, 6), None

    def parameters(self):
        return [Param("gain", "-", "relative error of the wave height at the model position (first-order load x (1 + g))",
                      lambda e: e.gain, positive=False)]


def viscous_drag(array, dof: str, drag_coefficient: float = 0.0) -> ViscousDrag:
    j = DOF_NAMES.index(dof)
    return ViscousDrag(name=f"effect.drag_{dof}", dof=j, drag_coefficient=jnp.asarray(float(drag_coefficient)),
                       reference=jnp.asarray(drag_reference(array, j)))


def mean_drift(array, scale: float = 0.0) -> MeanDrift:
    return MeanDrift(name="effect.drift", scale=jnp.asarray(float(scale)))


def steady_current(array, speed: float = 0.0, heading_deg: float = 0.0) -> SteadyCurrent:
    return SteadyCurrent(name="effect.current", speed=jnp.asarray(float(speed)),
                         area_x=jnp.asarray(drag_reference(array, 0)), area_y=jnp.asarray(drag_reference(array, 1)),
                         heading_deg=float(heading_deg))


def wave_height_scaling(array, gain: float = 0.0) -> WaveHeightScaling:
    return WaveHeightScaling(name="effect.wave_height", gain=jnp.asarray(float(gain)))
