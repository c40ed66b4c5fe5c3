r"""Hidden truths for the discovery blind suite: force elements the workflow never sees (not in its library).

Each :func:`make` entry is a :class:`fpvjax.model.ForceElement` put into a synthetic truth
(``tests/test_discover_blind.py``, ``benchmarks/discovery_blind.py``) with the DOF and the
kind of generic term a correct description of it names (``expect``; DOF ``rope`` is the learned
correction's per-rope tension term, :mod:`fpvjax.discover._learned_ropes`):

* ``wind`` - a steady horizontal load of 1.5 mN per float with its pitch moment
  (a wind on the panels: force at 20 mm above the waterplane, 30 uN m);
* ``rope_lengths`` - rope-length errors: three ropes 0.05 mm short (a constant extra
  tension :math:`k\,\delta` while taut);
* ``rope_hysteresis`` - hysteretic rope damping: a taut rope's tension grows by
  :math:`\eta T \tanh(\dot l / v_0)` while it stretches and falls as much while it
  relaxes (:math:`\eta = 0.3`, :math:`v_0` = 1 mm/s);
* ``reflection`` - a wave reflected by the tank's end: 20 % of the first-order load,
  arriving 0.35 s late;
* ``sum_frequency`` - a second-order surge force :math:`c\,\rho A\,u_x u_z` at twice the
  wave frequency;
* ``turning_current`` - a current of 30 mm/s whose heading turns at 10 deg/s (drag on
  the relative velocity minus the still-water law, as the library's current but not steady).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from fpvjax.discover import WaveDrive
from fpvjax.model import ForceElement, Param
from fpvjax.model._ropes import smooth_step


class SteadyWind(ForceElement):
    force: jnp.ndarray
    height: jnp.ndarray

    def __call__(self, t, q, v, state, model):
        out = jnp.zeros((model.n_bodies, 6)).at[:, 0].set(self.force)
        return out.at[:, 4].set(self.force * self.height), None

    def parameters(self):
        return [Param("force", "N", "steady surge load per float", lambda e: e.force, positive=False)]


class _RopeTruth(ForceElement):
    def increment(self, length, rate, ropes):
        raise NotImplementedError

    def _parts(self, q, v, model):
        ropes = model.element("ropes")
        length, rate, unit, ra, rb = ropes._geometry(q, v, model)
        return ropes, self.increment(length, rate, ropes), unit, ra, rb

    def __call__(self, t, q, v, state, model):
        ropes, dt, unit, ra, rb = self._parts(q, v, model)
        return ropes.end_loads(dt[:, None] * unit, ra, rb, model.n_bodies), None

    def outputs(self, t, q, v, state, model):
        ropes, dt, *_ = self._parts(q, v, model)
        tension = ropes.tension(q, v, model) + dt
        return {f"{n}_tension": tension[i] for i, n in enumerate(ropes.rope_names)}


class RopeLengthErrors(_RopeTruth):
    shortening: jnp.ndarray  # (nr,) [m]

    def increment(self, length, rate, ropes):
        return ropes.stiffness * self.shortening * smooth_step(length - ropes.unstretched_length, ropes.smoothing)


class RopeHysteresis(_RopeTruth):
    eta: jnp.ndarray
    v0: float = eqx.field(static=True, default=1e-3)

    def increment(self, length, rate, ropes):
        return self.eta * ropes._law(length, jnp.zeros_like(rate)) * jnp.tanh(rate / self.v0)


class Reflection(ForceElement):
    fraction: jnp.ndarray
    delay: float = eqx.field(static=True, default=0.35)
    drive: WaveDrive | None = None

    def __call__(self, t, q, v, state, model):
        if self.drive is None:
            return jnp.zeros((model.n_bodies, 6)), None
        return (self.fraction * self.drive.excitation.force(jnp.maximum(t - self.delay, 0.0))).reshape(model.n_bodies, 6), None


class SumFrequency(ForceElement):
    coefficient: jnp.ndarray
    drive: WaveDrive | None = None

    def __call__(self, t, q, v, state, model):
        if self.drive is None:
            return jnp.zeros((model.n_bodies, 6)), None
        u = self.drive.particle_velocity(t, model.n_bodies)
        f = self.coefficient * model.rho * 0.0783 * 0.0483 * u[:, 0] * u[:, 2]
        return jnp.zeros((model.n_bodies, 6)).at[:, 0].set(f), None


class TurningCurrent(ForceElement):
    speed: jnp.ndarray
    area_x: jnp.ndarray
    area_y: jnp.ndarray
    turn_rate: float = eqx.field(static=True, default=float(np.radians(10.0)))

    def __call__(self, t, q, v, state, model):
        beta = self.turn_rate * t
        out = jnp.zeros((model.n_bodies, 6))
        for j, (c, area) in enumerate(((jnp.cos(beta), self.area_x), (jnp.sin(beta), self.area_y))):
            rel = self.speed * c - v[:, j]
            out = out.at[:, j].set(0.5 * model.rho * area * (rel * jnp.abs(rel) + v[:, j] * jnp.abs(v[:, j])))
        return out, None


def make(name: str, array):
    """(element, expected [(dof, kind), ...] of a correct description) of the truth ``name``."""
    from fpvjax.discover._effects_flow import drag_reference

    nr = len(array.ropes)
    if name == "wind":
        return SteadyWind(name="truth.wind", force=jnp.asarray(1.5e-3), height=jnp.asarray(0.02)), [("surge", "constant"),
                                                                                                   ("pitch", "constant")]
    if name == "rope_lengths":
        short = np.zeros(nr)
        short[[0, 3, 5]] = 5e-5
        return RopeLengthErrors(name="truth.rope_lengths", shortening=jnp.asarray(short)), [("rope", "taut"),
                                                                                           ("surge", "constant"),
                                                                                           ("sway", "constant"),
                                                                                           ("yaw", "constant")]
    if name == "rope_hysteresis":
        return RopeHysteresis(name="truth.rope_hysteresis", eta=jnp.asarray(0.3)), [("rope", "T tanh(v/v0)"),
                                                                                   ("rope", "rate"),
                                                                                   ("surge", "tanh(v/v0)"),
                                                                                   ("surge", "v")]
    if name == "reflection":
        return Reflection(name="truth.reflection", fraction=jnp.asarray(0.2)), [("surge", "v"), ("heave", "v"),
                                                                               ("pitch", "v"), ("surge", "x")]
    if name == "sum_frequency":
        return SumFrequency(name="truth.sum_frequency", coefficient=jnp.asarray(0.3)), [("surge", "u_x u_z")]
    if name == "turning_current":
        return TurningCurrent(name="truth.turning_current", speed=jnp.asarray(0.03),
                              area_x=jnp.asarray(drag_reference(array, 0)), area_y=jnp.asarray(drag_reference(array, 1))), \
            [("surge", "constant"), ("sway", "constant")]
    raise KeyError(name)


OUT_OF_LIBRARY = ("wind", "rope_lengths", "rope_hysteresis", "reflection", "sum_frequency", "turning_current")
