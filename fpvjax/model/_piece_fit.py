r"""Radiation memory fitted piece by piece, for large arrays (host side).

A database whose floats couple only to their neighbours (``interaction = "none"``
or ``"neighbourhood"``) has a memory part that is a sum of small square pieces,
:math:`K(i\omega) = \sum_P E_P K_P(i\omega) E_P^T` (:func:`fpvjax.hydro.radiation_pieces`:
one float each for ``"none"``, rectangles of up to :math:`(R+1)^2` floats for
``"neighbourhood"``).  Each piece is fitted by :func:`fpvjax.model.fit_radiation` as
it fits a whole kernel (ERA, stable poles, least squares on the band, passivity
enforced to 3 omega_max), so every piece is passive and so is their sum: passivity
of the whole model is a property of its parts, and an array of any size is as
stable as its pieces.  Identical pieces (every float of ``"none"``, every piece of one
position class) are fitted once; fits are cached in memory and under
``cache_dir()/../radiation`` by a hash of the piece's data.
"""

from __future__ import annotations

import hashlib
import logging

import numpy as np

from ..hydro import cache_dir
from ._fit_io import load_fit, save_fit
from ._radiation import RadiationFit, fit_radiation

LOG = logging.getLogger(__name__)

_TAG = "v1-piece"
_MEMORY_CACHE: dict[str, RadiationFit] = {}


def _piece_key(omega, damping, added_mass_minus_inf, tolerance) -> str:
    h = hashlib.sha256()
    for x in (omega, damping, added_mass_minus_inf):
        h.update(np.ascontiguousarray(np.asarray(x, dtype=float) + 0.0).tobytes())
        h.update(str(np.shape(x)).encode())
    h.update(f"{tolerance}|{_TAG}".encode())
    return h.hexdigest()[:24]


def fit_piece(omega, damping, added_mass_minus_inf, *, tolerance: float = 0.03) -> RadiationFit:
    """The (cached) passive fit of one piece: B and A - A_inf of shape (nw, 6 s, 6 s)."""
    key = _piece_key(omega, damping, added_mass_minus_inf, tolerance)
    fit = _MEMORY_CACHE.get(key)
    if fit is None:
        path = cache_dir().parent / "radiation" / f"{key}.npz"
        fit = load_fit(path, key) if path.exists() else None
        if fit is None:
            n = damping.shape[-1]
            fit = fit_radiation(omega, added_mass_minus_inf, damping, np.zeros((n, n)), tolerance=tolerance)
            save_fit(fit, path, key)
        _MEMORY_CACHE[key] = fit
    return fit


def piece_fits(omega, pieces, *, tolerance: float = 0.03) -> list[RadiationFit]:
    """One fit per piece ``(members, damping, added_mass_minus_inf)`` (identical pieces share one)."""
    return [fit_piece(omega, b, a, tolerance=tolerance) for _, b, a in pieces]


def assembled_transfer(members, fits, omega, n_bodies: int) -> np.ndarray:
    """The whole (nw, 6 nb, 6 nb) fitted kernel K(i omega) = sum of the pieces' (dense; for checks)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    out = np.zeros((omega.size, 6 * n_bodies, 6 * n_bodies), dtype=complex)
    cache: dict[int, np.ndarray] = {}
    for mem, fit in zip(members, fits):
        if id(fit) not in cache:
            cache[id(fit)] = fit.transfer(omega)
        dof = (6 * np.asarray(mem)[:, None] + np.arange(6)[None, :]).reshape(-1)
        out[:, dof[:, None], dof[None, :]] += cache[id(fit)]
    return out


def dof_scale(radiation_damping) -> np.ndarray:
    """(6 nb,) DOF scales 1 / sqrt(max_omega B_ii), as the fits weigh DOFs."""
    diag = np.abs(np.diagonal(radiation_damping, axis1=1, axis2=2)).max(axis=0)
    return 1.0 / np.sqrt(np.maximum(diag, 1e-30))


def passivity_margin(kernel, scale=None) -> float:
    """Smallest eigenvalue of the Hermitian part of K(i omega) (nw, n, n) over its frequencies,
    relative to the largest, DOFs scaled by ``scale`` (>= 0: passive on that grid)."""
    k = np.asarray(kernel)
    if scale is not None:
        k = k * (scale[:, None] * scale[None, :])[None]
    lam = np.linalg.eigvalsh(0.5 * (k + np.conj(np.swapaxes(k, 1, 2))))
    return float(lam.min() / lam.max())
