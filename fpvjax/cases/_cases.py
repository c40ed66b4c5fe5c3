"""Load cases: the reference study's regular and irregular waves by name, and user cases in TOML.

A :class:`LoadCase` is host-side data (model scale, SI units).  The built-in cases
are those of ``shared/spec/upm-3x2-array.md``: WR1-WR10 (regular, heading 0) and
WIRR1-WIRR3 (JONSWAP seas), each with the reference study's calibrated quadratic
surge damping, so that running a case by name reproduces that study's numerical
model.  The spec gives the irregular seas' model-scale period as ``T_M`` without
saying which spectral period it is; this project reads it as the peak period
``Tp`` of a JONSWAP spectrum with gamma = 3.3 (configurable per case).

A user TOML file holds one or more ``[[case]]`` tables with the fields of
:class:`LoadCase` (``name``, ``kind``, ``wave_height`` [m], ``wave_period`` [s],
``heading_deg``, and optionally ``duration``, ``gamma``, ``seed``,
``quadratic_surge_damping``, ``scale``); a case in full scale (``scale = 60``) is
brought to model scale by Froude's law on loading.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .._text import plain_text
from ..analysis import froude_scale

KINDS = ("regular", "irregular", "decay", "calm")
#: Froude scale of the reference model.
REFERENCE_SCALE = 60.0


class CaseError(ValueError):
    """An unknown case name or an invalid case definition."""


@dataclass(frozen=True)
class LoadCase:
    """One load case at model scale (SI).

    Attributes:
        name: identifier (``WR3``).
        kind: ``regular``, ``irregular`` or ``decay``.
        wave_height: H (regular) or Hs (irregular) [m]; 0 for decay.
        wave_period: T (regular) or Tp (irregular) [s]; 0 for decay.
        heading_deg: wave heading [deg] (0 = waves travelling +x).
        duration: default simulated time [s].
        gamma: JONSWAP peak enhancement (irregular only).
        seed: random phases of the irregular realisation.
        quadratic_surge_damping: the reference study's calibrated surge damping per float [N/(m/s)^2].
        full_scale_period, full_scale_height: the prototype's figures [s], [m] (documentation; 0 if unknown).
        wind_speed, wind_heading_deg: mean wind on the panels [m/s] and the direction it blows towards [deg];
            wind_spectrum ``"none"``, ``"kaimal"`` or ``"npd"``; turbulence_intensity (Kaimal) [-];
            wind_seed: the gust realisation.  current_speed [m/s], current_heading_deg [deg]: a uniform current.
            Each has its own heading; a ``calm`` case has wind and current and no waves.
    """

    name: str
    kind: str
    wave_height: float = 0.0
    wave_period: float = 0.0
    heading_deg: float = 0.0
    duration: float = 0.0
    gamma: float = 3.3
    seed: int = 0
    quadratic_surge_damping: float = 0.0
    full_scale_period: float = 0.0
    full_scale_height: float = 0.0
    wind_speed: float = 0.0
    wind_heading_deg: float = 0.0
    wind_spectrum: str = "none"
    turbulence_intensity: float = 0.1
    wind_seed: int = 0
    current_speed: float = 0.0
    current_heading_deg: float = 0.0

    def __post_init__(self):
        where = f"load case {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise CaseError("a load case needs a non-empty name.")
        if self.kind not in KINDS:
            raise CaseError(f"{where}: kind must be one of {KINDS}, got {self.kind!r}.")
        for field in ("wave_height", "wave_period", "duration", "gamma", "quadratic_surge_damping", "wind_speed",
                      "turbulence_intensity", "current_speed"):
            value = getattr(self, field)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise CaseError(f"{where}: {field} must be a finite number >= 0, got {plain_text(value)}.")
        if self.is_wave and (self.wave_height <= 0 or self.wave_period <= 0):
            raise CaseError(f"{where}: a {self.kind} case needs wave_height > 0 [m] and wave_period > 0 [s].")
        if self.duration == 0:
            object.__setattr__(self, "duration", default_duration(self.kind, self.wave_period))

    @property
    def is_wave(self) -> bool:
        return self.kind in ("regular", "irregular")

    def parameters(self) -> dict:
        """The model parameters this case sets by default (the reference study's damping)."""
        return {"damping.quadratic.surge": self.quadratic_surge_damping} if self.quadratic_surge_damping else {}

    def wave(self, *, ramp_duration: float | None = None):
        """The fpvjax wave of this case (None for a decay case)."""
        from ..waves import IrregularWave, RegularWave

        if self.kind == "regular":
            return RegularWave(self.wave_height, self.wave_period, self.heading_deg, ramp_duration=ramp_duration)
        if self.kind == "irregular":
            return IrregularWave(self.wave_height, self.wave_period, gamma=self.gamma, heading_deg=self.heading_deg,
                                 seed=self.seed, ramp_duration=ramp_duration)
        return None

    def wind(self):
        """The case's :class:`fpvjax.waves.Wind` (None without wind)."""
        from ..waves import Wind

        if self.wind_speed == 0:
            return None
        return Wind(self.wind_speed, self.wind_heading_deg, spectrum=self.wind_spectrum,
                    turbulence_intensity=self.turbulence_intensity, seed=self.wind_seed)

    def current(self):
        """The case's :class:`fpvjax.waves.Current` (None without current)."""
        from ..waves import Current

        return None if self.current_speed == 0 else Current(self.current_speed, self.current_heading_deg)

    def steady_window(self, duration: float | None = None) -> tuple[float, float]:
        """The analysis window: the last 10 periods of a regular run, the part after start-up otherwise."""
        d = self.duration if duration is None else duration
        if self.kind == "regular":
            n = max(1, min(10, int((0.5 * d) // self.wave_period)))
            return (d - n * self.wave_period, d)
        if self.kind == "irregular":
            return (min(10 * self.wave_period, 0.5 * d), d)
        return (0.0, d)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def default_duration(kind: str, period: float) -> float:
    """Regular: 30 periods (start-up ramp + 10 steady periods with room); irregular: 200 Tp; decay: 30 s."""
    if kind == "regular":
        return round(30.0 * period, 6)
    if kind == "irregular":
        return round(200.0 * period, 6)
    return 30.0


# (id, full-scale T [s], full-scale H [m], model T [s], model H [mm], reference damping N/(mm/s)^2)
_REGULAR = (
    ("WR1", 7.8, 1.9, 1.00, 31.67, 2.5e-6), ("WR2", 8.6, 2.1, 1.11, 35.0, 4.5e-6),
    ("WR3", 9.3, 2.7, 1.20, 45.0, 4.5e-6), ("WR4", 10.0, 3.1, 1.29, 51.67, 4.5e-6),
    ("WR5", 10.6, 3.4, 1.37, 56.67, 5e-6), ("WR6", 11.2, 3.9, 1.45, 65.0, 5e-6),
    ("WR7", 11.8, 4.5, 1.52, 75.0, 6e-6), ("WR8", 12.3, 4.8, 1.59, 80.0, 5e-6),
    ("WR9", 12.8, 5.1, 1.65, 85.0, 5e-6), ("WR10", 12.0, 15.3, 1.55, 255.0, 7e-8),
)
# (id, full-scale Hs [m], full-scale T [s], model T_M [s], reference damping N/(mm/s)^2)
_IRREGULAR = (("WIRR1", 1.2, 6.7, 0.86, 5e-6), ("WIRR2", 2.8, 9.2, 1.19, 2.75e-6), ("WIRR3", 7.2, 10.9, 1.41, 5e-7))
#: Moored surge/sway free decay from a 300 mm offset needed 5e-7 N/(mm/s)^2 in the reference study.
DECAY_DAMPING = 5e-7 * 1e6

_PER_MM2 = 1e6  # N/(mm/s)^2 -> N/(m/s)^2


def _builtin() -> dict[str, LoadCase]:
    out = {}
    for name, tf, hf, tm, hm, b2 in _REGULAR:
        out[name] = LoadCase(name, "regular", hm * 1e-3, tm, 0.0, quadratic_surge_damping=b2 * _PER_MM2,
                             full_scale_period=tf, full_scale_height=hf)
    for name, hsf, tf, tm, b2 in _IRREGULAR:
        hs = froude_scale(hsf, "length", REFERENCE_SCALE, direction="to_model")
        out[name] = LoadCase(name, "irregular", hs, tm, 0.0, quadratic_surge_damping=b2 * _PER_MM2,
                             full_scale_period=tf, full_scale_height=hsf)
    return out


CASES: dict[str, LoadCase] = _builtin()


def case_names() -> list[str]:
    return list(CASES)


def load_case(name: str | LoadCase, cases_file: str | Path | None = None) -> LoadCase:
    """A case by name: built in (WR1-WR10, WIRR1-WIRR3) or from ``cases_file``."""
    if isinstance(name, LoadCase):
        return name
    table = dict(CASES)
    if cases_file is not None:
        table.update({c.name: c for c in load_cases(cases_file)})
    if name in table:
        return table[name]
    upper = {k.upper(): v for k, v in table.items()}
    if isinstance(name, str) and name.upper() in upper:
        return upper[name.upper()]
    raise CaseError(f"unknown load case {name!r}. Known cases: {', '.join(table)}. "
                    "Suggested solution: pick one of these, or define it in a TOML file ([[case]] tables) and pass --cases FILE.")


_FIELDS = {f.name for f in dataclasses.fields(LoadCase)}


def case_from_dict(d: dict, where: str = "case") -> LoadCase:
    d = dict(d)
    scale = float(d.pop("scale", 1.0))
    unknown = set(d) - _FIELDS
    if unknown:
        raise CaseError(f"{where}: unknown keys {sorted(unknown)}; allowed keys: {sorted(_FIELDS | {'scale'})}.")
    if "name" not in d or "kind" not in d:
        raise CaseError(f"{where}: 'name' and 'kind' are required.")
    if not (math.isfinite(scale) and scale >= 1):
        raise CaseError(f"{where}: scale must be >= 1 (1 = model scale, 60 = the reference prototype), got {scale}.")
    if scale != 1.0:
        d.setdefault("full_scale_height", d.get("wave_height", 0.0))
        d.setdefault("full_scale_period", d.get("wave_period", 0.0))
        for key, quantity in (("wave_height", "length"), ("wave_period", "time"), ("duration", "time"),
                              ("wind_speed", "velocity"), ("current_speed", "velocity")):
            if key in d:
                d[key] = froude_scale(float(d[key]), quantity, scale, direction="to_model")
    try:
        return LoadCase(**d)
    except TypeError as err:
        raise CaseError(f"{where}: {err}") from None


def load_cases(path: str | Path) -> list[LoadCase]:
    """The ``[[case]]`` tables of a TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CaseError(f"case file {str(path)!r} does not exist.") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise CaseError(f"case file {str(path)!r} is not valid TOML: {err}.") from None
    tables = data.get("case")
    if not isinstance(tables, list) or not tables:
        raise CaseError(f"case file {str(path)!r} holds no [[case]] tables.")
    return [case_from_dict(t, f"{path}: case {i + 1}") for i, t in enumerate(tables)]
