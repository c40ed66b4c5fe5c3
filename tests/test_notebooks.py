"""The notebooks run top to bottom (quick settings) so they cannot rot; each asserts its own numbers.

The docs build executes every notebook without a fresh executed copy (two at a time), and a
failing assert cell fails the build, so ``.ci/run`` proves them on every run; here they are
slow tests (``-m slow``; about seven CPU minutes together), for a contributor who changes a
notebook. Each executed copy is kept (``build/notebooks/``), and the docs build renders it
instead of executing the notebook again (``docs/contributing.md``).
"""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "fpvjax_docs_notebooks", Path(__file__).parent.parent / "docs" / "_hooks" / "notebooks.py")
nbexec = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(nbexec)

NOTEBOOKS = nbexec.notebooks()


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 4


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nb = nbexec.execute(path, tmp_path)  # raises CellExecutionError when a cell (one of its asserts) fails
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                 if o.output_type in ("display_data", "execute_result") and "image/png" in o.get("data", {}))
    assert images >= 1  # the notebook shows its plots
    assert nbexec.fresh_copy(path) is not None  # the docs build will render this copy
