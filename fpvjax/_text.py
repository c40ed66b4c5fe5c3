"""Numbers in messages written as Python writes plain numbers.

NumPy 2 writes a scalar's repr as ``np.float64(0.05)``, so a list of NumPy scalars,
an ``{x!r}`` of one, or a JAX array in an error message reads ``[np.float64(0.05)]``
or ``Array(0.05, dtype=float64)``.  :func:`plain_text` writes ``0.05`` and ``[0.05]``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def _python(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, (str, bytes, bool, int, float, complex)) or x is None:
        return x
    if isinstance(x, Mapping):
        return {_python(k): _python(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(_python(v) for v in x) if type(x) in (list, tuple) else [_python(v) for v in x]
    if hasattr(x, "__array__"):  # NumPy and JAX arrays
        return np.asarray(x).tolist()
    return x


def plain_text(x) -> str:
    """``x`` for a message: NumPy/JAX scalars and arrays as Python numbers and lists, strings quoted
    (as ``repr`` of the same value in plain Python types: ``0.05``, ``[0.05, 0.1]``, ``(5.0, 25.0)``)."""
    return repr(_python(x))
