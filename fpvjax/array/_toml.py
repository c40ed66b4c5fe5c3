"""Reading and writing :class:`ArrayDefinition` as TOML (all values in SI units).

Layout::

    name = "upm-3x2"
    scale = 60.0                      # Froude scale factor of the model
    [environment]                     # water_depth, rho, g, kinematic_viscosity
    [float_types.pontoon]             # length, width, height, draft, mass,
                                      # center_of_mass, inertia, holes = {ne = [x, y, z], ...}
    [[floats]]                        # name, type, x, y
    [[ropes]]                         # name, kind, a, b, stiffness | ea, ...
    [[mooring_lines]]                 # name, fairlead, pulley, length, ...
    [[connectors]]                    # name, kind = hinge | link | fender, a, b, ... (_connectors.py)
    [panels]                          # area, tilt_deg, height, coefficients, shielding (_panels.py)
    [[anchor_lines]]                  # name, fairlead, anchor, length, ea, weight (_anchors.py)

Unknown keys are refused (a typo must not silently fall back to a default).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

import tomli_w

from ._anchors import AnchorLine
from ._connectors import connector_from_dict
from ._definition import (
    ArrayDefinition,
    ArrayDefinitionError,
    Environment,
    Float,
    FloatType,
    Hole,
    MooringLine,
    Rope,
)
from ._panels import Panels

_TOP_KEYS = {"name", "scale", "environment", "float_types", "floats", "ropes", "mooring_lines", "connectors", "panels", "anchor_lines"}


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ArrayDefinitionError(
            f"{where}: unknown key(s) {unknown}. Suggested solution: remove them or use one of {sorted(allowed)}."
        )


def _tuple3(value, where: str) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ArrayDefinitionError(f"{where} must be a list of 3 numbers [m], got {value!r}.")
    return tuple(float(v) for v in value)


def _build(cls, table: dict, where: str, **overrides):
    allowed = _fields(cls) - set(overrides)
    _check_keys(table, allowed, where)
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in table
        and f.name not in overrides
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ArrayDefinitionError(f"{where}: missing required key(s) {missing}.")
    try:
        return cls(**table, **overrides)
    except TypeError as err:  # pragma: no cover - guarded by the key checks above
        raise ArrayDefinitionError(f"{where}: {err}") from err


def array_from_dict(data: dict) -> ArrayDefinition:
    """Build a validated :class:`ArrayDefinition` from a TOML-shaped dict."""
    _check_keys(data, _TOP_KEYS, "array file")
    env = _build(Environment, dict(data.get("environment", {})), "[environment]")
    types = []
    for tname, t in dict(data.get("float_types", {})).items():
        t = dict(t)
        where = f"[float_types.{tname}]"
        holes_table = t.pop("holes", {})
        if not isinstance(holes_table, dict):
            raise ArrayDefinitionError(f"{where}.holes must be a table {{name = [x, y, z]}} in m.")
        holes = tuple(Hole(n, _tuple3(p, f"{where}.holes.{n}")) for n, p in holes_table.items())
        if "center_of_mass" in t:
            t["center_of_mass"] = _tuple3(t["center_of_mass"], f"{where}.center_of_mass")
        if "inertia" in t:
            t["inertia"] = _tuple3(t["inertia"], f"{where}.inertia")
        types.append(_build(FloatType, t, where, name=tname, holes=holes))
    floats = tuple(_build(Float, dict(f), f"[[floats]] #{i + 1}") for i, f in enumerate(data.get("floats", [])))
    ropes = tuple(_build(Rope, dict(r), f"[[ropes]] #{i + 1}") for i, r in enumerate(data.get("ropes", [])))
    lines = []
    for i, m in enumerate(data.get("mooring_lines", [])):
        m = dict(m)
        if "pulley" in m:
            m["pulley"] = _tuple3(m["pulley"], f"[[mooring_lines]] #{i + 1}.pulley")
        lines.append(_build(MooringLine, m, f"[[mooring_lines]] #{i + 1}"))
    connectors = tuple(connector_from_dict(c, f"[[connectors]] #{i + 1}") for i, c in enumerate(data.get("connectors", [])))
    return ArrayDefinition(
        name=str(data.get("name", "array")),
        float_types=tuple(types),
        floats=floats,
        ropes=ropes,
        mooring_lines=tuple(lines),
        environment=env,
        scale=float(data.get("scale", 1.0)),
        connectors=connectors,
        panels=_build(Panels, dict(data["panels"]), "[panels]") if "panels" in data else None,
        anchor_lines=tuple(_build(AnchorLine, {**a, **({"anchor": _tuple3(a["anchor"], f"[[anchor_lines]] #{i + 1}.anchor")}
                                                    if "anchor" in a else {})}, f"[[anchor_lines]] #{i + 1}")
                           for i, a in enumerate(data.get("anchor_lines", []))),
    )


def array_to_dict(array: ArrayDefinition) -> dict:
    """The TOML-shaped dict of an array (inverse of :func:`array_from_dict`)."""

    def clean(obj, drop=()):
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(obj).items()
                if v is not None and k not in drop}

    types = {}
    for t in array.float_types:
        d = clean(t, drop=("name", "holes"))
        d["holes"] = {h.name: list(h.position) for h in t.holes}
        types[t.name] = d
    return {
        "name": array.name,
        "scale": array.scale,
        "environment": clean(array.environment),
        "float_types": types,
        "floats": [clean(f) for f in array.floats],
        "ropes": [clean(r) for r in array.ropes],
        "mooring_lines": [clean(m) for m in array.mooring_lines],
        **({"connectors": [_nested_lists(clean(c)) for c in array.connectors]} if array.connectors else {}),
        **({"panels": clean(array.panels)} if array.panels is not None else {}),
        **({"anchor_lines": [clean(a) for a in array.anchor_lines]} if array.anchor_lines else {}),
    }


def _nested_lists(d: dict) -> dict:
    return {k: [list(p) if isinstance(p, tuple) else p for p in v] if isinstance(v, list) else v for k, v in d.items()}


def load_array(path: str | os.PathLike) -> ArrayDefinition:
    """Read an array definition from a TOML file.

    Raises:
        ArrayDefinitionError: unreadable file, TOML syntax error, or invalid content.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ArrayDefinitionError(f"array file {str(path)!r} does not exist.") from None
    except tomllib.TOMLDecodeError as err:
        raise ArrayDefinitionError(f"array file {str(path)!r} is not valid TOML: {err}") from None
    try:
        return array_from_dict(data)
    except ArrayDefinitionError as err:
        raise ArrayDefinitionError(f"array file {str(path)!r}: {err}") from None


def save_array(array: ArrayDefinition, path: str | os.PathLike) -> None:
    """Write an array definition as TOML, atomically (no half-written file on failure)."""
    path = Path(path)
    text = tomli_w.dumps(array_to_dict(array))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private; a definition is not
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def default_array() -> ArrayDefinition:
    """The reference 1:60 3x2 tank array of ``shared/spec/upm-3x2-array.md``."""
    with resources.files("fpvjax.data").joinpath("upm_3x2.toml").open("rb") as fh:
        return array_from_dict(tomllib.load(fh))
