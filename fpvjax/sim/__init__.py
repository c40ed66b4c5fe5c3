"""Time-domain simulation with diffrax."""

from ._simulate import (
    Simulation as Simulation,
    SimulationError as SimulationError,
    SolverSettings as SolverSettings,
    simulate as simulate,
    solve as solve,
)
