"""Ready studies: the reference study's programme on the default array."""

from ._reference import reference_study as reference_study
from ._reference import wave_load_comparison as wave_load_comparison
