"""Blind suite of the discrepancy workflow: seeded truths it does not see, scored, written to JSON.

    PYTHONPATH=$PWD python benchmarks/discovery_blind.py [--only wind,sensor_gain,...] [--seeds 0,1] [--learned-steps 40]

Scenarios (truth elements in ``tests/discover_truths.py``; library effects through ``synthetic_run``):

* out-of-library (``wind``, ``rope_lengths``, ``rope_hysteresis``, ``reflection``, ``sum_frequency``,
  ``turning_current``): train WR2 + WR5, held out WR3, the learned correction on; scored: no library
  effect accepted outside its range (and which were accepted), the learned correction's fraction of
  the held-out gap to the noise floor closed (>= 0.5 passes), and whether its strongest generic term
  has the truth's DOF and kind;
* in-library at new magnitudes and cases (``friction_1mN``, ``absorption_8pc``, ``cubic_2e4``,
  ``absorption_friction``: two at once): train WR1 + WR4, held out WR6; scored: named first, every
  parameter within 15 %;
* measurement artifacts (``sensor_gain``: line1 load cell 5 % high; ``sensor_lag``: body1 surge 20 ms
  late), physics and sensor candidates offered together: scored: the first step is the sensor effect;
* ``no_effect``: truth = the base model; scored: nothing added.

Every run is appended to ``benchmarks/results/discovery_blind.json`` (keyed by scenario and seed, so
short sessions accumulate); the table in ``docs/discovery-honesty.md`` is generated from it
(``python benchmarks/discovery_blind.py --table``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

RESULTS = ROOT / "benchmarks" / "results" / "discovery_blind.json"
CANDIDATES = ("drag_surge", "absorption", "pulley_friction", "cubic_mooring", "rope_slack", "wave_height")
SENSORS = ("sensor.line1_tension.gain", "sensor.line3_tension.gain", "sensor.rope1_tension.gain",
           "sensor.body1_surge.lag", "sensor.body1_pitch.lag", "sensor.body4_surge.lag")
DURATION, NOISE = 6.0, 0.05
DAMPING = {"damping.quadratic.surge": 4.5}
OUT_CASES = (("WR2", "WR5"), ("WR3",))
IN_CASES = (("WR1", "WR4"), ("WR6",))
IN_LIBRARY = {
    "friction_1mN": {"pulley_friction": {"friction_force": 1.0e-3}},
    "absorption_8pc": {"absorption": {"mass_fraction": 0.08}},
    "cubic_2e4": {"cubic_mooring": {"cubic_stiffness": 2.0e4}},
    "absorption_friction": {"absorption": {"mass_fraction": 0.12}, "pulley_friction": {"friction_force": 1.5e-3}},
}
ARTIFACTS = {"sensor_gain": {"sensor.line1_tension.gain": {"gain": 0.05}},
             "sensor_lag": {"sensor.body1_surge.lag": {"lag": 0.02}}}


def _run_order(key: str):
    """Runs keyed ``scenario#seed`` in scenario order, then by seed as a number."""
    scenario, _, seed = key.partition("#")
    return scenario, int(seed) if seed.isdigit() else 0


def _runs(hidden, cases, seed, db, *, extra=None, candidates=CANDIDATES):
    from fpvjax.calibrate import synthesize
    from fpvjax.discover import synthetic_run, truth_model

    train, hold = cases
    out = []
    for j, group in enumerate((train, hold)):
        runs = []
        for i, case in enumerate(group):
            s = 100 * seed + 10 * j + i
            if extra is None:
                runs.append(synthetic_run(case, hidden, candidates=candidates, db=db, duration=DURATION, seed=s,
                                          noise_frac=NOISE, params=DAMPING))
            else:
                model, db_ = truth_model(case, (extra,), db=db, params=DAMPING, duration=DURATION)
                runs.append(synthesize(case, model=model, effects=(model.element(extra.name),), db=db_, duration=DURATION,
                                       seed=s, noise_frac=NOISE, params=DAMPING))
        out.append(runs)
    return out


