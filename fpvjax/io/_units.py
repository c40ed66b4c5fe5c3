"""Units of measured-run files and their conversion to SI.

A file variable declares its unit in a ``units`` attribute (netCDF) or in the
``# units:`` header line (CSV); a variable without one is SI.  Each unit is a
rational factor ``num / den`` to SI, applied as ``(x * num) / den``: one of the
two is 1, so the conversion is a single correctly rounded operation
(``12.5 mm -> 12.5 / 1000 = 0.0125 m`` exactly the float nearest the true value).

Accepted units (case-sensitive; ``mN`` is a millinewton, ``MN`` is refused):

=========  ======  ==========================
quantity   SI      also accepted
=========  ======  ==========================
length     m       mm, cm
angle      rad     deg
force      N       kN, mN
time       s       ms
=========  ======  ==========================
"""

from __future__ import annotations

import math

from collections.abc import Mapping

import numpy as np

from ._runs import Run, RunError, channel_quantity

#: Quantity -> {unit: (num, den)} with ``x_si = (x * num) / den``.  The SI unit is first.
UNITS: dict[str, dict[str, tuple[float, float]]] = {
    "length": {"m": (1.0, 1.0), "mm": (1.0, 1000.0), "cm": (1.0, 100.0)},
    "angle": {"rad": (1.0, 1.0), "deg": (math.pi / 180.0, 1.0)},
    "force": {"N": (1.0, 1.0), "kN": (1000.0, 1.0), "mN": (1.0, 1000.0)},
    "time": {"s": (1.0, 1.0), "ms": (1.0, 1000.0)},
}

#: Quantity -> its SI unit.
SI_UNITS: dict[str, str] = {q: next(iter(u)) for q, u in UNITS.items()}


class UnitError(RunError):
    """A unit that is unknown, or not a unit of the variable's quantity."""


def _accepted() -> str:
    return "; ".join(f"{q}: {', '.join(u)}" for q, u in UNITS.items())


def unit_factor(unit: str, quantity: str, variable: str) -> tuple[float, float]:
    """The factor ``(num, den)`` taking ``unit`` to SI for a variable of ``quantity``.

    Args:
        unit: the unit as written in the file (e.g. ``"mm"``).
        quantity: ``"length"``, ``"angle"``, ``"force"`` or ``"time"``.
        variable: the channel or time coordinate name, for the error message.

    Raises:
        UnitError: the unit is unknown or belongs to another quantity.
    """
    table = UNITS[quantity]
    what = "time coordinate" if quantity == "time" else "channel"
    if isinstance(unit, str) and unit in table:
        return table[unit]
    for other, other_table in UNITS.items():
        if isinstance(unit, str) and unit in other_table:
            raise UnitError(
                f"{what} {variable!r}: unit {unit!r} is a unit of {other}, but {variable!r} measures {quantity} "
                f"(accepted: {', '.join(table)}). Suggested solution: fix the variable's units."
            )
    raise UnitError(
        f"{what} {variable!r}: unknown unit {unit!r}. Accepted units are {_accepted()}. "
        f"Suggested solution: convert the data or declare one of these units."
    )


def to_si(values: np.ndarray, unit: str, quantity: str, variable: str) -> np.ndarray:
    """``values`` [unit] -> float64 SI values (NaN stays NaN)."""
    num, den = unit_factor(unit, quantity, variable)
    x = np.asarray(values, dtype=np.float64)
    if num == 1.0 and den == 1.0:
        return x.copy()
    return (x * num) / den


def from_si(values: np.ndarray, unit: str, quantity: str, variable: str) -> np.ndarray:
    """Float64 SI ``values`` -> ``unit`` (the inverse of :func:`to_si`, up to rounding)."""
    num, den = unit_factor(unit, quantity, variable)
    x = np.asarray(values, dtype=np.float64)
    if num == 1.0 and den == 1.0:
        return x.copy()
    return (x * den) / num


def output_units(run: Run, units: Mapping[str, str] | None) -> dict[str, str]:
    """Units to write each channel (and ``"time"``) in: SI unless ``units`` says otherwise.

    Args:
        run: the run to be written.
        units: optional ``{name: unit}``; keys are channel names of ``run`` or ``"time"``
            (all time axes of the file).

    Raises:
        UnitError: a key that is not a channel of ``run``, or a unit unknown for its quantity.
    """
    units = dict(units or {})
    extra = sorted(set(units) - set(run.names) - {"time"})
    if extra:
        raise UnitError(f"units given for {extra}, which are not channels of the run (it has {list(run.names)}).")
    out = {"time": units.get("time", "s")}
    unit_factor(out["time"], "time", "time")
    for name in run.names:
        quantity = channel_quantity(name)
        out[name] = units.get(name, SI_UNITS[quantity])
        unit_factor(out[name], quantity, name)
    return out
