"""Time-domain simulation with diffrax."""

from ._simulate import (
    Simulation as Simulation,
    SimulationError as SimulationError,
    SolverSettings as SolverSettings,
    simulate as simulate,
    solve as solve,
    solve_ensemble as solve_ensemble,
)
from ._statics import static_equilibrium as static_equilibrium, static_residual as static_residual
from ._run import (
    CaseRun as CaseRun,
    case_model as case_model,
    environment_elements as environment_elements,
    run_case as run_case,
    simulation_to_run as simulation_to_run,
)
from ._pure import (channels as channels, check_result as check_result, default_max_steps as default_max_steps,
                    ensemble_channels as ensemble_channels)
from ._statics import static_solve as static_solve, static_state as static_state
from ..model import force_elements as force_elements  # defined with assemble; kept here for fpvjax.sim callers
from ._modal import Mode as Mode, modal_analysis as modal_analysis, stiffness_matrix as stiffness_matrix
from ._decay import free_decay as free_decay
from ._line import LineSimulation as LineSimulation, SinusoidalMotion as SinusoidalMotion, line_solve as line_solve, simulate_line as simulate_line
from ._rosenbrock import (AbstractLinearisation as AbstractLinearisation, DenseLinearisation as DenseLinearisation,
                          RosenbrockW as RosenbrockW)
from ._linearise import ModelLinearisation as ModelLinearisation
