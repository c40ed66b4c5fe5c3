"""Measured runs: the :class:`Run` container and its netCDF / CSV files (``shared/spec/measured-data.md``)."""

from ._csv import read_csv as read_csv, write_csv as write_csv
from ._netcdf import (
    read_netcdf as read_netcdf,
    read_run as read_run,
    write_netcdf as write_netcdf,
    write_run as write_run,
)
from ._runs import (
    CHANNEL_PATTERNS as CHANNEL_PATTERNS,
    KINDS as KINDS,
    Run as Run,
    RunError as RunError,
    RunFileError as RunFileError,
    channel_quantity as channel_quantity,
)
from .._units import SI_UNITS as SI_UNITS, UNITS as UNITS, UnitError as UnitError
