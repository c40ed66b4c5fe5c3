"""Nonlinear wave loads (issue 20): their cost against the linear model, and the reference cases side by side.

Usage::

    python benchmarks/nonlinear_waves.py cost [--duration 60] [--pairs 2] [--irregular-duration 60]
    python benchmarks/nonlinear_waves.py reference [--regular-duration 16] [--irregular-duration 20] [--cases WR1,WR10]
                                                   [--wave-loads linear,nonlinear,nonlinear-phase]
    python benchmarks/nonlinear_waves.py doc      # the docs tables from the JSON files

``cost``: the moored 3x2 array (quasi-static mooring, the case's reference damping) in WR3 and in
WIRR1 (256 components), ``run_case`` with ``wave_loads="linear"`` and ``"nonlinear"``, each compiled
by a first call; then ``--pairs`` back-to-back pairs (alternating which goes first), the ratio
nonlinear / linear of each pair and their median (target <= 1.5).  Writes
``benchmarks/results/nonlinear_waves.json``.

``reference``: :func:`fpvjax.study.wave_load_comparison` on WR1-WR10 and WIRR1-WIRR3 with the given
durations (the case's steady window of that duration), writes
``benchmarks/results/nonlinear_reference.json`` and regenerates the table of
``docs/nonlinear-waves.md`` between its ``<!-- table -->`` markers.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
RESULTS = HERE / "results"
DOC = HERE.parent / "docs" / "nonlinear-waves.md"


def _element_loop(f, args, n):
    """Like ``explicit_floor.rhs_loop`` for any ``f(*args)``: a compiled loop of ``n`` calls, each call's inputs
    moved by its output (nothing is hoisted); calling it returns the seconds it took."""
    import jax.numpy as jnp

    @jax.jit
    def loop(args):
        def body(i, a):
            x = sum(jnp.sum(leaf) for leaf in jax.tree_util.tree_leaves(f(*a)))
            return jax.tree_util.tree_map(lambda u: u + 1e-30 * x, a)
        return jax.lax.fori_loop(0, n, body, args)

    jax.block_until_ready(loop(args))

    def run():
        t0 = time.perf_counter()
        jax.block_until_ready(loop(args))
        return time.perf_counter() - t0

    return run


def rhs_costs(case, array, db, models, n=2000) -> dict:
    """Per right-hand-side cost [us]: the linear model's vector field, the nonlinear pressure element in the
    case's wave and in calm water (the wetted-surface geometry alone), at a displaced state; interleaved rounds,
    the best of each (``explicit_floor.rhs_costs``)."""
    import equinox as eqx
    import jax.numpy as jnp
    import numpy as np
    from explicit_floor import rhs_loop
    from explicit_floor import rhs_costs as interleaved_best

    from fpvjax.model._nonlinear_loads import NonlinearPressure, bind_wave_field

    nl = bind_wave_field(models["nonlinear"], case.wave(), db, array, duration=20.0)
    element = next(f for f in nl.forces if isinstance(f, NonlinearPressure))
    calm = eqx.tree_at(lambda e: e.drive, element, None, is_leaf=lambda x: x is None)
    q = jnp.asarray(np.random.default_rng(0).normal(size=(array.n_floats, 6)) * [0.05, 0.05, 0.01, 0.05, 0.05, 0.05])
    t = jnp.asarray(12.3)
    loops = {"linear_vector_field_us": rhs_loop(models["linear"], q, None, n_eval=n),
             "nonlinear_element_us": _element_loop(lambda t, q: element(t, q, q, None, nl)[0], (t, q), n),
             "calm_element_us": _element_loop(lambda t, q: calm(t, q, q, None, nl)[0], (t, q), n)}
    out = {k: 1e6 * v for k, v in interleaved_best(loops, n, rounds=5).items()}
    inc = element.drive.incident
    out["components"] = int(inc.omega.size)
    if inc.expansion is not None:
        out["series_terms"], out["series_rank"] = list(inc.expansion.terms), inc.expansion.rank
    print(f"  per right-hand side: linear vector field {out['linear_vector_field_us']:.1f} us, nonlinear element "
          f"{out['nonlinear_element_us']:.1f} us ({out['calm_element_us']:.1f} us of it in calm water)")
    return out


def cost(duration: float, pairs: int, irregular_duration: float | None = None) -> dict:
    from _machine import loadavg, machine_info

    from fpvjax.array import default_array
    from fpvjax.cases import load_case
    from fpvjax.hydro import load_database
    from fpvjax.sim import case_model, run_case

    array = default_array()
    db = load_database(array)
    out = {"machine": machine_info({"jax": jax.__version__}), "duration_s": duration, "pairs": pairs, "cases": {}}
    for name in ("WR3", "WIRR1"):
        case = load_case(name)
        span = duration if case.kind == "regular" or irregular_duration is None else irregular_duration
        models = {wl: case_model(array, case, db=db, wave_loads=wl)[0] for wl in ("linear", "nonlinear")}
        first, times, steps = {}, {wl: [] for wl in models}, {}
        for wl, m in models.items():
            t0 = time.perf_counter()
            cr = run_case(case, array, model=m, db=db, duration=span)
            first[wl] = time.perf_counter() - t0
            steps[wl] = int(cr.simulation.num_steps)
        for i in range(pairs):
            order = ("linear", "nonlinear") if i % 2 == 0 else ("nonlinear", "linear")
            for wl in order:
                t0 = time.perf_counter()
                run_case(case, array, model=models[wl], db=db, duration=span)
                times[wl].append(time.perf_counter() - t0)
        ratios = [b / a for a, b in zip(times["linear"], times["nonlinear"])]
        per_rhs = rhs_costs(case, array, db, models)
        out["cases"][name] = {"first_call_s": first, "run_s": times, "steps": steps, "ratios": ratios,
                              "median_ratio": statistics.median(ratios), "target_ratio": 1.5,
                              "loadavg": loadavg(), "components": per_rhs["components"], "duration_s": span,
                              "per_rhs": per_rhs}
        print(f"{name}: linear {statistics.median(times['linear']):.1f} s, nonlinear {statistics.median(times['nonlinear']):.1f} s "
              f"for {span:g} s simulated; ratio {statistics.median(ratios):.2f} (target <= 1.5); steps {steps}")
    return out


def _fmt(x, scale=1.0, digits=3):
    return "-" if x is None else f"{x * scale:.{digits}g}"


def table(ref: dict) -> str:
    rows = [("| case | model | surge mean [mm] | surge max / min [mm] | surge 1st harm. [mm] | heave ampl. [mm] | "
             "line 1 mean / max [N] | line 3 mean / max [N] | diag. snatches |"),
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    def order(name):  # WR1 ... WR10, then WIRR1 ... WIRR3
        head = name.rstrip("0123456789")
        return head != "WR", int(name[len(head):] or 0)

    for name, c in sorted(ref["cases"].items(), key=lambda kv: order(kv[0])):
        for wl in ref["wave_loads"]:
            if wl not in c:  # a model run on some cases only (``--wave-loads``)
                continue
            r = c[wl]
            heave = r["heave_amplitude_m"] if r["heave_amplitude_m"] is not None else None
            rows.append(f"| {name} | {wl} | {_fmt(r['surge_mean_m'], 1e3)} | {_fmt(r['surge_max_m'], 1e3)} / "
                        f"{_fmt(r['surge_min_m'], 1e3)} | {_fmt(r['surge_first_harmonic_m'], 1e3)} | "
                        f"{_fmt(heave, 1e3) if heave is not None else 'std ' + _fmt(r['heave_std_m'], 1e3)} | "
                        f"{_fmt(r['line1_tension_mean_N'])} / {_fmt(r['line1_tension_max_N'])} | "
                        f"{_fmt(r['line3_tension_mean_N'])} / {_fmt(r['line3_tension_max_N'])} | "
                        f"{r['diagonal_snatch_events']} |")
    durations = sorted({(c["kind"], c["duration_s"]) for c in ref["cases"].values()})
    note = "; ".join(f"{k} cases {d:g} s" for k, d in durations)
    return "\n".join(rows) + f"\n\nSimulated time per run: {note} (statistics over each case's steady window).\n"


def cost_table(out: dict) -> str:
    rows = ["| case | components | simulated [s] | linear [s] | nonlinear [s] | ratio (median of pairs) | target | "
            "linear RHS [us] | nonlinear element [us] | of it in calm water [us] | series M x N, rank |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, c in out["cases"].items():
        r = c.get("per_rhs", {})
        us = [_fmt(r.get(k)) for k in ("linear_vector_field_us", "nonlinear_element_us", "calm_element_us")]
        us.append(f"{r['series_terms'][0]} x {r['series_terms'][1]}, {r['series_rank']}" if "series_terms" in r else "-")
        rows.append(f"| {name} | {c['components']} | {c['duration_s']:g} | {statistics.median(c['run_s']['linear']):.1f} | "
                    f"{statistics.median(c['run_s']['nonlinear']):.1f} | {c['median_ratio']:.2f} | <= {c['target_ratio']:g} | "
                    + " | ".join(us) + " |")
    return "\n".join(rows) + (f"\n\nWall time of `run_case` (statics, solve, outputs) after a compiling first call; "
                              f"{out['pairs']} back-to-back pair(s).  Per right-hand side: one call inside a compiled "
                              "loop, at a displaced state (`benchmarks/results/nonlinear_waves.json`).\n")


def write_doc_table(text_block: str, marker: str = "table") -> None:
    text = DOC.read_text()
    start, end = f"<!-- {marker} -->", f"<!-- /{marker} -->"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        DOC.write_text(head + start + "\n" + text_block + end + tail)


def reference(regular_duration: float, irregular_duration: float, cases, wave_loads=("linear", "nonlinear")) -> dict:
    from fpvjax.cases import load_case
    from fpvjax.study import wave_load_comparison

    durations = {n: regular_duration if load_case(n).kind == "regular" else irregular_duration for n in cases}
    t0 = time.perf_counter()
    ref = wave_load_comparison(tuple(cases), durations=durations, wave_loads=tuple(wave_loads))
    ref["wall_s"] = time.perf_counter() - t0
    return ref


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    c = sub.add_parser("cost")
    c.add_argument("--duration", type=float, default=60.0)
    c.add_argument("--pairs", type=int, default=2)
    c.add_argument("--irregular-duration", type=float, help="simulated time of the WIRR1 run (default --duration)")
    r = sub.add_parser("reference")
    r.add_argument("--regular-duration", type=float, default=16.0)
    r.add_argument("--irregular-duration", type=float, default=20.0)
    r.add_argument("--cases", default=",".join([f"WR{i}" for i in range(1, 11)] + ["WIRR1", "WIRR2", "WIRR3"]))
    r.add_argument("--wave-loads", default="linear,nonlinear",
                   help="comma-separated models (fpvjax.model.WAVE_LOADS), merged into the file case by case")
    sub.add_parser("doc", help="regenerate the tables of docs/nonlinear-waves.md from the JSON files")
    args = p.parse_args(argv)
    RESULTS.mkdir(exist_ok=True)
    if args.what == "doc":
        for name, make, marker in (("nonlinear_reference.json", table, "table"), ("nonlinear_waves.json", cost_table, "cost")):
            if (RESULTS / name).exists():
                write_doc_table(make(json.loads((RESULTS / name).read_text())), marker)
        return
    if args.what == "cost":
        out = cost(args.duration, args.pairs, args.irregular_duration)
        (RESULTS / "nonlinear_waves.json").write_text(json.dumps(out, indent=1))
        write_doc_table(cost_table(out), "cost")
    else:
        cases = [s.strip() for s in args.cases.split(",") if s.strip()]
        path = RESULTS / "nonlinear_reference.json"
        models = [s.strip() for s in args.wave_loads.split(",") if s.strip()]
        ref = reference(args.regular_duration, args.irregular_duration, cases, models)
        if path.exists():  # merge: cases and models run separately land in one file
            old = json.loads(path.read_text())
            for name, entry in ref["cases"].items():
                old["cases"].setdefault(name, {}).update(entry)
            order = list(old.get("wave_loads", [])) + [m for m in models if m not in old.get("wave_loads", [])]
            ref = {**old, "wave_loads": order, "wall_s": old.get("wall_s", 0.0) + ref["wall_s"]}
        path.write_text(json.dumps(ref, indent=1))
        write_doc_table(table(ref))
        print(table(ref))


if __name__ == "__main__":
    main()
