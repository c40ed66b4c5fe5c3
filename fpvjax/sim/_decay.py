"""Free decay of the moored array (or of one float alone, unmoored): simulation and analysis in one call."""

from __future__ import annotations

import numpy as np

from ..array import DOF_NAMES, ArrayDefinition, default_array


def decay_array(array: ArrayDefinition | None = None, *, single: bool = False) -> ArrayDefinition:
    """The array of a decay test: ``array`` itself (moored), or one float of its first type alone, unmoored."""
    from ..array import lattice_array

    array = array or default_array()
    if not single:
        return array
    return lattice_array(1, 1, mooring=False, float_type=array.float_types[0], environment=array.environment)


def free_decay(dof: str, offset: float, *, array: ArrayDefinition | None = None, single: bool = False,
               duration: float = 30.0, params: dict | None = None, model=None, db=None,
               min_amplitude_fraction: float = 2e-3) -> dict:
    """Release every float from ``offset`` [m or rad] in ``dof`` (from the static position) and analyse the decay.

    Args:
        dof: ``surge`` ... ``yaw``.
        single: one float alone, unmoored (heave, roll, pitch decays) instead of the moored array.
        params: model parameters (SI), on top of the reference decay damping for moored surge/sway
            (5e-7 N/(mm/s)^2 = 0.5 N/(m/s)^2 per float, the reference study's).
    Returns:
        dict with ``run`` (the decay run), ``decay`` (:func:`fpvjax.analysis.decay_analysis`), ``fit``
        (linear + quadratic damping, totals over the floats, mass with A_inf; None if not separable),
        ``mass`` and ``parameters``.
    """
    from ..analysis import decay_analysis, fit_linear_quadratic_damping
    from ..cases import DECAY_DAMPING, LoadCase
    from ..model import set_parameters
    from ._run import case_model, run_case

    if dof not in DOF_NAMES:
        raise ValueError(f"dof must be one of {DOF_NAMES}, got {dof!r}.")
    if not (np.isfinite(offset) and offset != 0):
        raise ValueError(f"the decay offset must be a non-zero finite number, got {offset!r}.")
    arr = decay_array(array, single=single)
    values = {f"damping.quadratic.{dof}": DECAY_DAMPING} if (not single and dof in ("surge", "sway")) else {}
    values.update(params or {})
    if model is None:
        model, db = case_model(arr, None, db=db)
    model = set_parameters(model, values)
    if not single and not model.forces:
        raise ValueError(f"array {arr.name!r} has no mooring: use single=True for an unmoored float.")
    j = DOF_NAMES.index(dof)
    q0 = np.zeros((model.n_bodies, 6))
    q0[:, j] = offset
    cr = run_case(LoadCase(f"decay-{dof}", "decay", duration=duration), arr, model=model, db=db, q0=q0,
                  attrs={"dof": dof, "offset": float(offset)})
    t, x = cr.run.channel(f"body1_{dof}")
    decay = decay_analysis(t, x, min_amplitude=min_amplitude_fraction * abs(offset))
    m = np.asarray(model.total_mass_matrix())
    mass = float(m[j::6, j::6].sum())
    try:
        fit = fit_linear_quadratic_damping(decay, mass=mass)
    except ValueError:
        fit = None
    return {"run": cr.run, "decay": decay, "fit": fit, "mass": mass, "parameters": values, "n_floats": model.n_bodies,
            "array": arr}
