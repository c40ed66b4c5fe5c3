"""The calibration benchmark's tables beyond :func:`bench_tables.calibration` (its solvers and long records)."""

from __future__ import annotations

from pathlib import Path

from bench_tables import _load, _source, _table


def calibration_solvers(results: Path) -> str:
    d = _load(results, "calibration")["solvers"]

    def cell(v):
        err = f"{v['relative_error']:.1e}" if v["relative_error"] == v["relative_error"] else "no reference"
        return f"{err}, {v['wall_s']:.2f} s" if v["ok"] else "fails (step budget)"

    rows = [[f"{e['case']}, {e['duration_s']:g} s{', lumped-mass lines' if e['mooring'] == 'lumped' else ''}",
             cell(e["tsit5"]), cell(e["dopri8"]), e["default"]] for e in d["runs"].values()]
    return (f"One forward of the calibration problem at the default start, rtol {d['rtol']:g}, atol {d['atol']:g}: relative "
            f"error of the residual against {d['reference']}, and wall time (best of two after the compile).\n\n"
            + _table(["run", "Tsit5", "Dopri8", "calibration's default"], rows)
            + _source("calibration", "`solvers`; `--solvers`"))


def calibration_long_records(results: Path) -> str:
    lr = _load(results, "calibration")["long_records"]
    rows = []
    for name in lr["after"]["cases"]:
        for label in ("before", "after"):
            e = lr.get(label, {}).get("cases", {}).get(name)
            if e is None:
                continue
            d, t = e["from_defaults"], e["from_truth"]
            code = (e.get("code") or lr[label].get("code") or {}).get("git_head") or "?"
            gap = e.get("max_gap_in_std_errors", max(e["gap_in_std_errors"].values()))
            cores = (e.get("machine") or lr[label].get("machine") or {}).get("affinity")
            rows.append([name, f"{label} ({code[:7]}{', one core' if cores == 1 else ''})", f"{d['wall_s']:.0f} s / {d['simulations']:.0f} / {d['iterations']}",
                         f"{t['wall_s']:.0f} s", f"{e['loss_excess_relative']:+.1e}", f"{gap:.3f}", f"{d['loadavg_before']:.1f}"])
    return ("Each case fitted from the model's defaults and from the truth, compilation included, on the 2-core machine "
            "(`before`: the code named, `after`: the current calibration; the load average at the start says how much else "
            "ran on the shared machine).\n\n"
            + _table(["case", "code", "from defaults: wall / simulations / iterations", "from the truth: wall",
                      "loss over the truth-started fit's (relative)", "largest parameter gap [SE]", "load average"], rows)
            + _source("calibration", "`long_records`; `--long`"))
