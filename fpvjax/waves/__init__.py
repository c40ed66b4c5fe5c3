"""Waves: spectra, regular/irregular/measured descriptions and their loads on the floats."""

from ._spectra import jonswap as jonswap, pierson_moskowitz as pierson_moskowitz, spectral_moment as spectral_moment
from ._waves import (
    IrregularWave as IrregularWave,
    MeasuredWave as MeasuredWave,
    RegularWave as RegularWave,
    WaveError as WaveError,
    check_steepness as check_steepness,
    irregular_components as irregular_components,
    wave_load as wave_load,
)
from ._wind import (
    WIND_SPECTRA as WIND_SPECTRA,
    Current as Current,
    Wind as Wind,
    kaimal_spectrum as kaimal_spectrum,
    npd_spectrum as npd_spectrum,
)
