"""The JAX time-domain model: assembly, equations of motion, force elements, parameters."""

from ._assemble import (DEFAULT_MOORING as DEFAULT_MOORING, MOORING_MODELS as MOORING_MODELS, assemble as assemble,
                        force_elements as force_elements, radiation_fit as radiation_fit)
from ._excitation import HarmonicLoad as HarmonicLoad, SampledLoad as SampledLoad, ramp as ramp
from ._forces import ForceElement as ForceElement, Param as Param
from ._kinematics import (float_loads as float_loads, float_points as float_points, point_kinematics as point_kinematics,
                          point_load as point_load, rotation_matrix as rotation_matrix, safe_norm as safe_norm)
from ._model import Model as Model, Radiation as Radiation, State as State
from ._params import (
    ParameterError as ParameterError,
    get_parameter as get_parameter,
    model_parameters as model_parameters,
    parameter_table as parameter_table,
    set_parameters as set_parameters,
)
from ._radiation import RadiationFit as RadiationFit, fit_radiation as fit_radiation
from ._piece_radiation import PieceRadiation as PieceRadiation, piece_radiation as piece_radiation
from ._piece_fit import piece_fits as piece_fits
from ._ropes import Ropes as Ropes, ropes_from_array as ropes_from_array
from ._smooth import smooth_ramp as smooth_ramp
from ._spring import DofSpring as DofSpring, dof_spring as dof_spring
from ._mooring_qs import QuasiStaticMooring as QuasiStaticMooring, quasi_static_mooring as quasi_static_mooring
from .._units import UnitError as UnitError, parse_quantity as parse_quantity, unit_factor as unit_factor
from ._catenary import solve_catenary as solve_catenary
from ._line import LumpedLine as LumpedLine, line_dynamics as line_dynamics, make_line as make_line, static_shape as static_shape
from ._mooring_lm import (
    LineState as LineState,
    LumpedMassMooring as LumpedMassMooring,
    line_from_definition as line_from_definition,
    lumped_mass_mooring as lumped_mass_mooring,
    mooring_from_array as mooring_from_array,
)
from ._nonlinear_wave import IncidentWave as IncidentWave, incident_wave as incident_wave
from ._nonlinear_box import BoxSurfaces as BoxSurfaces, Resolution as Resolution, box_surfaces as box_surfaces
from ._diffraction_phase import (
    DiffractionPhase as DiffractionPhase,
    diffraction_components as diffraction_components,
    diffraction_phase as diffraction_phase,
)
from ._nonlinear_loads import (
    WAVE_LOADS as WAVE_LOADS,
    WaveField as WaveField,
    bind_wave_field as bind_wave_field,
    NonlinearPressure as NonlinearPressure,
    SplashDrag as SplashDrag,
    incident_components as incident_components,
    nonlinear_pressure as nonlinear_pressure,
    splash_drag as splash_drag,
    warn_wetting as warn_wetting,
    wave_load_elements as wave_load_elements,
)
from ._joint import Joints as Joints
from ._hinge import Hinges as Hinges, hinges_from_array as hinges_from_array
from ._link import Links as Links, links_from_array as links_from_array
from ._fender import Fenders as Fenders, fenders_from_array as fenders_from_array
from ._connect import connectors_from_array as connectors_from_array
from ._wind import PanelWind as PanelWind, panel_wind as panel_wind
from ._current import CurrentDrag as CurrentDrag, current_drag as current_drag
from ._anchored import (AnchoredMooring as AnchoredMooring, anchored_mooring as anchored_mooring,
                        solve_anchored_catenary as solve_anchored_catenary)
