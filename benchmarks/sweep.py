"""Sweep benchmark: throughput of the batched forward map against batch size, against a loop, and a fixed-step variant.

Usage::

    python benchmarks/sweep.py            # full run (batches 1, 8, 64, 256; ~15 min on a shared 2-core CPU)
    python benchmarks/sweep.py --quick    # smoke run (batches 1, 8; JSON to /tmp)

The case: WR10 on the reference 3x2 array (coupled radiation memory of order 288,
18 tension-only ropes, 4 quasi-static mooring lines, the case's reference damping),
``DURATION`` s simulated per member from the static equilibrium (solved inside),
motions at 120 Hz and tensions at 50 Hz, Tsit5 rtol 1e-6 / atol 1e-9 (the defaults);
members differ in the diagonal rope stiffness (0.05-0.26 N/mm).

What is measured (compile time apart; each run ends with ``block_until_ready``;
median of ``--repeats``; the 1-minute load average around every timing):

1. batch B = 1, 8, 64, 256 of the sweep's own program (``fpvjax.sweep._forward.run_chunk``,
   vmap over members, one device): throughput = B x DURATION / wall [simulated s per wall s];
2. the peer: a Python loop over 64 single jitted runs (``fpvjax.sim.channels`` under
   ``eqx.filter_jit``, the parameter passed as a traced array, so one compile), same values;
   speed-up = batch-64 throughput / loop throughput (target >= 3x on 2 cores);
3. why: the solver steps of every member (adaptive steps differ between members; a vmapped
   ``while`` loop runs until the member with the most steps ends, so a batch costs
   max(steps) per member, not mean(steps)): mean / max;
4. the same batch of 64 sharded over 2 host devices (a subprocess with
   ``XLA_FLAGS=--xla_force_host_platform_device_count=2``: two XLA CPU devices, each on
   its own thread, i.e. both cores);
5. a constant-step variant (``SolverSettings(step=FIXED_DT)``, Tsit5 without error
   control, where the installed fpvjax has it): throughput at batch 64 and its error
   against the adaptive run (largest difference relative to each quantity's largest value);
6. the host-side statistics (``member_summary``) per member;
7. ``steps="shared"`` (``ForwardConfig.shared_steps``): each chunk solved as one ensemble ODE with one
   step size that meets the tolerances for every member (``fpvjax.sim.solve_ensemble``), at batch 8, 64,
   256 and on 2 host devices, with its accuracy against the members' own solves and against a solve at
   rtol 1e-11 (next to the own solves' error against the same).

Prints a table and writes ``benchmarks/results/sweep.json`` (``--quick``: ``/tmp/sweep_quick.json``).
A GPU run would be the real test of scale; this measures a shared 2-core CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import loadavg, machine_info  # noqa: E402

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import fpvjax  # noqa: E402,F401
from fpvjax.cases import load_case  # noqa: E402
from fpvjax.model import set_parameters  # noqa: E402
from fpvjax.sim import SolverSettings, case_model, channels, default_max_steps  # noqa: E402
from fpvjax.sweep._forward import ForwardConfig, make_mesh, place, place_statics, run_chunk  # noqa: E402
from fpvjax.sweep._results import member_summary  # noqa: E402
from fpvjax.waves import wave_load  # noqa: E402

DURATION = 2.0
CASE = "WR10"
NAME = "ropes.diagonal.stiffness"
BATCHES = (1, 8, 64, 256)
LOOP_N = 64
FIXED_DT = 4.0e-3
TARGET_SPEEDUP = 3.0


def block(x):
    return jax.tree_util.tree_map(lambda a: a.block_until_ready() if hasattr(a, "block_until_ready") else a, x)


def timed(fn, repeats):
    runs, loads = [], []
    for _ in range(repeats):
        la = loadavg()
        t0 = time.perf_counter()
        out = block(fn())
        runs.append(time.perf_counter() - t0)
        loads.append([la, loadavg()])
    return out, {"runs_s": runs, "median_s": statistics.median(runs), "min_s": min(runs), "loadavg_before_after": loads}


def setup():
    case = load_case(CASE)
    model, db = case_model(None, case)
    load = wave_load(case.wave(), db, duration=DURATION)
    tm = np.arange(0.0, DURATION + 1e-12, 1 / 120)
    tt = np.arange(0.0, DURATION + 1e-12, 1 / 50)
    return case, model, load, tm, tt, db


def batch_run(model, load, tm, tt, values, settings, mesh, shared=False):
    config = ForwardConfig(names=(NAME,), duration=DURATION, settings=settings, max_steps=default_max_steps(DURATION),
                           load_batched=False, shared_steps=shared)
    _, vals = place(mesh, load, values[:, None], config)
    statics = place_statics(mesh, model, vals, config)  # several devices: solved on the first, then split
    args = (model, load, vals, tm, tt, None, None, config, mesh, statics)
    t0 = time.perf_counter()
    compiled = run_chunk.lower(*args).compile()
    compile_s = time.perf_counter() - t0
    block(compiled(*args))
    if statics is None:
        return compiled, args, compile_s

    def run(*a):  # the timed call includes the statics, as a sweep's chunk does
        return compiled(*a[:-1], place_statics(mesh, model, vals, config))

    return run, args, compile_s


def member_steps(case, model, db, values, settings):
    """Solver steps (accepted + rejected) of each member, from ``fpvjax simulate``'s path (one jitted solve)."""
    from fpvjax.sim import run_case

    return np.array([run_case(case, duration=DURATION, model=set_parameters(model, {NAME: float(k)}), db=db,
                              settings=settings).simulation.num_steps for k in values])


