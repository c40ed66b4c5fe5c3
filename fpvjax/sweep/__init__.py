"""Parameter sweeps (vmap, chunks, devices, Dask), Monte Carlo over seeds, gradient sensitivities, and design
derivatives checked before a step is taken along them."""

from ._checked import (
    CheckedDerivative as CheckedDerivative,
    checked_derivative as checked_derivative,
    first_order_step as first_order_step,
)
from ._plan import CASE_FIELDS as CASE_FIELDS, SweepPlan as SweepPlan, make_plan as make_plan
from ._results import dataset_runs as dataset_runs
from ._sweep import DEFAULT_MEMORY_BUDGET as DEFAULT_MEMORY_BUDGET, sweep as sweep
from ._sensitivity import Sensitivity as Sensitivity, parse_statistic as parse_statistic, sensitivity as sensitivity
from ._sensitivity import window_statistic as window_statistic
from ._visualization import plot_sweep as plot_sweep
