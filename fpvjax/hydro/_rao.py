"""Frequency-domain response (RAOs) from a hydrodynamic database."""

from __future__ import annotations

import numpy as np

from ._database import HydroDatabase


def response_amplitude_operator(
    db: HydroDatabase,
    omega,
    heading_deg: float,
    *,
    extra_damping: np.ndarray | None = None,
    extra_stiffness: np.ndarray | None = None,
    extra_mass: np.ndarray | None = None,
) -> np.ndarray:
    r"""Complex motion RAOs of every DOF, shape (n_omega, 6 nb).

    Solves :math:`[-\omega^2 (M + A(\omega)) + i\omega (B(\omega) + B_e) + C + K_e] X = F(\omega)`
    in the e^{+i omega t} convention: translations in m/m, rotations in rad/m,
    phases relative to a wave crest at the array origin.  Coefficients are
    interpolated linearly in omega; omega outside the database is refused.

    Args:
        omega: angular frequencies [rad/s].
        heading_deg: a heading of the database [deg].
        extra_damping, extra_stiffness, extra_mass: (6nb, 6nb) additions
            (e.g. linearised other damping, a weak horizontal spring, mooring stiffness).
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    a = db.interp("added_mass", omega)
    b = db.interp("radiation_damping", omega)
    f = db.excitation_at(omega, heading_deg)
    n = db.n_dofs
    m = db.inertia + (extra_mass if extra_mass is not None else 0.0)
    c = db.hydrostatic_stiffness + (extra_stiffness if extra_stiffness is not None else 0.0)
    be = extra_damping if extra_damping is not None else np.zeros((n, n))
    out = np.empty((omega.size, n), dtype=complex)
    for i, w in enumerate(omega):
        z = -(w**2) * (m + a[i]) + 1j * w * (b[i] + be) + c
        out[i] = np.linalg.solve(z, f[i])
    return out


def body_rao(db: HydroDatabase, body: int, heading_deg: float, periods, **kwargs) -> dict:
    """RAO of float ``body`` (1-based, as in the CLI) at ``periods`` [s], per DOF name.

    Returns ``{"surge": complex array, ...}``.
    """
    from ..array import DOF_NAMES

    if not 1 <= body <= db.n_bodies:
        raise ValueError(f"body {body} does not exist: the database has floats 1 to {db.n_bodies}.")
    omega = 2.0 * np.pi / np.asarray(periods, dtype=float)
    x = response_amplitude_operator(db, omega, heading_deg, **kwargs)
    s = 6 * (body - 1)
    return {name: x[:, s + j] for j, name in enumerate(DOF_NAMES)}
