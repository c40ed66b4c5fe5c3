r"""A uniform current: quadratic drag on the floats' wetted frontal areas (stateless force element).

With the current :math:`U_c` towards the horizontal unit vector :math:`e` and the float
velocity :math:`\dot q`, the relative water velocity is :math:`r = U_c e - \dot q_{xy}` and,
per horizontal direction j with frontal area :math:`A_j` (``W d`` for x, ``L d`` for y),

.. math:: F_j = \tfrac12\rho\,C_d\,A_j\,r_j |r_j|,

so a float at rest carries :math:`\tfrac12\rho C_d A U_c^2` along the current and a moving one
the current's damping.  Parameters: ``current.speed``, ``current.drag_coefficient``.
(The discovery library's ``effect.current`` is the same law made exactly neutral at zero speed.)
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._forces import ForceElement, Param


class CurrentDrag(ForceElement):
    """Attributes: speed [m/s]; drag_coefficient [-]; area (nb, 2) frontal areas [m^2]; heading_deg (static)."""

    speed: jnp.ndarray
    drag_coefficient: jnp.ndarray
    area: jnp.ndarray
    heading_deg: float = eqx.field(static=True, default=0.0)

    def __call__(self, t, q, v, state, model):
        beta = np.radians(self.heading_deg)
        rel = self.speed * jnp.array([np.cos(beta), np.sin(beta)]) - v[:, :2]
        f = 0.5 * model.rho * self.drag_coefficient * self.area * rel * jnp.abs(rel)
        return jnp.zeros((model.n_bodies, 6)).at[:, :2].set(f), None

    def parameters(self):
        return [Param("speed", "m/s", f"uniform current towards {self.heading_deg:g} deg", lambda e: e.speed, positive=False),
                Param("drag_coefficient", "-", "current drag coefficient on the frontal areas", lambda e: e.drag_coefficient)]


def current_drag(array, current, *, drag_coefficient: float = 1.0, name: str = "current") -> CurrentDrag:
    """The :class:`CurrentDrag` of ``array`` in ``current`` (a :class:`fpvjax.waves.Current`)."""
    area = [[array.type_of(i).width * array.type_of(i).draft, array.type_of(i).length * array.type_of(i).draft]
            for i in range(array.n_floats)]
    return CurrentDrag(name=name, speed=jnp.asarray(float(current.speed)), drag_coefficient=jnp.asarray(float(drag_coefficient)),
                       area=jnp.asarray(np.asarray(area, dtype=float)), heading_deg=float(current.heading_deg))
