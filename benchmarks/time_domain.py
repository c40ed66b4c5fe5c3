"""Time-domain benchmark: forward simulation, reverse- and forward-mode gradients, and a SciPy peer.

Usage::

    python benchmarks/time_domain.py                      # full run (database from load_database(), ~10 min)
    python benchmarks/time_domain.py --db /tmp/fpvjax_default_db.nc
    python benchmarks/time_domain.py --quick --db ...     # smoke run: 10 s simulated, 2 repeats, JSON to /tmp

The case
--------
The reference 3x2 array (``fpvjax.default_array()``) with its coupled radiation
memory (the fitted state-space model of the whole 36 x 36 kernel), regular wave
WR3 (H = 0.045 m, T = 1.20 s, heading 0, default ramp of three periods),
``DURATION`` = 60 s of model-scale time, motions saved at 120 Hz (and, as
``simulate`` does, the 50 Hz tension grid), quadratic damping
``damping.quadratic.surge`` = 4.5 N/(m/s)^2 (= 4.5e-6 N/(mm/s)^2) on every float
set with ``set_parameters``, and no force elements (``assemble(array, db, forces=())``:
the floats alone, no ropes, no moorings; listed in the output).  Solver: ``SolverSettings()`` (Tsit5, PID controller, rtol 1e-6, atol 1e-9).

Without moorings surge, sway and yaw have no restoring force, so a radiation fit
that is not passive at low frequency gives growing modes (seen with a stale cached
fit of a development database: Re(eig) = +0.73 1/s in sway/yaw; the 60 s run then
hits max_steps).  The script checks the eigenvalues of the linearised model first
and records them; with ``--stabilise auto`` (default) an unstable model gets the
linear damping ``STAB_DAMPING`` in surge/sway/yaw, said in the table and the JSON;
a stable one (the shipped database and fit) is run as specified.

What is measured (each jitted function is lowered and compiled ahead of time, so
compile time is reported apart from the runs; each run ends with
``block_until_ready``; the median of ``--repeats`` runs is reported):

1. forward: ``fpvjax.sim.solve`` as ``simulate`` calls it; real time / wall time
   (target >= 100x);
2. reverse: ``jax.grad`` (``adjoint="recursive"``) of the loss = mean over the run
   and the floats of surge^2 + heave^2 + pitch^2 (divided by 3: the mean over those
   three DOFs) w.r.t. ``damping_linear`` and ``damping_quadratic`` (72 numbers);
   ratio to the forward evaluation of the same loss (target <= 4x);
3. forward mode: ``jax.jacfwd`` (``adjoint="forward"``) of the same loss w.r.t. 3
   named parameters (``damping.quadratic.surge``, ``damping.linear.heave``,
   ``body.mass`` via ``set_parameters``), and ``jax.grad`` (recursive) of the same
   3-parameter function, their ratio, the two gradients' agreement and a central
   finite difference of ``damping.quadratic.surge``;
4. the peer (``benchmarks/_scipy_peer.py``): the same equations in NumPy with
   ``scipy.integrate.solve_ivp(method="RK45")``, same tolerances, ``t_eval`` at
   120 Hz, matrices taken from the assembled model.  Its surge/heave/pitch series
   must agree with fpvjax's to max|diff| / max|fpvjax| < ``AGREEMENT_TOL`` per
   DOF; fpvjax/peer speed ratio from the same run (target >= 20x).
5. profile (timings: min of ``PROFILE_REPEATS``): solver steps (accepted/rejected);
   the cost of one right-hand side and of its radiation update (the library's form,
   dense or modal, beside a dense matvec of the same order) in jitted loops; diffrax's
   per-step overhead beyond its 6 evaluations; what the save grids and the pytree
   state cost (variants with motion-only / t1-only saving and a flat state array); a
   benchmark-only prototype of the same equations (flat state, modal A_r, only q
   saved); reverse mode with diffrax's default checkpoints vs one per step; a single
   damping vs mass parameter in reverse mode; a vmap over 8 wave heights; the Hankel
   singular values of the radiation model; steps and error at looser tolerances.

Ratios (gradient / forward, peer / fpvjax) are the median over back-to-back pairs of
runs (``paired_ratio``; the peer paired with one fpvjax forward after each of its
runs): this CPU is shared and its speed drifts over minutes, so the ratio of two
medians taken in separate blocks moves by 30 % or more between runs; the block-median
ratios are kept beside them in the JSON.

Quick runs (10 s) carry a fixed cost of a few ms per solve and are noisier: use them
as a smoke test, not for figures.

Prints a table and writes ``benchmarks/results/time_domain.json`` (``--quick``:
``/tmp/time_domain_quick.json``).  The machine may be shared: the 1-minute load
average is recorded around every timing.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from _machine import code_info, loadavg, machine_info as _machine_info  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import fpvjax  # noqa: E402,F401  (enables float64)
from fpvjax.array import DOF_NAMES, default_array  # noqa: E402
from fpvjax.hydro import HydroDatabase, load_database  # noqa: E402
from fpvjax.model import State, assemble, get_parameter, radiation_fit, set_parameters  # noqa: E402
from fpvjax.sim import SolverSettings, solve  # noqa: E402
from fpvjax.waves import RegularWave, wave_load  # noqa: E402

import _scipy_peer  # noqa: E402

DURATION = 60.0
QUICK_DURATION = 10.0
MOTION_RATE = 120.0
TENSION_RATE = 50.0
WAVE = RegularWave(height=0.045, period=1.20, heading_deg=0.0)  # WR3
QUAD_SURGE = 4.5  # N/(m/s)^2 = 4.5e-6 N/(mm/s)^2
LOSS_DOFS = ("surge", "heave", "pitch")
LOSS_IDX = tuple(DOF_NAMES.index(d) for d in LOSS_DOFS)
FWD_PARAMS = ("damping.quadratic.surge", "damping.linear.heave", "body.mass")
AGREEMENT_TOL = 1e-3
#: Linear damping added in surge/sway [N/(m/s)] and yaw [N m/(rad/s)] when the linearised model is
#: unstable (see ``--stabilise``): the smallest round values found to make every non-drift mode decay.
STAB_DAMPING = (0.05, 1e-4)
TARGETS = {"realtime_factor_min": 100.0, "grad_over_forward_max": 4.0, "peer_speedup_min": 20.0}


def machine_info() -> dict:
    import scipy

    return _machine_info({
        "jax": jax.__version__,
        "jaxlib": getattr(__import__("jaxlib"), "__version__", None),
        "diffrax": diffrax.__version__,
        "equinox": eqx.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "jax_devices": [str(d) for d in jax.devices()],
        "jax_enable_x64": bool(jax.config.jax_enable_x64),
    })


def block(x):
    return jax.tree_util.tree_map(lambda a: a.block_until_ready() if hasattr(a, "block_until_ready") else a, x)


def timed_jit(fn, args, repeats: int, log, label: str, keep: dict | None = None):
    """Lower + compile ``jax.jit(fn)`` ahead of time, then time ``repeats`` runs.  Returns (output, timing dict);
    the compiled function is put in ``keep[label]`` when ``keep`` is given (for :func:`paired_ratio`)."""
    jitted = jax.jit(fn)
    t0 = time.perf_counter()
    lowered = jitted.lower(*args)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    if keep is not None:
        keep[label] = compiled
    out = block(compiled(*args))  # warm-up run (not counted)
    t3 = time.perf_counter()
    runs, loads = [], []
    for _ in range(repeats):
        la = loadavg()
        s = time.perf_counter()
        out = block(compiled(*args))
        runs.append(time.perf_counter() - s)
        loads.append([la, loadavg()])
    res = {
        "trace_lower_s": t1 - t0, "compile_s": t2 - t1, "first_run_s": t3 - t2,
        "runs_s": runs, "median_s": statistics.median(runs), "min_s": min(runs),
        "spread": (max(runs) - min(runs)) / statistics.median(runs), "loadavg_before_after": loads,
    }
    log(f"  {label}: compile {res['compile_s']:.2f} s (trace {res['trace_lower_s']:.2f} s), "
        f"median {res['median_s']:.4g} s of {repeats} (min {res['min_s']:.4g}, spread {100 * res['spread']:.0f} %)")
    return out, res


def build_case(db_path: Path | None, duration: float, log, stabilise: str = "auto", stab=STAB_DAMPING):
    array = default_array()
    t0 = time.perf_counter()
    if db_path is not None:
        db = HydroDatabase.from_netcdf(db_path)
        db_source = str(db_path)
    else:
        db = load_database(array)
        db_source = "fpvjax.hydro.load_database()"
    t1 = time.perf_counter()
    model = assemble(array, db, forces=())
    t2 = time.perf_counter()
    model = set_parameters(model, {"damping.quadratic.surge": QUAD_SURGE})
    load = wave_load(WAVE, db)
    log(f"database {db_source} ({t1 - t0:.1f} s), assemble {t2 - t1:.1f} s; radiation order {model.radiation.order}, "
        f"force elements {[e.name for e in model.forces]}")
    stability = {"as_assembled": linear_stability(model), "mode": stabilise, "added": {}}
    st = stability["as_assembled"]
    log(f"linearised model as specified: max Re(eig) = {st['max_real_eig']:+.4f} 1/s ({st['n_unstable']} growing modes, "
        f"least stable in {st['least_stable_dofs']}; {st['n_zero_modes']} zero drift modes)")
    if stabilise == "auto" and st["n_unstable"]:
        added = {"damping.linear.surge": stab[0], "damping.linear.sway": stab[0], "damping.linear.yaw": stab[1]}
        model = set_parameters(model, added)
        stability["added"] = added
        stability["stabilised"] = linear_stability(model)
        st2 = stability["stabilised"]
        log(f"  UNSTABLE as specified: added {added}; now max Re(eig) = {st2['max_real_eig']:+.4f} 1/s "
            f"({st2['n_unstable']} growing modes)")
        if st2["n_unstable"]:
            raise SystemExit("the stabilising damping is not enough; raise --stab-damping")
    t_motion = np.arange(0.0, duration + 1e-12, 1.0 / MOTION_RATE)
    t_tension = np.arange(0.0, duration + 1e-12, 1.0 / TENSION_RATE)
    return array, db, db_source, model, load, t_motion, t_tension, stability


def hankel_singular_values(a, b, c):
    import scipy.linalg as sla

    p = sla.solve_continuous_lyapunov(a, -b @ b.T)
    q = sla.solve_continuous_lyapunov(a.T, -c.T @ c)
    ev = np.linalg.eigvals(p @ q)
    return np.sort(np.sqrt(np.abs(ev.real)))[::-1]


def linear_stability(model) -> dict:
    """Eigenvalues of the linearised equations (quadratic damping and the load left out).

    The state is [q, v, z]; rigid-body drift modes of unrestrained DOFs (surge, sway, yaw without
    moorings) give exact zeros, which are counted apart.  Returns the largest real part of the others,
    the number with a positive real part, and the DOFs that dominate the least stable mode."""
    n, nr = model.n_dofs, model.radiation.order
    minv = np.linalg.inv(np.asarray(model.total_mass_matrix()))
    lin = np.zeros((2 * n + nr, 2 * n + nr))
    lin[:n, n:2 * n] = np.eye(n)
    lin[n:2 * n, :n] = -minv @ np.asarray(model.hydrostatic_stiffness)
    lin[n:2 * n, n:2 * n] = -minv @ np.diag(np.asarray(model.damping_linear).reshape(-1))
    lin[n:2 * n, 2 * n:] = -minv @ np.asarray(model.radiation.c)
    lin[2 * n:, n:2 * n] = np.asarray(model.radiation.b)
    lin[2 * n:, 2 * n:] = np.asarray(model.radiation.a)
    lam, vec = np.linalg.eig(lin)
    zero = np.abs(lam) < 1e-7 * np.abs(lam).max()
    rest = np.where(zero, -np.inf, lam.real)
    k = int(np.argmax(rest))
    w = np.abs(vec[n:2 * n, k]).reshape(-1, 6).max(axis=0)
    dom = [DOF_NAMES[j] for j in np.argsort(-w)[:2]]
    return {"max_real_eig": float(rest[k]), "least_stable_eig": [float(lam[k].real), float(lam[k].imag)],
            "least_stable_dofs": dom, "n_unstable": int(np.sum(rest > 1e-9)), "n_zero_modes": int(zero.sum())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", type=Path, default=None,
                    help="hydrodynamic database (.nc); default fpvjax.hydro.load_database() for the default array")
    ap.add_argument("--quick", action="store_true", help="smoke run: 10 s simulated, 2 repeats, JSON to /tmp")
    ap.add_argument("--repeats", type=int, default=None, help="timed repeats (default 5; 2 with --quick)")
    ap.add_argument("--out", type=Path, default=None, help="JSON output (default benchmarks/results/time_domain.json)")
    ap.add_argument("--no-profile", action="store_true", help="skip the profiling section")
    ap.add_argument("--stabilise", choices=("auto", "off"), default="auto",
                    help="auto (default): if the linearised model has growing modes, add the linear damping "
                         "--stab-damping in surge/sway/yaw so that the 60 s run stays bounded; off: run as specified")
    ap.add_argument("--stab-damping", type=float, nargs=2, default=STAB_DAMPING, metavar=("SURGE_SWAY", "YAW"),
                    help=f"that damping [N/(m/s), N m/(rad/s)] (default {STAB_DAMPING[0]:g} {STAB_DAMPING[1]:g})")
    args = ap.parse_args(argv)
    duration = QUICK_DURATION if args.quick else DURATION
    repeats = args.repeats or (2 if args.quick else 5)
    out_path = args.out or (Path("/tmp/time_domain_quick.json") if args.quick else ROOT / "benchmarks" / "results" / "time_domain.json")

    def log(msg):
        print(msg, flush=True)

    code = code_info()  # before anything is imported lazily, so it describes the code that runs
    log(f"fpvjax time-domain benchmark: {duration:g} s simulated, {repeats} repeats, load average {loadavg()}; "
        f"code {str(code['git_head'])[:10]}{' + uncommitted fpvjax changes' if code['fpvjax_dirty'] else ''}")
    array, db, db_source, model, load, t_motion, t_tension, stability = build_case(
        args.db, duration, log, args.stabilise, tuple(args.stab_damping))
    settings_rec = SolverSettings(adjoint="recursive")
    settings_fwd = SolverSettings(adjoint="forward")
    max_steps = settings_rec.max_steps or max(4096, int(2000 * duration))  # as simulate()
    ts_sim = (jnp.asarray(t_motion), jnp.asarray(t_tension))
    ts_loss = (jnp.asarray(t_motion),)
    res: dict = {
        "case": {
            "array": "fpvjax.default_array() (3x2)", "n_floats": model.n_bodies, "n_dofs": model.n_dofs,
            "database": db_source, "wave": {"name": "WR3", "height_m": WAVE.height, "period_s": WAVE.period,
                                            "heading_deg": WAVE.heading_deg, "ramp_s": float(load.ramp_duration)},
            "duration_s": duration, "motion_rate_hz": MOTION_RATE, "tension_rate_hz": TENSION_RATE,
            "n_motion_samples": int(t_motion.size),
            "damping_quadratic_surge_N_per_m2s2": QUAD_SURGE,
            "stability": stability,
            "damping_nonzero": {"linear": int(np.count_nonzero(np.asarray(model.damping_linear))),
                                "quadratic": int(np.count_nonzero(np.asarray(model.damping_quadratic)))},
            "radiation": "coupled (full 36x36 kernel, one state-space model)",
            "radiation_order": int(model.radiation.order),
            "radiation_fit": {k: (float(v) if isinstance(v, float) else int(v)) for k, v in radiation_fit(db).summary().items()},
            "state_size": int(2 * model.n_dofs + model.radiation.order),
            "force_elements": [e.name for e in model.forces],
            "solver": {"solver": settings_rec.solver, "rtol": settings_rec.rtol, "atol": settings_rec.atol,
                       "controller": "PIDController (diffrax defaults)", "max_steps": max_steps,
                       "checkpoints": getattr(settings_rec, "checkpoints", None)},
        },
        "machine": machine_info(),
        "code": code,
        "repeats": repeats,
        "quick": bool(args.quick),
    }

    # ---- 1. forward ----------------------------------------------------------------------------
    log("1. forward simulation (solve, as simulate() calls it)")

    def forward(m, ld):
        ys, result, steps = solve(m, ld, m.initial_state(), ts_sim, float(duration), settings_rec, max_steps)
        return ys[0].q, result, steps

    compiled: dict = {}
    (q_fpv, result, n_steps), t_fwd = timed_jit(forward, (model, load), repeats, log, "forward", compiled)
    if result != diffrax.RESULTS.successful:
        raise SystemExit(f"the fpvjax solve failed: {result}; linear stability {stability}. With --stabilise off an "
                         "unstable model grows until the quadratic damping makes it stiff and max_steps is reached.")
    q_fpv = np.asarray(q_fpv)
    n_steps = int(n_steps)
    t_fwd["n_steps"] = n_steps
    t_fwd["realtime_factor"] = duration / t_fwd["median_s"]
    t_fwd["per_step_us"] = 1e6 * t_fwd["median_s"] / n_steps
    res["forward"] = t_fwd

    # ---- loss -----------------------------------------------------------------------------------
    # model and load are arguments (not closed-over constants), as in the forward timing
    def loss_of_model(m, ld, settings):
        ys, _, _ = solve(m, ld, m.initial_state(), ts_loss, float(duration), settings, max_steps)
        q = ys[0].q  # (nt, nb, 6)
        return jnp.mean(q[:, :, LOSS_IDX] ** 2)

    def loss_damping(dl, dq, m, ld):
        m = eqx.tree_at(lambda m_: (m_.damping_linear, m_.damping_quadratic), m, (dl, dq))
        return loss_of_model(m, ld, settings_rec)

    dl0, dq0 = model.damping_linear, model.damping_quadratic
    log("   forward loss (same loss as the gradients, motion grid only)")
    loss_val, t_loss = timed_jit(loss_damping, (dl0, dq0, model, load), repeats, log, "loss", compiled)
    res["loss_forward"] = {**t_loss, "value": float(loss_val)}

    # ---- 2. reverse ----------------------------------------------------------------------------
    log("2. reverse mode: grad w.r.t. damping_linear + damping_quadratic (72 numbers), adjoint='recursive'")
    (g_lin, g_quad), t_rev = timed_jit(jax.grad(loss_damping, argnums=(0, 1)), (dl0, dq0, model, load), repeats, log, "grad",
                                       compiled)
    largs = (dl0, dq0, model, load)
    t_rev["paired"] = paired_ratio(compiled["grad"], compiled["loss"], largs, largs, 2 * repeats)
    log(f"  grad / loss forward, {2 * repeats} back-to-back pairs: median x{t_rev['paired']['median_ratio']:.2f} "
        f"(range {t_rev['paired']['min_ratio']:.2f}-{t_rev['paired']['max_ratio']:.2f}, ratio of minima "
        f"{t_rev['paired']['ratio_of_mins']:.2f})")
    g_lin, g_quad = np.asarray(g_lin), np.asarray(g_quad)
    t_rev["n_params"] = int(g_lin.size + g_quad.size)
    t_rev["over_loss_forward"] = t_rev["median_s"] / t_loss["median_s"]
    t_rev["over_forward_simulation"] = t_rev["median_s"] / t_fwd["median_s"]
    t_rev["finite"] = bool(np.all(np.isfinite(g_lin)) and np.all(np.isfinite(g_quad)))
    t_rev["grad_norm"] = float(np.sqrt(np.sum(g_lin ** 2) + np.sum(g_quad ** 2)))
    t_rev["grad_quadratic_surge_per_float"] = g_quad[:, 0].tolist()
    res["reverse_grad_damping"] = t_rev

    # ---- 3. forward mode -------------------------------------------------------------------------
    log(f"3. forward mode: jacfwd w.r.t. {list(FWD_PARAMS)}, adjoint='forward'; vs grad (recursive) of the same")
    p0 = jnp.asarray([float(get_parameter(model, n)) for n in FWD_PARAMS])

    def loss3(p, m, ld, settings):
        return loss_of_model(set_parameters(m, dict(zip(FWD_PARAMS, p))), ld, settings)

    jf, t_jf = timed_jit(jax.jacfwd(lambda p, m, ld: loss3(p, m, ld, settings_fwd)), (p0, model, load), repeats, log, "jacfwd(3)")
    g3, t_g3 = timed_jit(jax.grad(lambda p, m, ld: loss3(p, m, ld, settings_rec)), (p0, model, load), repeats, log, "grad(3)")
    # the same 3 directional derivatives as 3 jvps one after the other (lax.map over the basis: a sequential
    # loop in one jit), and one jvp alone; jacfwd = vmap of jvp, which batches through the solver's while loop
    def jvp_dir(p, m, ld, tangent):
        return jax.jvp(lambda p_: loss3(p_, m, ld, settings_fwd), (p,), (tangent,))[1]

    _, t_jvp1 = timed_jit(jvp_dir, (p0, model, load, jnp.eye(3)[0]), repeats, log, "jvp(1)")
    jm, t_jvpm = timed_jit(lambda p, m, ld: jax.lax.map(lambda e: jvp_dir(p, m, ld, e), jnp.eye(3)),
                           (p0, model, load), repeats, log, "3 x jvp (lax.map)")
    jf, g3, jm = np.asarray(jf), np.asarray(g3), np.asarray(jm)
    # central finite difference of the first parameter, on the forward loss
    f3 = jax.jit(lambda p: loss3(p, model, load, settings_rec))
    h = 0.05 * max(abs(float(p0[0])), 1.0)  # large: the loss is weakly sensitive, solver noise ~ rtol
    e0 = jnp.zeros(3).at[0].set(h)
    fd0 = (float(f3(p0 + e0)) - float(f3(p0 - e0))) / (2 * h)
    res["forward_mode_3"] = {
        "params": list(FWD_PARAMS), "at": np.asarray(p0).tolist(),
        "jacfwd": {**t_jf, "value": jf.tolist()},
        "grad_recursive": {**t_g3, "value": g3.tolist()},
        "jvp_single": {**t_jvp1, "over_loss_forward": t_jvp1["median_s"] / t_loss["median_s"]},
        "jvp_x3_sequential": {**t_jvpm, "value": jm.tolist(), "over_grad": t_jvpm["median_s"] / t_g3["median_s"]},
        "jacfwd_over_grad": t_jf["median_s"] / t_g3["median_s"],
        "grad3_over_loss_forward": t_g3["median_s"] / t_loss["median_s"],
        "jacfwd_over_loss_forward": t_jf["median_s"] / t_loss["median_s"],
        "max_rel_diff_jacfwd_vs_grad": float(np.max(np.abs(jf - g3) / np.maximum(np.abs(g3), 1e-300))),
        "max_rel_diff_jvps_vs_grad": float(np.max(np.abs(jm - g3) / np.maximum(np.abs(g3), 1e-300))),
        "finite_difference_first_param": {"step": h, "value": fd0,
                                          "rel_diff_vs_grad": abs(fd0 - float(g3[0])) / max(abs(float(g3[0])), 1e-300)},
    }
    log(f"   jacfwd {jf}, grad {g3}, FD[0] {fd0:.6g}")

    # ---- 4. scipy peer ----------------------------------------------------------------------------
    log("4. SciPy peer (solve_ivp RK45, same equations, same tolerances, t_eval at 120 Hz)")
    peers = {}
    for name, fused in (("direct", False), ("fused", True)):
        peer = _scipy_peer.from_model(model, load, fused=fused)
        walls, loads, info, ours = [], [], None, []
        for _ in range(repeats):
            la = loadavg()
            q_peer, info = peer.simulate(t_motion, duration, rtol=settings_rec.rtol, atol=settings_rec.atol)
            walls.append(info["wall_s"])
            loads.append([la, loadavg()])
            s = time.perf_counter()  # fpvjax's forward right after: a back-to-back pair
            block(compiled["forward"](model, load))
            ours.append(time.perf_counter() - s)
        pair_ratios = [w / o for w, o in zip(walls, ours)]
        # per-call cost of its right-hand side
        y_probe = np.random.default_rng(0).normal(size=peer.size) * 1e-3
        nprobe = 20000
        s = time.perf_counter()
        for _ in range(nprobe):
            peer.rhs(1.0, y_probe)
        rhs_us = 1e6 * (time.perf_counter() - s) / nprobe
        amp = np.max(np.abs(q_fpv), axis=(0, 1))
        diff = np.max(np.abs(q_peer - q_fpv), axis=(0, 1))
        per_float = np.max(np.abs(q_peer - q_fpv), axis=0) / np.maximum(np.max(np.abs(q_fpv), axis=0), 1e-300)
        agreement = {d: {"max_abs_diff": float(diff[j]), "amplitude": float(amp[j]), "rel": float(diff[j] / amp[j]),
                         "worst_float_rel": float(per_float[:, j].max())} for d, j in zip(LOSS_DOFS, LOSS_IDX)}
        ok = all(a["rel"] < AGREEMENT_TOL for a in agreement.values())
        med = statistics.median(walls)
        peers[name] = {
            "runs_s": walls, "median_s": med, "min_s": min(walls), "loadavg_before_after": loads,
            "nfev": info["nfev"], "n_steps_est": info["n_steps_est"], "rhs_call_us": rhs_us,
            "realtime_factor": duration / med,
            "fpvjax_speedup": statistics.median(pair_ratios),
            "fpvjax_speedup_block_medians": med / t_fwd["median_s"],
            "paired": {"fpvjax_s": ours, "ratios": pair_ratios, "min_ratio": min(pair_ratios), "max_ratio": max(pair_ratios)},
            "agreement": agreement, "agreement_tol": AGREEMENT_TOL, "agrees": ok,
        }
        log(f"  peer {name}: median {med:.3f} s (min {min(walls):.3f}), nfev {info['nfev']} (~{info['n_steps_est']} steps), "
            f"rhs {rhs_us:.1f} us/call; fpvjax {statistics.median(pair_ratios):.1f}x faster (median of {repeats} back-to-back "
            f"pairs, range {min(pair_ratios):.1f}-{max(pair_ratios):.1f}; block medians {med / t_fwd['median_s']:.1f}x); agreement "
            + ", ".join(f"{d} {a['rel']:.2e}" for d, a in agreement.items()) + (" OK" if ok else " FAILED"))
    res["peer"] = peers

    # ---- 5. profile ----------------------------------------------------------------------------
    if not args.no_profile:
        log("5. profile")
        res["profile"] = profile(model, load, duration, t_fwd, max_steps, peers, log)

    res["targets"] = {
        **TARGETS,
        "realtime_factor": t_fwd["realtime_factor"], "realtime_met": t_fwd["realtime_factor"] >= TARGETS["realtime_factor_min"],
        # judged on the back-to-back pairs (steadier on a shared CPU); the ratio of block medians beside it
        "grad_over_forward": t_rev["paired"]["median_ratio"],
        "grad_met": t_rev["paired"]["median_ratio"] <= TARGETS["grad_over_forward_max"],
        "grad_over_forward_block_medians": t_rev["over_loss_forward"],
        "peer_speedup": peers["direct"]["fpvjax_speedup"], "peer_met": peers["direct"]["fpvjax_speedup"] >= TARGETS["peer_speedup_min"],
        "peer_speedup_vs_fused": peers["fused"]["fpvjax_speedup"],
        "agreement_met": peers["direct"]["agrees"] and peers["fused"]["agrees"],
    }
    print_table(res)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(res, indent=2))
    log(f"wrote {out_path}")
    return 0


PROFILE_REPEATS = 5


def paired_ratio(fa, fb, args_a, args_b, pairs: int) -> dict:
    """Time ``fa`` and ``fb`` (compiled) alternately, ``pairs`` times, and return the ratios time(fa) / time(fb) of
    each pair.  On a shared CPU whose speed drifts over minutes (seen here: the same gradient 0.88 s and 1.16 s
    a minute apart), the ratio of back-to-back runs is a steadier estimate than the ratio of two medians taken
    in separate blocks; the median and the spread of the per-pair ratios are reported."""
    ta, tb = [], []
    for i in range(pairs):
        # alternate which goes first, so a slow phase does not always land on the same one
        for f, args, acc in (((fa, args_a, ta), (fb, args_b, tb)) if i % 2 == 0 else ((fb, args_b, tb), (fa, args_a, ta))):
            s = time.perf_counter()
            block(f(*args))
            acc.append(time.perf_counter() - s)
    ratios = [a / b for a, b in zip(ta, tb)]
    return {"pairs": pairs, "a_s": ta, "b_s": tb, "ratios": ratios, "median_ratio": statistics.median(ratios),
            "min_ratio": min(ratios), "max_ratio": max(ratios), "ratio_of_mins": min(ta) / min(tb)}


def _median_time(fn, args, n=PROFILE_REPEATS):
    """(min over n runs, output) of a compiled ``fn``.  The profile compares small differences on a shared
    machine, so it uses the least-disturbed run (the min); the headline figures above are medians."""
    c = jax.jit(fn).lower(*args).compile()
    out = block(c(*args))
    w = []
    for _ in range(n):
        s = time.perf_counter()
        out = block(c(*args))
        w.append(time.perf_counter() - s)
    return min(w), out


def real_modal_form(a, b, c):
    """Exact similarity transform of (A, B, C) to a real block-diagonal A (2x2 blocks for complex poles)."""
    lam, vec = np.linalg.eig(a)
    cols, done = [], np.zeros(lam.size, bool)
    order = np.argsort(-np.abs(lam.imag))
    for k in order:
        if done[k]:
            continue
        done[k] = True
        if abs(lam[k].imag) > 1e-12 * max(abs(lam[k]), 1.0):
            mate = np.argmin(np.abs(lam - lam[k].conj()) + done * 1e300)
            done[mate] = True
            v = vec[:, k] if lam[k].imag > 0 else vec[:, mate]
            cols += [v.real, v.imag]
        else:
            cols.append(vec[:, k].real)
    t = np.column_stack(cols)
    am = np.linalg.solve(t, a @ t)
    bm = np.linalg.solve(t, b)
    cm = c @ t
    d0, du, dl = np.diag(am).copy(), np.r_[np.diag(am, 1), 0.0], np.r_[0.0, np.diag(am, -1)]
    band = np.diag(d0) + np.diag(du[:-1], 1) + np.diag(dl[1:], -1)
    return {"d0": d0, "du": du, "dl": dl, "b": bm, "c": cm, "cond_t": float(np.linalg.cond(t)),
            "off_band_rel": float(np.abs(am - band).max() / np.abs(am).max())}


def profile(model, load, duration, t_fwd, max_steps, peers, log) -> dict:
    """Where the time goes: steps, right-hand-side cost, radiation matvec cost, diffrax overhead, and what would help.

    Timings here are the min of ``PROFILE_REPEATS`` runs (see :func:`_median_time`)."""
    out: dict = {}
    minv = jnp.linalg.inv(model.total_mass_matrix())
    nr, n = model.radiation.order, model.n_dofs
    ts_m = jnp.arange(0.0, duration + 1e-12, 1.0 / MOTION_RATE)
    ts_t = jnp.arange(0.0, duration + 1e-12, 1.0 / TENSION_RATE)
    term = diffrax.ODETerm(lambda t, y, a: a[0].vector_field(t, y, a[1:]))

    def flat_field(t, y, a):
        m = a[0]
        st = State(q=y[:n].reshape(-1, 6), v=y[n:2 * n].reshape(-1, 6), z=y[2 * n:], elements=None)
        d = m.vector_field(t, st, a[1:])
        return jnp.concatenate([d.q.reshape(-1), d.v.reshape(-1), d.z])

    def make_run(rtol=1e-6, atol=1e-9, save="motion", flat=False, adjoint=None):
        def run(m, ld):
            mi = jnp.linalg.inv(m.total_mass_matrix())
            y0 = m.initial_state()
            if flat:
                y0 = jnp.zeros(2 * n + nr)
            if save == "motion":
                saveat = diffrax.SaveAt(ts=ts_m)
            elif save == "motion+tension":
                saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts_m), diffrax.SubSaveAt(ts=ts_t)])
            else:
                saveat = diffrax.SaveAt(t1=True)
            sol = diffrax.diffeqsolve(diffrax.ODETerm(flat_field) if flat else term, diffrax.Tsit5(), 0.0, float(duration),
                                      None, y0, args=(m, ld, mi), saveat=saveat,
                                      stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
                                      max_steps=max_steps, throw=False,
                                      adjoint=adjoint or diffrax.RecursiveCheckpointAdjoint())
            ys = sol.ys[0] if save == "motion+tension" else sol.ys
            q = ys[:, :n].reshape(ys.shape[0], -1, 6) if flat else ys.q
            return q, sol.stats["num_accepted_steps"], sol.stats["num_rejected_steps"], sol.stats["num_steps"]
        return run

    wall_ref, (q_ref, acc, rej, nst) = _median_time(make_run(), (model, load))
    q_ref = np.asarray(q_ref)
    nst = int(nst)
    out["steps"] = {"accepted": int(acc), "rejected": int(rej), "total": nst,
                    "mean_dt_ms": 1e3 * duration / int(acc), "rhs_evals_per_step": 6}
    log(f"  steps: {int(acc)} accepted + {int(rej)} rejected, mean dt {out['steps']['mean_dt_ms']:.2f} ms")

    # ---- cost of one right-hand side and of its radiation part, in dependent jitted loops
    n_loop = 20000
    rng = np.random.default_rng(1)
    ys = model.initial_state(rng.normal(size=(6, 6)) * 1e-3, rng.normal(size=(6, 6)) * 1e-3)
    ys = eqx.tree_at(lambda s_: s_.z, ys, jnp.asarray(rng.normal(size=nr) * 1e-6))
    # the library's radiation update: dense A_r (``radiation.a`` a field) or real modal form (``state_derivative``)
    library_modal = hasattr(model.radiation, "state_derivative")
    out["radiation_form_in_library"] = "modal (state_derivative)" if library_modal else "dense A_r"
    modal = real_modal_form(*(np.asarray(x) for x in (model.radiation.a, model.radiation.b, model.radiation.c)))
    md = {k: jnp.asarray(modal[k]) for k in ("d0", "du", "dl", "b", "c")}

    def loop_rhs(y, m, ld, mi, md):
        def body(i, y):
            dy = m.vector_field(1.0 + 1e-6 * i, y, (ld, mi))
            return jax.tree_util.tree_map(lambda a, b: a + 1e-9 * b, y, dy)
        return jax.lax.fori_loop(0, n_loop, body, y)

    def loop_rad(y, m, ld, mi, md):
        a, b, c = m.radiation.a, m.radiation.b, m.radiation.c

        def body(i, zv):
            z, v = zv
            return z + 1e-9 * (a @ z + b @ v), v + 1e-9 * (c @ z)
        return jax.lax.fori_loop(0, n_loop, body, (y.z, y.v.reshape(-1)))

    def loop_rad_modal(y, m, ld, mi, md):
        zero = jnp.zeros(1)

        def body(i, zv):
            z, v = zv
            az = md["d0"] * z + md["du"] * jnp.concatenate([z[1:], zero]) + md["dl"] * jnp.concatenate([zero, z[:-1]])
            return z + 1e-9 * (az + md["b"] @ v), v + 1e-9 * (md["c"] @ z)
        return jax.lax.fori_loop(0, n_loop, body, (y.z, y.v.reshape(-1)))

    def loop_rad_library(y, m, ld, mi, md):
        rad = m.radiation

        def body(i, zv):
            z, v = zv
            dz = rad.state_derivative(z, v) if library_modal else rad.a @ z + rad.b @ v
            return z + 1e-9 * dz, v + 1e-9 * (rad.c @ z)
        return jax.lax.fori_loop(0, n_loop, body, (y.z, y.v.reshape(-1)))

    def loop_empty(y, m, ld, mi, md):
        def body(i, zv):
            z, v = zv
            return z * (1.0 - 1e-9), v * (1.0 - 1e-9)
        return jax.lax.fori_loop(0, n_loop, body, (y.z, y.v.reshape(-1)))

    costs = {}
    for name, fn in (("rhs", loop_rhs), ("radiation_library", loop_rad_library), ("radiation_dense", loop_rad),
                     ("radiation_modal_banded", loop_rad_modal), ("loop_overhead", loop_empty)):
        w, _ = _median_time(fn, (ys, model, load, minv, md))
        costs[name] = 1e6 * w / n_loop
    per_step = 1e6 * wall_ref / nst
    out["per_eval_us"] = costs
    out["per_step_us_motion_save"] = per_step
    out["per_step_us_as_simulate"] = t_fwd["per_step_us"]
    out["rhs_share_of_step"] = 6 * costs["rhs"] / t_fwd["per_step_us"]
    out["radiation_share_of_step"] = 6 * costs["radiation_library"] / t_fwd["per_step_us"]
    out["diffrax_overhead_per_step_us"] = t_fwd["per_step_us"] - 6 * costs["rhs"]
    out["flops_per_rhs"] = {"radiation_dense": 2 * (nr * nr + 2 * nr * n), "radiation_modal": 2 * (3 * nr + 2 * nr * n),
                            "mass_and_stiffness": 2 * 2 * n * n}
    out["radiation_gflops_dense"] = out["flops_per_rhs"]["radiation_dense"] / (1e3 * costs["radiation_dense"])
    log(f"  per step {t_fwd['per_step_us']:.1f} us = 6 x rhs {costs['rhs']:.2f} us ({100 * out['rhs_share_of_step']:.0f} %; "
        f"radiation ({out['radiation_form_in_library']}) {costs['radiation_library']:.2f} us/eval; dense equivalent "
        f"{costs['radiation_dense']:.2f} us = {out['radiation_gflops_dense']:.1f} GFLOP/s) "
        f"+ diffrax {out['diffrax_overhead_per_step_us']:.1f} us; empty loop iteration {costs['loop_overhead']:.2f} us")

    # modal form: exact, only the representation changes
    a_, b_, c_ = (np.asarray(x) for x in (model.radiation.a, model.radiation.b, model.radiation.c))
    w_chk = np.linspace(0.5, 40.0, 80)
    k_dense = np.array([c_ @ np.linalg.solve(1j * w * np.eye(nr) - a_, b_) for w in w_chk])
    am_band = np.diag(modal["d0"]) + np.diag(modal["du"][:-1], 1) + np.diag(modal["dl"][1:], -1)
    k_modal = np.array([modal["c"] @ np.linalg.solve(1j * w * np.eye(nr) - am_band, modal["b"]) for w in w_chk])
    out["modal_form"] = {
        "cond_transform": modal["cond_t"], "off_band_rel": modal["off_band_rel"],
        "transfer_rel_err": float(np.linalg.norm(k_modal - k_dense) / np.linalg.norm(k_dense)),
        "radiation_us": costs["radiation_modal_banded"],
    }
    if not library_modal:  # what the modal form would save in the library's own step
        rhs_modal = costs["rhs"] - costs["radiation_library"] + costs["radiation_modal_banded"]
        per_step = t_fwd["per_step_us"] - 6 * (costs["rhs"] - rhs_modal)
        out["modal_form"].update({"rhs_us_estimate": rhs_modal, "per_step_us_estimate": per_step,
                                  "realtime_factor_estimate": duration / (1e-6 * nst * per_step)})
        log(f"  modal (block-diagonal) A_r: radiation {costs['radiation_modal_banded']:.2f} us/eval (dense "
            f"{costs['radiation_library']:.2f}); exact to {out['modal_form']['transfer_rel_err']:.1e} (cond T {modal['cond_t']:.1e}); "
            f"per step would be ~{per_step:.0f} us, real time x{duration / (1e-6 * nst * per_step):.0f}")

    # ---- diffrax overhead: what the saving and the pytree state cost
    variants = {}
    for name, kw in (("motion+tension (as simulate)", {"save": "motion+tension"}), ("motion only", {"save": "motion"}),
                     ("t1 only", {"save": "t1"}), ("t1 only, flat array state", {"save": "t1", "flat": True})):
        w, (_, _, _, ns) = _median_time(make_run(**kw), (model, load))
        variants[name] = {"wall_s": w, "per_step_us": 1e6 * w / int(ns), "steps": int(ns)}
    out["save_and_state_variants"] = variants
    log("  variants: " + "; ".join(f"{k} {v['per_step_us']:.1f} us/step" for k, v in variants.items()))

    # ---- prototype of the suggestions together (benchmark-only code, the same equations): one flat state
    # array, A_r in real modal form, only q saved at 120 Hz, no tension grid
    def proto(m, ld, md):
        mi = jnp.linalg.inv(m.total_mass_matrix())
        kmat, b1, b2 = m.hydrostatic_stiffness, m.damping_linear.reshape(-1), m.damping_quadratic.reshape(-1)
        zero = jnp.zeros(1)

        def field(t, y, args):
            q, v, z = y[:n], y[n:2 * n], y[2 * n:]
            force = ld.force(t) - kmat @ q - md["c"] @ z - (b1 * v + b2 * v * jnp.abs(v))
            dz = (md["d0"] * z + md["du"] * jnp.concatenate([z[1:], zero]) + md["dl"] * jnp.concatenate([zero, z[:-1]])
                  + md["b"] @ v)
            return jnp.concatenate([v, mi @ force, dz])

        sol = diffrax.diffeqsolve(diffrax.ODETerm(field), diffrax.Tsit5(), 0.0, float(duration), None,
                                  jnp.zeros(2 * n + nr), saveat=diffrax.SaveAt(ts=ts_m, fn=lambda t, y, a: y[:n]),
                                  stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-9),
                                  max_steps=max_steps, throw=False)
        return sol.ys.reshape(ts_m.shape[0], -1, 6), sol.stats["num_steps"]

    w_p, (q_p, ns_p) = _median_time(proto, (model, load, md))
    amp0 = np.max(np.abs(q_ref), axis=(0, 1))
    err_p = np.max(np.abs(np.asarray(q_p) - q_ref), axis=(0, 1)) / amp0
    peer_s = peers["direct"]["median_s"]
    out["prototype_flat_modal"] = {
        "wall_s": w_p, "steps": int(ns_p), "per_step_us": 1e6 * w_p / int(ns_p), "realtime_factor": duration / w_p,
        "speedup_vs_forward_min": variants["motion+tension (as simulate)"]["wall_s"] / w_p,
        "peer_over_prototype": peer_s / w_p,
        "rel_diff_vs_fpvjax": {d: float(err_p[j]) for d, j in zip(LOSS_DOFS, LOSS_IDX)},
    }
    log(f"  prototype (flat state, modal A_r, q-only save): {w_p:.3f} s, {int(ns_p)} steps, {1e6 * w_p / int(ns_p):.1f} us/step, "
        f"real time x{duration / w_p:.0f}, peer/prototype x{peer_s / w_p:.1f}; differs from fpvjax by "
        + ", ".join(f"{d} {err_p[j]:.1e}" for d, j in zip(LOSS_DOFS, LOSS_IDX)))

    # ---- reverse mode: checkpoints
    def make_loss(adjoint):
        run = make_run(adjoint=adjoint)

        def loss(dl, dq, m, ld):
            m = eqx.tree_at(lambda m_: (m_.damping_linear, m_.damping_quadratic), m, (dl, dq))
            q = run(m, ld)[0]
            return jnp.mean(q[:, :, LOSS_IDX] ** 2)
        return loss

    args = (model.damping_linear, model.damping_quadratic, model, load)
    w_loss, _ = _median_time(make_loss(None), args)
    ck_default = math.floor(-1.5 + math.sqrt(2 * max_steps + 0.25)) + 1
    ckpt = {"default_checkpoints": ck_default, "loss_forward_s": w_loss}
    for label, k in (("default", None), ("checkpoints=n_steps", nst + 16)):
        adj = diffrax.RecursiveCheckpointAdjoint(checkpoints=k)
        w, _ = _median_time(jax.grad(make_loss(adj), argnums=(0, 1)), args)
        ckpt[label] = {"checkpoints": k or ck_default, "grad_s": w, "over_loss_forward": w / w_loss}
    out["reverse_checkpoints"] = ckpt
    log(f"  reverse: default {ck_default} checkpoints for max_steps {max_steps} -> x{ckpt['default']['over_loss_forward']:.2f}; "
        f"checkpoints = n_steps ({nst + 16}) -> x{ckpt['checkpoints=n_steps']['over_loss_forward']:.2f}")

    # reverse cost by parameter kind: a damping leaf vs a mass leaf (the latter perturbs M^-1 inside the loop)
    def make_loss_named(name):
        run = make_run()

        def loss(p, m, ld):
            q = run(set_parameters(m, {name: p}), ld)[0]
            return jnp.mean(q[:, :, LOSS_IDX] ** 2)
        return loss

    per_kind = {}
    for name in ("damping.quadratic.surge", "body.mass"):
        w, _ = _median_time(jax.grad(make_loss_named(name)), (get_parameter(model, name), model, load))
        per_kind[name] = {"grad_s": w, "over_loss_forward": w / w_loss}
    ckpt["grad_single_parameter"] = per_kind
    log("  reverse, one parameter: " + "; ".join(f"{k} x{v['over_loss_forward']:.2f}" for k, v in per_kind.items()))

    # ---- throughput: a batch of 8 wave amplitudes, vmapped
    nb_batch = 8
    scales = jnp.linspace(0.6, 1.3, nb_batch)

    def batch(m, ld, sc):
        run = make_run()

        def one(s_):
            ld_ = eqx.tree_at(lambda x: (x.force_re, x.force_im), ld, (ld.force_re * s_, ld.force_im * s_))
            return run(m, ld_)
        return jax.vmap(one)(sc)

    w_b, (_, _, _, ns_b) = _median_time(batch, (model, load, scales))
    out["vmap_batch"] = {"batch": nb_batch, "wall_s": w_b, "per_simulation_s": w_b / nb_batch,
                         "realtime_factor_per_simulation": duration * nb_batch / w_b,
                         "speedup_vs_sequential": nb_batch * wall_ref / w_b, "steps": np.asarray(ns_b).tolist()}
    log(f"  vmap over {nb_batch} wave heights: {w_b:.3f} s ({w_b / nb_batch:.3f} s per simulation, "
        f"x{out['vmap_batch']['speedup_vs_sequential']:.1f} vs sequential, real time x{duration * nb_batch / w_b:.0f} each)")

    # ---- radiation model: Hankel singular values in the fit's DOF scaling
    try:
        hsv = hankel_singular_values(a_, b_, c_)
        tail = np.concatenate([np.cumsum(hsv[::-1])[::-1][1:], [0.0]])
        bound = 2 * tail / hsv[0]
        keep = {f"{tol:g}": int(np.argmax(bound < tol) + 1) if np.any(bound < tol) else nr for tol in (1e-2, 1e-3)}
        out["radiation_hsv"] = {"order": nr, "states_for_relative_hinf_bound": keep,
                                "eig_real_min": float(np.linalg.eigvals(a_).real.min()),
                                "eig_abs_max": float(np.abs(np.linalg.eigvals(a_)).max())}
        log(f"  radiation order {nr}: balanced truncation would keep {keep} states for a relative H-inf bound of 1e-2 / 1e-3")
    except Exception as err:  # noqa: BLE001
        out["radiation_hsv"] = {"error": repr(err)}

    # ---- steps and accuracy at looser tolerances (reference: the benchmark's 1e-6 / 1e-9)
    amp = np.max(np.abs(q_ref), axis=(0, 1))
    loose = []
    for rtol, atol in ((1e-5, 1e-8), (1e-4, 1e-7), (1e-6, 1e-7)):
        w, (q, acc_, rej_, _) = _median_time(make_run(rtol, atol), (model, load))
        err = np.max(np.abs(np.asarray(q) - q_ref), axis=(0, 1)) / amp
        loose.append({"rtol": rtol, "atol": atol, "accepted": int(acc_), "rejected": int(rej_), "wall_s": w,
                      "realtime_factor": duration / w,
                      "rel_err_vs_1e-6": {d: float(err[j]) for d, j in zip(LOSS_DOFS, LOSS_IDX)}})
        log(f"  rtol {rtol:g} atol {atol:g}: {int(acc_)} + {int(rej_)} steps, {w:.3f} s (x{duration / w:.0f} real time), "
            f"err vs 1e-6 " + ", ".join(f"{d} {err[j]:.1e}" for d, j in zip(LOSS_DOFS, LOSS_IDX)))
    out["looser_tolerances"] = loose

    # ---- the peer's floor: what fpvjax would need for 20x
    pd = peers["direct"]
    out["peer_floor"] = {
        "peer_per_step_us": 1e6 * pd["median_s"] / pd["n_steps_est"],
        "fpvjax_per_step_us_needed_for_20x": 1e6 * pd["median_s"] / 20 / nst,
        "fpvjax_6_rhs_us": 6 * costs["rhs"],
    }
    return out


def print_table(res: dict) -> None:
    c, f, lf, r, fm, p = res["case"], res["forward"], res["loss_forward"], res["reverse_grad_damping"], res["forward_mode_3"], res["peer"]
    tg = res["targets"]
    mark = lambda ok: "met" if ok else "MISSED"  # noqa: E731
    rows = [
        ("case", f"3x2, WR3 H {c['wave']['height_m']} m T {c['wave']['period_s']} s, {c['duration_s']:g} s, "
                 f"radiation order {c['radiation_order']}, state {c['state_size']}, elements {c['force_elements'] or 'none'}"),
        ("damping", f"quadratic surge {c['damping_quadratic_surge_N_per_m2s2']:g} N/(m/s)^2"
                    + (f"; ADDED for stability {c['stability']['added']} (as specified max Re(eig) "
                       f"{c['stability']['as_assembled']['max_real_eig']:+.3f} 1/s in {c['stability']['as_assembled']['least_stable_dofs']})"
                       if c["stability"]["added"] else "")),
        ("forward (solve)", f"{f['median_s']:.3f} s, compile {f['compile_s']:.2f} s, {f['n_steps']} steps, "
                            f"{f['per_step_us']:.1f} us/step; real time x{f['realtime_factor']:.0f} "
                            f"(target >= {tg['realtime_factor_min']:.0f}: {mark(tg['realtime_met'])})"),
        ("loss forward", f"{lf['median_s']:.3f} s, compile {lf['compile_s']:.2f} s"),
        ("grad (72, reverse)", f"{r['median_s']:.3f} s, compile {r['compile_s']:.2f} s; x{r['paired']['median_ratio']:.2f} loss forward "
                               f"(median of {r['paired']['pairs']} back-to-back pairs, range {r['paired']['min_ratio']:.2f}-"
                               f"{r['paired']['max_ratio']:.2f}; block medians x{r['over_loss_forward']:.2f}) (target <= {tg['grad_over_forward_max']:.0f}: {mark(tg['grad_met'])})"),
        ("jacfwd (3, forward)", f"{fm['jacfwd']['median_s']:.3f} s, compile {fm['jacfwd']['compile_s']:.2f} s; "
                                f"x{fm['jacfwd_over_grad']:.2f} grad(3) = {fm['grad_recursive']['median_s']:.3f} s; "
                                f"rel diff {fm['max_rel_diff_jacfwd_vs_grad']:.1e}, FD {fm['finite_difference_first_param']['rel_diff_vs_grad']:.1e}"),
        ("  jvp (forward)", f"1 jvp {fm['jvp_single']['median_s']:.3f} s (x{fm['jvp_single']['over_loss_forward']:.2f} loss forward); "
                            f"3 jvps in sequence {fm['jvp_x3_sequential']['median_s']:.3f} s = x{fm['jvp_x3_sequential']['over_grad']:.2f} grad(3); "
                            f"grad(3) = x{fm['grad3_over_loss_forward']:.2f} loss forward"),
    ]
    for name in ("direct", "fused"):
        q = p[name]
        rows.append((f"scipy peer ({name})", f"{q['median_s']:.3f} s, nfev {q['nfev']}, {q['rhs_call_us']:.1f} us/rhs; "
                                              f"fpvjax x{q['fpvjax_speedup']:.1f} faster"
                                              + (f" (target >= {tg['peer_speedup_min']:.0f}: {mark(tg['peer_met'])})" if name == "direct" else "")))
        rows.append((f"  agreement ({name})", ", ".join(f"{d} {a['rel']:.1e}" for d, a in q["agreement"].items())
                     + f" (tol {q['agreement_tol']:g}: {'OK' if q['agrees'] else 'FAILED'})"))
    if "profile" in res:
        pr = res["profile"]
        rows.append(("profile", f"{pr['steps']['accepted']}+{pr['steps']['rejected']} steps, rhs {pr['per_eval_us']['rhs']:.2f} us "
                                f"(radiation, {pr['radiation_form_in_library']}: {pr['per_eval_us']['radiation_library']:.2f} us; "
                                f"dense would be {pr['per_eval_us']['radiation_dense']:.2f} us), 6 rhs = {100 * pr['rhs_share_of_step']:.0f} % "
                                f"of a step, diffrax {pr['diffrax_overhead_per_step_us']:.1f} us/step"))
        vr = pr["save_and_state_variants"]
        rows.append(("  per step by variant", "; ".join(f"{k} {v['per_step_us']:.0f} us" for k, v in vr.items())))
        mf, rc, vb = pr["modal_form"], pr["reverse_checkpoints"], pr["vmap_batch"]
        pp = pr["prototype_flat_modal"]
        rows.append(("  prototype", f"flat state + modal A_r + q-only save: {pp['wall_s']:.3f} s, {pp['per_step_us']:.0f} us/step, "
                                    f"real time x{pp['realtime_factor']:.0f}, peer/prototype x{pp['peer_over_prototype']:.1f}"))
        if "per_step_us_estimate" in mf:
            rows.append(("  modal A_r (est.)", f"radiation {mf['radiation_us']:.2f} us/eval, ~{mf['per_step_us_estimate']:.0f} us/step, "
                                               f"real time x{mf['realtime_factor_estimate']:.0f}"))
        rows.append(("  grad checkpoints", f"default {rc['default']['checkpoints']}: x{rc['default']['over_loss_forward']:.2f}; "
                                           f"{rc['checkpoints=n_steps']['checkpoints']}: x{rc['checkpoints=n_steps']['over_loss_forward']:.2f}"))
        rows.append(("  vmap x8 heights", f"{vb['per_simulation_s']:.3f} s per simulation (x{vb['speedup_vs_sequential']:.1f} vs sequential)"))
        rows.append(("  peer floor", f"peer {pr['peer_floor']['peer_per_step_us']:.0f} us/step; 20x needs fpvjax "
                                     f"{pr['peer_floor']['fpvjax_per_step_us_needed_for_20x']:.1f} us/step, its 6 rhs alone take "
                                     f"{pr['peer_floor']['fpvjax_6_rhs_us']:.0f} us"))
    w = max(len(a) for a, _ in rows)
    print("\n" + "-" * 100)
    for a, b in rows:
        print(f"{a:<{w}}  {b}")
    m = res["machine"]
    print(f"{'machine':<{w}}  nproc {m['nproc']}, {m['cpu']}, jax {m['jax']}, diffrax {m['diffrax']}")
    print("-" * 100)


if __name__ == "__main__":
    raise SystemExit(main())
