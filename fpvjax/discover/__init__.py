"""The discrepancy workflow: find what the model is missing, name it, add it, show the gap shrink."""

from ._drive import WaveDrive as WaveDrive, bind_drive as bind_drive, case_drive as case_drive
from ._library import (
    EFFECTS as EFFECTS,
    EffectError as EffectError,
    EffectSpec as EffectSpec,
    apply_model_changes as apply_model_changes,
    effect_spec as effect_spec,
    effect_table as effect_table,
    make_effect as make_effect,
    parse_effect as parse_effect,
    truth_model as truth_model,
)
from ._library import synthetic_run as synthetic_run
from ._problem import DiscoveryProblem as DiscoveryProblem, informative_channels as informative_channels
from ._eliminate import Drop as Drop
from ._workflow import DiscoveryResult as DiscoveryResult, Score as Score, Step as Step, discover as discover, per_case_baseline as per_case_baseline
from ._report import write_report as write_report
from ._learned import LearnedForce as LearnedForce, learned_correction as learned_correction, learned_force as learned_force, stlsq as stlsq
