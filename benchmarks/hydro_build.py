"""Mesh convergence and build/load timing of the hydrodynamic database.

Usage::

    python benchmarks/hydro_build.py            # full study (about 20-30 min on 2 cores)
    python benchmarks/hydro_build.py --quick    # smoke run (about 1 min), writes to /tmp

What it does
------------
1. Mesh convergence of the free-floating RAO of float 1 (``body=1``) in surge,
   heave and pitch at heading 0, for a sequence of panel sizes h, each compared
   with a mesh of panel size h/2, on ``PERIODS`` (0.2 s to 3 s, denser at short
   periods where the mesh matters most).  A pair is run on the full six-float
   array (``interaction="full"``) when the finer mesh has at most
   ``--max-full-panels`` panels in all, and always on a single float
   (``lattice_array(1, 1, mooring=False)``), so that the cheap single-float pairs
   extend the sequence to fine meshes and the overlap shows whether the
   single float is representative of float 1 inside the array.

   Metrics, per DOF, with R_h the complex RAO at panel size h:

   * ``rel_max``: max_T |R_h - R_{h/2}| / max_T |R_{h/2}| (the acceptance metric);
   * ``rel_pointwise``: max over periods with |R_{h/2}| >= 10 % of max_T |R_{h/2}|
     of |R_h - R_{h/2}| / |R_{h/2}| (stricter: also counts the small-response periods);
   * ``amp_rel_max``: as ``rel_max`` on |R| only (phase ignored).

2. Recommends the default panel size: the coarsest h whose surge, heave and pitch
   ``rel_max`` are < 1 % and whose predicted full default build (6 floats,
   48 frequencies + infinity, 9 headings) is < 10 min; if none meets both, the
   h with the smallest change among those that meet the time limit (the
   compromise; the change is not monotone in h), with both numbers.
   Predicted build time = (time per frequency of the full array at h, from the
   study, 1 heading) x 49; panel sizes with no full-array run are extrapolated
   with a power law in the panel count.

3. Builds the full default database at the recommended h once (``drift=False``:
   the drift post-processing is not written yet), saves it (default
   ``/tmp/fpvjax_default_db.nc``) and times ``to_netcdf`` and
   ``from_netcdf`` (median of 5).  Then, last, the expensive full-array pairs
   (``--expensive-full-pairs``, default 4 mm vs 2 mm: 7560 panels, tens of minutes).
   ``--reuse-study JSON`` takes the study's runs from an earlier output instead.

4. Prints the tables and writes everything to ``benchmarks/results/hydro_build.json``.

Timings are wall-clock on a machine that may be shared; each timed step records
the 1-minute load average before and after, and cheap runs are repeated.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from _machine import loadavg, machine_info as _machine_info  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fpvjax.array import default_array, lattice_array  # noqa: E402
from fpvjax.hydro import HydroDatabase, HydroSettings, body_rao, compute_database, default_omegas  # noqa: E402
from fpvjax.hydro._build import DEFAULT_HEADINGS_DEG  # noqa: E402
from fpvjax.hydro._mesh import _count, panel_count  # noqa: E402

DOFS = ("surge", "heave", "pitch")
#: Study periods [s]: spread over the database's 0.2 s - 3 s, denser at short periods
#: (mesh-sensitive, heave/pitch resonance) and with the tank's regular band ends (1.0, 1.65 s).
PERIODS = (3.0, 1.65, 1.0, 0.6, 0.4, 0.3, 0.25, 0.2)
#: Coarse panel sizes [m]; each is compared with h/2.  3.5 mm is the coarsest with
#: two panels over the 3.57 mm draft.
PANEL_SIZES = (0.008, 0.006, 0.004, 0.0035, 0.003, 0.002)
QUICK_PERIODS = (1.0, 0.2)
QUICK_PANEL_SIZES = (0.008, 0.006)
TOL = 0.01
BUILD_LIMIT_S = 600.0
REPEAT_BELOW_S = 20.0  # repeat a run (timing only) while its wall time is below this
MAX_REPEATS = 3


def machine_info() -> dict:
    import capytaine
    import scipy
    import xarray

    return _machine_info({"capytaine": capytaine.__version__, "numpy": np.__version__, "scipy": scipy.__version__, "xarray": xarray.__version__})


def mesh_info(array, h: float) -> dict:
    ft = array.float_types[0]
    return {
        "panels_per_float": panel_count(ft, h),
        "panels_total": panel_count(ft, h) * array.n_floats,
        "resolution_xyz": [_count(ft.length, h, 2), _count(ft.width, h, 2), _count(ft.draft, h, 1)],
    }


class Runner:
    """Runs (and memoises) the study's databases; returns RAOs and timings."""

    def __init__(self, periods, log):
        self.periods = np.asarray(sorted(periods, reverse=True), dtype=float)  # omega increasing
        self.omegas = tuple(float(w) for w in 2.0 * np.pi / self.periods)
        self.memo = {}
        self.log = log

    def run(self, config: str, h: float) -> dict:
        key = (config, round(h, 7))
        if key in self.memo:
            return self.memo[key]
        array = default_array() if config == "full" else lattice_array(1, 1, mooring=False)
        settings = HydroSettings(panel_size=h, omegas=self.omegas, headings_deg=(0.0,), interaction="full", drift=False)
        walls, loads = [], []
        db = None
        while True:
            la0 = loadavg()
            t0 = time.perf_counter()
            db = compute_database(array, settings, progress=False)
            walls.append(time.perf_counter() - t0)
            loads.append([la0, loadavg()])
            if walls[-1] >= REPEAT_BELOW_S or len(walls) >= MAX_REPEATS:
                break
        rao = body_rao(db, 1, 0.0, self.periods)
        n_solves = len(self.omegas) + 1  # + omega = inf (radiation only)
        rec = {
            "config": config,
            "panel_size_mm": round(h * 1e3, 4),
            **mesh_info(array, h),
            "lid": bool(db.attrs.get("lid")),
            "wall_s": [round(w, 3) for w in walls],
            "loadavg_before_after": loads,
            "time_per_frequency_s": round(statistics.median(walls) / n_solves, 4),
            "time_per_frequency_min_s": round(min(walls) / n_solves, 4),
            "n_frequencies_solved": n_solves,
            "rao": {d: rao[d] for d in DOFS},
        }
        self.log(
            f"  {config:6s} h={h * 1e3:5.2f} mm  {rec['panels_per_float']:5d} panels/float "
            f"({rec['panels_total']:5d} total)  {statistics.median(walls):7.1f} s wall "
            f"(x{len(walls)})  {rec['time_per_frequency_s']:.2f} s/freq  load {loads[-1]}"
        )
        self.memo[key] = rec
        return rec


