r"""Library effects on the floats' mass and on the connectors: water absorption, pulley friction,
cubic mooring stiffness, rope slack behaviour.  All exactly neutral at 0.

* :class:`WaterAbsorption` - the foam takes up water, a fraction :math:`f` of the
  float's mass, held at the foam's centroid :math:`z_w = H/2 - d` (float frame).  Mass
  and inertia are a *model change* (:meth:`WaterAbsorption.modify_model`, applied once
  by :func:`fpvjax.discover.apply_model_changes`): :math:`m \to m + f m_0`, the centre
  of mass moves to :math:`(m_0 z_G + f m_0 z_w)/(m_0(1+f))`, the inertia grows by
  :math:`f I_0` plus the parallel-axis terms.  Forces: the water's weight
  :math:`-f m_0 g` in heave (the static solve sinks the float by :math:`f m_0 g/C_{33}
  = f d` for a wall-sided box) and the change of roll and pitch restoring for the
  deeper draft and the raised centre of gravity,
  :math:`\Delta C_{44} = \Delta C_{55} = m_0 g f (f d/2 - z_w)` (box hydrostatics; the
  added mass's change with draft is neglected).
* :class:`PulleyFriction` - Coulomb friction where each mooring line runs over its
  pulley: the fairlead tension exceeds the spring side by
  :math:`\Delta T = F_c \tanh(\dot d / v_s)`, with :math:`\dot d` the rate of the chord
  (line paid out towards the float) and :math:`v_s` the regularising velocity scale
  (``velocity_scale``, 2 mm/s: 1/10 of the reference cases' line speeds, so the law is
  Coulomb over most of a cycle yet smooth and differentiable).
* :class:`CubicMooring` - a hardening line: :math:`\Delta T = k_3 (d - d_0)^3` on top of
  the linear series law, :math:`d_0` the chord at rest.
* :class:`RopeSlack` - ropes that also push: a compressed rope (:math:`l < l_0`) carries
  :math:`-\alpha k\,s_\epsilon(l_0 - l)` (:math:`\alpha = 1`: a linear two-sided spring;
  0: tension only, the base model), with the ropes' own smooth switch :math:`s_\epsilon`.

The connector effects also correct their element's tension channels
(``line{j}_tension``, ``rope{k}_tension``) so that a fit to measured tensions sees them.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..model import ForceElement, Param, float_loads, float_points, safe_norm, smooth_ramp


class WaterAbsorption(ForceElement):
    """Attributes: mass_fraction f [-] (neutral 0); dry_mass (nb,) [kg]; com_z (nb,) [m];
    inertia (nb, 3) [kg m^2]; water_height z_w (nb,) [m]; draft (nb,) [m]."""

    mass_fraction: jnp.ndarray
    dry_mass: jnp.ndarray
    com_z: jnp.ndarray
    inertia: jnp.ndarray
    water_height: jnp.ndarray
    draft: jnp.ndarray

    def __call__(self, t, q, v, state, model):
        f, m0 = self.mass_fraction, self.dry_mass
        dc = m0 * model.g * f * (0.5 * f * self.draft - self.water_height)
        out = jnp.zeros((model.n_bodies, 6))
        out = out.at[:, 2].set(-f * m0 * model.g)
        out = out.at[:, 3].set(-dc * q[:, 3])
        return out.at[:, 4].set(-dc * q[:, 4]), None

    def modify_model(self, model):
        """The model with the absorbed water's mass, centre of mass and inertia (apply once)."""
        f, m0 = self.mass_fraction, self.dry_mass
        mass = model.body_mass + f * m0
        com_z = self.com_z + f * (self.water_height - self.com_z) / (1.0 + f)
        lever = m0 * f / (1.0 + f) * (self.water_height - self.com_z) ** 2
        inertia = model.body_inertia + f * self.inertia + jnp.stack([lever, lever, jnp.zeros_like(lever)], axis=-1)
        model = eqx.tree_at(lambda m: m.body_mass, model, mass)
        model = eqx.tree_at(lambda m: m.body_com, model, model.body_com.at[:, 2].set(com_z))
        return eqx.tree_at(lambda m: m.body_inertia, model, inertia)

    def parameters(self):
        return [Param("mass_fraction", "-", "water taken up by the foam, as a fraction of the float's mass "
                      "(mass, inertia, draft and restoring change)", lambda e: e.mass_fraction, positive=False)]


def _mooring_geometry(mooring, q, v, model):
    pos, vel, lever = float_points(model.body_position, q, v, mooring.body, mooring.fairlead)
    d = mooring.pulley - pos
    chord = safe_norm(d)
    unit = d / jnp.maximum(chord, 1e-12)[:, None]
    return chord, -jnp.sum(unit * vel, axis=-1), unit, lever


