"""Large arrays: hydrodynamic interaction models and the cost of the time domain against array size.

Usage::

    python benchmarks/large_arrays.py bem        # BEM: full vs neighbourhood vs none, 3x2 / 3x3 / 4x4 (~20-40 min here)
    python benchmarks/large_arrays.py time       # time domain: 3x2, 6x6, 10x10, forward and gradient (~20 min here)
    python benchmarks/large_arrays.py all
    python benchmarks/large_arrays.py time --quick   # smoke run (short simulations, 1 repeat)
    python benchmarks/large_arrays.py time --hydro none   # interaction='none' only (skips the neighbourhood fits)

Both parts write into ``benchmarks/results/large_arrays.json`` (each part replaces its
own section and keeps the other's).  The machine may be shared: the 1-minute load
average is recorded around every timing.

BEM part
--------
Full interaction solves every float in one capytaine problem: memory O(panels^2),
time O(panels^3).  The comparison uses a coarser mesh than the default database
(``PANEL`` = 8 mm, 104 panels per float: full 4x4 = 1664 panels) and
``N_OMEGA`` frequencies, so that full interaction on a 4x4 array still runs in
minutes on this 2-core machine; what is compared is the interaction model, at a mesh
where all three use the same panels.  Each solve runs in a child process, so that
its peak resident memory (``ru_maxrss`` of the child, which includes the Python and
library baseline of about 0.3 GB, measured alone and reported) is its own.

Measured: time and peak RSS of full interaction on 3x2 (6 floats), 3x3 (9), 4x4
(16), the neighbourhood model of the 4x4 (its 3x3 cluster's full solve + the
expansion), and ``interaction="none"`` (one float).  Errors of the 4x4
neighbourhood and none databases against full interaction, per position class
(corner, edge, interior) with DOFs weighted alike (each DOF scaled by
1/sqrt(max_omega B_ii) for A and B, by its largest |F| in the array for the
excitation): relative Frobenius norms over all frequencies of the float rows of A
and B (the whole row: self and coupling blocks) and of the self blocks alone, and
of the excitation per heading; also the plain cut-off variant of the neighbourhood
model (``memory="cutoff"``, not for the time domain) and its passivity margin.
Then RAOs of a corner float (body1) and an interior float (body6) in surge, heave
and pitch at heading 0: frequency-domain from each database (weak horizontal
spring), and from time-domain simulations of regular waves: the full database with
the dense radiation fit, the neighbourhood and none databases with per-float
radiation (``assemble(..., radiation="per-float")``), first harmonic over the last
whole periods.

Time part
---------
Lattices 3x2, 6x6, 10x10 (6, 36, 100 floats) with ropes (straight + diagonal,
tension-only) and the four quasi-static corner mooring lines, regular wave WR3
(H = 45 mm, T = 1.2 s), quadratic surge damping 4.5 N/(m/s)^2, Tsit5 rtol 1e-6 /
atol 1e-9 (``SolverSettings()``), ``DURATION`` = 5 s simulated from rest, motions saved at 120 Hz (2 repeats up to 36 floats, 1 for 100).
Hydrodynamics: ``interaction="none"`` (default 4 mm panels and frequencies, one
float solved) and ``"neighbourhood"`` (the 3x3 cluster at ``PANEL_NBH`` with the
default frequencies), both with ``radiation="per-float"``; the 3x2 also with the
shipped full-interaction database and its dense fit (the reference).  Measured for
each: forward wall time per simulated second (median of repeats, compile time
apart), reverse-mode gradient of a motion loss w.r.t. all linear and quadratic
damping leaves, solver steps, the cost of one right-hand side (jitted loop, and
XLA's flop count of the compiled right-hand side), the radiation model's
multiply-adds and state count, and memory: the JAX buffers of the model and
state (bytes of all arrays, deterministic) and the peak RSS of the process
(monotone over the run, so read as an upper bound per size; sizes run in
increasing order).  Growth exponents are least-squares slopes of log(cost)
against log(floats).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import loadavg, machine_info  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "large_arrays.json"
PANEL = 0.008
N_OMEGA = 16
T_MIN, T_MAX = 0.25, 3.0
HEADINGS = (0.0, 45.0, 90.0)
RAO_PERIODS = (0.4, 0.6, 0.9, 1.3)
PANEL_NBH = 0.004


def bem_omegas():
    return tuple(float(w) for w in np.linspace(2 * np.pi / T_MAX, 2 * np.pi / T_MIN, N_OMEGA))


def log(msg):
    print(msg, flush=True)


def peak_rss_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def versions() -> dict:
    import capytaine
    import diffrax
    import equinox
    import jax

    return {"jax": jax.__version__, "diffrax": diffrax.__version__, "equinox": equinox.__version__,
            "capytaine": capytaine.__version__, "numpy": np.__version__}


# ------------------------------------------------------------------------------------------------ BEM
def _child(args) -> None:
    """One BEM solve in this process: writes the database and prints {time_s, peak_rss_gib}."""
    os.environ.setdefault("CAPYTAINE_PROGRESS_BAR", "False")
    from fpvjax.array import lattice_array
    from fpvjax.hydro import HydroSettings, cluster_array, compute_database

    base = peak_rss_gib()
    arr = lattice_array(args.rows, args.cols, mooring=False)
    if args.cluster_of:
        arr = cluster_array(lattice_array(*args.cluster_of, mooring=False), 1)
    settings = HydroSettings(panel_size=args.panel, omegas=tuple(args.omegas), headings_deg=tuple(args.headings),
                             interaction=args.interaction, drift=False)
    t0 = time.perf_counter()
    db = compute_database(arr, settings, progress=False)
    dt = time.perf_counter() - t0
    db.to_netcdf(args.out)
    solved = 1 if args.interaction == "none" else arr.n_floats  # "none" solves one float
    print(json.dumps({"time_s": dt, "peak_rss_gib": peak_rss_gib(), "baseline_rss_gib": base,
                      "panels": int(db.attrs["panels_per_float"]) * solved, "floats": arr.n_floats}))


def _solve_in_child(tag, rows, cols, interaction, work: Path, *, cluster_of=None, panel=PANEL, omegas=None,
                    headings=HEADINGS) -> dict:
    out = work / f"{tag}.nc"
    if out.exists() and (work / f"{tag}.json").exists():
        log(f"  {tag}: reusing {out}")
        return json.loads((work / f"{tag}.json").read_text())
    cmd = [sys.executable, __file__, "_child", "--rows", str(rows), "--cols", str(cols), "--interaction", interaction,
           "--panel", str(panel), "--out", str(out), "--omegas", *map(str, omegas or bem_omegas()),
           "--headings", *map(str, headings)]
    if cluster_of:
        cmd += ["--cluster-of", *map(str, cluster_of)]
    la0 = loadavg()
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"BEM child {tag} failed:\n{res.stderr[-3000:]}")
    info = json.loads(res.stdout.strip().splitlines()[-1])
    info.update(tag=tag, interaction=interaction, loadavg_before_after=[la0, loadavg()])
    (work / f"{tag}.json").write_text(json.dumps(info))
    log(f"  {tag}: {info['floats']} floats, {info['panels']} panels: {info['time_s']:.1f} s, "
        f"peak RSS {info['peak_rss_gib']:.2f} GiB (load {la0} -> {info['loadavg_before_after'][1]})")
    return info


def _scaled(x, scale):
    return x * (scale[:, None] * scale[None, :])


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def class_errors(array, full, other, t_min: float = 0.0) -> dict:
    """Relative errors of ``other`` against ``full`` per position class (see module doc), over periods >= t_min."""
    band = 2 * np.pi / full.omega >= t_min
    full = _band(full, band)
    other = _band(other, band)
    from fpvjax.hydro import position_classes
    from fpvjax.model._piece_fit import dof_scale

    sc = dof_scale(full.radiation_damping)
    fa, fb = _scaled(full.added_mass, sc), _scaled(full.radiation_damping, sc)
    oa, ob = _scaled(other.added_mass, sc), _scaled(other.radiation_damping, sc)
    fmax = np.abs(full.excitation).max(axis=(0, 1))  # (6 nb,)
    fe, oe = full.excitation / fmax, other.excitation / fmax
    out = {}
    for cls, floats in position_classes(array).items():
        if not floats:
            continue
        rows = np.concatenate([np.arange(6 * i, 6 * i + 6) for i in floats])
        own = np.zeros((6 * array.n_floats, 6 * array.n_floats), dtype=bool)
        for i in floats:
            own[6 * i:6 * i + 6, 6 * i:6 * i + 6] = True
        out[cls] = {
            "floats": [f"body{i + 1}" for i in floats],
            "added_mass_rows": _rel(oa[:, rows], fa[:, rows]),
            "damping_rows": _rel(ob[:, rows], fb[:, rows]),
            "added_mass_self": _rel(oa[:, own], fa[:, own]),
            "damping_self": _rel(ob[:, own], fb[:, own]),
            "excitation_by_heading": {f"{float(h):g}": _rel(oe[:, k][:, rows], fe[:, k][:, rows])
                                      for k, h in enumerate(full.heading_deg)},
        }
    return out


def _band(db, band):
    import dataclasses

    return dataclasses.replace(db, omega=db.omega[band], added_mass=db.added_mass[band],
                               radiation_damping=db.radiation_damping[band], excitation=db.excitation[band],
                               froude_krylov=db.froude_krylov[band], diffraction=db.diffraction[band],
                               wavenumber=db.wavenumber[band])


def _holding(nb):
    # weak horizontal spring + damper: free floats have no restoring force in surge, sway, yaw
    return np.array([0.5, 0.5, 0.0, 0.0, 0.0, 1e-3]), np.array([0.05, 0.05, 0.0, 0.0, 0.0, 1e-4])


def frequency_rao(db, periods, bodies):
    from fpvjax.hydro import body_rao

    k, c = _holding(db.n_bodies)
    ks, cs = np.diag(np.tile(k, db.n_bodies)), np.diag(np.tile(c, db.n_bodies))
    return {f"body{b}": {d: body_rao(db, b, 0.0, periods, extra_stiffness=ks, extra_damping=cs)[d]
                         for d in ("surge", "heave", "pitch")} for b in bodies}


def time_rao(array, db, radiation, periods, bodies, height=0.01):
    """RAOs from regular-wave simulations (first harmonic over the last whole periods after 8 periods)."""
    from fpvjax.analysis import first_harmonic
    from fpvjax.model import assemble, dof_spring
    from fpvjax.sim import simulate
    from fpvjax.waves import RegularWave, wave_load

    k, c = _holding(db.n_bodies)
    t0 = time.perf_counter()
    model = assemble(array, db, radiation=radiation, forces=(dof_spring(db.n_bodies, stiffness=k, damping=c),))
    t_asm = time.perf_counter() - t0
    out = {f"body{b}": {d: [] for d in ("surge", "heave", "pitch")} for b in bodies}
    t_sim = 0.0
    for period in periods:
        duration = 14 * period
        wave = RegularWave(height=height, period=period, heading_deg=0.0)
        t1 = time.perf_counter()
        sim = simulate(model, wave_load(wave, db, duration=duration), duration=duration, motion_rate=200.0)
        t_sim += time.perf_counter() - t1
        window = (8 * period, duration)
        a_w, p_w = first_harmonic(sim.t, sim.elevation, period, window=window)
        for b in bodies:
            for j, d in ((0, "surge"), (2, "heave"), (4, "pitch")):
                a, p = first_harmonic(sim.t, sim.q[:, b - 1, j], period, window=window)
                out[f"body{b}"][d].append(a / a_w * np.exp(1j * (p - p_w)))
    info = {"order": int(model.radiation.order), "assemble_s": t_asm, "simulate_s": t_sim}
    return {b: {d: np.array(v) for d, v in dd.items()} for b, dd in out.items()}, info


def rao_error(rao, ref, keep=None):
    """max over periods (``keep``: a mask) of |RAO - RAO_ref| / max |RAO_ref| per float and DOF."""
    def one(x, r):
        x, r = (x, r) if keep is None else (x[keep], r[keep])
        return float(np.abs(x - r).max() / np.abs(r).max())

    return {b: {d: one(rao[b][d], ref[b][d]) for d in ref[b]} for b in ref}


def run_bem(args) -> dict:
    from fpvjax.array import lattice_array
    from fpvjax.hydro import HydroDatabase, expand_cluster
    from fpvjax.model._piece_fit import dof_scale, passivity_margin

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    log(f"BEM part: panel {PANEL * 1e3:.0f} mm, {N_OMEGA} frequencies ({T_MIN}-{T_MAX} s), headings {HEADINGS}; work {work}")
    costs = {
        "none_1float": _solve_in_child("none_4x4", 4, 4, "none", work),
        "full_3x2": _solve_in_child("full_3x2", 3, 2, "full", work),
        "full_3x3": _solve_in_child("full_3x3", 3, 3, "full", work),
        "cluster_3x3_of_4x4": _solve_in_child("cluster_4x4", 3, 3, "full", work, cluster_of=(4, 4)),
        "full_4x4": _solve_in_child("full_4x4", 4, 4, "full", work),
    }
    if args.full_6x6:
        costs["full_6x6_2freq"] = _solve_in_child("full_6x6_2freq", 6, 6, "full", work, omegas=bem_omegas()[-2:],
                                                   headings=(0.0,))
    arr = lattice_array(4, 4, mooring=False)
    full = HydroDatabase.from_netcdf(work / "full_4x4.nc")
    none = HydroDatabase.from_netcdf(work / "none_4x4.nc")
    cluster = HydroDatabase.from_netcdf(work / "cluster_4x4.nc")
    t0 = time.perf_counter()
    nbh = expand_cluster(arr, cluster, 1)
    t_expand = time.perf_counter() - t0
    cut = expand_cluster(arr, cluster, 1, memory="cutoff")
    costs["neighbourhood_4x4"] = {"time_s": costs["cluster_3x3_of_4x4"]["time_s"] + t_expand, "expand_s": t_expand,
                                  "peak_rss_gib": costs["cluster_3x3_of_4x4"]["peak_rss_gib"]}
    log(f"  neighbourhood 4x4 = cluster solve + expansion ({t_expand:.3f} s)")

    sc = dof_scale(full.radiation_damping)

    def margin(db):
        return passivity_margin(db.radiation_damping.astype(complex), sc)

    errors = {f"{name}{'' if t_min == 0 else f'_T>={t_min}s'}": class_errors(arr, full, db, t_min)
              for t_min in (0.0, 0.5, 1.0) for name, db in (("neighbourhood", nbh), ("neighbourhood_cutoff", cut), ("none", none))}
    margins = {"full": margin(full), "neighbourhood": margin(nbh), "neighbourhood_cutoff": margin(cut), "none": margin(none)}
    log("  relative errors against full interaction (4x4), rows of A / B (self blocks), excitation heading 0/45/90:")
    for model, per in errors.items():
        for cls, e in per.items():
            ex = "/".join(f"{100 * v:.1f}" for v in e["excitation_by_heading"].values())
            log(f"    {model:29s} {cls:8s}: A {100 * e['added_mass_rows']:5.1f} % ({100 * e['added_mass_self']:4.1f}), "
                f"B {100 * e['damping_rows']:5.1f} % ({100 * e['damping_self']:4.1f}), F {ex} %")
    log("  passivity margin of B (min/max eigenvalue, scaled): " + ", ".join(f"{k} {v:+.4f}" for k, v in margins.items()))

    periods = np.array(RAO_PERIODS)
    bodies = (1, 6)
    dense_periods = 2 * np.pi / np.linspace(full.omega[0], full.omega[-1], 40)
    fd = {name: frequency_rao(db, dense_periods, bodies) for name, db in (("full", full), ("neighbourhood", nbh), ("none", none))}
    fd_err = {f"{name}{'' if t_min == 0 else f'_T>={t_min}s'}": rao_error(fd[name], fd["full"], dense_periods >= t_min)
              for t_min in (0.0, 0.5, 1.0) for name in ("neighbourhood", "none")}
    log("  frequency-domain RAO, max |error| / max |RAO_full| over the periods (body1 corner, body6 interior):")
    for name, e in fd_err.items():
        log(f"    {name:21s} " + "; ".join(f"{b} " + " ".join(f"{d} {100 * v:.1f} %" for d, v in dd.items()) for b, dd in e.items()))
    td, td_info = {}, {}
    # The full-interaction reference is its frequency-domain RAO: a dense fit of the 96 x 96 kernel ran
    # for over 20 minutes here without finishing; the dense time domain reproduces the frequency domain
    # of its database to 0.85 % (tests/test_time_domain.py, the shipped 3x2).
    for name, db, rad in (("neighbourhood", nbh, "per-float"), ("none", none, "per-float")):
        t0 = time.perf_counter()
        td[name], td_info[name] = time_rao(arr, db, rad, periods, bodies)
        log(f"  time-domain RAO {name} ({rad}, order {td_info[name]['order']}): {time.perf_counter() - t0:.1f} s")
    fd_at = {name: frequency_rao(db, periods, bodies) for name, db in (("full", full), ("neighbourhood", nbh), ("none", none))}
    td_err = {name: rao_error(td[name], fd_at["full"]) for name in ("neighbourhood", "none")}
    td_vs_fd = {name: rao_error(td[name], fd_at[name]) for name in td}
    log(f"  time-domain RAO at T = {RAO_PERIODS} s, error against full interaction (its frequency-domain RAO):")
    for name, e in td_err.items():
        log(f"    {name:13s} " + "; ".join(f"{b} " + " ".join(f"{d} {100 * v:.1f} %" for d, v in dd.items()) for b, dd in e.items()))
    log("  each simulation against its own database's frequency-domain RAO: " + "; ".join(
        f"{n} {100 * max(v for dd in e.values() for v in dd.values()):.2f} %" for n, e in td_vs_fd.items()))

    def cplx(d):
        return {b: {k: [[float(x.real), float(x.imag)] for x in v] for k, v in dd.items()} for b, dd in d.items()}

    return {
        "settings": {"panel_size_m": PANEL, "n_omega": N_OMEGA, "period_range_s": [T_MIN, T_MAX], "headings_deg": HEADINGS,
                     "rao_periods_s": RAO_PERIODS, "note": "coarser mesh and fewer frequencies than the default "
                     "database, so that full interaction on 4x4 runs in minutes on this machine"},
        "costs": costs,
        "errors_vs_full_4x4": errors,
        "passivity_margin_B": margins,
        "rao_frequency_domain_error_vs_full": fd_err,
        "rao_time_domain_error_vs_full": td_err,
        "rao_time_domain_vs_own_frequency_domain": td_vs_fd,
        "rao_time_domain": {k: cplx(v) for k, v in td.items()},
        "time_domain_models": td_info,
    }


# ------------------------------------------------------------------------------------------------ main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="part", required=True)
    for name in ("bem", "time", "all"):
        p = sub.add_parser(name)
        p.add_argument("--work", default="/tmp/fpvjax_large_arrays", help="folder for the BEM databases")
        p.add_argument("--quick", action="store_true")
        p.add_argument("--full-6x6", action="store_true", help="also time full interaction on 6x6 (2 frequencies)")
        p.add_argument("--out", default=str(RESULTS))
        p.add_argument("--hydro", nargs="+", choices=("none", "neighbourhood"), default=None,
                       help="time part: interaction models to time (default both; the neighbourhood's piecewise "
                            "radiation fits take 5-15 min per lattice on 2 cores the first time, then are cached)")
    c = sub.add_parser("_child")
    c.add_argument("--rows", type=int)
    c.add_argument("--cols", type=int)
    c.add_argument("--interaction")
    c.add_argument("--panel", type=float)
    c.add_argument("--out")
    c.add_argument("--omegas", type=float, nargs="+")
    c.add_argument("--headings", type=float, nargs="+")
    c.add_argument("--cluster-of", type=int, nargs=2, default=None)
    args = ap.parse_args(argv)
    if args.part == "_child":
        _child(args)
        return
    import jax

    jax.config.update("jax_enable_x64", True)
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    result["machine"] = machine_info(versions())
    if args.part in ("bem", "all"):
        result["bem"] = run_bem(args)
        result["bem"]["recorded"] = time.strftime("%Y-%m-%d %H:%M:%S")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
    if args.part in ("time", "all"):
        from _large_time import run_time

        result["time_domain"] = run_time(args, log)
        result["time_domain"]["recorded"] = time.strftime("%Y-%m-%d %H:%M:%S")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
    log(f"wrote {out}")


if __name__ == "__main__":
    main()