def compare(coarse: dict, fine: dict) -> dict:
    out = {}
    for d in DOFS:
        a, b = coarse["rao"][d], fine["rao"][d]
        diff = np.abs(a - b)
        scale = np.max(np.abs(b))
        mask = np.abs(b) >= 0.1 * scale
        pw = diff / np.where(np.abs(b) > 0, np.abs(b), np.inf)
        out[d] = {
            "rel_max": float(np.max(diff) / scale),
            "rel_pointwise": float(np.max(pw[mask])),
            "amp_rel_max": float(np.max(np.abs(np.abs(a) - np.abs(b))) / scale),
            "worst_period_s": None,  # filled below
            "pointwise_by_period": [float(x) if m else None for x, m in zip(pw, mask)],
        }
    return out


def make_pair(runner: Runner, cfg: str, h: float) -> dict:
    c, f = runner.run(cfg, h), runner.run(cfg, h / 2)
    m = compare(c, f)
    for d in DOFS:
        diff = np.abs(c["rao"][d] - f["rao"][d])
        m[d]["worst_period_s"] = float(runner.periods[int(np.argmax(diff))])
    return {
        "config": cfg,
        "h_mm": round(h * 1e3, 4),
        "h_fine_mm": round(h * 5e2, 4),
        "panels_per_float": c["panels_per_float"],
        "panels_per_float_fine": f["panels_per_float"],
        "resolution_xyz": c["resolution_xyz"],
        "resolution_xyz_fine": f["resolution_xyz"],
        "time_per_frequency_s": c["time_per_frequency_s"],
        "time_per_frequency_fine_s": f["time_per_frequency_s"],
        "metrics": m,
    }