class _LineEffect(ForceElement):
    """A change of the mooring lines' tension law; subclasses give :meth:`tension_increment`."""

    mooring_name: str = eqx.field(static=True, default="mooring")

    def _mooring(self, model):
        from ..model import QuasiStaticMooring

        m = model.element(self.mooring_name)
        if not isinstance(m, QuasiStaticMooring):
            raise TypeError(f"{self.name} acts on quasi-static mooring lines, but {self.mooring_name!r} is a "
                            f"{type(m).__name__}. Suggested solution: use mooring='quasi-static'.")
        return m

    @abc.abstractmethod
    def tension_increment(self, q, v, model):
        """Extra fairlead tension of every line (nl,) [N]."""

    def __call__(self, t, q, v, state, model):
        m = self._mooring(model)
        dt = self.tension_increment(q, v, model)
        _, _, unit, lever = _mooring_geometry(m, q, v, model)
        return float_loads(model.n_bodies, m.body, dt[:, None] * unit, lever), None

    def outputs(self, t, q, v, state, model):
        # Every line effect emits the complete corrected tension, so the channel is right whatever their order.
        m = self._mooring(model)
        total = m.tension(q, model)
        for e in model.forces:
            if isinstance(e, _LineEffect) and e.mooring_name == self.mooring_name:
                total = total + e.tension_increment(q, v, model)
        return {f"{n}_tension": total[i] for i, n in enumerate(m.line_names)}


class PulleyFriction(_LineEffect):
    """Attributes: friction_force F_c [N] (neutral 0); velocity_scale v_s [m/s] (static)."""

    friction_force: jnp.ndarray = None
    velocity_scale: float = eqx.field(static=True, default=2.0e-3)

    def tension_increment(self, q, v, model):
        _, rate, _, _ = _mooring_geometry(self._mooring(model), q, v, model)
        return self.friction_force * jnp.tanh(rate / self.velocity_scale)

    def parameters(self):
        return [Param("friction_force", "N", f"Coulomb friction of each line on its pulley (tanh over "
                      f"{self.velocity_scale * 1e3:g} mm/s)", lambda e: e.friction_force, positive=False)]


class CubicMooring(_LineEffect):
    """Attributes: cubic_stiffness k_3 [N/m^3] (neutral 0)."""

    cubic_stiffness: jnp.ndarray = None

    def tension_increment(self, q, v, model):
        m = self._mooring(model)
        chord, _, _, _ = _mooring_geometry(m, q, v, model)
        return self.cubic_stiffness * (chord - m.rest_chord) ** 3

    def parameters(self):
        return [Param("cubic_stiffness", "N/m^3", "hardening of every mooring line: extra tension k3 (d - d0)^3",
                      lambda e: e.cubic_stiffness, positive=False)]


class RopeSlack(ForceElement):
    """Attributes: compression_fraction alpha [-] (neutral 0); ropes_name (static)."""

    compression_fraction: jnp.ndarray
    ropes_name: str = eqx.field(static=True, default="ropes")

    def compression(self, q, v, model):
        ropes = model.element(self.ropes_name)
        length, _, unit, ra, rb = ropes._geometry(q, v, model)
        push = -self.compression_fraction * ropes.stiffness * smooth_ramp(ropes.unstretched_length - length, ropes.smoothing)
        return push, unit, ra, rb, ropes

    def __call__(self, t, q, v, state, model):
        push, unit, ra, rb, ropes = self.compression(q, v, model)
        f = push[:, None] * unit
        return ropes.end_loads(f, ra, rb, model.n_bodies), None

    def outputs(self, t, q, v, state, model):
        push, _, _, _, ropes = self.compression(q, v, model)
        tension = ropes.tension(q, v, model) + push
        return {f"{n}_tension": tension[i] for i, n in enumerate(ropes.rope_names)}

    def parameters(self):
        return [Param("compression_fraction", "-", "push of a compressed rope as a fraction of its tension rate "
                      "(0 tension-only, 1 linear two-sided)", lambda e: e.compression_fraction, positive=False)]


def water_absorption(array, mass_fraction: float = 0.0) -> WaterAbsorption:
    types = [array.type_of(i) for i in range(array.n_floats)]
    f64 = lambda x: jnp.asarray(np.asarray(x, dtype=float))  # noqa: E731
    return WaterAbsorption(
        name="effect.absorption", mass_fraction=f64(mass_fraction),
        dry_mass=f64([t.mass for t in types]), com_z=f64([t.center_of_mass[2] for t in types]),
        inertia=f64([t.inertia for t in types]), water_height=f64([0.5 * t.height - t.draft for t in types]),
        draft=f64([t.draft for t in types]),
    )


def _need(array, what):
    if what == "mooring" and not array.mooring_lines:
        raise ValueError("this effect acts on mooring lines, but the array has none. Suggested solution: leave it out.")
    if what == "ropes" and not array.ropes:
        raise ValueError("this effect acts on ropes, but the array has none. Suggested solution: leave it out.")


def pulley_friction(array, friction_force: float = 0.0, velocity_scale: float = 2.0e-3) -> PulleyFriction:
    _need(array, "mooring")
    if not velocity_scale > 0:
        raise ValueError(f"pulley friction: velocity_scale must be > 0 [m/s], got {velocity_scale!r}.")
    return PulleyFriction(name="effect.pulley_friction", friction_force=jnp.asarray(float(friction_force)),
                          velocity_scale=float(velocity_scale))


def cubic_mooring(array, cubic_stiffness: float = 0.0) -> CubicMooring:
    _need(array, "mooring")
    return CubicMooring(name="effect.cubic_mooring", cubic_stiffness=jnp.asarray(float(cubic_stiffness)))


def rope_slack(array, compression_fraction: float = 0.0) -> RopeSlack:
    _need(array, "ropes")
    return RopeSlack(name="effect.rope_slack", compression_fraction=jnp.asarray(float(compression_fraction)))
