"""The record a learned correction returns (:func:`fpvjax.discover.learned_correction`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

__all__ = ["LearnedResult"]


@dataclass
class LearnedResult:
    heldout_error_before: float
    heldout_error_after: float
    training_loss: list
    validation_loss: list
    library_r2: float
    full_r2: float
    terms: dict
    named: str | None
    summary: str
    noise_floor: float = math.nan
    gap_closed: float = 0.0
    generic_terms: list = field(default_factory=list)
    library_terms: dict = field(default_factory=dict)
    stopped: str = ""
    rope_terms: list = field(default_factory=list)
    primary: str = "floats"
    part_gap: dict = field(default_factory=dict)
    description: dict = field(default_factory=dict)
    direct_terms: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}
