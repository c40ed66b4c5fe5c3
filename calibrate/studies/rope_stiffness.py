"""Rope-stiffness study: tension, length and snatching of a straight and a diagonal rope against stiffness.

The reference study reran its model by hand for each rope stiffness; here each sweep
is one batched call (``fpvjax.sweep.sweep``).  For each load case (WR10, the
survival regular wave, and WIRR1, the operational irregular sea) two sweeps:

* ``diagonal``: ``ropes.diagonal.stiffness`` over ``DIAGONAL_N_PER_MM`` (reference
  0.130 N/mm), straight ropes at their reference 0.183 N/mm;
* ``straight``: ``ropes.straight.stiffness`` over ``STRAIGHT_N_PER_MM``, diagonals at 0.130 N/mm.

Per sweep member it records, for the diagonal rope ``rope15`` (float 1 to float 5
across the upwave junction) and the most loaded straight rope: max / mean / std
tension and max / min length (steady window, as ``fpvjax simulate``), snatch events
over the whole run for every rope, and "where snatching stops": the smallest swept
stiffness from which on (all stiffer values) a rope has no snatch event, or where
it starts (the largest stiffness below which every softer value has none).

Why here (``calibrate/studies/``) and not ``benchmarks/``: this is an engineering
study of the model's physics (what the calibrated rope and damping parameters do to
the loads), run to inform calibration and design; ``benchmarks/`` holds timing
scripts.

Usage::

    python calibrate/studies/rope_stiffness.py                 # full: the cases' durations (WR10 46.5 s, WIRR1 172 s)
    python calibrate/studies/rope_stiffness.py --duration 20   # shorter runs
    python calibrate/studies/rope_stiffness.py --quick         # smoke run: 2 cases x 3 values x 8 s, /tmp

Writes ``calibrate/studies/results/rope_stiffness.json`` and PNGs under
``calibrate/studies/results/rope_stiffness/``.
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

DIAGONAL_N_PER_MM = (0.02, 0.04, 0.065, 0.09, 0.13, 0.18, 0.26)
STRAIGHT_N_PER_MM = (0.03, 0.06, 0.12, 0.183, 0.27, 0.37)
CASES = ("WR10", "WIRR1")
DIAGONAL_ROPE = "rope15"
OUT = ROOT / "calibrate" / "studies" / "results"


def _where(values, events, *, stops: bool):
    """Smallest value from which on every stiffer value has no event (stops=True), or the largest value up to
    which every softer value has none (stops=False); None if there is no such value."""
    order = np.argsort(values)
    v, e = np.asarray(values)[order], np.asarray(events)[order]
    if stops:
        for i in range(len(v)):
            if np.all(e[i:] == 0):
                return float(v[i])
        return None
    last = None
    for i in range(len(v)):
        if e[i] == 0:
            last = float(v[i])
        else:
            break
    return last


def study_sweep(case: str, kind: str, values_n_per_m, *, duration=None, progress=True, chunk_size=None):
    """One stiffness sweep with rope lengths: (Dataset, summary dict)."""
    name = f"ropes.{kind}.stiffness"
    ds = sweep(case, {name: list(values_n_per_m)}, duration=duration, rope_lengths=True, progress=progress,
               chunk_size=chunk_size)
    kinds = json.loads(ds.attrs["rope_kinds"])
    straight = [r for r, k in kinds.items() if k == "straight"]
    diagonal = [r for r, k in kinds.items() if k == "diagonal"]
    st = ds["statistics"]
    ref = int(np.argmin(np.abs(np.asarray(values_n_per_m) - (130.0 if kind == "diagonal" else 183.0))))
    loaded = max(straight, key=lambda r: float(st.sel(channel=f"{r}_tension", statistic="max").values[ref]))
    events = ds["snatch_events"]
    out = {"parameter": name, "unit": "N/m", "values": [float(v) for v in values_n_per_m],
           "values_N_per_mm": [float(v) / 1000.0 for v in values_n_per_m], "duration_s": ds.attrs["duration_s"],
           "steady_window_s": json.loads(ds.attrs["steady_window_s"]), "wall_s": ds.attrs["wall_s"], "ropes": {}}
    for label, rope in (("diagonal", DIAGONAL_ROPE), ("straight", loaded)):
        rec = {"rope": rope}
        for s in ("max", "mean", "std"):
            rec[f"tension_{s}_N"] = st.sel(channel=f"{rope}_tension", statistic=s).values.tolist()
        for s in ("max", "min"):
            rec[f"length_{s}_m"] = st.sel(channel=f"{rope}_length", statistic=s).values.tolist()
        rec["snatch_events"] = events.sel(element=rope).values.astype(int).tolist()
        rec["snatch_max_peak_N"] = ds["snatch_max_peak"].sel(element=rope).values.tolist()
        out["ropes"][label] = rec
    out["snatch_events"] = {r: events.sel(element=r).values.astype(int).tolist() for r in diagonal + straight}
    out["snatch_events_diagonal_total"] = events.sel(element=diagonal).sum("element").values.astype(int).tolist()
    out["snatch_events_straight_total"] = events.sel(element=straight).sum("element").values.astype(int).tolist()
    out["snatching_stops_at_N_per_m"] = {
        r: _where(values_n_per_m, out["snatch_events"][r], stops=True) for r in diagonal + straight}
    out["snatch_free_up_to_N_per_m"] = {
        r: _where(values_n_per_m, out["snatch_events"][r], stops=False) for r in diagonal + straight}
    return ds, out


def summary_plot(results: dict, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7), squeeze=False)
    for j, kind in enumerate(("diagonal", "straight")):
        for case, by_kind in results.items():
            r = by_kind.get(kind)
            if r is None:
                continue
            x = r["values_N_per_mm"]
            # the straight ropes never snatch (they carry the mooring pretension); show the diagonals in both panels
            axes[0, j].plot(x, r["snatch_events_diagonal_total"], "o-", label=f"{case}: all diagonal ropes")
            axes[0, j].plot(x, r["ropes"]["diagonal"]["snatch_events"], "s--", label=f"{case}: {r['ropes']['diagonal']['rope']}")
            axes[1, j].plot(x, r["ropes"][kind]["tension_max_N"], "o-", label=f"{case}: {r['ropes'][kind]['rope']} max")
            axes[1, j].plot(x, r["ropes"][kind]["tension_std_N"], "s--", label=f"{case}: std")
        axes[0, j].set_ylabel("diagonal-rope snatch events (whole run)")
        axes[1, j].set_ylabel("tension [N]")
        for ax in axes[:, j]:
            ax.set_xlabel(f"{kind} rope stiffness [N/mm]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle("rope-stiffness study")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, help="simulated time [s] (default: each case's)")
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, help="results folder (default calibrate/studies/results, --quick: /tmp)")
    args = p.parse_args(argv)
    out = args.out or (Path("/tmp/fpvjax_studies") if args.quick else OUT)
    diag = (0.04, 0.13, 0.26) if args.quick else DIAGONAL_N_PER_MM
    straight = (0.06, 0.183, 0.37) if args.quick else STRAIGHT_N_PER_MM
    duration = 8.0 if args.quick and args.duration is None else args.duration
    plots = out / "rope_stiffness"
    plots.mkdir(parents=True, exist_ok=True)
    results = {}
    t0 = time.perf_counter()
    for case in args.cases.split(","):
        results[case] = {}
        for kind, vals in (("diagonal", diag), ("straight", straight)):
            ds, rec = study_sweep(case, kind, [1000.0 * v for v in vals], duration=duration)
            rec["plots"] = [str(x.relative_to(ROOT) if x.is_relative_to(ROOT) else x)
                            for x in plot_sweep(ds, plots / f"{case}_{kind}")]
            results[case][kind] = rec
            d = rec["ropes"]["diagonal"]
            print(f"{case} {kind}: k = {rec['values_N_per_mm']} N/mm; {d['rope']} events {d['snatch_events']}, "
                  f"max T {np.round(d['tension_max_N'], 4).tolist()} N; all diagonal {rec['snatch_events_diagonal_total']}, "
                  f"all straight {rec['snatch_events_straight_total']} ({rec['wall_s']:.0f} s)", flush=True)
    summary_plot(results, plots / "summary.png")
    doc = {"study": "rope stiffness", "cases": results, "wall_s": time.perf_counter() - t0,
           "summary_plot": str((plots / "summary.png").relative_to(ROOT)) if (plots / "summary.png").is_relative_to(ROOT)
           else str(plots / "summary.png")}
    (out / "rope_stiffness.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out / 'rope_stiffness.json'}")


if __name__ == "__main__":
    main()
