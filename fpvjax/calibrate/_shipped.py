"""The shipped synthetic measurement set (``fpvjax/data/synthetic_*.nc``) behind ``fpvjax demo``.

Made by ``calibrate/make_shipped_set.py``: three short regular-wave runs of the reference
3x2 array (WR2, WR3, WR5, 10 s each) from a truth whose surge damping and straight-rope
stiffness differ from the model's defaults, degraded as a tank record (5 % noise,
0.1 mN load-cell steps, random response lags of up to 20 ms).  The manifest
``synthetic_set.json`` lists the files, the parameters the demo fits and their truth.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..io import read_run

MANIFEST = "synthetic_set.json"


def data_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "data"


def shipped_manifest() -> dict:
    """The manifest of the shipped set: files, fitted names, truth, how it was made."""
    path = data_dir() / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"the shipped synthetic set is missing ({path} does not exist). Suggested solution: "
                                "reinstall fpvjax, or run calibrate/make_shipped_set.py to make it.")
    return json.loads(path.read_text())


def shipped_runs() -> list[tuple[str, object]]:
    """(label, Run) of every run of the shipped set, in the manifest's order."""
    manifest = shipped_manifest()
    return [(Path(name).stem, read_run(data_dir() / name)) for name in manifest["runs"]]
