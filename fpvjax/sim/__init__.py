"""Time-domain simulation with diffrax."""

from ._simulate import (
    Simulation as Simulation,
    SimulationError as SimulationError,
    SolverSettings as SolverSettings,
    simulate as simulate,
    solve as solve,
)
from ._statics import static_equilibrium as static_equilibrium, static_residual as static_residual
