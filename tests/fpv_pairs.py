"""Two floats of the shipped 3x2 database as a 2x1 pair (helpers of the tests/test_fpv_*.py files).

Floats body1 and body4 of the 3x2 are neighbours along x; their 12-DOF block of the database
(A_inf, hydrostatics, excitation at heading 0, with the coupling between them) is the pair's.
``NO_MEMORY`` is a radiation fit of zero output, so the linear hydrodynamics are M + A_inf and C.
"""

import dataclasses

import numpy as np

from fpvjax.array import lattice_array
from fpvjax.model import RadiationFit, assemble, connectors_from_array


def pair_db(db):
    """The 12-DOF database of floats body1 and body4 of the 3x2 (renamed body1, body2, centred at y = 0)."""
    idx = np.r_[0:6, 18:24]
    def sub2(x):
        return None if x is None else x[..., idx[:, None], idx[None, :]]
    return dataclasses.replace(
        db, body_names=("body1", "body2"), body_positions=np.array([[-0.0475, 0.0], [0.0475, 0.0]]),
        added_mass=sub2(db.added_mass), radiation_damping=sub2(db.radiation_damping),
        added_mass_inf=sub2(db.added_mass_inf), hydrostatic_stiffness=sub2(db.hydrostatic_stiffness),
        inertia=sub2(db.inertia), excitation=db.excitation[..., idx], froude_krylov=db.froude_krylov[..., idx],
        diffraction=db.diffraction[..., idx], mean_drift=None, mean_drift_total=None)


NO_MEMORY = RadiationFit(a=np.array([[-1.0]]), b=np.zeros((1, 12)), c=np.zeros((12, 1)), order=1, error_damping=0.0,
                         error_added_mass=0.0, max_real_pole=-1.0, passivity_margin=0.0, data_passivity_margin=0.0)


def pair(db, *connectors, forces=()):
    arr = lattice_array(2, 1, mooring=False, connectors="ropes")
    arr = dataclasses.replace(arr, ropes=(), connectors=tuple(connectors))
    return arr, assemble(arr, pair_db(db), fit=NO_MEMORY, forces=connectors_from_array(arr) + tuple(forces))


