"""Time-domain part of ``benchmarks/large_arrays.py`` (see its docstring for what is measured)."""

from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np

import equinox as eqx
import jax
import jax.numpy as jnp

from _machine import loadavg  # noqa: E402

DURATION = 5.0
QUICK_DURATION = 2.0
SIZES = ((2, 3), (6, 6), (10, 10))  # the reference 3x2 is 2 rows along x by 3 floats along y
QUAD_SURGE = 4.5  # N/(m/s)^2, the reference study's WR3 value
#: the neighbourhood cluster of the time part: 3x3 floats, 6 mm panels, 32 frequencies (0.2-3 s), heading 0
CLUSTER_PANEL = 0.006
CLUSTER_N_OMEGA = 32


def _block(x):
    return jax.tree_util.tree_map(lambda a: a.block_until_ready() if hasattr(a, "block_until_ready") else a, x)


def _timed(fn, args, repeats):
    jitted = jax.jit(fn)
    t0 = time.perf_counter()
    compiled = jitted.lower(*args).compile()
    t1 = time.perf_counter()
    out = _block(compiled(*args))
    runs, loads = [], []
    for _ in range(repeats):
        la = loadavg()
        s = time.perf_counter()
        out = _block(compiled(*args))
        runs.append(time.perf_counter() - s)
        loads.append([la, loadavg()])
    return out, {"compile_s": t1 - t0, "runs_s": runs, "median_s": statistics.median(runs),
                 "loadavg_before_after": loads}


def _bytes(tree) -> int:
    return int(sum(x.nbytes for x in jax.tree_util.tree_leaves(tree) if hasattr(x, "nbytes")))


def _xla_flops(compiled) -> float | None:
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else ca
    return float(ca["flops"]) if ca and "flops" in ca else None


def _exponent(n, y):
    n, y = np.asarray(n, float), np.asarray(y, float)
    ok = np.isfinite(y) & (y > 0)
    return float(np.polyfit(np.log(n[ok]), np.log(y[ok]), 1)[0]) if ok.sum() >= 2 else None


def _cluster_db(shape, log):
    """The full-interaction cluster for a lattice of ``shape`` (3x3, or the array itself when smaller)."""
    from fpvjax.array import lattice_array
    from fpvjax.hydro import HydroSettings, cluster_array, default_omegas, load_database

    settings = HydroSettings(panel_size=CLUSTER_PANEL, omegas=default_omegas(CLUSTER_N_OMEGA), headings_deg=(0.0,),
                             drift=False)
    size = tuple(min(3, n) for n in shape)
    t0 = time.perf_counter()
    db = load_database(cluster_array(lattice_array(*size)), settings, progress=False)
    log(f"  neighbourhood cluster {size[0]}x{size[1]} ({CLUSTER_PANEL * 1e3:.0f} mm, {CLUSTER_N_OMEGA} frequencies, heading 0): "
        f"{time.perf_counter() - t0:.1f} s (cached after the first run)")
    return db


def _case(shape, hydro, cluster, log):
    """(array, db, model, load) for one size and hydrodynamic model."""
    from fpvjax.array import lattice_array
    from fpvjax.hydro import HydroSettings, expand_cluster, load_database, shipped_database
    from fpvjax.model import assemble, set_parameters
    from fpvjax.waves import RegularWave, wave_load

    arr = lattice_array(*shape)
    t0 = time.perf_counter()
    if hydro == "full-shipped":
        db, radiation = shipped_database(), "dense"
        from fpvjax.array import default_array

        arr = default_array()
    elif hydro == "none":
        db, radiation = load_database(arr, HydroSettings(interaction="none", drift=False), progress=False), "per-float"
    else:
        db, radiation = expand_cluster(arr, cluster, 1), "per-float"
    t_db = time.perf_counter() - t0
    model = assemble(arr, db, radiation=radiation, mooring="quasi-static")
    model = set_parameters(model, {"damping.quadratic.surge": QUAD_SURGE})
    t_asm = time.perf_counter() - t0 - t_db
    load = wave_load(RegularWave(height=0.045, period=1.2, heading_deg=0.0), db)
    log(f"  {shape[0]}x{shape[1]} {hydro}: database {t_db:.1f} s, assemble (fits cached after the first run) {t_asm:.1f} s, "
        f"radiation order {model.radiation.order}")
    return arr, db, model, load, {"database_s": t_db, "assemble_s": t_asm}