def group_err(a, b, groups) -> dict:
    """{group: largest |a - b| over the group's channels and the batch, relative to the largest |b| of the group}."""
    err = {}
    for group, suffixes in groups:
        names = [k for k in b if k.endswith(suffixes)]
        scale = max(float(np.max(np.abs(np.asarray(b[k])))) for k in names)
        err[group] = max(float(np.max(np.abs(np.asarray(a[k]) - np.asarray(b[k])))) for k in names) / scale
    return err


def has_constant_step() -> bool:
    import dataclasses

    return "step" in {f.name for f in dataclasses.fields(SolverSettings)}


_SHARDED = """
import json, os, sys, time, statistics
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
import numpy as np, jax
import sweep as b
from fpvjax.sim import SolverSettings
case, model, load, tm, tt, db = b.setup()
values = np.linspace(50.0, 260.0, {n})
out = {{}}
for ndev, shared in ((2, False), (1, False), (2, True), (1, True)):
    mesh = b.make_mesh(jax.devices()[:ndev])
    fn, args, c = b.batch_run(model, load, tm, tt, values, SolverSettings(), mesh, shared=shared)
    _, t = b.timed(lambda: fn(*args), {repeats})
    out[str(ndev) + ("_shared" if shared else "")] = {{"compile_s": c, **t, "throughput": {n} * b.DURATION / t["median_s"]}}
print(json.dumps(out))
"""


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    batches = (1, 8) if args.quick else BATCHES
    loop_n = 8 if args.quick else LOOP_N
    out_path = Path("/tmp/sweep_quick.json") if args.quick else ROOT / "benchmarks" / "results" / "sweep.json"
    log = lambda s: print(s, flush=True)  # noqa: E731
    settings = SolverSettings()
    case, model, load, tm, tt, db = setup()
    mesh = make_mesh(jax.devices()[:1])
    res = {"case": CASE, "duration_s": DURATION, "parameter": NAME, "settings": {"rtol": settings.rtol, "atol": settings.atol},
           "machine": machine_info({"jax": jax.__version__, "diffrax": diffrax.__version__, "equinox": eqx.__version__,
                                    "jax_devices": [str(d) for d in jax.devices()]}),
           "batches": {}}
    for b in batches:
        values = np.linspace(50.0, 260.0, b)
        fn, a, c = batch_run(model, load, tm, tt, values, settings, mesh)
        _, t = timed(lambda: fn(*a), 1 if b >= 256 else args.repeats)
        t.update(compile_s=c, throughput=b * DURATION / t["median_s"])
        res["batches"][str(b)] = t
        log(f"batch {b:4d}: {t['median_s']:.3f} s -> {t['throughput']:.1f} simulated s / wall s (compile {c:.1f} s)")
    res["batches_shared_steps"] = {}
    for b in [x for x in batches if x > 1]:
        values = np.linspace(50.0, 260.0, b)
        fn, a, c = batch_run(model, load, tm, tt, values, settings, mesh, shared=True)
        _, t = timed(lambda: fn(*a), 1 if b >= 256 else args.repeats)
        t.update(compile_s=c, throughput=b * DURATION / t["median_s"])
        res["batches_shared_steps"][str(b)] = t
        log(f"batch {b:4d}, shared steps: {t['median_s']:.3f} s -> {t['throughput']:.1f} (compile {c:.1f} s)")
    # the loop peer
    values = np.linspace(50.0, 260.0, loop_n)
    tmj, ttj = jnp.asarray(tm), jnp.asarray(tt)
    one = eqx.filter_jit(lambda m, k: channels(set_parameters(m, {NAME: k}), load, tmj, ttj, duration=DURATION))
    block(one(model, jnp.asarray(values[0])))
    _, t = timed(lambda: [one(model, jnp.asarray(k)) for k in values], args.repeats)
    t["throughput"] = loop_n * DURATION / t["median_s"]
    res["loop"] = {"n": loop_n, **t}
    key = str(loop_n) if str(loop_n) in res["batches"] else str(max(batches))
    res["speedup_batch_over_loop"] = res["batches"][key]["throughput"] / t["throughput"]
    log(f"loop of {loop_n}: {t['median_s']:.3f} s -> {t['throughput']:.1f}; batch {key} / loop = {res['speedup_batch_over_loop']:.2f}x")
    if key in res["batches_shared_steps"]:
        res["speedup_shared_batch_over_loop"] = res["batches_shared_steps"][key]["throughput"] / t["throughput"]
        log(f"shared-step batch {key} / loop = {res['speedup_shared_batch_over_loop']:.2f}x")
    # steps per member
    steps = member_steps(case, model, db, values, settings)
    res["steps"] = {"mean": float(steps.mean()), "max": int(steps.max()), "min": int(steps.min()),
                    "vmap_efficiency_mean_over_max": float(steps.mean() / steps.max())}
    log(f"steps per member: mean {steps.mean():.0f}, min {steps.min()}, max {steps.max()} "
        f"(a batch pays the max: efficiency {steps.mean() / steps.max():.2f})")
    # the adaptive batch of loop_n as the reference, and a constant-step batch
    ref_fn, ref_args, _ = batch_run(model, load, tm, tt, values, settings, mesh)
    ref, _ = ref_fn(*ref_args)
    # the shared-step ensemble against the members' own solves, and both against a much tighter solve
    sh_fn, sh_args, _ = batch_run(model, load, tm, tt, values, settings, mesh, shared=True)
    shared_out, _ = sh_fn(*sh_args)
    tight_fn, tight_args, _ = batch_run(model, load, tm, tt, values, SolverSettings(rtol=1e-11, atol=1e-14), mesh)
    tight, _ = tight_fn(*tight_args)

    groups = (("tension", ("_tension",)), ("translation", ("_surge", "_sway", "_heave")),
              ("rotation", ("_roll", "_pitch", "_yaw")))
    res["shared_steps_accuracy"] = {"shared_vs_independent": group_err(shared_out, ref, groups),
                                    "independent_vs_tight": group_err(ref, tight, groups),
                                    "shared_vs_tight": group_err(shared_out, tight, groups),
                                    "tight": {"rtol": 1e-11, "atol": 1e-14},
                                    "note": "largest difference over the batch, relative to each quantity's largest value"}
    log(f"shared-step accuracy (batch {loop_n}): {res['shared_steps_accuracy']}")
    if has_constant_step():
        fixed_settings = SolverSettings(step=FIXED_DT)
        fn, a, cf = batch_run(model, load, tm, tt, values, fixed_settings, mesh)
        (fout, _), tf = timed(lambda: fn(*a), args.repeats)
        err = group_err(fout, ref, (("tension", ("_tension",)), ("heave", ("_heave",)), ("surge", ("_surge",))))
        tf.update(compile_s=cf, dt=FIXED_DT, steps=int(round(DURATION / FIXED_DT)),
                  throughput=loop_n * DURATION / tf["median_s"], error_rel=err)
        res["fixed_step"] = tf
        log(f"fixed step dt = {FIXED_DT * 1e3:.1f} ms ({tf['steps']} steps), batch {loop_n}: {tf['median_s']:.3f} s -> "
            f"{tf['throughput']:.1f}; error vs adaptive (of each quantity's largest value) {err}")
    else:
        res["fixed_step"] = {"note": "SolverSettings has no constant-step option in this version"}
    # host statistics
    member = {k: np.asarray(v)[0] for k, v in ref.items()}
    member["wave_elevation"] = np.asarray(jax.vmap(load.elevation)(jnp.asarray(tm)))
    t0 = time.perf_counter()
    for _ in range(8):
        member_summary(member, tm, tt, case, model.body_names)
    res["summary_per_member_s"] = (time.perf_counter() - t0) / 8
    log(f"host statistics per member: {res['summary_per_member_s'] * 1e3:.0f} ms")
    # two host devices
    code = _SHARDED.format(root=str(ROOT), bench=str(Path(__file__).resolve().parent), n=loop_n, repeats=args.repeats)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=3000)
    if proc.returncode == 0:
        sh = json.loads(proc.stdout.strip().splitlines()[-1])
        res["two_host_devices"] = sh
        res["speedup_two_devices_over_loop"] = sh["2"]["throughput"] / t["throughput"]
        res["speedup_two_devices_shared_over_loop"] = sh["2_shared"]["throughput"] / t["throughput"]
        log(f"batch {loop_n} on 2 host devices: {sh['2']['throughput']:.1f} (1 device in the same process: "
            f"{sh['1']['throughput']:.1f}); over the loop: {res['speedup_two_devices_over_loop']:.2f}x; shared steps: "
            f"{sh['2_shared']['throughput']:.1f} (1 device {sh['1_shared']['throughput']:.1f}), over the loop "
            f"{res['speedup_two_devices_shared_over_loop']:.2f}x")
    else:
        res["two_host_devices"] = {"error": proc.stderr[-2000:]}
        log("two-device run failed: " + proc.stderr[-500:])
    res["target_speedup"] = TARGET_SPEEDUP
    res["loadavg_end"] = loadavg()
    log("\n| quantity | value |\n| --- | --- |")
    for b, v in res["batches"].items():
        log(f"| batch {b} | {v['throughput']:.1f} sim s / wall s ({v['median_s']:.3f} s) |")
    log(f"| loop of {loop_n} single jitted runs | {t['throughput']:.1f} |")
    log(f"| batch {key} / loop | {res['speedup_batch_over_loop']:.2f}x (target {TARGET_SPEEDUP}x) |")
    for b, v in res["batches_shared_steps"].items():
        log(f"| batch {b}, shared steps | {v['throughput']:.1f} sim s / wall s ({v['median_s']:.3f} s) |")
    if "speedup_shared_batch_over_loop" in res:
        log(f"| shared-step batch {key} / loop | {res['speedup_shared_batch_over_loop']:.2f}x |")
    if "speedup_two_devices_over_loop" in res:
        log(f"| batch {loop_n} on 2 host devices / loop | {res['speedup_two_devices_over_loop']:.2f}x |")
        log(f"| shared-step batch {loop_n} on 2 host devices / loop | {res['speedup_two_devices_shared_over_loop']:.2f}x "
            f"(target {TARGET_SPEEDUP}x) |")
    if "throughput" in res["fixed_step"]:
        tf = res["fixed_step"]
        log(f"| fixed step {FIXED_DT * 1e3:.0f} ms, batch {loop_n} | {tf['throughput']:.1f} "
            f"(tension error {tf['error_rel']['tension']:.1e}) |")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(res, indent=1) + "\n")
    log(f"wrote {out_path}")


if __name__ == "__main__":
    main()
