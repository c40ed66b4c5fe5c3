"""Damping study: what the reference study's per-case quadratic surge damping does to motions and loads.

The reference study calibrated ``damping.quadratic.surge`` by hand per case, from
7e-8 N/(mm/s)^2 (WR10) to 6e-6 N/(mm/s)^2 (WR7).  This sweeps it over that whole
range (``VALUES_N_PER_MM2``) for WR3 (operational, reference 4.5e-6) and WR10
(survival, reference 7e-8), one batched call per case, and records the surge
response (first-harmonic amplitude and mean offset of floats 1 and 4), the heave
amplitude of float 1, the mooring-line and rope tensions (max, std) and the snatch
events: how much of the response the per-case coefficient actually controls.

Usage::

    python calibrate/studies/damping.py            # the cases' durations (WR3 36 s, WR10 46.5 s)
    python calibrate/studies/damping.py --quick    # 3 values x 8 s, /tmp

Writes ``calibrate/studies/results/damping.json`` and PNGs under ``calibrate/studies/results/damping/``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fpvjax.sweep import plot_sweep, sweep  # noqa: E402

VALUES_N_PER_MM2 = (7e-8, 5e-7, 2.5e-6, 4.5e-6, 7.5e-6)
CASES = ("WR3", "WR10")
NAME = "damping.quadratic.surge"
OUT = ROOT / "calibrate" / "studies" / "results"
CHANNELS = ("body1_surge", "body4_surge", "body1_heave", "line1_tension", "line3_tension", "rope15_tension", "rope3_tension")


def study_case(case: str, values_si, *, duration=None, progress=True):
    ds = sweep(case, {NAME: list(values_si)}, duration=duration, progress=progress)
    st = ds["statistics"]
    rec = {"parameter": NAME, "unit": "N/(m/s)^2", "values": [float(v) for v in values_si],
           "values_N_per_mm_s2": [float(v) * 1e-6 for v in values_si], "duration_s": ds.attrs["duration_s"],
           "wall_s": ds.attrs["wall_s"], "channels": {}}
    for c in CHANNELS:
        keys = ("amplitude", "mean", "max", "std") if "amplitude" in st["statistic"].values else ("mean", "max", "std")
        rec["channels"][c] = {k: st.sel(channel=c, statistic=k).values.tolist() for k in keys}
    ev = ds["snatch_events"]
    rec["snatch_events_total"] = ev.sum("element").values.astype(int).tolist()
    return ds, rec


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    out = args.out or (Path("/tmp/fpvjax_studies") if args.quick else OUT)
    values = (7e-8, 2.5e-6, 7.5e-6) if args.quick else VALUES_N_PER_MM2
    duration = 8.0 if args.quick and args.duration is None else args.duration
    plots = out / "damping"
    results, t0 = {}, time.perf_counter()
    for case in CASES:
        ds, rec = study_case(case, [v * 1e6 for v in values], duration=duration)
        rec["plots"] = [str(x) for x in plot_sweep(ds, plots / case, channels=list(CHANNELS[:4]),
                                                   statistics=("amplitude", "mean", "max") if "amplitude" in ds["statistic"].values
                                                   else ("mean", "max", "std"))]
        results[case] = rec
        s1 = rec["channels"]["body1_surge"]
        print(f"{case}: b2 = {rec['values_N_per_mm_s2']} N/(mm/s)^2; body1 surge amplitude "
              f"{np.round(s1.get('amplitude', s1['std']), 5).tolist()} m, line1 max "
              f"{np.round(rec['channels']['line1_tension']['max'], 4).tolist()} N; snatch {rec['snatch_events_total']}", flush=True)
    doc = {"study": "quadratic surge damping", "cases": results, "wall_s": time.perf_counter() - t0}
    out.mkdir(parents=True, exist_ok=True)
    (out / "damping.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out / 'damping.json'}")


if __name__ == "__main__":
    main()
