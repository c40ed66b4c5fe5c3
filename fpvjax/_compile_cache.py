"""JAX's persistent compilation cache for fpvjax's command line.

Most of a short ``fpvjax`` command's time is XLA compilation: the simulation, its
sensitivities and the many small programs that prepare a model.  XLA keys a compiled
program by its HLO, the compiler options and the jax/jaxlib versions, so a program
compiled once can be read back from disk by every later process
(https://docs.jax.dev/en/latest/persistent_compilation_cache.html); a repeated
``fpvjax simulate`` then starts about twice as fast.

The command line switches it on in ``$FPVJAX_CACHE/jax`` (default ``~/.cache/fpvjax/jax``).
It is left alone when ``jax_compilation_cache_dir`` is already set (for example through
the ``JAX_COMPILATION_CACHE_DIR`` environment variable) and switched off by
``FPVJAX_COMPILATION_CACHE=0``.  The library itself never changes JAX's configuration:
a program that imports fpvjax calls :func:`enable_compilation_cache` itself if it wants it.
"""

from __future__ import annotations

import os
from pathlib import Path

from ._paths import cache_root


def compilation_cache_dir() -> Path:
    """``$FPVJAX_CACHE/jax`` (default ``~/.cache/fpvjax/jax``)."""
    return cache_root() / "jax"


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Switch JAX's persistent compilation cache on in ``path`` (default :func:`compilation_cache_dir`).

    Every compiled program is kept (no minimum compile time: the many small programs that
    prepare a model add up). Returns the directory in use, or None when the cache is
    switched off (``FPVJAX_COMPILATION_CACHE=0``) or cannot be created.
    """
    import jax

    if os.environ.get("FPVJAX_COMPILATION_CACHE", "1").lower() in ("0", "false", "no", "off"):
        return None
    current = jax.config.jax_compilation_cache_dir
    if current:
        return Path(current)
    target = Path(path) if path is not None else compilation_cache_dir()
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home: run without the cache
    jax.config.update("jax_compilation_cache_dir", str(target))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return target