def study(runner: Runner, panel_sizes, max_full_panels: int, log) -> list:
    """The h vs h/2 pairs: single float always, full array where h/2 is affordable."""
    full_ft = default_array()
    pairs = []
    log(f"mesh convergence: periods {[float(t) for t in runner.periods]} s, heading 0, body 1, drift off")
    for h in panel_sizes:
        configs = ["single"]
        if mesh_info(full_ft, h / 2)["panels_total"] <= max_full_panels:
            configs.insert(0, "full")
        for cfg in configs:
            pairs.append(make_pair(runner, cfg, h))
    # The full-array time per frequency of every candidate h is needed for the build
    # prediction: run the full array at h where it is affordable and not run yet.
    for h in panel_sizes:
        if mesh_info(full_ft, h)["panels_total"] <= max_full_panels:
            runner.run("full", h)
    return pairs


def cross_check(runner: Runner) -> dict:
    """Every full-array run against the finest full-array run (not h/2: a lower bound on the error),
    and the single float against float 1 of the array at the same h (hydrodynamic interaction)."""
    full = sorted((h, rec) for (cfg, h), rec in runner.memo.items() if cfg == "full")
    out = {"against_finest_full": [], "single_vs_full": []}
    if full:
        h_ref, ref = full[0]
        for h, rec in full[1:]:
            m = compare(rec, ref)
            out["against_finest_full"].append({"h_mm": round(h * 1e3, 4), "ref_mm": round(h_ref * 1e3, 4),
                                               "metrics": {d: {k: m[d][k] for k in ("rel_max", "rel_pointwise")} for d in DOFS}})
    singles = sorted((h, rec) for (cfg, h), rec in runner.memo.items() if cfg == "single")
    out["single_against_finest_single"] = []
    if singles:
        h_ref, ref = singles[0]
        for h, rec in singles[1:]:
            m = compare(rec, ref)
            out["single_against_finest_single"].append({"h_mm": round(h * 1e3, 4), "ref_mm": round(h_ref * 1e3, 4),
                                                        "metrics": {d: {k: m[d][k] for k in ("rel_max", "rel_pointwise")} for d in DOFS}})
    # Amplitudes only: the single float sits at the origin, float 1 of the array at x < 0,
    # so their phases (relative to a crest at the origin) differ by k x.
    for (cfg, h), rec in sorted(runner.memo.items()):
        if cfg == "single" and ("full", h) in runner.memo:
            m = compare(rec, runner.memo[("full", h)])
            out["single_vs_full"].append({"h_mm": round(h * 1e3, 4),
                                          "metrics": {d: {"amp_rel_max": m[d]["amp_rel_max"]} for d in DOFS}})
    return out


def runs_table(runner: Runner) -> list:
    runs = []
    for (cfg, h), rec in sorted(runner.memo.items(), key=lambda kv: (kv[0][0], -kv[0][1])):
        r = {k: v for k, v in rec.items() if k != "rao"}
        r["rao"] = {d: {"abs": np.abs(v).tolist(), "phase_deg": np.degrees(np.angle(v)).tolist()} for d, v in rec["rao"].items()}
        runs.append(r)
    return runs


def build_time_model(memo: dict, n_solves: int) -> dict:
    """Full-array time per frequency vs total panels: measured points and a power-law fit."""
    pts = sorted(((rec["panels_total"], rec["time_per_frequency_s"]) for (cfg, _), rec in memo.items() if cfg == "full"))
    fit = None
    big = [(n, t) for n, t in pts if n >= 1000]  # small meshes are overhead-dominated
    if len(big) >= 2:
        p = np.polyfit(np.log([n for n, _ in big]), np.log([t for _, t in big]), 1)
        fit = {"exponent": float(p[0]), "coef": float(np.exp(p[1])), "points_used": big}
    return {"points": pts, "fit": fit, "n_solves": n_solves}


