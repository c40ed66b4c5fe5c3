"""The one boundary from the host world to JAX: array definition + database -> :class:`Model`.

Like MJX's ``put_model``: everything below this step is a pytree of arrays; no
capytaine, xarray or file access happens inside the JAX kernels.
"""

from __future__ import annotations

import dataclasses
import hashlib
from importlib import resources
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..array import ArrayDefinition, default_array
from ..hydro import HydroDatabase, cache_dir, load_database, radiation_pieces
from ._anchored import anchored_mooring
from ._connect import connectors_from_array
from ._fit_io import load_fit, save_fit
from ._model import Model, Radiation
from ._mooring_lm import mooring_from_array
from ._mooring_qs import quasi_static_mooring
from ._piece_fit import piece_fits
from ._piece_radiation import piece_radiation
from ._radiation import RadiationFit, fit_radiation, real_modal_form
from ._ropes import ropes_from_array

SHIPPED_FIT = "upm_3x2_radiation.npz"
#: ``assemble(..., radiation=...)``: one fit of the whole coupled kernel, or one per float's column.
RADIATION_STRUCTURES = ("dense", "per-float")
_MEMORY_CACHE: dict[str, RadiationFit] = {}
#: ``assemble(..., mooring=...)``: how the array's mooring lines are modelled (see :func:`force_elements`).
MOORING_MODELS = ("quasi-static", "lumped", "auto")
#: The one mooring default of the package (``assemble``, ``run_case``, calibration, sweeps and the CLI).
DEFAULT_MOORING = "quasi-static"


def _fit_key(db: HydroDatabase, tolerance: float) -> str:
    # the tag names the fitting algorithm: change it whenever fit_radiation changes
    return hashlib.sha256(f"{db.checksum()}|{tolerance}|v3-passive".encode()).hexdigest()[:24]


def radiation_fit(db: HydroDatabase, *, tolerance: float = 0.03) -> RadiationFit:
    """The radiation state-space fit of ``db``: from memory, the shipped file, the cache, or fitted."""
    key = _fit_key(db, tolerance)
    if key in _MEMORY_CACHE:
        return _MEMORY_CACHE[key]
    shipped = Path(str(resources.files("fpvjax.data").joinpath(SHIPPED_FIT)))
    cached = cache_dir().parent / "radiation" / f"{key}.npz"
    fit = None
    for path in (shipped, cached):
        if path.exists():
            fit = load_fit(path, key)
            if fit is not None:
                break
    if fit is None:
        fit = fit_radiation(db.omega, db.added_mass, db.radiation_damping, db.added_mass_inf, tolerance=tolerance)
        save_fit(fit, cached, key)
    _MEMORY_CACHE[key] = fit
    return fit


def _radiation_module(fit: RadiationFit) -> Radiation:
    sigma, omega, real, b, c = real_modal_form(fit.a, fit.b, fit.c)
    f64 = lambda x: jnp.asarray(np.asarray(x, dtype=float))  # noqa: E731
    return Radiation(pair_sigma=f64(sigma), pair_omega=f64(omega), real_poles=f64(real), b=f64(b), c=f64(c))


def _check_mooring(mooring: str) -> None:
    if mooring not in MOORING_MODELS:
        raise ValueError(f"mooring = {mooring!r} is unknown. Suggested solution: use one of {MOORING_MODELS}.")


def force_elements(array: ArrayDefinition, *, mooring: str = DEFAULT_MOORING) -> tuple:
    """The force elements ``array`` defines: its connecting ropes, its mooring lines, its anchored lines
    (``anchors``), then its hinges, links and fenders.

    ``mooring``: ``"quasi-static"`` (massless straight line in series with its spring),
    ``"lumped"`` (lumped-mass lines), or ``"auto"`` (each line as its definition's
    ``model`` field says; quasi-static lines then carry their catenary sag).
    """
    _check_mooring(mooring)
    elements = [ropes_from_array(array)] if array.ropes else []
    if array.mooring_lines:
        if mooring == "quasi-static":
            elements.append(quasi_static_mooring(array))
        else:
            elements.extend(mooring_from_array(array, model=None if mooring == "auto" else mooring))
    if array.anchor_lines:  # anchored catenaries with seabed contact
        elements.append(anchored_mooring(array, [dataclasses.asdict(a) for a in array.anchor_lines]))
    elements.extend(connectors_from_array(array))  # hinges, links, fenders
    return tuple(elements)


