"""Where fpvjax keeps what it computes once: ``$FPVJAX_CACHE`` or ``~/.cache/fpvjax``."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """``$FPVJAX_CACHE`` or ``~/.cache/fpvjax``: hydro databases in ``hydro/``, compiled programs in ``jax/``."""
    return Path(os.environ.get("FPVJAX_CACHE", Path.home() / ".cache" / "fpvjax"))
