"""Driving capytaine: radiation and diffraction of a set of floats solved together.

The floats are joined in one capytaine ``Multibody`` (full hydrodynamic
interaction) or solved one at a time.  Results leave this module already converted
to fpvjax's e^{+i omega t} convention (:func:`fpvjax.hydro._convention.from_capytaine`).

Water depth: each frequency is solved at the finite depth of the array unless the
water is deep for that wave (h > lambda / 2, lambda from the finite-depth dispersion
relation), where the infinite-depth Green function is used (identical to within
BEM accuracy there, cheaper, and free of capytaine's deep-water warning).  The
infinite-frequency added mass is always solved with the infinite-depth Green
function (at omega -> infinity every depth is deep).
"""

from __future__ import annotations

import contextlib
import sys

import logging

import numpy as np

from ._convention import from_capytaine

LOG = logging.getLogger(__name__)

_CPT_DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")


def wavenumber(omega, water_depth: float, g: float = 9.81):
    r"""Wavenumber k [rad/m] from the linear dispersion relation
    :math:`\omega^2 = g k \tanh(k h)` (Newton iteration; deep water where h is inf)."""
    omega = np.asarray(omega, dtype=float)
    k = omega**2 / g
    if np.isinf(water_depth):
        return k
    k = np.maximum(k, omega / np.sqrt(g * water_depth))
    k = np.where(k > 0, k, 1.0)  # omega = 0 -> k = 0 (set below); avoid 0/0 in the iteration
    for _ in range(60):
        th = np.tanh(k * water_depth)
        f = g * k * th - omega**2
        df = g * th + g * k * water_depth * (1.0 - th**2)
        k = k - f / df
    return np.where(omega > 0, k, 0.0)


def depth_for(omega: float, water_depth: float, g: float) -> float:
    """The depth handed to capytaine: inf when h > lambda / 2 (deep water), else h."""
    if np.isinf(omega):
        return np.inf
    k = float(wavenumber(omega, water_depth, g))
    return np.inf if water_depth > np.pi / k else water_depth


def _dof_index(body_names: list[str], dof_name: str) -> int:
    body, _, dof = dof_name.partition("__")
    if not dof:  # a single FloatingBody: no prefix
        body, dof = body_names[0], dof_name
    return 6 * body_names.index(body) + _CPT_DOFS.index(dof)


def solve_bodies(
    bodies,
    omegas,
    headings,
    *,
    water_depth: float,
    rho: float = 1000.0,
    g: float = 9.81,
    interaction: bool = True,
    progress: bool = True,
    keep_details: bool = False,
) -> dict:
    """Solve radiation (every DOF) and diffraction (every heading) problems.

    Args:
        bodies: list of capytaine ``FloatingBody`` with the six rigid DOFs each.
        omegas: finite angular frequencies [rad/s], shape (nw,).
        headings: wave directions [rad] (0 = waves travelling +x), shape (nh,).
        water_depth: [m] (np.inf for deep water).
        interaction: join the bodies in one ``Multibody`` (True), or solve each alone
            (False; cross-body coefficients are then zero).
        keep_details: also return capytaine's result objects (for post-processing).

    Returns:
        dict with ``added_mass``, ``radiation_damping`` (nw, n, n), ``added_mass_inf``
        (n, n), ``froude_krylov``, ``diffraction`` (nw, nh, n) complex in fpvjax's
        convention, ``depth_used`` (nw,), and ``results`` if asked.
    """
    import capytaine as cpt
    from capytaine.bem.airy_waves import froude_krylov_force

    names = [b.name for b in bodies]
    n = 6 * len(bodies)
    omegas = np.asarray(omegas, dtype=float)
    headings = np.asarray(headings, dtype=float)
    groups = [cpt.Multibody(bodies)] if interaction and len(bodies) > 1 else list(bodies)

    problems = []
    for grp in groups:
        for w in list(omegas) + [np.inf]:
            depth = depth_for(w, water_depth, g)
            for dof in grp.dofs:
                problems.append(cpt.RadiationProblem(body=grp, radiating_dof=dof, omega=w, water_depth=depth, rho=rho, g=g))
            if np.isfinite(w):
                for beta in headings:
                    problems.append(cpt.DiffractionProblem(body=grp, wave_direction=float(beta), omega=w, water_depth=depth, rho=rho, g=g))

    solver = cpt.BEMSolver()
    # capytaine's progress bar writes to stdout; keep stdout for results (``--json`` prints one object there)
    with contextlib.redirect_stdout(sys.stderr):
        results = solver.solve_all(problems, keep_details=keep_details, progress_bar=progress)

    nw, nh = omegas.size, headings.size
    added_mass = np.zeros((nw, n, n))
    damping = np.zeros((nw, n, n))
    added_mass_inf = np.zeros((n, n))
    fk = np.zeros((nw, nh, n), dtype=complex)
    diff = np.zeros((nw, nh, n), dtype=complex)
    for res in results:
        pb = res.problem
        w = float(pb.omega)
        if isinstance(pb, cpt.RadiationProblem):
            j = _dof_index(names, pb.radiating_dof)
            for dof, val in res.added_mass.items():
                i = _dof_index(names, dof)
                if np.isinf(w):
                    added_mass_inf[i, j] = val
                else:
                    iw = int(np.argmin(np.abs(omegas - w)))
                    added_mass[iw, i, j] = val
                    damping[iw, i, j] = res.radiation_damping[dof]
        else:
            iw = int(np.argmin(np.abs(omegas - w)))
            ih = int(np.argmin(np.abs(headings - float(pb.wave_direction))))
            for dof, val in res.forces.items():
                diff[iw, ih, _dof_index(names, dof)] = val
            for dof, val in froude_krylov_force(pb).items():
                fk[iw, ih, _dof_index(names, dof)] = val
    bad = [v for v in (added_mass, damping, added_mass_inf, fk, diff) if not np.all(np.isfinite(v))]
    if bad:
        raise RuntimeError(
            "capytaine returned non-finite coefficients (a failed BEM problem). "
            "Suggested solution: check the mesh (panel size, no panels above the waterline) and the frequency range."
        )
    out = dict(
        added_mass=added_mass,
        radiation_damping=damping,
        added_mass_inf=added_mass_inf,
        froude_krylov=from_capytaine(fk),
        diffraction=from_capytaine(diff),
        depth_used=np.array([depth_for(w, water_depth, g) for w in omegas]),
    )
    if keep_details:
        out["results"] = results
    return out
