"""Builder for regular N x M lattices of identical rectangular floats.

The default pattern is the reference one: straight ropes between facing corner holes of
neighbouring floats, an X of two diagonal ropes at every interior junction where
four floats meet, and one mooring line from each of the four outer corners,
running outwards in plan along the array diagonal and rising at a small angle
to a pulley.  ``connectors="hinged"`` puts a hinge between neighbours along x
instead (ropes along y, no diagonals), and ``fenders=True`` a fender on every
facing edge.  Floats are numbered row by row: row 1 is the upwave row (smallest x),
and within a row from -y to +y (``body1``, ``body2``, ...).
"""

from __future__ import annotations

import math

from ._connectors import Fender, Hinge
from ._definition import ArrayDefinition, Environment, Float, FloatType, Hole, MooringLine, Rope

#: ``lattice_array(connectors=...)``: the reference rope pattern, or hinges along x and ropes along y.
CONNECTOR_PATTERNS = ("ropes", "hinged")

#: Corner hole names: compass letters with x = east, y = north.
CORNERS = ("sw", "se", "nw", "ne")


def corner_holes(length: float, width: float, inset: float, z: float) -> tuple[Hole, ...]:
    """Four corner holes ``inset`` [m] in from each corner along the 45 deg diagonal, at height ``z`` [m]."""
    d = inset / math.sqrt(2.0)
    hx, hy = 0.5 * length - d, 0.5 * width - d
    signs = {"sw": (-1, -1), "se": (1, -1), "nw": (-1, 1), "ne": (1, 1)}
    return tuple(Hole(n, (sx * hx, sy * hy, z)) for n, (sx, sy) in signs.items())


def reference_float_type() -> FloatType:
    """The 1:60 pontoon of the reference tank test (SI units)."""
    length, width, height, draft = 0.0783, 0.0483, 0.010, 0.00357
    return FloatType(
        name="pontoon",
        length=length,
        width=width,
        height=height,
        draft=draft,
        mass=0.0135,
        center_of_mass=(0.0, 0.0, 0.001736),
        inertia=(2.85e-6, 7.06e-6, 9.52e-6),
        # Holes at deck level (height - draft above the waterline): the report ties
        # ropes and lines through the deck holes; the height is an input, not a fact.
        holes=corner_holes(length, width, inset=0.0075, z=height - draft),
    )


def reference_mooring_line(name: str, fairlead: str, pulley: tuple[float, float, float]) -> MooringLine:
    """The reference polypropylene mooring line (reference numerical model values).

    EA is not given by the test report; 83.4 N is the 8-strand polypropylene rule
    EA = 1.18e5 D^2 kN (D in m) at D = 0.8405 mm, and is a calibration leaf.
    """
    d = 0.8405e-3
    return MooringLine(
        name=name,
        fairlead=fairlead,
        pulley=pulley,
        length=1.9325,
        diameter=d,
        mass_per_length=5.0e-4,
        weight_per_length=4.9e-3,
        buoyancy_per_length=5.44e-3,
        ea=1.18e8 * d * d,
        segments=19,
        internal_damping=0.0,
        wire_length=1.0,
        spring_stiffness=0.95,
        pretension=0.245,
        breaking_load=117.0,
    )


