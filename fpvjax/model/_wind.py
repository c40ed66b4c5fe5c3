r"""Wind on the solar panels: drag and lift per float, mean wind plus a gust realisation (stateless element).

With the wind speed :math:`U(t) = U + \sum_k a_k\cos(2\pi f_k t + \phi_k)` towards the unit
horizontal direction :math:`e`, the relative speed at float i's panel centre
:math:`u_i = U(t) - e\cdot\dot P_i` and the dynamic pressure
:math:`q_i = \tfrac12\rho_{air} u_i |u_i|`, the panel carries

.. math::
    F_i = s_i A\,q_i\,(C_D\, e + C_L\, e_z)

at its centre :math:`P_i` (drag along the wind, lift vertical; the relative speed adds the
aerodynamic damping :math:`\rho_{air} C_D A U` of the float's own motion).  :math:`s_i` is 1
for a float in the wind and ``shielding`` for a float with a float directly upwind of it.
A float at rest in a steady wind carries :math:`\tfrac12\rho_{air} C_D A U^2` exactly.
Parameters (one naming scheme): ``wind.speed``, ``wind.drag_coefficient``,
``wind.lift_coefficient``, ``wind.shielding``.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._forces import ForceElement, Param
from ._kinematics import float_loads, float_points


class PanelWind(ForceElement):
    """Attributes: speed U [m/s]; drag_coefficient, lift_coefficient [-]; shielding [-]; area [m^2] (per float);
    rho_air [kg/m^3]; panel_point (nb, 3) panel centres in the float frames [m]; shielded (nb,) 0/1;
    gust_frequency [Hz], gust_amplitude [m/s], gust_phase [rad] (nc,); heading_deg (static)."""

    speed: jnp.ndarray
    drag_coefficient: jnp.ndarray
    lift_coefficient: jnp.ndarray
    shielding: jnp.ndarray
    area: jnp.ndarray
    rho_air: jnp.ndarray
    panel_point: jnp.ndarray
    shielded: jnp.ndarray
    gust_frequency: jnp.ndarray
    gust_amplitude: jnp.ndarray
    gust_phase: jnp.ndarray
    heading_deg: float = eqx.field(static=True, default=0.0)

    def wind_speed(self, t):
        """U(t) [m/s]: the mean plus the gust realisation."""
        return self.speed + jnp.sum(self.gust_amplitude * jnp.cos(2.0 * jnp.pi * self.gust_frequency * t + self.gust_phase))

    def panel_forces(self, t, q, v, model):
        """(forces (nb, 3) [N] at the panel centres, lever arms (nb, 3) [m])."""
        nb = q.shape[0]
        beta = np.radians(self.heading_deg)
        e = jnp.array([np.cos(beta), np.sin(beta), 0.0])
        _, vel, lever = float_points(model.body_position, q, v, tuple(range(nb)), self.panel_point)
        u = self.wind_speed(t) - vel @ e
        factor = jnp.where(self.shielded > 0.5, self.shielding, 1.0) * self.area * 0.5 * self.rho_air * u * jnp.abs(u)
        f = factor[:, None] * (self.drag_coefficient * e + self.lift_coefficient * jnp.array([0.0, 0.0, 1.0]))
        return f, lever

    def __call__(self, t, q, v, state, model):
        f, lever = self.panel_forces(t, q, v, model)
        return float_loads(q.shape[0], tuple(range(q.shape[0])), f, lever), None

    def parameters(self):
        return [
            Param("speed", "m/s", f"mean wind speed towards {self.heading_deg:g} deg", lambda e: e.speed, positive=False),
            Param("drag_coefficient", "-", "panel drag coefficient on the panel area", lambda e: e.drag_coefficient,
                  positive=False),
            Param("lift_coefficient", "-", "panel lift coefficient (negative: down-force)", lambda e: e.lift_coefficient,
                  positive=False),
            Param("shielding", "-", "factor on the wind loads of floats with a float directly upwind", lambda e: e.shielding,
                  positive=False),
        ]


def shielded_floats(array, heading_deg: float) -> np.ndarray:
    """(nb,) 1 where another float lies directly upwind within two float lengths (its shadow), else 0."""
    beta = np.radians(heading_deg)
    e, n = np.array([np.cos(beta), np.sin(beta)]), np.array([-np.sin(beta), np.cos(beta)])
    xy = np.array([[f.x, f.y] for f in array.floats])
    out = np.zeros(array.n_floats)
    for i in range(array.n_floats):
        t = array.type_of(i)
        reach = 2.0 * (abs(e[0]) * t.length + abs(e[1]) * t.width)
        half_width = 0.5 * (abs(n[0]) * t.length + abs(n[1]) * t.width)
        d = xy - xy[i]
        along, across = d @ e, d @ n
        out[i] = float(np.any((along < -1e-9) & (along > -reach) & (np.abs(across) < half_width)))
    return out


def panel_wind(array, wind, *, duration: float, name: str = "wind") -> PanelWind:
    """The :class:`PanelWind` of ``array``'s panels in ``wind`` (a :class:`fpvjax.waves.Wind`) over ``duration`` [s]."""
    if array.panels is None:
        raise ValueError("the array has no [panels] table, so the wind has nothing to act on. Suggested solution: add "
                         "[panels] (area [m^2], tilt_deg, height [m]) to the array file, or drop the wind from the case.")
    p = array.panels
    cd, cl = p.coefficients()
    f, a, ph = wind.components(duration)
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    nb = array.n_floats
    return PanelWind(name=name, speed=f64(wind.speed), drag_coefficient=f64(cd), lift_coefficient=f64(cl),
                     shielding=f64(p.shielding), area=f64(np.full(nb, p.area)), rho_air=f64(p.rho_air),
                     panel_point=f64(np.tile([0.0, 0.0, p.height], (nb, 1))),
                     shielded=f64(shielded_floats(array, wind.heading_deg)), gust_frequency=f64(f), gust_amplitude=f64(a),
                     gust_phase=f64(ph), heading_deg=float(wind.heading_deg))
