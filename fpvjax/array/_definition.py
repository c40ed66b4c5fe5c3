"""The array as data: floats, holes, ropes, mooring lines and environment.

Everything here is host-side, immutable and in SI units (m, kg, N, s, rad).
An :class:`ArrayDefinition` is validated when it is built, so a definition that
exists is a definition that makes physical sense; :mod:`fpvjax.array._toml` reads
and writes it as TOML.

Frames
------
Global frame: x along the 0 deg wave direction, z up, z = 0 at the still water
level.  Each float has its own frame whose origin is the centre of its waterplane
(the reference point of all six DOFs and of the hydrodynamic database) and whose
axes are parallel to the global ones at rest.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from .._text import plain_text
from ._anchors import validate_anchor_lines
from ._connectors import validate_connectors
from ._errors import ArrayDefinitionError

DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def _positive(value: float, where: str, unit: str) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ArrayDefinitionError(
            f"{where} must be a finite number in {unit}, got {plain_text(value)}. "
            f"Suggested solution: give it as a plain number in {unit}."
        )
    if value <= 0.0:
        raise ArrayDefinitionError(
            f"{where} must be positive, got {plain_text(value)} {unit}. "
            f"Suggested solution: give a strictly positive value in {unit}."
        )
    return float(value)


@dataclass(frozen=True)
class Hole:
    """An attachment point on a float, in the float's own frame [m]."""

    name: str
    position: tuple[float, float, float]


@dataclass(frozen=True)
class FloatType:
    """A rectangular pontoon.

    Attributes:
        length: extent along x [m].
        width: extent along y [m].
        height: total height, keel to deck [m].
        draft: depth of the keel below the still water level at rest [m].
        mass: total mass, tracking marker included [kg].
        center_of_mass: in the float frame (origin at the waterplane centre) [m].
        inertia: principal moments (Ixx, Iyy, Izz) about the centre of mass [kg m^2].
        holes: attachment points (corner holes by default).
    """

    name: str
    length: float
    width: float
    height: float
    draft: float
    mass: float
    center_of_mass: tuple[float, float, float]
    inertia: tuple[float, float, float]
    holes: tuple[Hole, ...]

    def hole(self, name: str) -> Hole:
        for h in self.holes:
            if h.name == name:
                return h
        raise KeyError(name)

    @property
    def displaced_volume(self) -> float:
        return self.length * self.width * self.draft

    @property
    def waterplane_area(self) -> float:
        return self.length * self.width


@dataclass(frozen=True)
class Float:
    """One float of the array, placed with its waterplane centre at (x, y, 0)."""

    name: str
    type: str
    x: float
    y: float


@dataclass(frozen=True)
class Rope:
    """A massless tension-only connecting rope between two holes.

    ``a`` and ``b`` are hole references ``"<float>.<hole>"``.  The rate is either a
    spring rate ``stiffness`` [N/m] or an axial stiffness ``ea`` [N]
    (stiffness = EA / l0).  ``unstretched_length`` [m] defaults to the static hole
    distance minus ``slack_offset`` [m].  ``damping`` [N s/m] acts only while taut.
    """

    name: str
    kind: str
    a: str
    b: str
    stiffness: float | None = None
    ea: float | None = None
    unstretched_length: float | None = None
    slack_offset: float = 1.0e-5
    damping: float = 0.0


@dataclass(frozen=True)
class MooringLine:
    """A mooring line from a fairlead hole over a fixed pulley to a linear spring.

    The line runs from ``fairlead`` (``"<float>.<hole>"``) to the pulley at
    ``pulley`` (global frame, m).  Beyond the pulley a wire of ``wire_length`` [m]
    leads to a spring of rate ``spring_stiffness`` [N/m] whose far end is fixed;
    ``pretension`` [N] is the spring preload with the floats at rest, from which the
    spring's unstretched length follows.
    """

    name: str
    fairlead: str
    pulley: tuple[float, float, float]
    length: float
    diameter: float
    mass_per_length: float
    weight_per_length: float
    buoyancy_per_length: float
    ea: float
    segments: int = 19
    internal_damping: float = 0.0
    wire_length: float = 1.0
    spring_stiffness: float = 0.95
    pretension: float = 0.245
    breaking_load: float = 117.0
    model: str = "lumped"


@dataclass(frozen=True)
class Environment:
    water_depth: float = 2.245
    rho: float = 1000.0
    g: float = 9.81
    kinematic_viscosity: float = 1.35e-6


