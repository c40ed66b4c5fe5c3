r"""Units at the user boundary, converted to SI: one table for files, parameters and the CLI.

Each unit has a rational factor ``num / den`` to SI and its dimension (exponents of
kg, m, s, rad).  Two readers use the table:

* **parameter values** (command line, scripts): a number with an optional unit
  expression after it (``0.183N/mm``, ``4.5e-6N/(mm/s)^2``, ``950e-6 N/mm``, ``13.5g``),
  converted to the SI unit the parameter is declared in (``fpvjax params``) after
  checking that both have the same dimension (:func:`parse_quantity`);
* **measured-run files**: a variable declares its unit in a ``units`` attribute
  (netCDF) or the ``# units:`` header line (CSV); a variable without one is SI.  Only
  the units of :data:`UNITS` are accepted for the variable's quantity (case-sensitive:
  ``mN`` is a millinewton, ``MN`` is refused), applied as ``(x * num) / den`` with one
  of the two equal to 1, so the conversion is a single correctly rounded operation
  (``12.5 mm -> 12.5 / 1000 = 0.0125 m``, the float nearest the true value).

=========  ======  ==========================
quantity   SI      also accepted in files
=========  ======  ==========================
length     m       mm, cm
angle      rad     deg
force      N       kN, mN
time       s       ms
=========  ======  ==========================
"""

from __future__ import annotations

import ast
import math
import re

import numpy as np

_KG, _M, _S, _RAD, _ONE = (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1), (0, 0, 0, 0)
_N = (1, 1, -2, 0)
#: unit -> ((num, den) with x_si = (x * num) / den, dimension exponents (kg, m, s, rad))
_TABLE: dict[str, tuple[tuple[float, float], tuple[int, int, int, int]]] = {
    "kg": ((1.0, 1.0), _KG), "g": ((1.0, 1000.0), _KG), "t": ((1000.0, 1.0), _KG),
    "m": ((1.0, 1.0), _M), "mm": ((1.0, 1000.0), _M), "cm": ((1.0, 100.0), _M), "km": ((1000.0, 1.0), _M),
    "s": ((1.0, 1.0), _S), "ms": ((1.0, 1000.0), _S), "min": ((60.0, 1.0), _S),
    "N": ((1.0, 1.0), _N), "kN": ((1000.0, 1.0), _N), "mN": ((1.0, 1000.0), _N), "MN": ((1e6, 1.0), _N),
    "rad": ((1.0, 1.0), _RAD), "deg": ((math.pi / 180.0, 1.0), _RAD),
    "Hz": ((1.0, 1.0), (0, 0, -1, 0)), "J": ((1.0, 1.0), (1, 2, -2, 0)), "W": ((1.0, 1.0), (1, 2, -3, 0)),
    "Pa": ((1.0, 1.0), (1, -1, -2, 0)), "-": ((1.0, 1.0), _ONE), "1": ((1.0, 1.0), _ONE),
    "N m": ((1.0, 1.0), (1, 2, -2, 0)), "kN m": ((1000.0, 1.0), (1, 2, -2, 0)),
}
#: Quantity -> {unit: (num, den)} accepted in measured-run files.  The SI unit is first.
UNITS: dict[str, dict[str, tuple[float, float]]] = {
    quantity: {u: _TABLE[u][0] for u in names}
    for quantity, names in (("length", ("m", "mm", "cm")), ("angle", ("rad", "deg")), ("force", ("N", "kN", "mN")),
                            ("time", ("s", "ms")), ("moment", ("N m", "kN m")))
}
#: Quantity -> its SI unit.
SI_UNITS: dict[str, str] = {q: next(iter(u)) for q, u in UNITS.items()}
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
# Python names cannot start with a digit or be '-': map them through aliases.
_ALIASES = {k: k for k in _TABLE if k.isidentifier()}
_ALIASES["one"] = "1"
_HOW = "Write it like N/mm, N/(mm/s)^2, N m/(rad/s), kg."


class UnitError(ValueError):
    """A unit that is unknown, of the wrong dimension, or not a unit of the variable's quantity."""


def _unit(name: str) -> tuple[float, tuple[int, int, int, int]]:
    (num, den), dim = _TABLE[name]
    return num / den, dim


def _evaluate(node, text):
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, text)
    if isinstance(node, ast.Name):
        if node.id not in _ALIASES:
            raise UnitError(f"unknown unit {node.id!r} in {text!r}; known units: {', '.join(sorted(_TABLE))}.")
        return _unit(_ALIASES[node.id])
    if isinstance(node, ast.Constant) and node.value == 1:
        return _unit("1")
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, ast.Pow):
            if not (isinstance(node.right, ast.Constant) and isinstance(node.right.value, int)):
                raise UnitError(f"unit {text!r}: powers must be whole numbers.")
            f, d = _evaluate(node.left, text)
            n = node.right.value
            return f**n, tuple(x * n for x in d)
        (fa, da), (fb, db) = _evaluate(node.left, text), _evaluate(node.right, text)
        if isinstance(node.op, ast.Mult):
            return fa * fb, tuple(a + b for a, b in zip(da, db))
        if isinstance(node.op, ast.Div):
            return fa / fb, tuple(a - b for a, b in zip(da, db))
    raise UnitError(f"cannot read the unit {text!r}. {_HOW}")


def unit_factor(unit: str) -> tuple[float, tuple[int, int, int, int]]:
    """(factor to SI, dimension) of a unit expression such as ``N/(mm/s)^2``."""
    text = unit.strip()
    if text in ("", "-", "1"):
        return _unit("1")
    expr = re.sub(r"(?<=[\w)])\s+(?=[\w(])", "*", text).replace("^", "**")
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError:
        raise UnitError(f"cannot read the unit {unit!r}. {_HOW}") from None
    return _evaluate(tree, unit)


def parse_quantity(text: str, si_unit: str, what: str = "value") -> float:
    """The SI value of ``text`` (a number with an optional unit) for a parameter whose SI unit is ``si_unit``."""
    m = _NUMBER.match(str(text))
    if not m:
        raise UnitError(f"{what}: {text!r} is not a number (with an optional unit, e.g. 0.183N/mm).")
    value, unit = float(m.group(1)), m.group(2)
    if not unit:
        return value
    factor, dim = unit_factor(unit)
    si_factor, si_dim = unit_factor(si_unit)
    if dim != si_dim:
        raise UnitError(f"{what}: unit {unit!r} does not match the parameter's unit {si_unit!r}. "
                        f"Suggested solution: give the value in {si_unit} or a unit of the same dimension.")
    return value * factor / si_factor


def _accepted() -> str:
    return "; ".join(f"{q}: {', '.join(u)}" for q, u in UNITS.items())


def variable_factor(unit: str, quantity: str, variable: str) -> tuple[float, float]:
    """The factor ``(num, den)`` taking a file variable's ``unit`` to SI.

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
    num, den = variable_factor(unit, quantity, variable)
    x = np.asarray(values, dtype=np.float64)
    if num == 1.0 and den == 1.0:
        return x.copy()
    return (x * num) / den


def from_si(values: np.ndarray, unit: str, quantity: str, variable: str) -> np.ndarray:
    """Float64 SI ``values`` -> ``unit`` (the inverse of :func:`to_si`, up to rounding)."""
    num, den = variable_factor(unit, quantity, variable)
    x = np.asarray(values, dtype=np.float64)
    if num == 1.0 and den == 1.0:
        return x.copy()
    return (x * den) / num
