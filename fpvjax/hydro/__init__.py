"""Hydrodynamic database: capytaine on the host side, NumPy arrays out."""

from ._bem import solve_bodies as solve_bodies, wavenumber as wavenumber
from ._build import (
    DEFAULT_HEADINGS_DEG as DEFAULT_HEADINGS_DEG,
    HydroSettings as HydroSettings,
    cache_dir as cache_dir,
    cache_key as cache_key,
    compute_database as compute_database,
    default_omegas as default_omegas,
    load_database as load_database,
    rigid_body_inertia as rigid_body_inertia,
    shipped_database as shipped_database,
    hydrostatic_stiffness as hydrostatic_stiffness,
)
from ._convention import PHASE_CONVENTION as PHASE_CONVENTION, from_capytaine as from_capytaine
from ._database import HydroDatabase as HydroDatabase, HydroDatabaseError as HydroDatabaseError
from ._neighbourhood import (
    cluster_array as cluster_array,
    expand_cluster as expand_cluster,
    lattice_of as lattice_of,
    neighbourhood_pieces as neighbourhood_pieces,
    position_classes as position_classes,
)
from ._pieces import radiation_pieces as radiation_pieces
from ._mesh import first_irregular_frequency as first_irregular_frequency, float_body as float_body
from ._rao import body_rao as body_rao, response_amplitude_operator as response_amplitude_operator