def _measure(model, load, duration, repeats, log):
    repeats = repeats if model.n_bodies <= 36 else 1
    from fpvjax.sim import SolverSettings, solve

    settings = SolverSettings()
    # step counts grow with the lattice (rope modes and slack events); the default limit
    # (2000 per simulated second) is too small for 100 roped floats
    max_steps = max(4096, int(10000 * duration))
    ts = (jnp.arange(0.0, duration + 1e-12, 1.0 / 120.0),)
    y0 = model.initial_state()

    def forward(m, ld):
        ys, result, steps = solve(m, ld, y0, ts, float(duration), settings, max_steps)
        return ys[0].q, result, steps

    (q, result, steps), t_fwd = _timed(forward, (model, load), repeats)
    import diffrax

    if result != diffrax.RESULTS.successful:
        raise RuntimeError(f"solve failed: {result}")

    def loss(dl, dq, m, ld):
        m = eqx.tree_at(lambda m_: (m_.damping_linear, m_.damping_quadratic), m, (dl, dq))
        ys, _, _ = solve(m, ld, y0, ts, float(duration), settings, max_steps)
        return jnp.mean(ys[0].q[:, :, jnp.array([0, 2, 4])] ** 2)

    (g_lin, g_quad), t_grad = _timed(jax.grad(loss, argnums=(0, 1)), (model.damping_linear, model.damping_quadratic,
                                                                       model, load), repeats)
    # one right-hand side, jitted loop of 200 calls on a perturbed state
    minv = model.inverse_mass_matrix()
    rng = np.random.default_rng(0)
    y = dataclasses.replace(y0, q=y0.q + 1e-4 * jnp.asarray(rng.normal(size=y0.q.shape)),
                            v=y0.v + 1e-3 * jnp.asarray(rng.normal(size=y0.v.shape)))

    def rhs_loop(m, y, ld):
        # the state moves a little each call, so that nothing in the right-hand side is loop-invariant
        def body(i, y):
            dy = m.vector_field(0.01 * i, y, (ld, minv))
            return jax.tree_util.tree_map(lambda a, b: a + 1e-9 * b, y, dy)

        return jax.lax.fori_loop(0, 200, body, y)

    _, t_rhs = _timed(rhs_loop, (model, y, load), max(repeats, 3))
    rhs_compiled = jax.jit(lambda m, y, ld: m.vector_field(0.1, y, (ld, minv))).lower(model, y, load).compile()
    n_steps = int(steps)
    out = {
        "forward": {**t_fwd, "n_steps": n_steps, "wall_per_simulated_s": t_fwd["median_s"] / duration,
                    "per_step_us": 1e6 * t_fwd["median_s"] / n_steps},
        "gradient": {**t_grad, "wall_per_simulated_s": t_grad["median_s"] / duration,
                     "over_forward": t_grad["median_s"] / t_fwd["median_s"], "n_params": int(g_lin.size + g_quad.size),
                     "finite": bool(np.all(np.isfinite(np.asarray(g_lin))) and np.all(np.isfinite(np.asarray(g_quad))))},
        "rhs_us": 1e6 * t_rhs["median_s"] / 200,
        "rhs_xla_flops": _xla_flops(rhs_compiled),
        "radiation_order": int(model.radiation.order),
        "radiation_multiply_adds": (model.radiation.multiply_adds()["total"] if hasattr(model.radiation, "multiply_adds")
                                    else int(model.radiation.b.size + model.radiation.c.size + 2 * model.radiation.order)),
        "jax_bytes_model": _bytes(model),
        "jax_bytes_state": _bytes(y0),
        "state_size": int(sum(x.size for x in jax.tree_util.tree_leaves(y0))),
    }
    log(f"    forward {t_fwd['median_s']:.3f} s ({n_steps} steps, {out['forward']['wall_per_simulated_s']:.3f} s per simulated s, "
        f"compile {t_fwd['compile_s']:.1f} s); gradient {t_grad['median_s']:.3f} s = {out['gradient']['over_forward']:.2f}x; "
        f"RHS {out['rhs_us']:.1f} us, {out['rhs_xla_flops']:.3g} flops; model {out['jax_bytes_model'] / 2**20:.1f} MiB")
    return out


