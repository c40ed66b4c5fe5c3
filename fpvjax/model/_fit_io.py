"""A :class:`~fpvjax.model.RadiationFit` on disk (``.npz``), keyed by a hash of the data it fits.

Used by the whole-kernel fit cache of :func:`fpvjax.model.radiation_fit` and by the
per-piece fits of large arrays (:mod:`fpvjax.model._piece_fit`).  A file whose key
differs (other data, other fitting algorithm) or that cannot be read is ignored, so
the caller fits again.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ._radiation import RadiationFit

LOG = logging.getLogger(__name__)


def save_fit(fit: RadiationFit, path: Path, key: str) -> None:
    """Write ``fit`` with its ``key`` to ``path`` (atomically: a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    summary = fit.summary()
    np.savez(tmp, a=fit.a, b=fit.b, c=fit.c, key=key, **{k: np.asarray(v) for k, v in summary.items()})
    tmp.replace(path)


def load_fit(path: Path, key: str) -> RadiationFit | None:
    """The fit stored at ``path`` under ``key``; None if the key differs or the file is unreadable (logged)."""
    try:
        with np.load(path) as f:
            if str(f["key"]) != key:
                return None
            return RadiationFit(
                a=f["a"], b=f["b"], c=f["c"], order=int(f["order"]),
                error_damping=float(f["error_damping"]), error_added_mass=float(f["error_added_mass"]),
                max_real_pole=float(f["max_real_pole"]), passivity_margin=float(f["passivity_margin"]),
                data_passivity_margin=float(f["data_passivity_margin"]),
            )
    except (OSError, KeyError, ValueError) as err:
        LOG.warning("radiation fit cache %s unreadable (%s); refitting", path, err)
        return None
