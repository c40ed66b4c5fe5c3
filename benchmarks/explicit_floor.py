"""What an explicit integrator can reach for the moored 3x2 at best: the floor under the real-time targets.

Usage::

    python benchmarks/explicit_floor.py            # about 3 min; writes results/explicit_floor.json
    python benchmarks/explicit_floor.py --quick    # smoke run, JSON to /tmp

The issue's targets for a 60 s WR3 run are 10x real time with lumped-mass lines at their
physical EA and 100x with quasi-static lines.  The solver benchmarks
(``mooring_line.py``) measure what diffrax's explicit solvers reach; this script measures
the two quantities that bound *any* explicit Runge-Kutta method on this model, so the
gap can be read as a property of the model and the CPU, not of a solver setting:

1. the cost of one right-hand side (jitted loop of ``N_EVAL`` evaluations; the minimum over
   ``ROUNDS`` interleaved rounds, since this CPU's speed drifts by 40 % over minutes) of
   the model variants: floats only, + ropes, + quasi-static catenary lines, + lumped lines
   (19 segments), and of each force element on its own;
2. the spectrum of the linearised model at its static equilibrium (``jax.jacfwd`` of the
   flat vector field, ``numpy.linalg.eigvals``): the largest |lambda| and the damping
   ratio -Re/|lambda| of the fastest modes.

The bound: an s-stage explicit Runge-Kutta method is stable on the imaginary axis at most
to |h lambda| = s - 1 (Kinnmark & Gray 1984; Vichnevetsky 1983), so lightly damped modes
(damping ratio << 1: they sit next to the imaginary axis) need more than
T |lambda|_max s / (s - 1) > T |lambda|_max right-hand sides over a run of length T, and
the run takes at least T |lambda|_max t_rhs: the real-time factor is at most
1 / (|lambda|_max t_rhs), before any step-control overhead (diffrax's is 9-22 us per step
here).  For the quasi-static case a second, accuracy floor: even with its stiff modes
removed the run would need the floats-only model's steps (Tsit5 at rtol 1e-6, measured here)
at the moored right-hand side's cost.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

jax.config.update("jax_enable_x64", True)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))

from _machine import loadavg, machine_info  # noqa: E402
from mooring_line import TARGETS, build, linearised_eigenvalues, run_array  # noqa: E402
from fpvjax.array import default_array  # noqa: E402
from fpvjax.cases import load_case  # noqa: E402
from fpvjax.hydro import load_database  # noqa: E402
from fpvjax.sim import SolverSettings  # noqa: E402
from fpvjax.waves import wave_load  # noqa: E402

N_EVAL = 4000
ROUNDS = 9
DURATION = 60.0


def rhs_loop(model, q0, load, n_eval=N_EVAL):
    """A compiled loop of ``n_eval`` right-hand sides of ``model`` about ``q0`` (each result feeds the next, so
    none is elided); calling it returns the seconds it took."""
    flat, unravel = ravel_pytree(model.initial_state(q0))
    minv = model.inverse_mass_matrix()

    @jax.jit
    def loop(y):
        def body(i, y):
            return y + 1e-12 * ravel_pytree(model.vector_field(0.1 + 1e-4 * i, unravel(y), (load, minv)))[0]
        return jax.lax.fori_loop(0, n_eval, body, y)

    loop(flat).block_until_ready()

    def run():
        t0 = time.perf_counter()
        loop(flat).block_until_ready()
        return time.perf_counter() - t0

    return run


def rhs_costs(loops: dict, n_eval: int, rounds: int = ROUNDS) -> dict:
    """Seconds per right-hand side of every loop: the minimum over ``rounds`` rounds, each of which runs every
    loop once (interleaved, so a slow phase of the shared CPU does not land on one variant only)."""
    best = {k: np.inf for k in loops}
    for _ in range(rounds):
        for k, run in loops.items():
            best[k] = min(best[k], run())
    return {k: v / n_eval for k, v in best.items()}


def spectrum(model, q0) -> dict:
    """The fastest modes of the linearised model at rest at ``q0``, with their damping ratios."""
    top = linearised_eigenvalues(model, q0)[:8]
    return {"states": int(ravel_pytree(model.initial_state(q0))[0].size), "abs_max": float(abs(top[0])),
            "fastest": [{"re": float(z.real), "im": float(z.imag), "abs": float(abs(z)),
                         "damping_ratio": float(-z.real / abs(z))} for z in top]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or (Path("/tmp/explicit_floor_quick.json") if args.quick else ROOT / "benchmarks" / "results" / "explicit_floor.json")
    n_eval = 500 if args.quick else N_EVAL
    log = lambda m: print(m, flush=True)  # noqa: E731
    array, db = default_array(), load_database()
    load = wave_load(load_case("WR3").wave(), db)
    res = {"machine": machine_info({"jax": jax.__version__}), "targets": TARGETS, "duration_s": DURATION, "quick": args.quick,
           "load_before": loadavg()}
    loops, spectra = {}, {}
    for kind in ("quasi-static", "lumped"):
        model, q0 = build(array, db, kind, "WR3")
        loops[(kind, "rhs_us")] = rhs_loop(model, q0, load, n_eval)
        for e in model.forces:
            loops[(kind, f"floats_plus_{e.name}_us")] = rhs_loop(eqx.tree_at(lambda m: m.forces, model, (e,)), q0, load, n_eval)
        spectra[kind] = spectrum(model, q0)
    floats = eqx.tree_at(lambda m: m.forces, model, ())  # the floats alone (the forces of either model removed)
    q_rest = jnp.zeros((floats.n_bodies, 6))
    loops[("floats_only", "rhs_us")] = rhs_loop(floats, q_rest, load, n_eval)
    costs = rhs_costs(loops, n_eval, 2 if args.quick else ROUNDS)
    cases = {"quasi-static": {}, "lumped": {}, "floats_only": {}}
    for (kind, key), c in costs.items():
        cases[kind][key] = 1e6 * c
    for kind in ("quasi-static", "lumped"):
        entry = cases[kind]
        entry["spectrum"] = spectra[kind]
        w, t = entry["spectrum"]["abs_max"], entry["rhs_us"] * 1e-6
        entry["explicit_bound_realtime_factor"] = 1.0 / (w * t)
        entry["explicit_bound_min_rhs_evaluations"] = DURATION * w
        log(f"{kind}: rhs {entry['rhs_us']:.2f} us ({entry['spectrum']['states']} states), |lambda|max "
            f"{w:.1f} rad/s (damping ratio {entry['spectrum']['fastest'][0]['damping_ratio']:.2e}): explicit bound "
            f"{entry['explicit_bound_realtime_factor']:.1f}x real time")
    fl = cases["floats_only"]
    duration = 10.0 if args.quick else DURATION
    (_, _, steps) = run_array(floats, load, q_rest, duration, SolverSettings())()
    fl["tsit5_steps"] = int(steps)
    fl["tsit5_steps_per_s"] = int(steps) / duration
    qs = cases["quasi-static"]
    # accuracy floor: the floats-only step count (no stiff modes) at the moored right-hand side's cost, 6 per step
    qs["accuracy_floor_realtime_factor"] = 1.0 / (fl["tsit5_steps_per_s"] * 6 * qs["rhs_us"] * 1e-6)
    log(f"floats only: rhs {fl['rhs_us']:.2f} us, {fl['tsit5_steps']} Tsit5 steps in {duration:g} s; quasi-static accuracy "
        f"floor {qs['accuracy_floor_realtime_factor']:.0f}x real time (6 rhs per step, no step-control cost)")
    res["cases"] = cases
    res["load_after"] = loadavg()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    lm = cases["lumped"]
    print("-" * 100)
    rows = [
        ("lumped lines (19 segments)", f"rhs {lm['rhs_us']:.1f} us; |lambda|max {lm['spectrum']['abs_max']:.0f} rad/s, damping ratio "
                                       f"{lm['spectrum']['fastest'][0]['damping_ratio']:.1e}; any explicit RK: <= "
                                       f"{lm['explicit_bound_realtime_factor']:.1f}x real time (target {TARGETS['lumped_realtime_min']:g}x)"),
        ("quasi-static lines", f"rhs {qs['rhs_us']:.1f} us; |lambda|max {qs['spectrum']['abs_max']:.0f} rad/s, damping ratio "
                               f"{qs['spectrum']['fastest'][0]['damping_ratio']:.1e}; any explicit RK: <= "
                               f"{qs['explicit_bound_realtime_factor']:.0f}x; without the stiff modes <= "
                               f"{qs['accuracy_floor_realtime_factor']:.0f}x (target {TARGETS['quasi_static_realtime_min']:g}x)"),
        ("floats only", f"rhs {fl['rhs_us']:.1f} us, {fl['tsit5_steps_per_s']:.0f} Tsit5 steps per simulated s"),
    ]
    w = max(len(a) for a, _ in rows)
    for a, b in rows:
        print(f"{a:<{w}}  {b}")
    print("-" * 100)
    log(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
