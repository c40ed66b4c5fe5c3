"""Parameter values with units at the user boundary: ``0.183N/mm`` -> 183.0 (N/m).

A value given on the command line or in a script may carry a unit after the number
(``4.5e-6N/(mm/s)^2``, ``950e-6 N/mm``, ``13.5g``); it is converted to the SI unit
the parameter is declared in (``fpvjax params``), after checking that the two
units have the same dimension.  A bare number is taken in the SI unit.
"""

from __future__ import annotations

import ast
import math
import re

# unit -> (factor to SI, dimension exponents (kg, m, s, rad))
_BASE: dict[str, tuple[float, tuple[int, int, int, int]]] = {
    "kg": (1.0, (1, 0, 0, 0)), "g": (1e-3, (1, 0, 0, 0)), "t": (1e3, (1, 0, 0, 0)),
    "m": (1.0, (0, 1, 0, 0)), "mm": (1e-3, (0, 1, 0, 0)), "cm": (1e-2, (0, 1, 0, 0)), "km": (1e3, (0, 1, 0, 0)),
    "s": (1.0, (0, 0, 1, 0)), "ms": (1e-3, (0, 0, 1, 0)), "min": (60.0, (0, 0, 1, 0)),
    "N": (1.0, (1, 1, -2, 0)), "kN": (1e3, (1, 1, -2, 0)), "mN": (1e-3, (1, 1, -2, 0)), "MN": (1e6, (1, 1, -2, 0)),
    "rad": (1.0, (0, 0, 0, 1)), "deg": (math.pi / 180.0, (0, 0, 0, 1)),
    "Hz": (1.0, (0, 0, -1, 0)), "J": (1.0, (1, 2, -2, 0)), "W": (1.0, (1, 2, -3, 0)), "Pa": (1.0, (1, -1, -2, 0)),
    "-": (1.0, (0, 0, 0, 0)), "1": (1.0, (0, 0, 0, 0)),
}
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


class UnitError(ValueError):
    """A unit that is unknown or of the wrong dimension."""


def _evaluate(node, text):
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, text)
    if isinstance(node, ast.Name):
        if node.id not in _ALIASES:
            raise UnitError(f"unknown unit {node.id!r} in {text!r}; known units: {', '.join(sorted(_BASE))}.")
        return _BASE[_ALIASES[node.id]]
    if isinstance(node, ast.Constant) and node.value == 1:
        return _BASE["1"]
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
    raise UnitError(f"cannot read the unit {text!r}. Write it like N/mm, N/(mm/s)^2, N m/(rad/s), kg.")


# Python names cannot start with a digit or be '-': map them through aliases.
_ALIASES = {k: k for k in _BASE if k.isidentifier()}
_ALIASES["one"] = "1"


def unit_factor(unit: str) -> tuple[float, tuple[int, int, int, int]]:
    """(factor to SI, dimension) of a unit expression such as ``N/(mm/s)^2``."""
    text = unit.strip()
    if text in ("", "-", "1"):
        return _BASE["1"]
    expr = re.sub(r"(?<=[\w)])\s+(?=[\w(])", "*", text).replace("^", "**")
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError:
        raise UnitError(f"cannot read the unit {unit!r}. Write it like N/mm, N/(mm/s)^2, N m/(rad/s), kg.") from None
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