def _accepted_in_range(result) -> bool:
    from fpvjax.discover._library import admissible_range

    p = result.problem
    for s in result.steps:
        for name, v in s.parameters.items():
            lo, hi = admissible_range(name, p.array)
            if not lo <= v["value"] <= hi:
                return False
    return True


def run_scenario(name: str, seed: int, db, array, learned_steps: int) -> dict:
    from discover_truths import OUT_OF_LIBRARY, make

    from fpvjax.discover import discover

    t0 = time.perf_counter()
    entry = {"scenario": name, "seed": seed}
    if name in OUT_OF_LIBRARY:
        element, expect = make(name, array)
        train, hold = _runs({}, OUT_CASES, seed, db, extra=element)
        t1 = time.perf_counter()
        result = discover(train, hold, candidates=CANDIDATES, db=db, learned=False)
        learned = None
        if not result.final["residual_white"]:
            from fpvjax.discover import learned_correction

            learned = learned_correction(result.problem, result.fits[-1], result.heldouts[-1], steps=learned_steps,
                                         noise_floor=result.final["noise_floor"]).to_dict()
        # the strongest term that holds with one value in every training run (the run-dependent ones are not named)
        # (of the rope term when it alone closes more of the gap than the float term)
        # (or of the generic terms fitted directly when they close more of it than both)
        terms = ({"ropes": learned.get("rope_terms", []), "terms": learned.get("direct_terms", [])}
                 .get(learned.get("primary"), learned["generic_terms"])) if learned else []
        # and the records see (dropping it from the description loses some of what the description closes)
        unseen = ((learned or {}).get("description") or {}).get("unseen", [])
        top = next((t for t in terms if t.get("consistent", True) and t["words"] not in unseen), None)
        entry.update(kind="out-of-library", expect=expect, accepted=result.effects,
                     accepted_in_range=_accepted_in_range(result),
                     learned_gap_closed=learned["gap_closed"] if learned else None,
                     learned_summary=learned["summary"] if learned else "residual white: no learned correction",
                     learned_named=learned["named"] if learned else None,
                     learned_primary=learned.get("primary") if learned else None,
                     learned_part_gap=learned.get("part_gap") if learned else None,
                     top_term=top and {k: top[k] for k in ("kind", "dof", "value", "words")},
                     run_dependent=[t["words"] for t in (learned or {}).get("generic_terms", [])
                                    if not t.get("consistent", True) and t["share"] >= 0.02],
                     # named only when the named terms, simulated alone, close half the learned correction's gap
                     description=(learned or {}).get("description"),
                     description_holds=bool(((learned or {}).get("description") or {}).get("holds")),
                     right_dof=bool(top and any(top["dof"] == d for d, _ in expect)),
                     right_kind=bool(top and any(top["dof"] == d and top["kind"] == k for d, k in expect)),
                     training_loss_finite=bool(learned is None or all(math.isfinite(v) for v in learned["training_loss"])))
    elif name in IN_LIBRARY or name in ARTIFACTS or name == "no_effect":
        hidden = IN_LIBRARY.get(name) or ARTIFACTS.get(name) or {}
        candidates = CANDIDATES + SENSORS if name in ARTIFACTS else CANDIDATES
        cases = IN_CASES if name in IN_LIBRARY else OUT_CASES
        train, hold = _runs(hidden, cases, seed, db, candidates=candidates)
        t1 = time.perf_counter()
        result = discover(train, hold, candidates=candidates, db=db)
        found = {}
        for s in result.steps:
            for pname, v in s.parameters.items():
                found[pname] = v["value"]
        truth = {(f"effect.{e}.{p}" if not e.startswith("sensor.") else e): v for e, ps in hidden.items() for p, v in ps.items()}
        within = {k: (abs(found[k] - v) <= 0.15 * abs(v)) if k in found else False for k, v in truth.items()}
        first = result.effects[0] if result.effects else None
        entry.update(kind="in-library" if name in IN_LIBRARY else ("artifact" if name in ARTIFACTS else "no-effect"),
                     hidden=hidden, accepted=result.effects, first=first,
                     named_first=bool(first in hidden) if hidden else first is None,
                     within_15pc=within, found={k: found.get(k) for k in truth},
                     accepted_in_range=_accepted_in_range(result),
                     physics_before_sensor=bool(name in ARTIFACTS and first is not None and not first.startswith("sensor.")))
    else:
        raise KeyError(name)
    d = result.to_dict()
    entry.update(base_heldout=d["base"]["heldout_error"], final_heldout=d["final"]["heldout_error"],
                 noise_floor=d["final"]["noise_floor"],
                 steps=[{"effect": s["effect"], "gap_closed": s["gap_closed"], "delta_bic": s["delta_bic"]} for s in d["steps"]],
                 rejected=d["rejected"] and {"effect": d["rejected"]["effect"], "why": d["rejected"]["explained"]},
                 seconds_synthesis=round(t1 - t0, 1), seconds_discovery=round(time.perf_counter() - t1, 1))
    return entry


