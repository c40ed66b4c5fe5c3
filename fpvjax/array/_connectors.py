"""Connectors between floats beyond ropes, as data: hinges, bolted links and fenders.

Host-side, immutable, SI.  In the array TOML each is a ``[[connectors]]`` table with
``kind = "hinge" | "link" | "fender"`` and the floats ``a`` and ``b`` it joins:

* ``hinge``: a pin joint along the edge the two floats share (the mid-gap line between
  their facing edges, over the length where the edges overlap, at ``height`` above the
  waterline; default deck level).  ``line = [[x, y, z], [x, y, z]]`` (global, m) may give
  the hinge line explicitly; it must then lie on that shared edge.  Penalty stiffness in
  translation [N/m] (all three directions), in bending about the two axes normal to the
  hinge line [N m/rad], and an optional rotational spring about the hinge line [N m/rad]
  (0: free), each with a damping.
* ``link``: a bolted connection at one ``point`` (global, m; default the middle of the
  shared edge at ``height``) with six stiffnesses ``stiffness = [kx, ky, kz, krx, kry, krz]``
  [N/m, N m/rad] and six dampings in the float-``a`` frame.
* ``fender``: a unilateral penalty contact between the facing edges: no force while the
  edges are apart, ``stiffness`` [N/m] per contact point (the two ends of the facing edge
  of float ``a`` against the face of ``b``) and ``damping`` [N s/m] once they touch.
  ``max_penetration`` [m] is the stated penalty depth: a simulation that pushes the edges
  further into each other fails with the time and the pair.

The geometry checks (``shared_edge``) are what make a connector's topology mean something:
the floats must exist, must not overlap, and must face each other across a gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._errors import ArrayDefinitionError

CONNECTOR_KINDS = ("hinge", "link", "fender")


@dataclass(frozen=True)
class Hinge:
    name: str
    a: str
    b: str
    translational_stiffness: float = 1.0e6
    bending_stiffness: float = 1.0e6
    rotational_stiffness: float = 0.0
    translational_damping: float = 0.0
    bending_damping: float = 0.0
    rotational_damping: float = 0.0
    line: tuple | None = None
    height: float | None = None
    kind: str = "hinge"


@dataclass(frozen=True)
class Link:
    name: str
    a: str
    b: str
    stiffness: tuple = (1.0e6,) * 6
    damping: tuple = (0.0,) * 6
    point: tuple | None = None
    height: float | None = None
    kind: str = "link"


@dataclass(frozen=True)
class Fender:
    name: str
    a: str
    b: str
    stiffness: float = 1.0e5
    damping: float = 0.0
    max_penetration: float = 0.05
    smoothing: float = 1.0e-4
    height: float = 0.0
    kind: str = "fender"


@dataclass(frozen=True)
class SharedEdge:
    """The facing edges of two floats at rest (global frame).

    Attributes:
        axis: 0 when the floats face each other along x (edge along y), 1 along y.
        sign: +1 when ``b`` lies on the + side of ``a``.
        gap: clear distance between the facing edges [m].
        middle: the mid-gap coordinate along ``axis`` [m].
        span: (low, high) the overlap of the edges along the other axis [m].
    """

    axis: int
    sign: int
    gap: float
    middle: float
    span: tuple[float, float]


def shared_edge(array, a: str, b: str) -> SharedEdge | None:
    """The shared edge of floats ``a`` and ``b`` (names), or None if they do not face each other."""
    fa, fb = array.floats[array.float_index(a)], array.floats[array.float_index(b)]
    ta, tb = array.float_type(fa.type), array.float_type(fb.type)
    ca, cb = (fa.x, fa.y), (fb.x, fb.y)
    half_a, half_b = (0.5 * ta.length, 0.5 * ta.width), (0.5 * tb.length, 0.5 * tb.width)
    for axis in (0, 1):
        other = 1 - axis
        d = cb[axis] - ca[axis]
        gap = abs(d) - half_a[axis] - half_b[axis]
        low = max(ca[other] - half_a[other], cb[other] - half_b[other])
        high = min(ca[other] + half_a[other], cb[other] + half_b[other])
        # facing: a non-negative gap no wider than the smaller float's extent, and edges that overlap
        if gap >= -1e-12 and gap <= min(half_a[axis], half_b[axis]) and high - low > 1e-9:
            sign = 1 if d > 0 else -1
            middle = ca[axis] + sign * (half_a[axis] + 0.5 * max(gap, 0.0))
            return SharedEdge(axis, sign, max(gap, 0.0), middle, (low, high))
    return None


def _err(msg: str):
    return ArrayDefinitionError(msg)


def _nonnegative(value, where: str, unit: str) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value < 0:
        raise _err(f"{where} must be a finite number >= 0 {unit}, got {value!r}. "
                   f"Suggested solution: give a non-negative value in {unit}.")


def deck_height(array, name: str) -> float:
    """Deck level of float ``name`` above the still water line [m] (default height of hinges and links)."""
    t = array.type_of(array.float_index(name))
    return t.height - t.draft


def hinge_line(array, h: Hinge) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The two end points (global, at rest) of a hinge's line [m]."""
    if h.line is not None:
        return tuple(tuple(float(c) for c in p) for p in h.line)
    e = shared_edge(array, h.a, h.b)
    z = deck_height(array, h.a) if h.height is None else float(h.height)
    p, q = [0.0, 0.0, z], [0.0, 0.0, z]
    p[e.axis] = q[e.axis] = e.middle
    p[1 - e.axis], q[1 - e.axis] = e.span
    return tuple(p), tuple(q)


