"""FPV designs: the hinged full-scale array with fenders, panels in wind, current and corner catenaries.

Usage::

    python benchmarks/fpv_designs.py                 # sizes 2x3, 6x6, 10x10 (~15 min here)
    python benchmarks/fpv_designs.py --sizes 2x3,6x6,10x10,20x20
    python benchmarks/fpv_designs.py --quick         # smoke run (2x3 and 6x6, 10 s simulated)
    python benchmarks/fpv_designs.py --design-only   # only the checked design derivative
    python benchmarks/fpv_designs.py --sizes 2x3,6x6,10x10,20x20 --duration 5 --no-gradient

For each size: the hydrodynamic database (``interaction="none"``: one full-scale pontoon solved
by capytaine at a coarse mesh, replicated with the wave phase of each float's position), the
model (per-float radiation; hinges along x, ropes along y, fenders on every facing edge, panel
wind with an NPD gust realisation, a uniform current, four anchored corner catenaries), and a
simulation of the operational case ``FPV-OPER`` (JONSWAP Hs 1 m, Tp 5 s at 0 deg; wind 10 m/s at
15 deg; current 0.3 m/s at 30 deg).  Timed: the compile + first run, then the median of
``REPEATS`` runs of the compiled solve, as wall seconds per simulated second, and the same
array with the reference rope pattern (ropes along x too, no hinges) as the peer, in
back-to-back pairs (the ratio of the pairs' times; ``time_domain.paired_ratio``).  Also the
design statistics of the 10x10 (or largest) run: DEL and MPM of the worst hinge moment and
fender force, the fender contacts, and the design derivative on the 2x3 array:
d(Dirlik DEL of the worst hinge's moment)/d(hinge rotational stiffness) by reverse-mode autodiff,
checked against central differences (``fpvjax.sweep.checked_derivative``), with the cross-row ropes
and without them, and the DEL after one first-order step where the derivative passes its check
(``--design-only`` reruns just this part).

Writes ``benchmarks/results/fpv_designs.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import diffrax
import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import code_info, loadavg, machine_info  # noqa: E402

from fpvjax.analysis import dirlik_del, periodogram, run_design_statistics, spectral_moments  # noqa: E402
from fpvjax.cases import hinged_array, hinged_cases  # noqa: E402
from fpvjax.hydro import HydroSettings, load_database  # noqa: E402
from fpvjax.model import assemble, force_elements, set_parameters  # noqa: E402
from fpvjax.sim import SolverSettings, environment_elements, simulate, simulation_to_run  # noqa: E402
from fpvjax.sim._simulate import solve  # noqa: E402
from fpvjax.waves import wave_load  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "fpv_designs.json"
REPEATS = 3
HYDRO = HydroSettings(panel_size=0.8, omegas=tuple(float(w) for w in np.linspace(2 * np.pi / 20.0, 2 * np.pi / 2.5, 10)),
                      headings_deg=(0.0,), interaction="none", drift=False)
SETTINGS = SolverSettings(rtol=1e-5, atol=1e-6)


def build(n_rows, n_cols, pattern="hinged", case=None):
    arr = hinged_array(n_rows, n_cols)
    if pattern == "ropes":
        from fpvjax.array import lattice_array

        ref = lattice_array(n_rows, n_cols, float_type=arr.float_types[0], gap=1.0, straight_stiffness=2.0e6,
                            diagonal_stiffness=2.0e6, mooring=False, environment=arr.environment, scale=1.0, fenders=True,
                            fender_properties=dict(stiffness=2.0e6, damping=2.0e4, max_penetration=0.25, smoothing=2e-3))
        arr = ref.replace(panels=arr.panels)
    case = case or hinged_cases()[0]
    db = load_database(arr, HYDRO, progress=False)
    if pattern == "ropes":
        arr = arr.replace(anchor_lines=hinged_array(n_rows, n_cols).anchor_lines)
    elements = force_elements(arr) + environment_elements(arr, case)
    model = assemble(arr, db, forces=elements, radiation="per-float")
    return arr, db, model, case


def timed_run(model, load, duration):
    y0 = model.initial_state()
    ts = (jnp.arange(0.0, duration, 0.5),)
    max_steps = 200000

    def run():
        ys, result, steps = solve(model, load, y0, ts, float(duration), SETTINGS, max_steps)
        jax.block_until_ready(ys)
        return bool(result == diffrax.RESULTS.successful), int(steps)

    s = time.perf_counter()
    first = run()
    compile_and_first = time.perf_counter() - s
    return run, first, compile_and_first


def size_row(n_rows, n_cols, duration):
    out = {"size": f"{n_rows}x{n_cols}", "floats": n_rows * n_cols, "duration_s": duration, "load_before": loadavg()}
    runs = {}
    for pattern in ("hinged", "ropes"):
        s = time.perf_counter()
        _, db, model, case = build(n_rows, n_cols, pattern)
        out[f"{pattern}_build_s"] = time.perf_counter() - s
        load = wave_load(case.wave(), db, duration=duration)
        run, (result, steps), first = timed_run(model, load, duration)
        out[f"{pattern}_compile_and_first_s"] = first
        out[f"{pattern}_steps"] = steps
        out[f"{pattern}_successful"] = result
        runs[pattern] = run
    ta, tb = [], []
    for i in range(REPEATS):
        order = ("hinged", "ropes") if i % 2 == 0 else ("ropes", "hinged")
        for p in order:
            s = time.perf_counter()
            runs[p]()
            (ta if p == "hinged" else tb).append(time.perf_counter() - s)
    out["hinged_wall_per_simulated_s"] = statistics.median(ta) / duration
    out["ropes_wall_per_simulated_s"] = statistics.median(tb) / duration
    out["hinged_over_ropes_median_pair_ratio"] = statistics.median([a / b for a, b in zip(ta, tb)])
    out["load_after"] = loadavg()
    return out


def design_summary(n_rows, n_cols, duration):
    _, db, model, case = build(n_rows, n_cols)
    load = wave_load(case.wave(), db, duration=duration)
    sim = simulate(model, load, duration=duration, settings=SETTINGS, tension_rate=10.0, motion_rate=2.0)
    run = simulation_to_run(sim, None)
    stats = run_design_statistics(run, window=(0.25 * duration, duration), slope=3.0)
    hinge = {k: v for k, v in stats.items() if k.startswith("hinge") and k.endswith("_moment_x")}
    fender = {k: v for k, v in stats.items() if k.startswith("fender")}
    worst_h = max(hinge, key=lambda k: hinge[k]["del"])
    worst_f = max(fender, key=lambda k: fender[k]["mpm"] or 0.0)
    return {"size": f"{n_rows}x{n_cols}", "duration_s": duration, "worst_hinge_moment": {worst_h: hinge[worst_h]},
            "worst_fender": {worst_f: fender[worst_f]},
            "fender_contacts": int(sum(v.get("contact_events", 0) for v in fender.values())),
            "anchor_tension_max_N": max(float(np.max(sim.outputs[f"anchor{j}_tension"])) for j in range(1, 5))}


#: The design derivative's solver: a constant step (inside the explicit stability limit of the joints), so the
#: computed DEL is a smooth function of the stiffness wherever the physics is (an adaptive step sequence that
#: changes with the parameter would add its own noise to the central differences).
DESIGN_SETTINGS = SolverSettings(step=0.005)


def without_ropes(model):
    """The same array with its cross-row ropes taken out: rows joined only by their fenders."""
    return model.without_forces("ropes")


def design_gradient(duration):
    """The checked derivative of the worst hinge's Dirlik DEL with respect to the hinges' rotational stiffness on
    the 2x3 array, with its cross-row ropes (the example) and without them, and one first-order step where the
    derivative passes its check (``fpvjax.sweep.checked_derivative``)."""
    from fpvjax.sweep import checked_derivative, first_order_step

    _, db, model, case = build(2, 3)
    load = wave_load(case.wave(), db, duration=duration)
    dt = 0.25
    ts = jnp.arange(0.25 * duration, duration, dt)
    out = {"duration_s": duration, "solver_step_s": DESIGN_SETTINGS.step, "variants": {}}
    for label, base in (("ropes", model), ("no_ropes", without_ropes(model))):
        def dels(k_r, base=base):
            m = set_parameters(base, {"hinges.rotational_stiffness": k_r})
            (states,), _, _ = solve(m, load, m.initial_state(), (ts,), float(duration), DESIGN_SETTINGS, 200000)
            mx = jax.vmap(lambda q, v: m.element("hinges").joint_loads(q, v, m)[1][:, 0])(states.q, states.v)

            def one(x):
                f, s = periodogram(x, dt)
                return dirlik_del(*spectral_moments(f, s), slope=3.0, duration=0.75 * duration,
                                  reference_cycles=0.75 * duration)

            return jax.vmap(one, in_axes=1)(mx)

        k0 = float(base.element("hinges").stiffness[0, 3])
        s = time.perf_counter()
        d0 = np.asarray(dels(k0))
        worst = int(np.argmax(d0))
        check = checked_derivative(lambda k: dels(k)[worst], k0, rel_steps=(1e-3, 1e-2))
        row = {"worst_hinge": base.element("hinges").joint_names[worst], "dels0_Nm": d0.tolist(),
               "check": check.to_dict()}
        k1 = first_order_step(check, target=0.5 * check.value)  # halve the worst DEL to first order
        if k1 is not None:
            d1 = np.asarray(dels(k1))
            row.update(k_r1_Nm_per_rad=k1, predicted_del1_Nm=check.value + check.derivative * (k1 - k0),
                       del1_Nm=float(d1[worst]), dels1_Nm=d1.tolist(), worst_del1_Nm=float(d1.max()))
        row["wall_s"] = time.perf_counter() - s
        out["variants"][label] = row
        print(f"{label}: {check.reason}", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="2x3,6x6,10x10")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per timing run (full scale)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--design-only", action="store_true", help="only the design derivative (kept beside the sizes)")
    ap.add_argument("--no-gradient", action="store_true", help="keep the design derivative already in the JSON")
    args = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in ("2x3,6x6" if args.quick else args.sizes).split(",")]
    duration = 10.0 if args.quick else args.duration
    os.environ.setdefault("CAPYTAINE_PROGRESS_BAR", "False")
    result = {"machine": machine_info({"jax": jax.__version__}), "code": code_info(), "settings":
              {"rtol": SETTINGS.rtol, "atol": SETTINGS.atol, "solver": SETTINGS.solver, "repeats": REPEATS,
               "panel_size_m": HYDRO.panel_size, "n_omega": len(HYDRO.omegas), "interaction": HYDRO.interaction}}
    if args.design_only:
        result = json.loads(OUT.read_text()) if OUT.exists() else result
        result["design_gradient"] = design_gradient(2 * duration)
        result["design_gradient"].update(machine=machine_info({"jax": jax.__version__}), code=code_info())
        OUT.write_text(json.dumps(result, indent=1))
        print(f"wrote {OUT}")
        return
    previous = json.loads(OUT.read_text()) if OUT.exists() else {}
    rows = []
    for n_rows, n_cols in sizes:
        rows.append(size_row(n_rows, n_cols, duration))
        print(f"{rows[-1]['size']:>6} floats {rows[-1]['floats']:4d}: hinged {rows[-1]['hinged_wall_per_simulated_s']:.3f} "
              f"s/s ({rows[-1]['hinged_steps']} steps), ropes {rows[-1]['ropes_wall_per_simulated_s']:.3f} s/s, "
              f"pair ratio {rows[-1]['hinged_over_ropes_median_pair_ratio']:.2f}", flush=True)
        result["sizes"] = rows
        result["growth_exponent"] = growth_exponents(rows)
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps({**previous, **result}, indent=1))  # each size kept as it is measured
    print(f"growth exponents (wall per simulated second against floats): {result['growth_exponent']}", flush=True)
    largest = max(sizes, key=lambda s: s[0] * s[1])
    result["design"] = design_summary(*largest, 2 * duration)
    print(json.dumps(result["design"], indent=1), flush=True)
    if args.no_gradient and "design_gradient" in previous:
        result["design_gradient"] = previous["design_gradient"]
    else:
        result["design_gradient"] = design_gradient(2 * duration)
        print(json.dumps(result["design_gradient"], indent=1), flush=True)
    OUT.write_text(json.dumps(result, indent=1))
    print(f"wrote {OUT}")


def growth_exponents(rows):
    """Least-squares slope of log(wall per simulated second) against log(floats), hinged and ropes (None below two
    sizes)."""
    if len(rows) < 2:
        return None
    n = np.log([r["floats"] for r in rows])
    return {p: float(np.polyfit(n, np.log([r[f"{p}_wall_per_simulated_s"] for r in rows]), 1)[0])
            for p in ("hinged", "ropes")}


if __name__ == "__main__":
    main()
