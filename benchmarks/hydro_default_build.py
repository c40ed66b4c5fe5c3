"""Time the default database build (drift included) and the cached load, and compare
``interaction = "full"`` with ``"none"`` on the 3x2 array.

    python benchmarks/hydro_default_build.py [--skip-build] [--out benchmarks/results/hydro_default_build.json]

Prints a table and writes JSON.  The mesh-convergence study behind the default panel
size is ``benchmarks/hydro_build.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from fpvjax.array import default_array
from fpvjax.hydro import HydroDatabase, HydroSettings, body_rao, compute_database, shipped_database


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-build", action="store_true", help="use the shipped database instead of rebuilding it")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "hydro_default_build.json")
    args = ap.parse_args()
    os.environ.setdefault("CAPYTAINE_PROGRESS_BAR", "False")
    array = default_array()
    out = {"machine": {"nproc": os.cpu_count(), "loadavg_start": os.getloadavg()}}
    if args.skip_build:
        full = shipped_database()
    else:
        t0 = time.perf_counter()
        full = compute_database(array, HydroSettings(), progress=False)
        out["build_full_with_drift_s"] = time.perf_counter() - t0
    out["loadavg_after_build"] = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "db.nc"
        full.to_netcdf(path)
        loads = []
        for _ in range(5):
            t0 = time.perf_counter()
            HydroDatabase.from_netcdf(path)
            loads.append(time.perf_counter() - t0)
    out["cached_load_median_s"] = statistics.median(loads)
    t0 = time.perf_counter()
    none = compute_database(array, HydroSettings(interaction="none", drift=False), progress=False)
    out["build_none_s"] = time.perf_counter() - t0
    periods = np.array([0.3, 0.5, 0.8, 1.0, 1.2, 1.45, 1.65, 2.5])
    comparison = {}
    for body in (1, 2, 4, 5):
        rf, rn = body_rao(full, body, 0.0, periods), body_rao(none, body, 0.0, periods)
        comparison[f"body{body}"] = {
            dof: (np.abs(np.abs(rn[dof]) - np.abs(rf[dof])) / np.maximum(np.abs(rf[dof]), 1e-12)).round(4).tolist()
            for dof in ("surge", "heave", "pitch")
        }
    out["none_vs_full_rao_relative_difference"] = {"period_s": periods.tolist(), **comparison}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"{'quantity':40s} value")
    for k in ("build_full_with_drift_s", "cached_load_median_s", "build_none_s"):
        if k in out:
            print(f"{k:40s} {out[k]:.3f}")
    print("| interaction none vs full: | RAO amplitude, relative difference | at periods", periods.tolist())
    for b, d in comparison.items():
        for dof, v in d.items():
            print(f"{b:6s} {dof:6s} " + " ".join(f"{x:7.3f}" for x in v))


if __name__ == "__main__":
    main()