def predict_build(model: dict, memo: dict, h: float) -> tuple[float, str]:
    rec = memo.get(("full", round(h, 7)))
    if rec is not None:
        return rec["time_per_frequency_s"] * model["n_solves"], "measured per-frequency time x 49"
    n = mesh_info(default_array(), h)["panels_total"]
    fit = model["fit"]
    if fit is None:
        return float("nan"), "no data"
    return fit["coef"] * n ** fit["exponent"] * model["n_solves"], f"extrapolated (t ~ N^{fit['exponent']:.2f})"


def _worst_against_finest_single(memo: dict, h: float):
    singles = sorted(h2 for (cfg, h2) in memo if cfg == "single")
    key = ("single", round(h, 7))
    if not singles or key not in memo or singles[0] == key[1]:
        return None
    m = compare(memo[key], memo[("single", singles[0])])
    return {"ref_mm": round(singles[0] * 1e3, 4), "worst_rel_max": max(m[d]["rel_max"] for d in DOFS),
            "worst_dof": max(DOFS, key=lambda d: m[d]["rel_max"])}


def recommend(pairs: list, model: dict, memo: dict) -> dict:
    """Coarsest h meeting both limits; if none, the most accurate h within the time limit.

    The accuracy of an h is its h vs h/2 change (full array where that pair was run,
    else single float).  The change is not monotone in h here (the mesh builder rounds
    the panel counts up, and the bottom/side panel sizes at the keel edge match at some
    h and not at others), so the compromise is the fast-enough h with the smallest
    change, not simply the finest fast-enough h (ties go to the coarser).
    """
    rows = []
    for h_mm in sorted({p["h_mm"] for p in pairs}, reverse=True):
        cands = [p for p in pairs if p["h_mm"] == h_mm]
        pick = next((p for p in cands if p["config"] == "full"), cands[0])
        worst = max(pick["metrics"][d]["rel_max"] for d in DOFS)
        t, how = predict_build(model, memo, h_mm * 1e-3)
        rows.append({
            "h_mm": h_mm,
            "metric_from": pick["config"],
            "worst_rel_max": worst,
            "worst_dof": max(DOFS, key=lambda d: pick["metrics"][d]["rel_max"]),
            "accurate": worst < TOL,
            "against_finest_single": _worst_against_finest_single(memo, h_mm * 1e-3),
            "predicted_build_s": t,
            "prediction": how,
            "fast_enough": bool(t < BUILD_LIMIT_S),
        })
    both = [r for r in rows if r["accurate"] and r["fast_enough"]]
    if both:
        best = both[0]
        return {"panel_size_mm": best["h_mm"], "both_met": True, "candidates": rows,
                "reason": f"coarsest h with surge/heave/pitch change < {TOL:.0%} against h/2 "
                          f"(worst {best['worst_rel_max']:.2%}, {best['worst_dof']}) and predicted build "
                          f"{best['predicted_build_s']:.0f} s < {BUILD_LIMIT_S:.0f} s"}
    accurate = [r for r in rows if r["accurate"]]
    fast = [r for r in rows if r["fast_enough"]]
    best = min(fast, key=lambda r: (round(r["worst_rel_max"], 4), -r["h_mm"])) if fast else rows[-1]
    msg = "cannot meet both: "
    if accurate:
        a = accurate[0]
        msg += (f"the coarsest accurate h = {a['h_mm']} mm (worst change {a['worst_rel_max']:.2%}, {a['metric_from']}) "
                f"predicts a {a['predicted_build_s']:.0f} s build ({a['prediction']}); ")
    else:
        msg += f"no h in the sequence reaches < {TOL:.0%}; "
    msg += (f"within {BUILD_LIMIT_S:.0f} s the most accurate h is {best['h_mm']} mm (predicted {best['predicted_build_s']:.0f} s, "
            f"worst change {best['worst_rel_max']:.2%} in {best['worst_dof']}, {best['metric_from']}); "
            "recommending it as the compromise")
    return {"panel_size_mm": best["h_mm"], "both_met": False, "candidates": rows, "reason": msg}


