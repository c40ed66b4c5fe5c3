r"""The solar panels on the floats, for the wind loads (host side, SI).

One panel field per float (``[panels]`` in the array TOML): plan ``area`` [m^2] tilted by
``tilt_deg`` about the float's y axis, its centre ``height`` [m] above the still water line.
Default coefficients are the flat-plate normal force :math:`C_N = C_{N,90}\sin\alpha` at the
angle of attack :math:`\alpha` = tilt for a horizontal wind onto the panel's face, resolved
into drag :math:`C_D = C_N \sin\alpha` and lift :math:`C_L = -C_N\cos\alpha` (a down-force);
measured or CFD coefficients replace them.  ``shielding`` is the factor on the wind loads of
a float with another float directly upwind of it (the downwind rows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._errors import ArrayDefinitionError


@dataclass(frozen=True)
class Panels:
    area: float
    tilt_deg: float = 10.0
    height: float = 0.5
    drag_coefficient: float | None = None
    lift_coefficient: float | None = None
    normal_force_coefficient: float = 1.2
    shielding: float = 0.5
    rho_air: float = 1.225

    def coefficients(self) -> tuple[float, float]:
        """(C_D, C_L) of the panel: the given ones, or the flat-plate values of the module docstring."""
        a = math.radians(self.tilt_deg)
        cn = self.normal_force_coefficient * math.sin(a)
        cd = cn * math.sin(a) if self.drag_coefficient is None else self.drag_coefficient
        cl = -cn * math.cos(a) if self.lift_coefficient is None else self.lift_coefficient
        return cd, cl

    def validate(self) -> None:
        for key, unit in (("area", "m^2"), ("rho_air", "kg/m^3")):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ArrayDefinitionError(f"panels.{key} must be a positive number in {unit}, got {v!r}. "
                                           f"Suggested solution: give it in {unit}.")
        if not 0.0 <= self.tilt_deg <= 90.0:
            raise ArrayDefinitionError(f"panels.tilt_deg must lie in [0, 90] deg, got {self.tilt_deg!r}.")
        if not 0.0 <= self.shielding <= 1.0:
            raise ArrayDefinitionError(f"panels.shielding must lie in [0, 1], got {self.shielding!r}. "
                                       "Suggested solution: 1 = no shielding, 0 = downwind rows see no wind.")
        if self.drag_coefficient is not None and self.drag_coefficient < 0:
            raise ArrayDefinitionError(f"panels.drag_coefficient must be >= 0, got {self.drag_coefficient!r}.")
        if self.normal_force_coefficient < 0:
            raise ArrayDefinitionError(f"panels.normal_force_coefficient must be >= 0, got {self.normal_force_coefficient!r}.")