def link_point(array, lk: Link) -> tuple[float, float, float]:
    """The global rest position of a link's point [m]."""
    if lk.point is not None:
        return tuple(float(c) for c in lk.point)
    e = shared_edge(array, lk.a, lk.b)
    p = [0.0, 0.0, deck_height(array, lk.a) if lk.height is None else float(lk.height)]
    p[e.axis] = e.middle
    p[1 - e.axis] = 0.5 * (e.span[0] + e.span[1])
    return tuple(p)


def validate_connectors(array) -> None:
    """Refuse connectors that cannot describe the array (names, floats, geometry, signs)."""
    seen = {r.name for r in array.ropes}
    for c in array.connectors:
        where = f"connectors[{c.name}]"
        if c.kind not in CONNECTOR_KINDS:
            raise _err(f"{where}.kind = {c.kind!r} is unknown. Suggested solution: use one of {CONNECTOR_KINDS}.")
        if c.name in seen or "." in c.name:
            raise _err(f"{where}: the name is used twice or contains '.'. "
                       "Suggested solution: give every rope and connector its own name without dots.")
        seen.add(c.name)
        for end in ("a", "b"):
            ref = getattr(c, end)
            if ref not in array.float_names:
                raise _err(f"{where}.{end} = {ref!r} is not a float of the array. "
                           f"Suggested solution: use one of {list(array.float_names)} (a float name, not a hole).")
        if c.a == c.b:
            raise _err(f"{where} joins float {c.a!r} to itself. Suggested solution: give two different floats a and b.")
        edge = shared_edge(array, c.a, c.b)
        if edge is None:
            raise _err(f"{where}: floats {c.a!r} and {c.b!r} do not face each other across a gap, so there is no "
                       f"shared edge for a {c.kind}. Suggested solution: join neighbouring floats, or use a rope.")
        if isinstance(c, Hinge):
            _validate_hinge(array, c, edge, where)
        elif isinstance(c, Link):
            for key in ("stiffness", "damping"):
                values = getattr(c, key)
                if not isinstance(values, (list, tuple)) or len(values) != 6:
                    raise _err(f"{where}.{key} must be 6 numbers [kx, ky, kz, krx, kry, krz], got {values!r}.")
                for i, v in enumerate(values):
                    _nonnegative(v, f"{where}.{key}[{i}]", "N/m or N m/rad" if key == "stiffness" else "N s/m or N m s/rad")
            if c.point is not None and (not isinstance(c.point, (list, tuple)) or len(c.point) != 3):
                raise _err(f"{where}.point must be [x, y, z] in m, got {c.point!r}.")
        else:
            for key, unit in (("stiffness", "N/m"), ("max_penetration", "m"), ("smoothing", "m")):
                v = getattr(c, key)
                _nonnegative(v, f"{where}.{key}", unit)
                if v == 0:
                    raise _err(f"{where}.{key} must be positive. Suggested solution: give a value > 0 {unit}.")
            _nonnegative(c.damping, f"{where}.damping", "N s/m")
            if c.smoothing >= c.max_penetration:
                raise _err(f"{where}: smoothing {c.smoothing} m is not below max_penetration {c.max_penetration} m. "
                           "Suggested solution: a smoothing of a few percent of the penalty depth.")


