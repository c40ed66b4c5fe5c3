"""Calibration by autodiff: fit named model leaves to measured runs, with standard errors.

* :func:`synthesize` - a synthetic tank run (truth simulated, then sampled and degraded);
* :func:`calibrate` - fit parameters by name to one or many runs (Levenberg-Marquardt,
  Gauss-Newton, Adam, L-BFGS) with a fitted time offset per run, standard errors,
  correlations and identifiability warnings;
* :func:`bootstrap` - residual-bootstrap standard errors of a finished fit (refits batched with vmap);
* :class:`CalibrationProblem` - the residuals, Jacobian and gradient behind it, for
  custom optimisers and benchmarks.
"""

from ._calibrate import calibrate as calibrate
from ._problem import (
    CALIBRATION_SETTINGS as CALIBRATION_SETTINGS,
    LOSSES as LOSSES,
    SMOOTH_LOAD_SETTINGS as SMOOTH_LOAD_SETTINGS,
    CalibrationProblem as CalibrationProblem,
    calibration_settings as calibration_settings,
)
from ._optimise import METHODS as METHODS
from ._result import CalibrationResult as CalibrationResult
from ._synth import (
    DEFAULT_TENSION_RESOLUTION as DEFAULT_TENSION_RESOLUTION,
    SynthesisError as SynthesisError,
    TRUTH_SETTINGS as TRUTH_SETTINGS,
    decay_case as decay_case,
    synthesize as synthesize,
)
from ..fit import CalibrationError as CalibrationError, FitParameter as FitParameter
from ._bootstrap import bootstrap as bootstrap
