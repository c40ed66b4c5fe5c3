r"""Library effects of the weakly nonlinear wave loads (issue 20), each exactly neutral at 0.

* ``nonlinear_fk`` - :class:`~fpvjax.model.NonlinearPressure` with blend :math:`s`: the hydrostatic and
  incident-wave pressure on each float's instantaneous wetted surface replaces the linear
  :math:`C q` and mean-surface Froude-Krylov load in proportion :math:`s`,
  :math:`F = s\,[F_p(t, q) - F_p^{(0)} + C_p q - F^{lin}_{FK}(t)]`.  Physical range
  :math:`0 \le s \le 1` (0 = linear theory, 1 = the full pressure integral; a value outside says
  the effect stands in for something else).
* ``splash_drag`` - :class:`~fpvjax.model.SplashDrag`: Morison drag on the walls' instantaneous
  wetted height on the relative normal velocity at the instantaneous position, coefficient
  :math:`C_d`.  Physical range :math:`0 \le C_d \le 3` (a flat plate normal to the flow is about
  2; a short box in oscillating flow at Keulegan-Carpenter numbers of 1-50 lies within 0.5-3,
  Sarpkaya & Isaacson 1981); with a uniform current :math:`U` it sees (range :math:`|U| \le 0.5`
  m/s at model scale: the tests had none, so a fitted :math:`U` flags a missing steady load).

Both read the incident field from the bound :class:`~fpvjax.discover.WaveDrive` (``incident``,
``froude_krylov``), so they act in every case the discrepancy workflow fits.
"""

from __future__ import annotations

from ..model import nonlinear_pressure as _nonlinear_pressure
from ..model import splash_drag as _splash_drag

#: Declared physical ranges of the parameters (module doc), for the admissible-range checks.
RANGES = {"nonlinear_fk": {"blend": (0.0, 1.0)}, "splash_drag": {"drag_coefficient": (0.0, 3.0), "current_speed": (-0.5, 0.5)}}


def nonlinear_fk(array, blend: float = 0.0):
    return _nonlinear_pressure(array, blend=blend, name="effect.nonlinear_fk")


def splash_drag(array, drag_coefficient: float = 0.0, current_speed: float = 0.0):
    return _splash_drag(array, drag_coefficient=drag_coefficient, current_speed=current_speed, name="effect.splash_drag")


def specs(effect_spec_class):
    """The library entries (registered by :mod:`._library` with one line)."""
    return [
        effect_spec_class("nonlinear_fk", nonlinear_fk, "hydrostatics and Froude-Krylov on the instantaneous wetted "
                          "surface: blend s from the linear C q + mean-surface excitation (0) to nonlinear (1)",
                          {"blend": 1.0}, "pressure on the wetted surface (relative elevation^2)",
                          RANGES["nonlinear_fk"]),
        effect_spec_class("splash_drag", splash_drag, "splash-zone Morison drag on the walls' instantaneous wetted "
                          "height, relative velocity at the instantaneous position", {"drag_coefficient": 1.0, "current_speed": 0.05},
                          "u_r|u_r| over keel-to-surface", RANGES["splash_drag"]),
    ]