def build_and_load(h: float, db_path: Path, omegas, headings, n_loads: int, log) -> dict:
    settings = HydroSettings(panel_size=h, omegas=tuple(omegas), headings_deg=tuple(headings), drift=False)
    log(f"full default build: h = {h * 1e3:g} mm, {len(omegas)} frequencies + inf, {len(headings)} headings, drift off ...")
    la0 = loadavg()
    t0 = time.perf_counter()
    db = compute_database(default_array(), settings, progress=False)
    t_build = time.perf_counter() - t0
    la1 = loadavg()
    log(f"  built in {t_build:.1f} s (load {la0} -> {la1})")
    t0 = time.perf_counter()
    db.to_netcdf(db_path)
    t_write = time.perf_counter() - t0
    loads = []
    for _ in range(n_loads):
        t0 = time.perf_counter()
        db2 = HydroDatabase.from_netcdf(db_path)
        loads.append(time.perf_counter() - t0)
    same = bool(db2.checksum() == db.checksum())
    log(f"  to_netcdf {t_write:.3f} s, from_netcdf median {statistics.median(loads):.3f} s of {n_loads} "
        f"({', '.join(f'{x:.3f}' for x in loads)}); round trip identical: {same}")
    return {
        "panel_size_mm": round(h * 1e3, 4),
        **mesh_info(default_array(), h),
        "n_frequencies": len(omegas),
        "n_headings": len(headings),
        "drift": False,
        "drift_note": "drift=False: the mean-drift post-processing (fpvjax.hydro._drift) is not written yet; "
                      "a drift build will cost more",
        "build_s": round(t_build, 2),
        "build_per_frequency_s": round(t_build / (len(omegas) + 1), 3),
        "build_limit_s": BUILD_LIMIT_S,
        "build_within_limit": bool(t_build < BUILD_LIMIT_S),
        "loadavg_before_after": [la0, la1],
        "to_netcdf_s": round(t_write, 4),
        "from_netcdf_s": [round(x, 4) for x in loads],
        "from_netcdf_median_s": round(statistics.median(loads), 4),
        "load_target_s": 2.0,
        "round_trip_identical": same,
        "database_path": str(db_path),
        "file_size_mb": round(db_path.stat().st_size / 2**20, 2),
    }


