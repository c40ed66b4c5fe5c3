"""Post-processing of measured and simulated records: plain NumPy/SciPy on plain arrays
(and, for the comparison of two runs, on :class:`fpvjax.io.Run`).

Time in s, signals in SI units. No JAX here: these run on test data and on simulation
output alike, after the simulation (Dirlik's spectral fatigue and the periodogram are
plain arithmetic, so they also run on JAX arrays, for gradients).
"""

from ._compare import (
    compare_runs as compare_runs,
    time_lag as time_lag,
)
from ._decay import (
    decay_analysis as decay_analysis,
    fit_linear_quadratic_damping as fit_linear_quadratic_damping,
)
from ._design import (
    LOAD_SUFFIXES as LOAD_SUFFIXES,
    design_statistics as design_statistics,
    run_design_statistics as run_design_statistics,
)
from ._extremes import (
    gumbel_mpm as gumbel_mpm,
    most_probable_maximum as most_probable_maximum,
    pot_weibull_mpm as pot_weibull_mpm,
    rayleigh_mpm as rayleigh_mpm,
    rice_mpm as rice_mpm,
)
from ._fatigue import (
    contact_events as contact_events,
    damage_equivalent_load as damage_equivalent_load,
    dirlik_del as dirlik_del,
    periodogram as periodogram,
    rainflow_cycles as rainflow_cycles,
    spectral_moments as spectral_moments,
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
