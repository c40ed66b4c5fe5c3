"""Post-processing of measured and simulated records: plain NumPy/SciPy on plain arrays
(and, for the comparison of two runs, on :class:`fpvjax.io.Run`).

Time in s, signals in SI units. No JAX here: these run on test data and on simulation
output alike, after the simulation.
"""

from ._compare import (
    compare_runs as compare_runs,
    time_lag as time_lag,
)
from ._decay import (
    decay_analysis as decay_analysis,
    fit_linear_quadratic_damping as fit_linear_quadratic_damping,
)
from ._harmonic import (
    first_harmonic as first_harmonic,
    rao_curve as rao_curve,
    rao_from_regular as rao_from_regular,
)
from ._scaling import (
    FROUDE_EXPONENTS as FROUDE_EXPONENTS,
    froude_factor as froude_factor,
    froude_scale as froude_scale,
)
from ._snatch import (
    SnatchEvent as SnatchEvent,
    detect_snatch as detect_snatch,
    snatch_summary as snatch_summary,
)
from ._spectra import (
    PARZEN_BANDWIDTH_LAG as PARZEN_BANDWIDTH_LAG,
    cross_spectrum as cross_spectrum,
    parzen_lag_window as parzen_lag_window,
    parzen_spectrum as parzen_spectrum,
    spectral_moment as spectral_moment,
    transfer_function as transfer_function,
    welch_spectrum as welch_spectrum,
)
from ._stats import (
    positive_peaks as positive_peaks,
    statistics as statistics,
)
from ._summary import channel_summary as channel_summary, run_summary as run_summary
