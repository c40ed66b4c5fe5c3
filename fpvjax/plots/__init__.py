"""Plots of runs and arrays (matplotlib, Agg canvas, never shown): data in, Figure out.

Every function takes data in SI, labels its axes in mm, deg and N, returns the
:class:`matplotlib.figure.Figure`, and saves it atomically when given ``path=``.
"""

from ._common import DISPLAY as DISPLAY, save_figure as save_figure
from ._decay import plot_decay as plot_decay
from ._design import plot_design_statistics as plot_design_statistics
from ._plan import plot_array_plan as plot_array_plan, tension_norm as tension_norm
from ._rao import plot_rao as plot_rao
from ._run import MAIN_MOTIONS as MAIN_MOTIONS, plot_run as plot_run
from ._spectra import plot_spectra as plot_spectra
from ._tension import (
    KIND_COLORS as KIND_COLORS,
    plot_snatch as plot_snatch,
    plot_tension_statistics as plot_tension_statistics,
)
from ._timeseries import plot_time_series as plot_time_series
from ._mode import plot_mode_shape as plot_mode_shape