@dataclass(frozen=True)
class ArrayDefinition:
    """A whole array: float types, floats, ropes, mooring lines, environment.

    Built objects are validated (see :meth:`validate`); use
    :func:`dataclasses.replace` to derive a changed definition, which is
    validated again.
    """

    name: str
    float_types: tuple[FloatType, ...]
    floats: tuple[Float, ...]
    ropes: tuple[Rope, ...] = ()
    mooring_lines: tuple[MooringLine, ...] = ()
    environment: Environment = field(default_factory=Environment)
    scale: float = 1.0
    #: hinges, links and fenders (:mod:`fpvjax.array._connectors`)
    connectors: tuple = ()
    #: the solar panels for wind loads (:class:`fpvjax.array._panels.Panels`), or None
    panels: object = None
    #: anchored catenary lines (:class:`fpvjax.array._anchors.AnchorLine`)
    anchor_lines: tuple = ()

    def __post_init__(self):
        self.validate()

    # ---------------------------------------------------------------- lookup
    @property
    def n_floats(self) -> int:
        return len(self.floats)

    @property
    def float_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.floats)

    def float_type(self, name: str) -> FloatType:
        for t in self.float_types:
            if t.name == name:
                return t
        raise KeyError(name)

    def float_index(self, name: str) -> int:
        return self.float_names.index(name)

    def type_of(self, flt: Float | int) -> FloatType:
        if isinstance(flt, int):
            flt = self.floats[flt]
        return self.float_type(flt.type)

    def resolve_hole(self, ref: str) -> tuple[int, tuple[float, float, float]]:
        """``"<float>.<hole>"`` -> (float index, hole position in the float frame)."""
        float_name, _, hole_name = ref.partition(".")
        idx = self.float_index(float_name)
        return idx, self.type_of(idx).hole(hole_name).position

    def hole_global_position(self, ref: str) -> tuple[float, float, float]:
        idx, (hx, hy, hz) = self.resolve_hole(ref)
        f = self.floats[idx]
        return (f.x + hx, f.y + hy, hz)

    def rope_static_length(self, rope: Rope) -> float:
        pa = self.hole_global_position(rope.a)
        pb = self.hole_global_position(rope.b)
        return math.dist(pa, pb)

    def rope_unstretched_length(self, rope: Rope) -> float:
        if rope.unstretched_length is not None:
            return rope.unstretched_length
        return self.rope_static_length(rope) - rope.slack_offset

    def rope_stiffness(self, rope: Rope) -> float:
        """Spring rate [N/m] of a rope, from ``stiffness`` or ``ea / l0``."""
        if rope.stiffness is not None:
            return rope.stiffness
        return rope.ea / self.rope_unstretched_length(rope)

    def replace(self, **changes) -> ArrayDefinition:
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------ validation
    def validate(self) -> None:
        """Refuse a definition that cannot be a physical array.

        Raises:
            ArrayDefinitionError: naming the field at fault and the fix.
        """
        env = self.environment
        _positive(env.water_depth, "environment.water_depth", "m")
        _positive(env.rho, "environment.rho", "kg/m^3")
        _positive(env.g, "environment.g", "m/s^2")
        _positive(env.kinematic_viscosity, "environment.kinematic_viscosity", "m^2/s")
        _positive(self.scale, "scale", "(-)")
        if not self.floats:
            raise ArrayDefinitionError(
                "The array has no floats. Suggested solution: add at least one [[floats]] entry."
            )
        type_names = [t.name for t in self.float_types]
        if len(set(type_names)) != len(type_names):
            raise ArrayDefinitionError(f"float_types: duplicate type names in {type_names}.")
        for t in self.float_types:
            self._validate_float_type(t, env)
        names = [f.name for f in self.floats]
        if len(set(names)) != len(names):
            raise ArrayDefinitionError(
                f"floats: duplicate float names in {names}. Suggested solution: give every float its own name."
            )
        for f in self.floats:
            if "." in f.name:
                raise ArrayDefinitionError(
                    f"floats[{f.name}].name must not contain '.', which separates float and hole in references."
                )
            if f.type not in type_names:
                raise ArrayDefinitionError(
                    f"floats[{f.name}].type = {f.type!r} is not a known float type. "
                    f"Suggested solution: use one of {type_names} or define it under [float_types]."
                )
        self._validate_no_overlap()
        seen = set()
        for r in self.ropes:
            if r.name in seen:
                raise ArrayDefinitionError(f"ropes: duplicate rope name {r.name!r}.")
            seen.add(r.name)
            self._validate_rope(r)
        seen = set()
        for m in self.mooring_lines:
            if m.name in seen:
                raise ArrayDefinitionError(f"mooring_lines: duplicate line name {m.name!r}.")
            seen.add(m.name)
            self._validate_line(m)
        validate_connectors(self)
        if self.panels is not None:
            self.panels.validate()
        validate_anchor_lines(self)

    def _validate_float_type(self, t: FloatType, env: Environment) -> None:
        where = f"float_types.{t.name}"
        for attr, unit in (("length", "m"), ("width", "m"), ("height", "m"), ("draft", "m"), ("mass", "kg")):
            _positive(getattr(t, attr), f"{where}.{attr}", unit)
        for i, v in enumerate(t.inertia):
            _positive(v, f"{where}.inertia[{i}]", "kg m^2")
        if t.draft >= t.height:
            raise ArrayDefinitionError(
                f"{where}.draft = {t.draft} m is not less than its height {t.height} m: the float would be submerged. "
                "Suggested solution: check the draft and height (both in m)."
            )
        displaced = env.rho * t.displaced_volume
        if abs(displaced - t.mass) > 0.01 * t.mass:
            raise ArrayDefinitionError(
                f"{where}: displaced mass rho*L*B*draft = {displaced:.6g} kg differs from mass = {t.mass:.6g} kg "
                f"by {100 * abs(displaced - t.mass) / t.mass:.2f} % (> 1 %): the float would not float at this draft. "
                f"Suggested solution: set draft = {t.mass / (env.rho * t.waterplane_area):.6g} m or mass = {displaced:.6g} kg."
            )
        hole_names = [h.name for h in t.holes]
        if len(set(hole_names)) != len(hole_names):
            raise ArrayDefinitionError(f"{where}.holes: duplicate hole names in {hole_names}.")

    def _validate_no_overlap(self) -> None:
        for i, fi in enumerate(self.floats):
            ti = self.float_type(fi.type)
            for fj in self.floats[i + 1 :]:
                tj = self.float_type(fj.type)
                overlap_x = abs(fi.x - fj.x) < 0.5 * (ti.length + tj.length) - 1e-12
                overlap_y = abs(fi.y - fj.y) < 0.5 * (ti.width + tj.width) - 1e-12
                if overlap_x and overlap_y:
                    raise ArrayDefinitionError(
                        f"floats {fi.name} at ({fi.x}, {fi.y}) m and {fj.name} at ({fj.x}, {fj.y}) m overlap in plan. "
                        "Suggested solution: move them apart by at least half the sum of their lengths (x) or widths (y)."
                    )

    def _check_hole_ref(self, ref: str, where: str) -> None:
        float_name, dot, hole_name = ref.partition(".")
        if not dot:
            raise ArrayDefinitionError(
                f"{where} = {ref!r} is not a hole reference. Suggested solution: write it as '<float>.<hole>', e.g. 'body1.ne'."
            )
        if float_name not in self.float_names:
            raise ArrayDefinitionError(
                f"{where} = {ref!r} names float {float_name!r}, which does not exist. "
                f"Suggested solution: use one of {list(self.float_names)}."
            )
        t = self.type_of(self.float_index(float_name))
        if hole_name not in [h.name for h in t.holes]:
            raise ArrayDefinitionError(
                f"{where} = {ref!r}: float {float_name!r} has no hole {hole_name!r}. "
                f"Suggested solution: use one of {[h.name for h in t.holes]}."
            )

    def _validate_rope(self, r: Rope) -> None:
        where = f"ropes[{r.name}]"
        if r.kind not in ("straight", "diagonal"):
            raise ArrayDefinitionError(
                f"{where}.kind = {r.kind!r} is unknown. Suggested solution: use 'straight' or 'diagonal'."
            )
        self._check_hole_ref(r.a, f"{where}.a")
        self._check_hole_ref(r.b, f"{where}.b")
        if r.a.partition(".")[0] == r.b.partition(".")[0]:
            raise ArrayDefinitionError(f"{where} joins two holes of the same float; a rope must join two floats.")
        if (r.stiffness is None) == (r.ea is None):
            raise ArrayDefinitionError(
                f"{where}: give exactly one of stiffness [N/m] or ea [N] (stiffness = ea / unstretched_length)."
            )
        if r.stiffness is not None:
            _positive(r.stiffness, f"{where}.stiffness", "N/m")
        if r.ea is not None:
            _positive(r.ea, f"{where}.ea", "N")
        if r.damping < 0:
            raise ArrayDefinitionError(f"{where}.damping must be >= 0 N s/m, got {r.damping}.")
        l0 = self.rope_unstretched_length(r)
        _positive(l0, f"{where}.unstretched_length", "m")

    def _validate_line(self, m: MooringLine) -> None:
        where = f"mooring_lines[{m.name}]"
        self._check_hole_ref(m.fairlead, f"{where}.fairlead")
        for attr, unit in (
            ("length", "m"),
            ("diameter", "m"),
            ("mass_per_length", "kg/m"),
            ("ea", "N"),
            ("wire_length", "m"),
            ("spring_stiffness", "N/m"),
            ("pretension", "N"),
            ("breaking_load", "N"),
        ):
            _positive(getattr(m, attr), f"{where}.{attr}", unit)
        if m.weight_per_length < 0 or m.buoyancy_per_length < 0:
            raise ArrayDefinitionError(f"{where}: weight_per_length and buoyancy_per_length must be >= 0 N/m.")
        if not isinstance(m.segments, int) or m.segments < 1:
            raise ArrayDefinitionError(f"{where}.segments must be a positive integer, got {m.segments!r}.")
        if m.model not in ("lumped", "quasi_static"):
            raise ArrayDefinitionError(
                f"{where}.model = {m.model!r} is unknown. Suggested solution: use 'lumped' or 'quasi_static'."
            )
        span = math.dist(self.hole_global_position(m.fairlead), m.pulley)
        if span > m.length * (1.0 + m.pretension / m.ea) * 1.001:
            raise ArrayDefinitionError(
                f"{where}: the pulley is {span:.6g} m from the fairlead but the line is only {m.length:.6g} m long "
                "and would have to stretch far beyond its pretension. "
                "Suggested solution: move the pulley closer or lengthen the line."
            )