def table(data: dict) -> str:
    """The Markdown table of every recorded run (docs/discovery-honesty.md)."""
    lines = ["| scenario | kind | seed | accepted | in range | base -> final held-out (floor) | verdict | discovery time [s] (load) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for key in sorted(data["runs"], key=_run_order):
        e = data["runs"][key]
        if e["kind"] == "out-of-library":
            verdict = _out_verdict(e)
        elif e["kind"] == "no-effect":
            verdict = "nothing added" if not e["accepted"] else f"FALSE: {e['accepted']}"
        else:
            parts = []
            for k, ok in e["within_15pc"].items():
                got = e["found"][k]
                parts.append(f"{k.rsplit('.', 1)[-1]} {'within 15 %' if ok else 'off'} "
                             f"({'not found' if got is None else f'{got:.4g}'})")
            verdict = f"first {e['first']}; " + ", ".join(parts)
        lines.append(f"| {e['scenario']} | {e['kind']} | {e['seed']} | {', '.join(e['accepted']) or 'none'} | "
                     f"{'yes' if e['accepted_in_range'] else 'NO'} | {e['base_heldout']:.3g} -> {e['final_heldout']:.3g} "
                     f"({e['noise_floor']:.3g}) | {verdict} | {e['seconds_discovery']:.0f} ({e.get('load_average', '?')}) |")
    outs = [data["runs"][k] for k in sorted(data["runs"], key=_run_order) if data["runs"][k]["kind"] == "out-of-library"]
    notes = [f"- {e['scenario']} (seed {e['seed']}): {e['learned_summary']}" for e in outs]
    if outs:
        half = sum(1 for e in outs if (e["learned_gap_closed"] or 0) >= 0.5)
        named = [e for e in outs if e.get("description_holds")]
        right = sum(1 for e in named if e["right_dof"] and e["right_kind"])
        notes = [f"Out-of-library runs: {len(outs)}; the learned correction closes at least half of the gap in {half}; "
                 f"a description is named in {len(named)}, with the truth's DOF and kind in {right} and wrongly in "
                 f"{len(named) - right}; nothing is named in {len(outs) - len(named)}.", ""] + notes
    return "\n".join(lines + ([""] + notes if notes else []))


def _out_verdict(e: dict) -> str:
    """An out-of-library row's verdict: the learned correction's share of the gap, then what is named (only a
    description that holds) and whether it is the truth's DOF and kind."""
    gap = e["learned_gap_closed"]
    if gap is None:
        return e["learned_summary"]
    text = f"learned: {100 * gap:.0f} % of gap; "
    d = e.get("description") or {}
    closed = d.get("gap_closed")
    if e.get("description_holds"):
        top = e["top_term"]["words"] if e["top_term"] else "-"
        return text + (f"named ({100 * closed:.0f} % alone): {top}; DOF {'right' if e['right_dof'] else 'wrong'}, "
                       f"kind {'right' if e['right_kind'] else 'wrong'}")
    if d.get("learned_short"):
        return text + "not named (the learned correction closed under half)"
    if not d.get("terms"):
        return text + "not named (no term holds with one value in every training run)"
    if closed is not None and closed == closed:
        return text + f"not named (the named terms alone close {100 * closed:.0f} %)"
    return text + "not named"


def ranges_table() -> str:
    from fpvjax.discover import effect_table

    lines = ["| parameter | unit | typical | physical range |", "| --- | --- | --- | --- |"]
    for e in effect_table().values():
        for p in e["parameters"].values():
            lo, hi = p["range"]
            lines.append(f"| `{p['name']}` | {p['unit']} | {p['typical']:g} | [{lo:.4g}, {hi:.4g}] |")
    return "\n".join(lines)


def grid_table() -> str:
    path = ROOT / "benchmarks" / "results" / "discovery_grid_rate.json"
    if not path.exists():
        return "(not measured yet: run `benchmarks/discovery_grid_rate.py`)"
    data = json.loads(path.read_text())
    lines = ["| case | grid | normalised misfit, all channels | worst channel | its misfit |", "| --- | --- | --- | --- | --- |"]
    for case, per in data["cases"].items():
        for rate, v in per.items():
            lines.append(f"| {case} | {rate} Hz | {v['total']:.2e} | {v['worst_channel']} | {v['worst']:.2e} |")
    return "\n".join(lines)


def write_docs(data: dict) -> None:
    import re

    doc = ROOT / "docs" / "discovery-honesty.md"
    text = doc.read_text()
    for marker, body in (("ranges-table", ranges_table()), ("grid-table", grid_table()), ("blind-table", table(data))):
        block = f"<!-- {marker} -->\n{body}\n<!-- /{marker} -->"
        text = re.sub(rf"<!-- {marker} -->.*?<!-- /{marker} -->", lambda _m, b=block: b, text, flags=re.DOTALL)
    doc.write_text(text)


def _commit() -> str:
    """The checkout's commit when the run starts (its code is imported then), marked ``+dirty`` when the code it runs
    (fpvjax/, benchmarks/ but the results, tests/) has uncommitted changes."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--", "fpvjax", "benchmarks", "tests", ":!benchmarks/results")
    except OSError:
        return "?"
    return head + ("+dirty" if dirty else "")


def main(argv=None) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    from discover_truths import OUT_OF_LIBRARY

    from _machine import loadavg, machine_info

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated scenarios (default: all)")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    ap.add_argument("--learned-steps", type=int, default=40)
    ap.add_argument("--table", action="store_true", help="print the Markdown table of the recorded runs and exit")
    ap.add_argument("--write-docs", action="store_true", help="fill the generated tables of docs/discovery-honesty.md")
    args = ap.parse_args(argv)
    data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {"runs": {}}
    if args.table:
        print(table(data))
        return 0
    if args.write_docs:
        write_docs(data)
        return 0
    from fpvjax.array import default_array
    from fpvjax.hydro import load_database

    array = default_array()
    db = load_database(array)
    commit = _commit()
    names = args.only.split(",") if args.only else list(OUT_OF_LIBRARY) + list(IN_LIBRARY) + list(ARTIFACTS) + ["no_effect"]
    for seed in (int(s) for s in args.seeds.split(",")):
        for name in names:
            entry = run_scenario(name, seed, db, array, args.learned_steps)
            entry["load_average"] = loadavg()
            entry["commit"] = commit
            # re-read before writing: another run of this script may have added its rows since this one started
            data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {"runs": {}}
            data["runs"][f"{name}#{seed}"] = entry
            data["machine"] = machine_info({"jax": jax.__version__})
            data["settings"] = {"duration_s": DURATION, "noise_frac": NOISE, "candidates": CANDIDATES, "sensors": SENSORS,
                                "out_of_library_cases": OUT_CASES, "in_library_cases": IN_CASES,
                                "learned_steps": args.learned_steps}
            RESULTS.parent.mkdir(parents=True, exist_ok=True)
            RESULTS.write_text(json.dumps(data, indent=1, default=str))
            print(json.dumps({k: entry[k] for k in entry if k not in ("learned_summary",)}, default=str), flush=True)
    print(table(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