def print_tables(res: dict) -> None:
    print()
    print("Mesh convergence: float 1, heading 0; change of the complex RAO against h/2")
    print("rel_max = max_T |R_h - R_h/2| / max_T |R_h/2|;  pw = pointwise max where |R_h/2| >= 10 % of its max")
    hdr = f"{'config':6s} {'h mm':>5s} {'h/2':>5s} {'pan/float':>9s} {'nx,ny,nz':>9s} {'s/freq':>7s} {'s/freq h/2':>10s}"
    for d in DOFS:
        hdr += f" {d + ' max':>10s} {d + ' pw':>9s}"
    print(hdr)
    for p in res["convergence"]["pairs"]:
        line = (f"{p['config']:6s} {p['h_mm']:5.2f} {p['h_fine_mm']:5.2f} {p['panels_per_float']:9d} "
                f"{','.join(map(str, p['resolution_xyz'])):>9s} {p['time_per_frequency_s']:7.2f} {p['time_per_frequency_fine_s']:10.2f}")
        for d in DOFS:
            m = p["metrics"][d]
            line += f" {m['rel_max']:10.2%} {m['rel_pointwise']:9.2%}"
        print(line)
    cc = res["convergence"].get("cross_check", {})
    if cc.get("against_finest_full"):
        print()
        print("Full array against its finest run (rel_max; a lower bound on the change against h/2):")
        for r in cc["against_finest_full"]:
            print(f"  {r['h_mm']:5.2f} mm vs {r['ref_mm']:.2f} mm: " + "  ".join(
                f"{d} {r['metrics'][d]['rel_max']:.2%} (pw {r['metrics'][d]['rel_pointwise']:.2%})" for d in DOFS))
    if cc.get("single_against_finest_single"):
        print("Single float against its finest run (rel_max):")
        for r in cc["single_against_finest_single"]:
            print(f"  {r['h_mm']:5.2f} mm vs {r['ref_mm']:.2f} mm: " + "  ".join(
                f"{d} {r['metrics'][d]['rel_max']:.2%}" for d in DOFS))
    if cc.get("single_vs_full"):
        print("Single float against float 1 of the array, same h (interaction effect; |RAO| only, amp_rel_max):")
        for r in cc["single_vs_full"]:
            print(f"  {r['h_mm']:5.2f} mm: " + "  ".join(f"{d} {r['metrics'][d]['amp_rel_max']:.1%}" for d in DOFS))
    print()
    print("Candidates (metric from the full array where run, else single float; predicted full default build):")
    for r in res["recommendation"]["candidates"]:
        print(f"  h={r['h_mm']:5.2f} mm  worst {r['worst_rel_max']:6.2%} ({r['worst_dof']}, {r['metric_from']})  "
              f"build ~{r['predicted_build_s']:7.0f} s [{r['prediction']}]  accurate={r['accurate']} fast={r['fast_enough']}")
    print(f"Recommendation: {res['recommendation']['panel_size_mm']} mm -- {res['recommendation']['reason']}")
    if "recommendation_final" in res:
        print(f"With the expensive pairs: {res['recommendation_final']['panel_size_mm']} mm -- {res['recommendation_final']['reason']}")
    for pb in res.get("previous_builds", []):
        print(f"Earlier build (kept from the reused JSON): {pb['panel_size_mm']} mm, {pb['panels_total']} panels: "
              f"{pb['build_s']:.1f} s ({pb['build_per_frequency_s']:.2f} s/freq), load {pb['loadavg_before_after']}, "
              f"from_netcdf median {pb['from_netcdf_median_s']:.3f} s, file {pb['database_path']}")
    b = res.get("build")
    if b:
        print()
        print(f"Full default build at {b['panel_size_mm']} mm ({b['panels_total']} panels, {b['n_frequencies']}+1 "
              f"frequencies, {b['n_headings']} headings, drift off): {b['build_s']:.1f} s "
              f"({b['build_per_frequency_s']:.2f} s/freq), limit {b['build_limit_s']:.0f} s -> "
              f"{'OK' if b['build_within_limit'] else 'OVER'}")
        if b.get("predicted_build_s") is not None:
            print(f"  (predicted from the study: {b['predicted_build_s']:.0f} s, {b['prediction']})")
        print(f"to_netcdf {b['to_netcdf_s']:.3f} s; from_netcdf median {b['from_netcdf_median_s']:.3f} s "
              f"(target {b['load_target_s']} s); file {b['database_path']} ({b['file_size_mb']} MiB)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke run: 2 periods, 8 and 6 mm, a tiny build")
    ap.add_argument("--out", type=Path, default=None, help="JSON output (default benchmarks/results/hydro_build.json; /tmp for --quick)")
    ap.add_argument("--db-out", type=Path, default=None, help="where to save the built database (default /tmp/fpvjax_default_db.nc)")
    ap.add_argument("--max-full-panels", type=int, default=4000,
                    help="run a pair on the full array only if its finer mesh has at most this many panels in all")
    ap.add_argument("--build-panel-size", type=float, default=None, help="override the build's panel size [mm]")
    ap.add_argument("--no-build", action="store_true", help="skip the full default build and load timing")
    ap.add_argument("--reuse-study", type=Path, default=None,
                    help="take the study's runs (RAOs and timings) from an earlier JSON of this script instead of "
                         "recomputing them; its build, if any, is kept under previous_builds")
    ap.add_argument("--expensive-full-pairs", type=float, nargs="*", default=None,
                    help="coarse panel sizes [mm] whose full-array pair against h/2 is run last, after the build "
                         "(default: 4 mm, i.e. a 7560-panel array at 2 mm; none with --quick)")
    args = ap.parse_args(argv)

    def log(msg):
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)

    t_start = time.perf_counter()
    if args.expensive_full_pairs is None:
        args.expensive_full_pairs = [] if args.quick else [4.0]
    if args.quick:
        panel_sizes, periods = QUICK_PANEL_SIZES, QUICK_PERIODS
        out = args.out or Path("/tmp/fpvjax_hydro_build_quick.json")
        db_path = args.db_out or Path("/tmp/fpvjax_quick_db.nc")
        b_omegas, b_headings = default_omegas(4), (0.0, 90.0)
    else:
        panel_sizes, periods = PANEL_SIZES, PERIODS
        out = args.out or ROOT / "benchmarks" / "results" / "hydro_build.json"
        db_path = args.db_out or Path("/tmp/fpvjax_default_db.nc")
        b_omegas, b_headings = default_omegas(), DEFAULT_HEADINGS_DEG

    res = {"benchmark": "hydro_build", "quick": args.quick, "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "machine": machine_info(), "tolerance": TOL,
           "metric_definitions": {
               "rel_max": "max over periods |R_h - R_{h/2}| / max over periods |R_{h/2}| (complex RAO)",
               "rel_pointwise": "max over periods where |R_{h/2}| >= 0.1 max|R_{h/2}| of |R_h - R_{h/2}| / |R_{h/2}|",
               "amp_rel_max": "max over periods ||R_h| - |R_{h/2}|| / max over periods |R_{h/2}|",
               "time_per_frequency_s": "median wall time of compute_database / (n periods + 1 for omega = inf), 1 heading",
           }}
    runner = Runner(periods, log)
    n_solves = len(default_omegas()) + 1
    if args.reuse_study:
        old = json.loads(args.reuse_study.read_text())
        if [float(t) for t in runner.periods] != old["convergence"]["periods_s"]:
            raise SystemExit(f"--reuse-study: {args.reuse_study} used other periods")
        for r in old["convergence"]["runs"]:
            rec = {k: v for k, v in r.items() if k != "rao"}
            rec["rao"] = {d: np.asarray(v["abs"]) * np.exp(1j * np.radians(v["phase_deg"])) for d, v in r["rao"].items()}
            runner.memo[(r["config"], round(r["panel_size_mm"] * 1e-3, 7))] = rec
        res["reused_study_from"] = {"path": str(args.reuse_study), "date": old.get("date")}
        res["previous_builds"] = old.get("previous_builds", []) + ([old["build"]] if "build" in old else [])
        log(f"reusing {len(runner.memo)} study runs from {args.reuse_study} ({old.get('date')})")

    def refresh(stage: str):
        res["stage"] = stage
        res["convergence"] = {"periods_s": [float(t) for t in runner.periods], "pairs": pairs,
                              "cross_check": cross_check(runner), "runs": runs_table(runner)}
        res["build_time_model"] = build_time_model(runner.memo, n_solves)
        res["total_wall_s"] = round(time.perf_counter() - t_start, 1)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=1, default=float))

    # Stage 1: the affordable pairs; recommendation; stage 2: the build at the recommended h.
    pairs = study(runner, panel_sizes, args.max_full_panels, log)
    refresh("study")
    res["recommendation"] = recommend(pairs, res["build_time_model"], runner.memo)
    log(f"recommendation: {res['recommendation']['panel_size_mm']} mm ({res['recommendation']['reason']})")
    refresh("recommendation")
    if not args.no_build:
        h_mm = args.build_panel_size or res["recommendation"]["panel_size_mm"]
        if args.quick and args.build_panel_size is None:
            h_mm = 8.0
        res["build"] = build_and_load(h_mm * 1e-3, db_path, b_omegas, b_headings, 5, log)
        if not args.quick:
            t_pred, how = predict_build(res["build_time_model"], runner.memo, h_mm * 1e-3)
            res["build"]["predicted_build_s"] = t_pred
            res["build"]["prediction"] = how
        refresh("build")
    # Stage 3 (last, so that a kill loses nothing else): expensive full-array pairs.
    for h_mm in args.expensive_full_pairs:
        log(f"expensive full-array pair {h_mm} mm vs {h_mm / 2} mm ...")
        pairs.append(make_pair(runner, "full", h_mm * 1e-3))
        res["recommendation_final"] = recommend(pairs, build_time_model(runner.memo, n_solves), runner.memo)
        refresh(f"expensive pair {h_mm} mm")
    if "recommendation_final" in res and res["recommendation_final"]["panel_size_mm"] != res["recommendation"]["panel_size_mm"]:
        log(f"NOTE: with the expensive pairs the recommendation becomes {res['recommendation_final']['panel_size_mm']} mm")
    refresh("done")
    print_tables(res)
    log(f"wrote {out} (total {res['total_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
