"""Execute the example notebooks once and keep the executed copies for the docs.

The test suite (``tests/test_notebooks.py``) executes every ``notebooks/*.ipynb`` with quick
settings (``FPVJAX_NOTEBOOK_QUICK=1``); the notebooks' own assert cells are the checks. Each
executed copy is written to :func:`executed_dir` with a fingerprint of the notebook and of
the ``fpvjax`` sources in its metadata. The docs build (``docs/_hooks/fpvjax_docs.py``)
renders a copy whose fingerprint still matches and executes the notebook itself only when
there is none, so one CI run executes each notebook once.
"""

from __future__ import annotations

import hashlib
import os
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK_DIR = ROOT / "notebooks"
FINGERPRINT_KEY = "fpvjax_source_fingerprint"


def notebooks() -> list[Path]:
    """The example notebooks, in the order they are read."""
    return sorted(NOTEBOOK_DIR.glob("*.ipynb"))


def executed_dir() -> Path:
    """``$FPVJAX_EXECUTED_NOTEBOOKS`` or ``build/notebooks`` under the repository root (git-ignored)."""
    return Path(os.environ.get("FPVJAX_EXECUTED_NOTEBOOKS", ROOT / "build" / "notebooks"))


def fingerprint(path: Path) -> str:
    """SHA-256 over the notebook and every ``fpvjax/**/*.py`` (an executed copy is stale when either changed)."""
    h = hashlib.sha256(path.read_bytes())
    for src in sorted((ROOT / "fpvjax").rglob("*.py")):
        h.update(str(src.relative_to(ROOT)).encode())
        h.update(src.read_bytes())
    return h.hexdigest()


def fresh_copy(path: Path) -> Path | None:
    """The executed copy of ``path`` if it was made from the present notebook and sources, else None."""
    import nbformat

    copy = executed_dir() / path.name
    if not copy.exists():
        return None
    nb = nbformat.read(copy, as_version=4)
    return copy if nb.metadata.get(FINGERPRINT_KEY) == fingerprint(path) else None


def execute(path: Path, workdir: Path, timeout: int = 900):
    """Execute ``path`` with quick settings in ``workdir``; write the executed copy; return the notebook.

    The kernel gets this process's environment with ``FPVJAX_NOTEBOOK_QUICK=1`` and without
    ``MPLBACKEND`` (CI sets Agg; the kernel must use its inline backend so the plots are
    kept as outputs); this process's own environment is not changed, so several notebooks
    can execute side by side. Raises nbclient's ``CellExecutionError`` when a cell (an
    assert) fails; no copy is written then.
    """
    import nbformat
    from nbclient import NotebookClient

    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["FPVJAX_NOTEBOOK_QUICK"] = "1"
    nb = nbformat.read(path, as_version=4)
    stamp = fingerprint(path)
    NotebookClient(nb, timeout=timeout, kernel_name="python3",
                   resources={"metadata": {"path": str(workdir)}}).execute(env=env)
    nb.metadata[FINGERPRINT_KEY] = stamp
    out = executed_dir()
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp"
    nbformat.write(nb, tmp)
    tmp.replace(out / path.name)  # atomic: parallel test workers never see half a file
    return nb
