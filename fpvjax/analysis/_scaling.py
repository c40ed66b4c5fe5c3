r"""Froude scaling between a model (scale 1:alpha) and full scale.

Froude similarity keeps :math:`Fr = U/\sqrt{gL}` (same g) and geometric similarity with
length ratio :math:`\alpha = L_\mathrm{full}/L_\mathrm{model}`; with a fluid density ratio
:math:`\lambda_\rho = \rho_\mathrm{full}/\rho_\mathrm{model}` (1025/1000 for sea water
against a fresh-water tank) every quantity of dimension
:math:`\mathrm{kg}^a\,\mathrm{m}^b\,\mathrm{s}^c` scales as

.. math:: q_\mathrm{full} = q_\mathrm{model}\,\lambda_\rho^{a}\,\alpha^{3a + b + c/2}

(mass scales as :math:`\rho L^3`, time as :math:`\sqrt{L/g}`). Hence time x alpha^0.5,
velocity x alpha^0.5, acceleration x 1, mass and force x lambda_rho alpha^3, moment
x lambda_rho alpha^4 (Chakrabarti, *Offshore Structure Modeling*, World Scientific 1994,
on Froude models; Hughes, *Physical Models and Laboratory Techniques in Coastal
Engineering*, 1993).
"""

from __future__ import annotations

import numpy as np

#: (density power a, Froude power of alpha) per quantity; the power is 3a + b + c/2 for kg^a m^b s^c.
FROUDE_EXPONENTS: dict[str, tuple[int, float]] = {
    "length": (0, 1.0),
    "area": (0, 2.0),
    "volume": (0, 3.0),
    "time": (0, 0.5),
    "period": (0, 0.5),
    "frequency": (0, -0.5),
    "angular_velocity": (0, -0.5),
    "velocity": (0, 0.5),
    "acceleration": (0, 0.0),
    "angle": (0, 0.0),
    "mass": (1, 3.0),
    "force": (1, 3.0),
    "moment": (1, 4.0),
    "stiffness": (1, 2.0),             # N/m = kg s^-2
    "rotational_stiffness": (1, 4.0),  # N m/rad = kg m^2 s^-2
    "linear_damping": (1, 2.5),        # N/(m/s) = kg s^-1
    "quadratic_damping": (1, 2.0),     # N/(m/s)^2 = kg m^-1
    "pressure": (1, 1.0),              # N/m^2 = kg m^-1 s^-2
    "energy": (1, 4.0),                # J = kg m^2 s^-2
    "power": (1, 3.5),                 # W = kg m^2 s^-3
    "inertia": (1, 5.0),               # kg m^2
}


def froude_factor(quantity: str, alpha: float, *, density_ratio: float = 1.0) -> float:
    r"""Factor :math:`q_\mathrm{full}/q_\mathrm{model} = \lambda_\rho^a\,\alpha^p` for ``quantity``.

    Args:
        quantity: a key of :data:`FROUDE_EXPONENTS` (e.g. ``"force"``).
        alpha: length scale ratio full/model [-], > 0 (60 for the reference tank test).
        density_ratio: rho_full / rho_model [-] (1025/1000 for sea water); applies to
            mass-like quantities only.
    """
    if quantity not in FROUDE_EXPONENTS:
        raise ValueError(
            f"unknown quantity {quantity!r}. Suggested solution: use one of {sorted(FROUDE_EXPONENTS)}."
        )
    if not (np.isfinite(alpha) and alpha > 0.0):
        raise ValueError(f"alpha must be a positive scale ratio (full/model), got {alpha!r}.")
    if not (np.isfinite(density_ratio) and density_ratio > 0.0):
        raise ValueError(f"density_ratio must be positive, got {density_ratio!r}.")
    a, p = FROUDE_EXPONENTS[quantity]
    return float(density_ratio) ** a * float(alpha) ** p


def froude_scale(value, quantity: str, alpha: float, *, direction: str = "to_full", density_ratio: float = 1.0):
    r"""Scale a model value to full scale (``direction="to_full"``) or back (``"to_model"``).

    :math:`q_\mathrm{full} = q_\mathrm{model} \cdot` :func:`froude_factor`, and the inverse.
    SI units on both sides (e.g. model force in N gives full-scale force in N).

    Args:
        value: scalar or array, SI unit of ``quantity``.
        quantity: see :data:`FROUDE_EXPONENTS`.
        alpha: length scale ratio full/model [-].
        direction: ``"to_full"`` or ``"to_model"``.
        density_ratio: rho_full / rho_model [-].

    Returns:
        the scaled value, float or array like ``value``.
    """
    factor = froude_factor(quantity, alpha, density_ratio=density_ratio)
    if direction == "to_full":
        return np.asarray(value, dtype=float) * factor if np.ndim(value) else float(value) * factor
    if direction == "to_model":
        return np.asarray(value, dtype=float) / factor if np.ndim(value) else float(value) / factor
    raise ValueError(f"direction must be 'to_full' or 'to_model', got {direction!r}.")
