"""Building, caching and loading hydrodynamic databases."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .._paths import cache_root
from ..array import ArrayDefinition, array_to_dict, default_array
from ._bem import solve_bodies, wavenumber
from ._database import SCHEMA_VERSION, HydroDatabase, HydroDatabaseError
from ._mesh import first_irregular_frequency, float_body, panel_count
from ._neighbourhood import cluster_array, expand_cluster

LOG = logging.getLogger(__name__)

DEFAULT_HEADINGS_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 180.0, 270.0)
SHIPPED_DATABASE = "upm_3x2_hydro.nc"
INTERACTIONS = ("full", "none", "neighbourhood")


def default_omegas(n: int = 48, t_min: float = 0.2, t_max: float = 3.0) -> tuple[float, ...]:
    """``n`` angular frequencies uniform in omega from 2 pi / t_max to 2 pi / t_min.

    Uniform spacing in omega suits the radiation-kernel transform; 48 points over
    0.2 s to 3 s put 5 points in the tank's regular-wave band (1.0 s to 1.65 s).
    """
    return tuple(float(w) for w in np.linspace(2 * np.pi / t_max, 2 * np.pi / t_min, n))


@dataclass(frozen=True)
class HydroSettings:
    """What determines a database besides the array.

    Attributes:
        panel_size: largest panel edge [m]; 4 mm default from the mesh-convergence
            study (``benchmarks/hydro_build.py``).
        omegas: finite angular frequencies [rad/s].
        headings_deg: wave headings [deg].
        interaction: ``"full"`` (all floats in one capytaine Multibody),
            ``"none"`` (one float solved alone, coefficients replicated and the
            excitation shifted in phase to each float's position) or
            ``"neighbourhood"`` (a lattice: a cluster of at most
            (2 cluster_reach + 1)^2 floats solved with full interaction, its
            coefficients applied to every float by position class, coupling kept
            between floats within ``cluster_reach`` lattice steps;
            :mod:`fpvjax.hydro._neighbourhood`).
        cluster_reach: lattice steps of coupling kept by ``"neighbourhood"`` (1: a
            3x3 cluster).
            Not part of the cache key of the other interactions.
        lid: ``"auto"`` (a lid where the highest frequency reaches 80 % of the
            first irregular frequency), ``"yes"`` or ``"no"``.
        drift: also compute per-float mean drift coefficients.
    """

    panel_size: float = 0.004
    omegas: tuple[float, ...] = dataclasses.field(default_factory=default_omegas)
    headings_deg: tuple[float, ...] = DEFAULT_HEADINGS_DEG
    interaction: str = "full"
    lid: str = "auto"
    drift: bool = True
    cluster_reach: int = 1

    def __post_init__(self):
        if self.interaction not in INTERACTIONS:
            raise ValueError(f"interaction = {self.interaction!r}: use 'full', 'none' or 'neighbourhood'.")
        if not isinstance(self.cluster_reach, int) or isinstance(self.cluster_reach, bool) or self.cluster_reach < 1:
            raise ValueError(f"cluster_reach must be an integer >= 1, got {self.cluster_reach!r}.")
        if self.lid not in ("auto", "yes", "no"):
            raise ValueError(f"lid = {self.lid!r}: use 'auto', 'yes' or 'no'.")
        if not self.panel_size > 0:
            raise ValueError(f"panel_size must be > 0 m, got {self.panel_size}.")
        w = np.asarray(self.omegas, dtype=float)
        if w.size < 2 or np.any(np.diff(w) <= 0) or np.any(w <= 0) or not np.all(np.isfinite(w)):
            raise ValueError("omegas must be at least two finite, positive, strictly increasing angular frequencies [rad/s].")


def cache_key(array: ArrayDefinition, settings: HydroSettings) -> str:
    """Hash of everything the database depends on (inputs and code versions)."""
    import capytaine

    settings_dict = dataclasses.asdict(settings)
    if settings.interaction != "neighbourhood":
        # the reach means nothing there: keep the keys of existing databases (the shipped one included)
        settings_dict.pop("cluster_reach")
    array_dict = array_to_dict(array)
    array_dict.pop("connectors", None)  # hinges, links, fenders and panels do not change the hydrodynamics
    array_dict.pop("panels", None)
    array_dict.pop("anchor_lines", None)
    payload = {
        "array": array_dict,
        "settings": settings_dict,
        "capytaine": capytaine.__version__,
        "schema": SCHEMA_VERSION,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:24]


def cache_dir() -> Path:
    """``$FPVJAX_CACHE`` or ``~/.cache/fpvjax``; databases live in its ``hydro/``."""
    return cache_root() / "hydro"


def rigid_body_inertia(array: ArrayDefinition, index: int) -> np.ndarray:
    r"""6x6 rigid-body mass matrix about the float's waterplane centre.

    :math:`M = \begin{bmatrix} m I & -m S(r) \\ m S(r) & I_c - m S(r)^2 \end{bmatrix}`
    with :math:`r` the centre of mass relative to the reference point and
    :math:`S(r) v = r \times v` (Fossen 2011, eq. 3.44).
    """
    ft = array.type_of(index)
    m = ft.mass
    r = np.asarray(ft.center_of_mass, dtype=float)
    s = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    out = np.zeros((6, 6))
    out[:3, :3] = m * np.eye(3)
    out[:3, 3:] = -m * s
    out[3:, :3] = m * s
    out[3:, 3:] = np.diag(ft.inertia) - m * s @ s
    return out


def hydrostatic_stiffness(array: ArrayDefinition, index: int) -> np.ndarray:
    r"""Exact 6x6 hydrostatic stiffness of a rectangular pontoon about its waterplane centre.

    With waterplane :math:`L\times B`, displaced volume :math:`V = L B d`, centre of
    buoyancy :math:`z_b = -d/2` and centre of mass :math:`(x_g, y_g, z_g)`:
    :math:`C_{33} = \rho g L B`,
    :math:`C_{44} = \rho g (L B^3/12 + V z_b) - m g z_g`,
    :math:`C_{55} = \rho g (B L^3/12 + V z_b) - m g z_g`,
    :math:`C_{46} = m g x_g`, :math:`C_{56} = m g y_g` (capytaine's conventions,
    ``bodies/hydrostatics.py``).  Capytaine's own panel quadrature of the
    waterplane moments is low by about :math:`A\,\Delta x^2/12` (1 % at 8 mm
    panels), hence the closed form for the box.
    """
    ft = array.type_of(index)
    env = array.environment
    rho_g = env.rho * env.g
    length, width, d = ft.length, ft.width, ft.draft
    vol = length * width * d
    xg, yg, zg = ft.center_of_mass
    mg = ft.mass * env.g
    c = np.zeros((6, 6))
    c[2, 2] = rho_g * length * width
    c[3, 3] = rho_g * (length * width**3 / 12.0 + vol * (-0.5 * d)) - mg * zg
    c[4, 4] = rho_g * (width * length**3 / 12.0 + vol * (-0.5 * d)) - mg * zg
    c[3, 5] = mg * xg
    c[4, 5] = mg * yg
    return c


def _lid_needed(array: ArrayDefinition, settings: HydroSettings) -> bool:
    if settings.lid != "auto":
        return settings.lid == "yes"
    w_irr = min(first_irregular_frequency(t, array.environment.g) for t in array.float_types)
    return max(settings.omegas) >= 0.8 * w_irr


def compute_database(array: ArrayDefinition, settings: HydroSettings | None = None, *, progress: bool = True) -> HydroDatabase:
    """Run capytaine for ``array`` (no cache); see :func:`load_database`."""
    import capytaine

    settings = settings or HydroSettings()
    if settings.interaction == "neighbourhood":
        return _neighbourhood_database(array, settings, progress=progress)
    env = array.environment
    lid = _lid_needed(array, settings)
    omegas = np.asarray(settings.omegas, dtype=float)
    headings = np.radians(np.asarray(settings.headings_deg, dtype=float))
    nb = array.n_floats
    n = 6 * nb
    positions = np.array([[f.x, f.y] for f in array.floats])
    kw = dict(water_depth=env.water_depth, rho=env.rho, g=env.g, progress=progress)
    keep = settings.drift and settings.interaction == "full"
    if settings.interaction == "full":
        bodies = [float_body(array, i, settings.panel_size, lid) for i in range(nb)]
        raw = solve_bodies(bodies, omegas, headings, interaction=True, keep_details=keep, **kw)
        am, bb, am_inf = raw["added_mass"], raw["radiation_damping"], raw["added_mass_inf"]
        fk, diff = raw["froude_krylov"], raw["diffraction"]
    else:
        # One solve per float type at the origin, then place every float by phase.
        per_type = {}
        for t in array.float_types:
            idx = next(i for i, f in enumerate(array.floats) if f.type == t.name)
            body = float_body(array, idx, settings.panel_size, lid, at_origin=True)
            per_type[t.name] = solve_bodies([body], omegas, headings, interaction=False, **kw)
        k = wavenumber(omegas, env.water_depth, env.g)
        am, bb = np.zeros((omegas.size, n, n)), np.zeros((omegas.size, n, n))
        am_inf = np.zeros((n, n))
        fk = np.zeros((omegas.size, headings.size, n), dtype=complex)
        diff = np.zeros_like(fk)
        for i, f in enumerate(array.floats):
            r = per_type[f.type]
            s = slice(6 * i, 6 * i + 6)
            am[:, s, s], bb[:, s, s], am_inf[s, s] = r["added_mass"], r["radiation_damping"], r["added_mass_inf"]
            # e^{+i omega t}: the incident wave at (x, y) lags the origin by k (x cos b + y sin b)
            phase = np.exp(-1j * k[:, None] * (f.x * np.cos(headings)[None, :] + f.y * np.sin(headings)[None, :]))
            fk[:, :, s] = r["froude_krylov"] * phase[:, :, None]
            diff[:, :, s] = r["diffraction"] * phase[:, :, None]
        raw = {}

    inertia = np.zeros((n, n))
    stiffness = np.zeros((n, n))
    for i in range(nb):
        s = slice(6 * i, 6 * i + 6)
        inertia[s, s] = rigid_body_inertia(array, i)
        stiffness[s, s] = hydrostatic_stiffness(array, i)

    drift = drift_total = None
    if keep:
        from ._drift import per_body_mean_drift

        drift, drift_total = per_body_mean_drift(
            raw["results"], bodies, omegas, headings,
            added_mass=am, radiation_damping=bb, froude_krylov=fk, diffraction=diff,
            inertia=inertia, stiffness=stiffness, rho=env.rho, g=env.g, water_depth=env.water_depth,
        )
    return HydroDatabase(
        omega=omegas,
        heading=headings,
        body_names=array.float_names,
        body_positions=positions,
        added_mass=am,
        radiation_damping=bb,
        added_mass_inf=am_inf,
        excitation=fk + diff,
        froude_krylov=fk,
        diffraction=diff,
        hydrostatic_stiffness=stiffness,
        inertia=inertia,
        wavenumber=wavenumber(omegas, env.water_depth, env.g),
        water_depth=env.water_depth,
        rho=env.rho,
        g=env.g,
        mean_drift=drift,
        mean_drift_total=drift_total,
        attrs={
            "array": json.dumps(array_to_dict(array)),
            "settings": json.dumps(dataclasses.asdict(settings)),
            "panels_per_float": panel_count(array.float_types[0], settings.panel_size),
            "lid": int(lid),
            "capytaine_version": capytaine.__version__,
            "fpvjax_version": _fpvjax_version(),
            "cache_key": cache_key(array, settings),
        },
    )


def _neighbourhood_database(array: ArrayDefinition, settings: HydroSettings, *, progress: bool) -> HydroDatabase:
    """Full interaction on the cluster (through the cache), expanded to the lattice by position class."""
    cluster = cluster_array(array, settings.cluster_reach)
    cluster_db = load_database(cluster, dataclasses.replace(settings, interaction="full"), progress=progress)
    db = expand_cluster(array, cluster_db, settings.cluster_reach)
    db.attrs.update(
        array=json.dumps(array_to_dict(array)),
        settings=json.dumps(dataclasses.asdict(settings)),
        cache_key=cache_key(array, settings),
    )
    return db


def _fpvjax_version() -> str:
    from .. import __version__

    return __version__


def _shipped_path() -> Path:
    return Path(str(resources.files("fpvjax.data").joinpath(SHIPPED_DATABASE)))


def shipped_database() -> HydroDatabase:
    """The database shipped for the default array (no BEM run, no cache lookup)."""
    return HydroDatabase.from_netcdf(_shipped_path())


def load_database(
    array: ArrayDefinition | None = None,
    settings: HydroSettings | None = None,
    *,
    progress: bool = True,
    use_cache: bool = True,
) -> HydroDatabase:
    """The database for ``array`` and ``settings``: shipped, cached, or computed.

    The shipped database of the default array is used when its key matches; else
    the cache (``cache_dir()/<key>.nc``) is tried; a corrupted cache file is
    reported, removed and rebuilt; a miss runs capytaine and stores the result.
    """
    array = array or default_array()
    settings = settings or HydroSettings()
    key = cache_key(array, settings)
    shipped = _shipped_path()
    if shipped.exists():
        try:
            db = HydroDatabase.from_netcdf(shipped)
            if db.attrs.get("cache_key") == key:
                return db
        except HydroDatabaseError as err:
            LOG.warning("shipped hydrodynamic database unusable (%s); computing instead", err)
    path = cache_dir() / f"{key}.nc"
    if use_cache and path.exists():
        try:
            db = HydroDatabase.from_netcdf(path)
            if db.attrs.get("cache_key") == key:
                LOG.info("hydrodynamic database loaded from cache %s", path)
                return db
            LOG.warning("cache file %s has a different key; rebuilding", path)
        except HydroDatabaseError as err:
            LOG.warning("%s; rebuilding it", err)
        path.unlink(missing_ok=True)
    db = compute_database(array, settings, progress=progress)
    if use_cache:
        db.to_netcdf(path)
    return db
