"""Anchored catenary mooring lines as data: fairlead hole to a seabed anchor (``[[anchor_lines]]``, SI).

Each line: ``name``, ``fairlead`` (``"<float>.<hole>"``), ``anchor`` = [x, y, z] (global, m; on or
above the seabed), unstretched ``length`` [m], axial stiffness ``ea`` [N] and submerged ``weight``
per length [N/m].  The model is :class:`fpvjax.model.AnchoredMooring` (quasi-static catenary with
seabed contact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._errors import ArrayDefinitionError


@dataclass(frozen=True)
class AnchorLine:
    name: str
    fairlead: str
    anchor: tuple
    length: float
    ea: float
    weight: float


def validate_anchor_lines(array) -> None:
    seen = set()
    for ln in array.anchor_lines:
        where = f"anchor_lines[{ln.name}]"
        if ln.name in seen:
            raise ArrayDefinitionError(f"{where}: duplicate line name. Suggested solution: give every line its own name.")
        seen.add(ln.name)
        array._check_hole_ref(ln.fairlead, f"{where}.fairlead")
        for key, unit in (("length", "m"), ("ea", "N"), ("weight", "N/m")):
            v = getattr(ln, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ArrayDefinitionError(f"{where}.{key} must be a positive number in {unit}, got {v!r}. "
                                           f"Suggested solution: give it in {unit}.")
        if not (isinstance(ln.anchor, (list, tuple)) and len(ln.anchor) == 3):
            raise ArrayDefinitionError(f"{where}.anchor must be [x, y, z] in m, got {ln.anchor!r}.")
        depth = array.environment.water_depth
        if ln.anchor[2] < -depth - 1e-9:
            raise ArrayDefinitionError(f"{where}.anchor z = {ln.anchor[2]} m lies below the seabed (-{depth} m). "
                                       "Suggested solution: put the anchor on the seabed, z = -water_depth.")
        chord = math.dist(array.hole_global_position(ln.fairlead), ln.anchor)
        if chord > ln.length * (1.0 + 0.5):
            raise ArrayDefinitionError(f"{where}: the anchor is {chord:.6g} m from the fairlead but the line is only "
                                       f"{ln.length:.6g} m long. Suggested solution: lengthen the line or move the anchor.")
