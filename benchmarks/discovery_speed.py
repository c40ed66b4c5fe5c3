"""Wall time of the default discovery run: every library candidate, three 6 s runs (issue 18's own case).

    PYTHONPATH=$PWD python benchmarks/discovery_speed.py [--modes narrow,full] [--seed 0]

The truth is the blind suite's steady wind (``tests/discover_truths.py``: 1.5 mN of surge force and its
pitch moment per float, not in the library), trained on WR2 + WR5 and held out on WR3, 6 s, 5 % noise,
as in the issue. :func:`fpvjax.discover.discover` runs with its defaults (every physics candidate, the
learned correction off), once per mode, each in its own process (so each compiles everything it uses;
the library leaves JAX's persistent compilation cache off):

* ``narrow``: a fit's sensitivities along its freed entries only (``DiscoveryProblem.fit_width`` = 4);
* ``full``: every evaluation along every entry (``fit_width = None``), as before.

Printed as a table and written to ``benchmarks/results/discovery_speed.json``: wall seconds (compilation
included), solves, tangents, the effects added and the final held-out error (the two modes must agree:
the narrow basis changes which columns are computed, not the fits), and the ratio full / narrow.
Target: the default run within 180 s on this machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
RESULTS = ROOT / "benchmarks" / "results" / "discovery_speed.json"
TARGET_S = 180.0


def run_mode(mode: str, seed: int, db, array) -> dict:
    from discover_truths import make
    from discovery_blind import OUT_CASES, _runs

    from fpvjax.discover import DiscoveryProblem, discover
    from fpvjax.discover._problem import FIT_WIDTH

    element, _ = make("wind", array)
    train, hold = _runs({}, OUT_CASES, seed, db, extra=element)
    t0 = time.perf_counter()
    problem = DiscoveryProblem(train, hold, db=db)
    problem.fit_width = None if mode == "full" else FIT_WIDTH
    result = discover(None, problem=problem)
    wall = time.perf_counter() - t0
    d = result.to_dict()
    return {"mode": mode, "seed": seed, "wall_s": wall, "candidates": len(problem.candidates), "parameters": problem.n_params,
            "solves": problem.n_jacobian, "tangents": problem.n_tangents, "effects": result.effects,
            "final_heldout": d["final"]["heldout_error"], "base_heldout": d["base"]["heldout_error"]}


def table(out: dict) -> str:
    rows = ["| mode | candidates | parameters | wall [s] | solves | tangents | effects | held-out base -> final |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in out["runs"]:
        rows.append(f"| {r['mode']} | {r['candidates']} | {r['parameters']} | {r['wall_s']:.0f} | {r['solves']} | "
                    f"{r['tangents']} | {', '.join(r['effects']) or 'none'} | {r['base_heldout']:.4g} -> {r['final_heldout']:.4g} |")
    if "full_over_narrow" in out:
        rows.append(f"\nfull / narrow wall time: {out['full_over_narrow']:.2f}; target {TARGET_S:.0f} s")
    return "\n".join(rows)


def main(argv=None) -> int:
    import subprocess

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default="narrow,full")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--one", help=argparse.SUPPRESS)  # run one mode in this process, print its JSON line
    args = ap.parse_args(argv)
    if args.one:
        import jax

        jax.config.update("jax_enable_x64", True)
        from _machine import loadavg

        from fpvjax.array import default_array
        from fpvjax.hydro import load_database

        array = default_array()
        entry = run_mode(args.one, args.seed, load_database(array), array)
        entry["load_average"] = loadavg()
        print("RESULT " + json.dumps(entry), flush=True)
        return 0
    import jax
    from _machine import machine_info

    out = {"machine": machine_info({"jax": jax.__version__}), "target_s": TARGET_S, "runs": []}
    for mode in args.modes.split(","):
        proc = subprocess.run([sys.executable, __file__, "--one", mode.strip(), "--seed", str(args.seed)],
                              capture_output=True, text=True, check=True)
        line = next(x for x in proc.stdout.splitlines() if x.startswith("RESULT "))
        out["runs"].append(json.loads(line[len("RESULT "):]))
        print(line, flush=True)
    walls = {r["mode"]: r["wall_s"] for r in out["runs"]}
    if {"narrow", "full"} <= set(walls):
        out["full_over_narrow"] = walls["full"] / walls["narrow"]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1, default=str))
    print(table(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
