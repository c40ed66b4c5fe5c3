"""Strict JSON values: what ``json.dumps`` writes for fpvjax's outputs (NaN and infinities become null)."""

from __future__ import annotations

import math

import numpy as np


def strict(x):
    """``x`` with dict keys as strings, tuples as lists, NumPy scalars as Python numbers, and every
    non-finite float as None, so that ``json.dumps`` writes standard JSON (no ``NaN`` / ``Infinity``)."""
    if isinstance(x, dict):
        return {str(k): strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [strict(v) for v in x]
    if isinstance(x, np.generic):
        return strict(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
