"""Load cases (the reference study's WR1-WR10 and WIRR1-WIRR3, and user cases in TOML) and Froude scaling of runs."""

from ._cases import (
    CASES as CASES,
    DECAY_DAMPING as DECAY_DAMPING,
    REFERENCE_SCALE as REFERENCE_SCALE,
    CaseError as CaseError,
    LoadCase as LoadCase,
    case_from_dict as case_from_dict,
    case_names as case_names,
    load_case as load_case,
    load_cases as load_cases,
)
from ._scale_run import scale_run as scale_run
from ._hinged_example import (
    corner_anchor_lines as corner_anchor_lines,
    full_scale_pontoon as full_scale_pontoon,
    hinged_array as hinged_array,
    hinged_cases as hinged_cases,
)
