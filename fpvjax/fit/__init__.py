"""The fitting kernel shared by :mod:`fpvjax.calibrate` and :mod:`fpvjax.discover` (semi-public).

As ``equinox.internal`` serves equinox's sibling libraries, this namespace is what the two
fitting subpackages share instead of importing each other's private modules.  It is stable
enough for them and for custom optimisers, but not part of the user API:

* transforms - :class:`FitParameter` (one fitted leaf: log, linear or bounded transform) and
  :class:`ParameterMap` (their traceable form), :func:`make_fit_parameters`,
  ``TIME_OFFSET_SCALE``;
* the residual kernel - :class:`RunKernel` (one run ready for a compiled residual) and the pure
  functions on it: :func:`simulate`, :func:`predict`, :func:`residual`, :func:`best_offset`
  (variable projection of the time offset), :func:`sensitivity` (forward mode),
  :func:`residual_jacobian`, with :func:`stack_runs` / :func:`map_runs` to batch runs;
* the optimiser - :func:`levenberg_marquardt` (offset profiling, step extension, Broyden
  updates) and its :class:`Outcome`;
* uncertainty - :func:`covariance` (Newey-West sandwich, identifiability warnings).
"""

from ._kernel import (
    DEFAULT_GRID_RATE as DEFAULT_GRID_RATE,
    RunKernel as RunKernel,
    best_offset as best_offset,
    catmull_rom as catmull_rom,
    columns as columns,
    map_runs as map_runs,
    predict as predict,
    realised_model as realised_model,
    residual as residual,
    residual_jacobian as residual_jacobian,
    sensitivity as sensitivity,
    simulate as simulate,
    stack_runs as stack_runs,
    stream_residuals as stream_residuals,
)
from ._lm import gauss_newton_report as gauss_newton_report, levenberg_marquardt as levenberg_marquardt, projected as projected
from ._outcome import Outcome as Outcome, Progress as Progress, history_entry as history_entry, start_failed as start_failed
from ._transforms import (
    TIME_OFFSET_SCALE as TIME_OFFSET_SCALE,
    TRANSFORMS as TRANSFORMS,
    CalibrationError as CalibrationError,
    FitParameter as FitParameter,
    ParameterMap as ParameterMap,
    make_fit_parameters as make_fit_parameters,
)
from ._uncertainty import CORR_LIMIT as CORR_LIMIT, COND_LIMIT as COND_LIMIT, covariance as covariance, lag_window as lag_window