def lattice_array(
    n_rows: int = 2,
    n_cols: int = 3,
    *,
    float_type: FloatType | None = None,
    gap: float = 0.0167,
    straight_stiffness: float = 183.0,
    diagonal_stiffness: float = 130.0,
    slack_offset: float = 1.0e-5,
    mooring: bool = True,
    mooring_rise_deg: float = 4.0,
    environment: Environment | None = None,
    name: str | None = None,
    scale: float = 60.0,
    connectors: str = "ropes",
    fenders: bool = False,
    hinge_properties: dict | None = None,
    fender_properties: dict | None = None,
) -> ArrayDefinition:
    """A regular lattice of ``n_rows`` (along x) by ``n_cols`` (along y) floats.

    Args:
        n_rows: number of rows along the wave direction x.
        n_cols: floats per row, along y.
        float_type: the float (default: the reference pontoon).
        gap: clear gap between neighbouring floats [m].
        straight_stiffness, diagonal_stiffness: rope spring rates [N/m].
        slack_offset: unstretched length = static hole distance - slack_offset [m].
        mooring: add the four corner mooring lines.
        mooring_rise_deg: angle of each line above the horizontal [deg].
        connectors: ``"ropes"`` (straight and diagonal ropes, the reference pattern) or ``"hinged"``
            (a hinge between neighbours along x, hinge line along y, and the straight ropes between
            neighbours along y; no diagonals).
        fenders: add a fender on every facing edge (along x and y).
        hinge_properties, fender_properties: fields of :class:`~fpvjax.array.Hinge` /
            :class:`~fpvjax.array.Fender` (stiffness, damping, ...) for every hinge / fender.
    """
    if n_rows < 1 or n_cols < 1:
        raise ValueError(f"lattice_array needs n_rows >= 1 and n_cols >= 1, got {n_rows} x {n_cols}.")
    if connectors not in CONNECTOR_PATTERNS:
        raise ValueError(f"connectors = {connectors!r} is unknown. Suggested solution: use one of {CONNECTOR_PATTERNS}.")
    ft = float_type or reference_float_type()
    px, py = ft.length + gap, ft.width + gap
    x0, y0 = -0.5 * (n_rows - 1) * px, -0.5 * (n_cols - 1) * py

    def fname(r: int, c: int) -> str:
        return f"body{r * n_cols + c + 1}"

    floats = tuple(
        Float(fname(r, c), ft.name, x0 + r * px, y0 + c * py) for r in range(n_rows) for c in range(n_cols)
    )
    straight, diagonal, joints, facing = [], [], [], []
    hinged = connectors == "hinged"
    for r in range(n_rows):
        for c in range(n_cols):
            a = fname(r, c)
            if r + 1 < n_rows:  # neighbour downwave: facing +x corners to -x corners
                b = fname(r + 1, c)
                facing.append((a, b))
                if hinged:
                    joints.append((a, b))
                else:
                    straight += [(f"{a}.se", f"{b}.sw"), (f"{a}.ne", f"{b}.nw")]
            if c + 1 < n_cols:  # neighbour towards +y
                b = fname(r, c + 1)
                facing.append((a, b))
                straight += [(f"{a}.nw", f"{b}.sw"), (f"{a}.ne", f"{b}.se")]
            if not hinged and r + 1 < n_rows and c + 1 < n_cols:  # interior junction: an X
                diagonal += [(f"{a}.ne", f"{fname(r + 1, c + 1)}.sw"), (f"{fname(r, c + 1)}.se", f"{fname(r + 1, c)}.nw")]
    ropes = [Rope(f"rope{i + 1}", "straight", a, b, stiffness=straight_stiffness, slack_offset=slack_offset)
             for i, (a, b) in enumerate(straight)]
    ropes += [Rope(f"rope{len(straight) + i + 1}", "diagonal", a, b, stiffness=diagonal_stiffness, slack_offset=slack_offset)
              for i, (a, b) in enumerate(diagonal)]

    conn = [Hinge(f"hinge{i + 1}", a, b, **(hinge_properties or {})) for i, (a, b) in enumerate(joints)]
    if fenders:
        conn += [Fender(f"fender{i + 1}", a, b, **(fender_properties or {})) for i, (a, b) in enumerate(facing)]
    env = environment or Environment()
    lines = []
    if mooring:
        # line1 upwave -y, line2 upwave +y, line3 downwave +y (opposite line1), line4 downwave -y
        corners = [
            f"{fname(0, 0)}.sw",
            f"{fname(0, n_cols - 1)}.nw",
            f"{fname(n_rows - 1, n_cols - 1)}.ne",
            f"{fname(n_rows - 1, 0)}.se",
        ]
        partial = ArrayDefinition(name="tmp", float_types=(ft,), floats=floats, environment=env)
        rise = math.radians(mooring_rise_deg)
        for j, ref in enumerate(corners):
            fx, fy, fz = partial.hole_global_position(ref)
            norm = math.hypot(fx, fy)
            ux, uy = fx / norm, fy / norm
            proto = reference_mooring_line(f"line{j + 1}", ref, (0.0, 0.0, 0.0))
            # Chord chosen so that the pulley lies one line length away (taut, straight at rest).
            span = proto.length
            pulley = (fx + span * math.cos(rise) * ux, fy + span * math.cos(rise) * uy, fz + span * math.sin(rise))
            lines.append(reference_mooring_line(f"line{j + 1}", ref, pulley))
    return ArrayDefinition(
        name=name or f"lattice-{n_rows}x{n_cols}",
        float_types=(ft,),
        floats=floats,
        ropes=tuple(ropes),
        mooring_lines=tuple(lines),
        environment=env,
        scale=scale,
        connectors=tuple(conn),
    )