def run_time(args, log) -> dict:
    import resource

    duration = QUICK_DURATION if args.quick else DURATION
    repeats = 1 if args.quick else 2
    log(f"time part: {duration} s simulated, {repeats} repeats, WR3, ropes + quasi-static mooring")
    rows = []
    hydros = tuple(getattr(args, "hydro", None) or ("none", "neighbourhood"))
    cases = [((2, 3), "full-shipped")] + [(s, h) for h in hydros for s in SIZES]
    for shape, hydro in cases:
        cluster = _cluster_db(shape, log) if hydro == "neighbourhood" else None
        arr, db, model, load, info = _case(shape, hydro, cluster, log)
        meas = _measure(model, load, duration, repeats, log)
        meas.update(info, floats=arr.n_floats, shape=list(shape), hydro=hydro,
                    radiation=type(model.radiation).__name__, block_mass=bool(model.block_mass),
                    peak_rss_gib_so_far=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                    n_ropes=len(arr.ropes), n_lines=len(arr.mooring_lines))
        rows.append(meas)
        del model, db, load
    table, exponents = [], {}
    for hydro in hydros:
        sel = [r for r in rows if r["hydro"] == hydro]
        n = [r["floats"] for r in sel]
        exponents[hydro] = {
            "forward_wall_per_s": _exponent(n, [r["forward"]["wall_per_simulated_s"] for r in sel]),
            "gradient_wall_per_s": _exponent(n, [r["gradient"]["wall_per_simulated_s"] for r in sel]),
            "rhs_us": _exponent(n, [r["rhs_us"] for r in sel]),
            "rhs_xla_flops": _exponent(n, [r["rhs_xla_flops"] for r in sel]),
            "radiation_multiply_adds": _exponent(n, [r["radiation_multiply_adds"] for r in sel]),
            "per_step_us": _exponent(n, [r["forward"]["per_step_us"] for r in sel]),
            "jax_bytes_model": _exponent(n, [r["jax_bytes_model"] for r in sel]),
            "n_steps": _exponent(n, [r["forward"]["n_steps"] for r in sel]),
        }
    log("| floats | hydro | radiation order | steps | forward s/sim s | gradient s/sim s | grad/fwd | RHS us | RHS Mflop | model MiB |")
    for r in rows:
        line = (f"| {r['floats']} | {r['hydro']} | {r['radiation_order']} | {r['forward']['n_steps']} | "
                f"{r['forward']['wall_per_simulated_s']:.3f} | {r['gradient']['wall_per_simulated_s']:.3f} | "
                f"{r['gradient']['over_forward']:.2f} | {r['rhs_us']:.1f} | {r['rhs_xla_flops'] / 1e6:.2f} | "
                f"{r['jax_bytes_model'] / 2**20:.1f} |")
        table.append(line)
        log(line)
    for hydro, e in exponents.items():
        log(f"growth exponents ({hydro}, 6 -> 100 floats): " + ", ".join(f"{k} {v:.2f}" for k, v in e.items() if v is not None))
    return {"duration_s": duration, "repeats": repeats, "rows": rows, "exponents": exponents, "table": table,
            "memory_note": "jax_bytes_*: bytes of all arrays in the model / initial state (deterministic); "
                           "peak_rss_gib_so_far: the process's peak RSS after each case (monotone, cases in "
                           "increasing size per hydro model)"}