def assemble(
    array: ArrayDefinition | None = None,
    db: HydroDatabase | None = None,
    *,
    fit: RadiationFit | None = None,
    fit_tolerance: float = 0.03,
    damping_linear=None,
    damping_quadratic=None,
    forces: tuple | None = None,
    extra_forces: tuple = (),
    mooring: str = DEFAULT_MOORING,
    radiation: str = "dense",
) -> Model:
    """Build the whole JAX model of ``array`` (default: the reference 3x2) from its database:
    floats, radiation memory, connectors and mooring.

    Args:
        array: the array definition.
        db: its hydrodynamic database (default: loaded for ``array``).
        fit: a radiation fit (default: fitted/cached for ``db``; ``radiation="dense"`` only).
        damping_linear, damping_quadratic: (nb, 6) other damping (default zero).
        forces: the force elements (default: the array's own, :func:`force_elements`;
            ``()`` for the floats alone).
        extra_forces: elements added after ``forces`` (e.g. discovered effects).
        mooring: the mooring line model of the default ``forces`` (:data:`MOORING_MODELS`).
        radiation: ``"dense"`` (one state-space fit of the whole coupled kernel) or
            ``"per-float"`` (the kernel as a sum of small passive pieces: each float
            alone for an ``interaction="none"`` database, rectangles of neighbours for
            ``"neighbourhood"``; :class:`~fpvjax.model.PieceRadiation`, identical pieces
            fitted once).  ``"per-float"`` also uses 6x6 float blocks of the mass matrix
            and the hydrostatic stiffness where they have no cross-float terms, so the
            right-hand side of an ``interaction="none"`` array costs O(floats).
    """
    if radiation not in RADIATION_STRUCTURES:
        raise ValueError(f"radiation = {radiation!r} is unknown. Suggested solution: use one of {RADIATION_STRUCTURES}.")
    if radiation != "dense" and fit is not None:
        raise ValueError("fit= is a fit of the whole kernel, used by radiation='dense' only. "
                         "Suggested solution: drop fit=, or assemble with radiation='dense'.")
    _check_mooring(mooring)
    array = array or default_array()
    forces = (force_elements(array, mooring=mooring) if forces is None else tuple(forces)) + tuple(extra_forces)
    db = db if db is not None else load_database(array)
    if tuple(db.body_names) != array.float_names:
        raise ValueError(
            f"the hydrodynamic database is for floats {list(db.body_names)}, the array has {list(array.float_names)}. "
            "Suggested solution: build the database for this array (fpvjax hydro build --array FILE)."
        )
    nb = array.n_floats
    if radiation == "dense":
        memory = _radiation_module(fit or radiation_fit(db, tolerance=fit_tolerance))
        block_mass = block_stiffness = False
    else:
        pieces = radiation_pieces(array, db)
        memory = piece_radiation([m for m, _, _ in pieces], piece_fits(db.omega, pieces, tolerance=fit_tolerance))
        block_mass, block_stiffness = (not _cross_float_terms(x, nb) for x in (db.added_mass_inf, db.hydrostatic_stiffness))
    types = [array.type_of(i) for i in range(nb)]
    f64 = lambda x: jnp.asarray(np.asarray(x, dtype=float))  # noqa: E731
    return Model(
        body_names=array.float_names,
        body_position=f64([[f.x, f.y, 0.0] for f in array.floats]),
        body_mass=f64([t.mass for t in types]),
        body_com=f64([t.center_of_mass for t in types]),
        body_inertia=f64([t.inertia for t in types]),
        added_mass_inf=f64(db.added_mass_inf),
        added_mass_scale=f64(1.0),
        hydrostatic_stiffness=f64(db.hydrostatic_stiffness),
        radiation=memory,
        damping_linear=f64(np.zeros((nb, 6)) if damping_linear is None else damping_linear),
        damping_quadratic=f64(np.zeros((nb, 6)) if damping_quadratic is None else damping_quadratic),
        forces=forces,
        rho=f64(array.environment.rho),
        g=f64(array.environment.g),
        block_mass=block_mass,
        block_stiffness=block_stiffness,
    )


def _cross_float_terms(matrix, nb: int) -> bool:
    """Whether a (6 nb, 6 nb) matrix has a nonzero entry outside its 6x6 float blocks."""
    x = np.asarray(matrix).reshape(nb, 6, nb, 6).copy()
    x[np.arange(nb), :, np.arange(nb), :] = 0.0
    return bool(np.any(x != 0.0))