def _validate_hinge(array, h: Hinge, edge: SharedEdge, where: str) -> None:
    for key in ("translational_stiffness", "bending_stiffness", "rotational_stiffness", "translational_damping",
                "bending_damping", "rotational_damping"):
        _nonnegative(getattr(h, key), f"{where}.{key}", "N/m" if key.startswith("translational") else "N m/rad")
    if h.translational_stiffness == 0:
        raise _err(f"{where}.translational_stiffness must be positive (it holds the pin). "
                   "Suggested solution: a penalty much stiffer than the floats' hydrostatics, e.g. 1e3 x rho g A.")
    if h.line is None:
        return
    if not (isinstance(h.line, (list, tuple)) and len(h.line) == 2 and all(len(p) == 3 for p in h.line)):
        raise _err(f"{where}.line must be two points [[x, y, z], [x, y, z]] in m, got {h.line!r}.")
    size = max(array.type_of(array.float_index(h.a)).length, array.type_of(array.float_index(h.a)).width)
    tol = 1e-6 * size + 0.5 * edge.gap
    for p in h.line:
        along = p[1 - edge.axis]
        if abs(p[edge.axis] - edge.middle) > tol or not (edge.span[0] - tol <= along <= edge.span[1] + tol):
            raise _err(f"{where}.line point {list(p)} is not on the edge shared by {h.a!r} and {h.b!r} "
                       f"({'xy'[edge.axis]} = {edge.middle:.6g} m, {'yx'[edge.axis]} in "
                       f"[{edge.span[0]:.6g}, {edge.span[1]:.6g}] m). Suggested solution: put the hinge line on that "
                       "edge, or leave 'line' out to use the whole shared edge.")
    if math.dist(h.line[0], h.line[1]) < 1e-9:
        raise _err(f"{where}.line has two equal points. Suggested solution: give the two ends of the hinge line.")


def connector_from_dict(d: dict, where: str):
    """A connector from one ``[[connectors]]`` table (unknown keys refused)."""
    import dataclasses

    d = dict(d)
    kind = d.get("kind")
    cls = {"hinge": Hinge, "link": Link, "fender": Fender}.get(kind)
    if cls is None:
        raise _err(f"{where}.kind = {kind!r} is unknown. Suggested solution: use one of {CONNECTOR_KINDS}.")
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise _err(f"{where}: unknown key(s) {unknown} for a {kind}. Suggested solution: use some of {sorted(allowed)}.")
    missing = [k for k in ("name", "a", "b") if k not in d]
    if missing:
        raise _err(f"{where}: missing required key(s) {missing}.")
    for key in ("line", "point", "stiffness", "damping"):
        if isinstance(d.get(key), list):
            d[key] = tuple(tuple(p) if isinstance(p, list) else p for p in d[key])
    return cls(**d)
