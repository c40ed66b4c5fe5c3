"""The Rosenbrock-W solver (``solver="rosw"``) on the moored 3x2 against the best explicit method and SciPy.

Usage::

    python benchmarks/implicit.py                     # 60 s of WR3; writes results/implicit.json
    python benchmarks/implicit.py --duration 10       # shorter runs (the JSON records the duration)
    python benchmarks/implicit.py --quick             # smoke run, JSON to /tmp
    python benchmarks/implicit.py --kinds lumped --duration 10 --merge   # one section into the existing JSON

For each mooring model (quasi-static catenary lines; lumped-mass lines, 19 segments, physical EA) of
the reference 3x2 array in WR3:

1. a reference solve: Tsit5 at rtol 1e-9, atol 1e-12;
2. the best explicit method: Tsit5 at rtol 1e-6 (quasi-static; its steps are set by the ropes'
   ~377 rad/s modes), Bosh3 on a constant step 1.5 / omega_max just inside its stability bound
   (lumped; ``benchmarks/mooring_line.py``);
3. ``rosw`` at the loosest rtol (of 1e-3, 1e-4, 1e-5) that keeps the motions within 0.5 % RMS and
   the rope and line tensions within 1 % RMS of the reference (RMS of the error over the standard
   deviation of the reference channel);
4. SciPy ``solve_ivp`` on the same equations (the same jitted fpvjax vector field, called from
   NumPy): RK45 at the explicit method's tolerances, and Radau with the Jacobian's sparsity pattern
   (``jac_sparsity``, from ``jax.jacfwd`` at two states) at rosw's tolerances.

Speed ratios come from back-to-back pairs (``time_domain.paired_ratio``): the CPU's speed drifts
over minutes on a shared machine.  The snatch section runs WR10 (ropes go slack and snatch taut)
with quasi-static lines and compares peak rope tensions and snatch-event counts with the reference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))

import diffrax
from _machine import loadavg, machine_info
from jax.flatten_util import ravel_pytree
from mooring_line import omega_max
from time_domain import paired_ratio

from fpvjax.analysis import detect_snatch
from fpvjax.array import default_array
from fpvjax.cases import load_case
from fpvjax.hydro import load_database
from fpvjax.model import assemble, mooring_from_array, ropes_from_array, set_parameters
from fpvjax.sim import SolverSettings, solve, static_equilibrium
from fpvjax.sim._simulate import _vector_field, element_outputs
from fpvjax.waves import wave_load

TARGETS = {"quasi_static_realtime_min": 200.0, "lumped_realtime_min": 20.0, "peer_speedup_min": 20.0}
MOTION_TOL, TENSION_TOL = 5e-3, 1e-2


def build(array, db, kind, case):
    model = assemble(array, db, forces=(ropes_from_array(array),) + mooring_from_array(array, model=kind))
    model = set_parameters(model, load_case(case).parameters())
    return model, static_equilibrium(model), wave_load(load_case(case).wave(), db)


def runner(model, load, q0, duration, settings):
    t_save = (jnp.arange(0.0, duration + 1e-12, 1 / 120), jnp.arange(0.0, duration + 1e-12, 1 / 50))
    y0 = model.initial_state(q0)
    return lambda: solve(model, load, y0, t_save, float(duration), settings, 10 ** 8)


def run_timed(fn):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, first, time.perf_counter() - t0


def errors(model, duration, ref, out):
    """(motion error, tension error, per-channel tension errors): RMS error / std of the reference."""
    (m_ref, t_ref), (m_out, t_out) = ref, out
    q_ref, q_out = np.asarray(m_ref.q)[..., [0, 2, 4]], np.asarray(m_out.q)[..., [0, 2, 4]]
    motion = float(np.max(np.sqrt(np.mean((q_out - q_ref) ** 2, axis=0)) / np.std(q_ref, axis=0)))
    ts = jnp.arange(0.0, duration + 1e-12, 1 / 50)
    o_ref, o_out = element_outputs(model, ts, t_ref), element_outputs(model, ts, t_out)
    per = {k: float(np.sqrt(np.mean((o_out[k] - o_ref[k]) ** 2)) / np.std(o_ref[k]))
           for k in o_ref if k.endswith("_tension") and np.std(o_ref[k]) > 0}
    return motion, max(per.values()), per


def scipy_peer(model, load, q0, duration, method, rtol, atol):
    """solve_ivp on the same jitted vector field; the sparsity pattern for the implicit methods from jacfwd at the
    start state and at a perturbed one (entries that vanish at rest, e.g. slack ropes, are kept)."""
    from scipy.integrate import solve_ivp
    from scipy.sparse import csr_matrix

    y0 = model.initial_state(q0)
    flat, unravel = ravel_pytree(y0)
    args = (model, load, model.inverse_mass_matrix(), unravel)
    f = jax.jit(lambda t, y: _vector_field(t, y, args))
    def rhs(t, y):
        return np.asarray(f(t, jnp.asarray(y)))
    rhs(0.0, np.asarray(flat))
    kw = {}
    if method in ("Radau", "BDF"):
        jac = jax.jit(jax.jacfwd(lambda y: _vector_field(0.5, y, args)))
        rng = np.random.default_rng(0)
        pattern = (np.asarray(jac(flat)) != 0) | (np.asarray(jac(flat + 1e-3 * jnp.asarray(rng.standard_normal(flat.shape))))
                                                 != 0)
        kw["jac_sparsity"] = csr_matrix(pattern)
        kw["nnz"] = int(pattern.sum())
    nnz = kw.pop("nnz", None)
    t_eval = np.arange(0.0, duration + 1e-12, 1 / 120)
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, duration), np.asarray(flat), method=method, rtol=rtol, atol=atol, t_eval=t_eval, **kw)
    wall = time.perf_counter() - t0
    q = sol.y.T[:, : 6 * model.n_bodies].reshape(len(t_eval), model.n_bodies, 6) if sol.success else None
    return {"method": method, "rtol": rtol, "atol": atol, "wall_s": wall, "realtime_factor": duration / wall,
            "nfev": int(sol.nfev), "njev": int(getattr(sol, "njev", 0)), "success": bool(sol.success),
            "jacobian_nonzeros": nnz, "state_size": int(flat.size)}, q


def motion_error(q_ref, q):
    q_ref, q = np.asarray(q_ref)[..., [0, 2, 4]], np.asarray(q)[..., [0, 2, 4]]
    return float(np.max(np.sqrt(np.mean((q - q_ref) ** 2, axis=0)) / np.std(q_ref, axis=0)))


def moored_section(array, db, kind, duration, pairs, log, rtols, peers=True):
    model, q0, load = build(array, db, kind, "WR3")
    entry = {"duration_s": duration}
    ref, first, wall = run_timed(runner(model, load, q0, duration, SolverSettings(rtol=1e-9, atol=1e-12)))
    entry["reference"] = {"solver": "tsit5", "rtol": 1e-9, "atol": 1e-12, "steps": int(ref[2]), "wall_s": wall}
    log(f"{kind}: reference {int(ref[2])} steps, {wall:.2f} s")
    if kind == "lumped":
        (el,) = [e for e in model.forces if e.name == "mooring"]
        explicit = SolverSettings(solver="bosh3", step=1.5 / omega_max(el))
        entry["explicit"] = {"solver": "bosh3", "step_s": 1.5 / omega_max(el)}
    else:
        explicit = SolverSettings(rtol=1e-6, atol=1e-9)
        entry["explicit"] = {"solver": "tsit5", "rtol": 1e-6, "atol": 1e-9}
    ex_fn = runner(model, load, q0, duration, explicit)
    ex_out, ex_first, ex_wall = run_timed(ex_fn)
    m_err, t_err, _ = errors(model, duration, ref[0], ex_out[0])
    entry["explicit"].update(steps=int(ex_out[2]), wall_s=ex_wall, compile_and_run_s=ex_first,
                             realtime_factor=duration / ex_wall, motion_error=m_err, tension_error=t_err)
    log(f"{kind}: explicit {entry['explicit']}")
    entry["rosw"] = []
    chosen = None
    for rtol in rtols:
        st = SolverSettings(solver="rosw", rtol=rtol, atol=rtol * 1e-3)
        fn = runner(model, load, q0, duration, st)
        out, first, wall = run_timed(fn)
        ok = bool(out[1] == diffrax.RESULTS.successful)
        m_err, t_err, per = errors(model, duration, ref[0], out[0]) if ok else (np.inf, np.inf, {})
        row = {"rtol": rtol, "atol": rtol * 1e-3, "ok": ok, "steps": int(out[2]), "wall_s": wall,
               "compile_and_run_s": first, "realtime_factor": duration / wall, "motion_error": m_err,
               "tension_error": t_err, "worst_tension_channel": max(per, key=per.get) if per else None,
               "within_tolerance": bool(m_err < MOTION_TOL and t_err < TENSION_TOL)}
        entry["rosw"].append(row)
        log(f"{kind}: rosw {row}")
        if row["within_tolerance"] and chosen is None:
            chosen = (rtol, fn)
    if chosen is not None:
        pr = paired_ratio(lambda: chosen[1](), ex_fn, (), (), pairs)
        entry["paired"] = {"rosw_rtol": chosen[0], "time_rosw_over_explicit": pr,
                           "speedup_vs_explicit": 1.0 / pr["median_ratio"]}
        log(f"{kind}: rosw / explicit time ratio {pr['median_ratio']:.3f} (pairs {pr['ratios']})")
    if peers:
        q_ref = np.asarray(ref[0][0].q)
        entry["scipy"] = []
        for method, rtol, atol in (("RK45", 1e-6, 1e-9), ("Radau", chosen[0] if chosen else 1e-4,
                                                           (chosen[0] if chosen else 1e-4) * 1e-3)):
            res, q = scipy_peer(model, load, q0, duration, method, rtol, atol)
            res["motion_error"] = motion_error(q_ref, q) if q is not None else None
            entry["scipy"].append(res)
            log(f"{kind}: scipy {res}")
    return entry


def snatch_section(array, db, duration, log):
    model, q0, load = build(array, db, "quasi-static", "WR10")
    ts = jnp.arange(0.0, duration + 1e-12, 1 / 50)
    out = {"case": "WR10", "duration_s": duration}
    runs = {}
    for name, st in (("reference", SolverSettings(rtol=1e-9, atol=1e-12)),
                     ("tsit5", SolverSettings()), ("rosw_1e-4", SolverSettings(solver="rosw", rtol=1e-4, atol=1e-7)),
                     ("rosw_1e-5", SolverSettings(solver="rosw", rtol=1e-5, atol=1e-8))):
        (_, tension), _, steps = runner(model, load, q0, duration, st)()
        o = element_outputs(model, ts, tension)
        ropes = sorted(k for k in o if k.startswith("rope"))
        tens = np.stack([o[k] for k in ropes], axis=1)
        if name == "reference":  # the ropes that carry load; one slack most of the record has a median of 0, so its
            # events are counted from a level of its peak
            keep = tens.max(axis=0) > 0.1 * tens.max()
            static = np.maximum(np.median(tens[:, keep], axis=0), 0.05 * tens[:, keep].max(axis=0))
        events = detect_snatch(np.asarray(ts), tens[:, keep], static_tension=static)
        runs[name] = (tens, len(events), int(steps))
    ref = runs["reference"][0]
    for name, (tens, n_events, steps) in runs.items():
        peak_ref, peak = ref.max(axis=0), tens.max(axis=0)
        out[name] = {"steps": steps, "snatch_events": n_events,
                     "peak_tension_max_rel_error": float(np.max(np.abs(peak - peak_ref)[keep] / peak_ref[keep])),
                     "peak_tension_max_N": float(peak.max())}
        log(f"snatch {name}: {out[name]}")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--snatch-duration", type=float, default=20.0)
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--kinds", default="quasi-static,lumped")
    parser.add_argument("--no-peers", action="store_true")
    parser.add_argument("--no-snatch", action="store_true")
    parser.add_argument("--merge", action="store_true",
                        help="keep the other sections of an existing JSON (e.g. --kinds lumped --merge after a full run)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if args.quick:
        args.duration, args.snatch_duration, args.pairs = 2.0, 2.0, 1
    out_path = args.out or (Path("/tmp/implicit_quick.json") if args.quick else ROOT / "benchmarks/results/implicit.json")

    def log(msg):
        print(msg, flush=True)

    array, db = default_array(), load_database()
    result = {"machine": machine_info({"jax": jax.__version__, "diffrax": diffrax.__version__}), "targets": TARGETS,
              "tolerances": {"motion_rms": MOTION_TOL, "tension_rms": TENSION_TOL}, "quick": args.quick,
              "load_before": loadavg(), "cases": {}}
    if args.merge and out_path.exists():
        old = json.loads(out_path.read_text())
        result["cases"] = old.get("cases", {})
        if "snatch" in old:
            result["snatch"] = old["snatch"]
    for kind in filter(None, args.kinds.split(",")):
        result["cases"][kind] = moored_section(array, db, kind, args.duration, args.pairs, log,
                                               rtols=(1e-3, 1e-4, 1e-5), peers=not args.no_peers)
        out_path.write_text(json.dumps(result, indent=1, default=float))
    if not args.no_snatch:
        result["snatch"] = snatch_section(array, db, args.snatch_duration, log)
    result["load_after"] = loadavg()
    out_path.write_text(json.dumps(result, indent=1, default=float))
    log(f"wrote {out_path}")


if __name__ == "__main__":
    main()
