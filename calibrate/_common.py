"""Shared pieces of the calibration task scripts: arguments, measured-or-synthetic runs, the report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fpvjax  # noqa: E402,F401  (float64)


def parser(description: str, name: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--measured", nargs="+", type=Path, metavar="RUN",
                   help="measured-run files to calibrate to (default: synthetic runs made here from a known truth)")
    p.add_argument("--out", type=Path, default=ROOT / "calibrate" / "results" / name, help="report folder")
    p.add_argument("--duration", type=float, default=8.0, help="length of the synthetic runs [s] (default 8)")
    p.add_argument("--noise-frac", type=float, default=0.05, help="noise of the synthetic runs (default 0.05)")
    p.add_argument("--progress", action="store_true", help="progress bar on stderr")
    return p


def measured_runs(paths) -> list:
    from fpvjax.io import read_run

    return [read_run(p) for p in paths]


def report(result, out: Path, *, truth: dict | None = None, extra: dict | None = None, text: str | None = None) -> None:
    """Write the report folder (calibration.json + plots) and print the table."""
    from fpvjax.calibrate._report import write_report

    out.mkdir(parents=True, exist_ok=True)
    written = write_report(result, out, truth=truth, extra=extra)
    print(text or result.table(truth))
    print(f"report: {written['json']} and {len(written['plots'])} plots in {out}")


def write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
