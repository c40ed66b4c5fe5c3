"""The hydrodynamic database: frequency-domain coefficients of all floats (NumPy, host side).

All arrays are in SI units and in fpvjax's e^{+i omega t} convention
(:mod:`fpvjax.hydro._convention`).  DOFs are ordered float by float,
``[surge, sway, heave, roll, pitch, yaw]`` about each float's waterplane centre,
so the generalised index of DOF ``j`` of float ``i`` is ``6 i + j``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._text import plain_text
from ..array import DOF_NAMES
from ._convention import PHASE_CONVENTION

SCHEMA_VERSION = "1"


class HydroDatabaseError(ValueError):
    """A hydrodynamic database that is unreadable, corrupted or out of range."""


@dataclass(frozen=True, eq=False)
class HydroDatabase:
    """Frequency-domain hydrodynamics of an array.

    Attributes:
        omega: angular frequencies [rad/s], shape (nw,), increasing.
        heading: wave headings [rad], shape (nh,).
        body_names: float names, length nb.
        body_positions: waterplane centres (x, y) [m], shape (nb, 2).
        added_mass: A(omega), shape (nw, 6nb, 6nb) [kg, kg m, kg m^2].
        radiation_damping: B(omega), shape (nw, 6nb, 6nb).
        added_mass_inf: A at omega = infinity, shape (6nb, 6nb).
        excitation: total wave excitation per unit wave amplitude, complex,
            shape (nw, nh, 6nb) [N/m, N m/m]; phase relative to a crest at the origin.
        froude_krylov, diffraction: the two parts of ``excitation``.
        hydrostatic_stiffness: C, shape (6nb, 6nb) [N/m, N, N m].
        inertia: rigid-body mass matrix about the reference points, shape (6nb, 6nb).
        wavenumber: k(omega) at the database's water depth [rad/m], shape (nw,).
        mean_drift: mean drift force per unit amplitude squared per float,
            shape (nw, nh, nb, 3) for (surge, sway, yaw) [N/m^2, N m/m^2], or None.
        attrs: provenance (array definition, mesh settings, versions, convention, key).
    """

    omega: np.ndarray
    heading: np.ndarray
    body_names: tuple[str, ...]
    body_positions: np.ndarray
    added_mass: np.ndarray
    radiation_damping: np.ndarray
    added_mass_inf: np.ndarray
    excitation: np.ndarray
    froude_krylov: np.ndarray
    diffraction: np.ndarray
    hydrostatic_stiffness: np.ndarray
    inertia: np.ndarray
    wavenumber: np.ndarray
    water_depth: float
    rho: float
    g: float
    mean_drift: np.ndarray | None = None
    mean_drift_total: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)

    # -------------------------------------------------------------- geometry
    @property
    def n_bodies(self) -> int:
        return len(self.body_names)

    @property
    def n_dofs(self) -> int:
        return 6 * self.n_bodies

    @property
    def period(self) -> np.ndarray:
        return 2.0 * np.pi / self.omega

    @property
    def heading_deg(self) -> np.ndarray:
        return np.degrees(self.heading)

    def heading_index(self, heading_deg: float) -> int:
        """Index of a database heading [deg]; refuses one that is not in the database."""
        diff = np.abs(((self.heading_deg - heading_deg) + 180.0) % 360.0 - 180.0)
        i = int(np.argmin(diff))
        if diff[i] > 1e-6:
            raise HydroDatabaseError(
                f"heading {heading_deg} deg is not in the hydrodynamic database, which has "
                f"{[float(h) for h in self.heading_deg]} deg. Suggested solution: use one of those, "
                "or rebuild the database with this heading (fpvjax hydro build)."
            )
        return i

    def check_omega(self, omega) -> None:
        """Refuse angular frequencies outside the database's range."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        lo, hi = float(self.omega[0]), float(self.omega[-1])
        bad = omega[(omega < lo * (1 - 1e-9)) | (omega > hi * (1 + 1e-9))]
        if bad.size:
            raise HydroDatabaseError(
                f"period(s) {plain_text(np.round(2 * np.pi / bad, 6))} s lie outside the hydrodynamic database's "
                f"range {2 * np.pi / hi:.4g} s to {2 * np.pi / lo:.4g} s. Suggested solution: choose periods "
                "in that range, or rebuild the database with a wider period grid."
            )

    # ----------------------------------------------------------- interpolate
    def interp(self, name: str, omega) -> np.ndarray:
        """Linear interpolation of a frequency-dependent array along omega (checked range)."""
        self.check_omega(omega)
        data = getattr(self, name)
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        flat = data.reshape(data.shape[0], -1)
        out = np.empty((omega.size, flat.shape[1]), dtype=flat.dtype)
        for j in range(flat.shape[1]):
            if np.iscomplexobj(flat):
                out[:, j] = np.interp(omega, self.omega, flat[:, j].real) + 1j * np.interp(omega, self.omega, flat[:, j].imag)
            else:
                out[:, j] = np.interp(omega, self.omega, flat[:, j])
        return out.reshape((omega.size,) + data.shape[1:])

    def excitation_at(self, omega, heading_deg: float) -> np.ndarray:
        """Complex excitation per unit amplitude, shape (n_omega, 6nb), interpolated in omega."""
        ih = self.heading_index(heading_deg)
        return self.interp("excitation", omega)[:, ih, :]

    def dof_labels(self) -> list[str]:
        return [f"{b}_{d}" for b in self.body_names for d in DOF_NAMES]

    # --------------------------------------------------------------- storage
    def checksum(self) -> str:
        """SHA-256 over every numeric array: detects a corrupted cache file."""
        h = hashlib.sha256()
        for name in _ARRAY_FIELDS:
            arr = getattr(self, name)
            if arr is not None:
                h.update(name.encode())
                # + 0.0 maps -0.0 to 0.0, which netCDF round trips do not preserve in complex parts
                h.update(np.ascontiguousarray(np.asarray(arr) + 0.0).tobytes())
        return h.hexdigest()

    def to_netcdf(self, path: str | os.PathLike) -> None:
        """Write as netCDF (atomically: a failed write leaves no file behind)."""
        import xarray as xr

        nb = self.n_bodies
        dof = self.dof_labels()
        coords = {
            "omega": ("omega", self.omega, {"units": "rad/s"}),
            "heading": ("heading", self.heading, {"units": "rad"}),
            "dof_i": ("dof_i", dof),
            "dof_j": ("dof_j", dof),
            "body": ("body", list(self.body_names)),
            "drift_dof": ("drift_dof", ["surge", "sway", "yaw"]),
        }
        data = {
            "body_positions": (("body", "xy"), self.body_positions),
            "added_mass": (("omega", "dof_i", "dof_j"), self.added_mass),
            "radiation_damping": (("omega", "dof_i", "dof_j"), self.radiation_damping),
            "added_mass_inf": (("dof_i", "dof_j"), self.added_mass_inf),
            "hydrostatic_stiffness": (("dof_i", "dof_j"), self.hydrostatic_stiffness),
            "inertia": (("dof_i", "dof_j"), self.inertia),
            "wavenumber": (("omega",), self.wavenumber),
        }
        for name in ("excitation", "froude_krylov", "diffraction"):
            arr = getattr(self, name)
            data[f"{name}_re"] = (("omega", "heading", "dof_i"), arr.real)
            data[f"{name}_im"] = (("omega", "heading", "dof_i"), arr.imag)
        if self.mean_drift is not None:
            data["mean_drift"] = (("omega", "heading", "body", "drift_dof"), self.mean_drift)
        if self.mean_drift_total is not None:
            data["mean_drift_total"] = (("omega", "heading", "drift_dof"), self.mean_drift_total)
        attrs = {}
        for k, v in self.attrs.items():
            v = v.item() if isinstance(v, np.generic) else v  # attributes read back from netCDF are numpy scalars
            attrs[k] = v if isinstance(v, (str, int, float)) else json.dumps(v)
        attrs.update(
            schema_version=SCHEMA_VERSION,
            phase_convention=PHASE_CONVENTION,
            water_depth=float(self.water_depth),
            rho=float(self.rho),
            g=float(self.g),
            checksum=self.checksum(),
            n_bodies=nb,
        )
        ds = xr.Dataset(data, coords=coords, attrs=attrs)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        try:
            ds.to_netcdf(tmp, engine="netcdf4")
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def from_netcdf(cls, path: str | os.PathLike) -> HydroDatabase:
        """Read a database written by :meth:`to_netcdf`; verifies its checksum.

        Raises:
            HydroDatabaseError: unreadable file, wrong schema or checksum mismatch.
        """
        import xarray as xr

        try:
            with xr.open_dataset(path, engine="netcdf4") as ds:
                ds = ds.load()
        except Exception as err:  # netCDF raises OSError, ValueError, KeyError... for broken files
            raise HydroDatabaseError(f"cannot read hydrodynamic database {str(path)!r}: {err}") from err
        try:
            attrs = dict(ds.attrs)
            if str(attrs.get("schema_version")) != SCHEMA_VERSION:
                raise HydroDatabaseError(
                    f"{str(path)!r} has schema version {attrs.get('schema_version')!r}, expected {SCHEMA_VERSION!r}: rebuild it."
                )
            cplx = {n: _complex(ds[f"{n}_re"].values, ds[f"{n}_im"].values) for n in ("excitation", "froude_krylov", "diffraction")}
            db = cls(
                omega=ds["omega"].values,
                heading=ds["heading"].values,
                body_names=tuple(str(b) for b in ds["body"].values),
                body_positions=ds["body_positions"].values,
                added_mass=ds["added_mass"].values,
                radiation_damping=ds["radiation_damping"].values,
                added_mass_inf=ds["added_mass_inf"].values,
                hydrostatic_stiffness=ds["hydrostatic_stiffness"].values,
                inertia=ds["inertia"].values,
                wavenumber=ds["wavenumber"].values,
                water_depth=float(attrs.pop("water_depth")),
                rho=float(attrs.pop("rho")),
                g=float(attrs.pop("g")),
                mean_drift=ds["mean_drift"].values if "mean_drift" in ds else None,
                mean_drift_total=ds["mean_drift_total"].values if "mean_drift_total" in ds else None,
                attrs={k: v for k, v in attrs.items() if k != "checksum"},
                **cplx,
            )
        except KeyError as err:
            raise HydroDatabaseError(f"hydrodynamic database {str(path)!r} lacks variable {err}: rebuild it.") from err
        if db.checksum() != attrs.get("checksum"):
            raise HydroDatabaseError(
                f"hydrodynamic database {str(path)!r} is corrupted (checksum mismatch): delete it or rebuild it."
            )
        return db


def _complex(re: np.ndarray, im: np.ndarray) -> np.ndarray:
    out = np.empty(re.shape, dtype=complex)
    out.real, out.imag = re, im
    return out


_ARRAY_FIELDS = (
    "omega",
    "heading",
    "body_positions",
    "added_mass",
    "radiation_damping",
    "added_mass_inf",
    "excitation",
    "froude_krylov",
    "diffraction",
    "hydrostatic_stiffness",
    "inertia",
    "wavenumber",
    "mean_drift",
    "mean_drift_total",
)
