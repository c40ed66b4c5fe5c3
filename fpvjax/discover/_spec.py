"""The library's entry type: :class:`EffectSpec` (one candidate effect with its physical ranges) and
:class:`EffectError`, in their own module so the effect families can import them without the library."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


class EffectError(ValueError):
    """An unknown effect, parameter or value; the message says how to fix it."""


@dataclass(frozen=True)
class EffectSpec:
    """One library entry.

    Attributes:
        name: library name (``drag_surge``); the element is ``effect.<name>``.
        build: ``build(array, **values)`` -> the force element (values SI, default neutral).
        description: one line of physics.
        scales: typical size of each parameter [SI] (the fits' step).
        regressor: the state function the effect's force follows (for the locate step).
        bounds: physical range of each parameter, ``(lower, upper)`` [SI] or ``array -> (lower, upper)``;
            the neutral value 0 lies in it (often at its edge).
        family: ``physics`` or ``sensor`` (a measurement artifact, not a force).
    """

    name: str
    build: Callable
    description: str
    scales: dict = field(default_factory=dict)
    regressor: str = ""
    bounds: dict = field(default_factory=dict)
    family: str = "physics"

    def admissible_range(self, param: str, array=None) -> tuple[float, float]:
        """Physical range ``(lower, upper)`` [SI] of ``param`` for ``array`` (default the reference 3x2)."""
        from ..array import default_array

        if param not in self.bounds:
            raise EffectError(f"effect {self.name}: no physical range for {param!r}. Suggested solution: declare "
                              "bounds={param: (lower, upper)} in its EffectSpec.")
        b = self.bounds[param]
        lo, hi = b(array or default_array()) if callable(b) else b
        return float(lo), float(hi)
