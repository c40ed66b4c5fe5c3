"""Ready studies: the reference study's programme on the default array."""

from ._reference import reference_study as reference_study
