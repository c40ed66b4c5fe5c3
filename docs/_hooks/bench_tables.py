"""Markdown tables of the benchmark results, generated from ``benchmarks/results/*.json``.

A page asks for a table with a marker line ``<!-- bench: NAME -->``; the docs hook replaces
it by ``TABLES[NAME](results_dir)``. Each table names the file and keys it reads, so a
number in the docs is the number the benchmark script last wrote. A missing file or key
raises ``KeyError``/``FileNotFoundError``, which the hook turns into a build warning (an
error under ``mkdocs build --strict``).
"""

from __future__ import annotations

import json
from pathlib import Path


def _load(results: Path, name: str) -> dict:
    return json.loads((results / f"{name}.json").read_text())


def _pct(x: float, digits: int = 2) -> str:
    return f"{100.0 * x:.{digits}g} %" if x < 0.1 else f"{100.0 * x:.1f} %"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _source(name: str, keys: str) -> str:
    return f"\n\n<small>Generated from `benchmarks/results/{name}.json` ({keys}); rerun `python benchmarks/{name}.py`.</small>\n"


def _met(value: float, target: float, larger_is_better: bool = True) -> str:
    ok = value >= target if larger_is_better else value <= target
    return "met" if ok else "**not met**"


def mesh_convergence(results: Path) -> str:
    h = _load(results, "hydro_build")
    default = h["recommendation"]["panel_size_mm"]
    rows = []
    for p in h["convergence"]["pairs"]:
        m = p["metrics"]
        label = f"{p['h_mm']:g} ({'single float' if p['config'] == 'single' else 'full array'})"
        if p["h_mm"] == default and p["config"] == "single":
            label = f"**{label}, default**"
        rows.append([label, f"{p['h_fine_mm']:g}", p["panels_per_float"],
                     *(_pct(m[d]["rel_max"]) for d in ("surge", "heave", "pitch"))])
    return _table(["panel (mm)", "against (mm)", "panels per float", "surge", "heave", "pitch"], rows) + _source(
        "hydro_build", "`convergence.pairs[*].metrics.*.rel_max`, `recommendation.panel_size_mm`")


def database_build(results: Path) -> str:
    d = _load(results, "hydro_default_build")
    diff = d["none_vs_full_rao_relative_difference"]
    periods = diff["period_s"]
    bodies = [b for b in diff if b != "period_s"]
    worst_short = max(diff[b][dof][0] for b in bodies for dof in diff[b])
    i05 = periods.index(0.5)
    worst_long = max(max(diff[b][dof][i05:]) for b in bodies for dof in diff[b])
    rows = [
        ["default build: 6 floats, full interaction, per-float drift", f"{d['build_full_with_drift_s']:.0f} s", "< 600 s"],
        ["cached load (netCDF, checksum verified), median", f"{d['cached_load_median_s']:.3f} s", "< 2 s"],
        ['`interaction="none"` build (one float, replicated)', f"{d['build_none_s']:.1f} s", ""],
        [f"none vs full, RAO amplitude of {', '.join(bodies)} (surge, heave, pitch)",
         f"<= {_pct(worst_short)} at T = {periods[0]:g} s, <= {_pct(worst_long)} for T >= 0.5 s", ""],
    ]
    return _table(["quantity", "measured", "target"], rows) + _source(
        "hydro_default_build", "`build_full_with_drift_s`, `cached_load_median_s`, `build_none_s`, "
        "`none_vs_full_rao_relative_difference`")


def time_domain(results: Path) -> str:
    t = _load(results, "time_domain")
    f, g, fm, peer, tg = t["forward"], t["reverse_grad_damping"], t["forward_mode_3"], t["peer"], t["targets"]
    pd = peer["direct"]["paired"]
    rows = [
        [f"forward simulation ({f['n_steps']} steps)",
         f"{f['median_s']:.3f} s = {f['realtime_factor']:.0f}x real time (compile {f['compile_s']:.2f} s)",
         f">= {tg['realtime_factor_min']:g}x real time: {_met(tg['realtime_factor'], tg['realtime_factor_min'])}"],
        [f"reverse-mode gradient of a loss over the run w.r.t. all {g['n_params']} damping leaves",
         f"{g['median_s']:.2f} s; {g['paired']['median_ratio']:.1f}x the loss's forward (median of "
         f"{g['paired']['pairs']} back-to-back pairs, range {g['paired']['min_ratio']:.1f}-{g['paired']['max_ratio']:.1f})",
         f"<= {tg['grad_over_forward_max']:g}x: {_met(tg['grad_over_forward'], tg['grad_over_forward_max'], False)}"],
        [f"forward mode (`jax.jacfwd`, {len(fm['params'])} parameters)",
         f"{fm['jacfwd']['median_s']:.2f} s = {fm['jacfwd_over_grad']:.2f}x the reverse gradient of the same "
         f"{len(fm['params'])}; one jvp = {fm['jvp_single']['over_loss_forward']:.1f} forward solves", ""],
        ["SciPy peer (`solve_ivp`, RK45, same equations and tolerances)",
         f"{peer['direct']['median_s']:.2f} s, {peer['direct']['rhs_call_us']:.0f} us per right-hand side: fpvjax "
         f"**{tg['peer_speedup']:.1f}x** faster (median of back-to-back pairs, range "
         f"{pd['min_ratio']:.1f}-{pd['max_ratio']:.1f}); {tg['peer_speedup_vs_fused']:.1f}x against the fused peer",
         f">= {tg['peer_speedup_min']:g}x: {_met(tg['peer_speedup'], tg['peer_speedup_min'])}"],
    ]
    agree = max(v["rel"] for v in peer["direct"]["agreement"].values())
    return _table(["quantity", "measured", "target"], rows) + (
        f"\n\nThe peer agrees with fpvjax to {agree:.1e} of each channel's amplitude.") + _source(
        "time_domain", "`forward`, `reverse_grad_damping.paired`, `forward_mode_3`, `peer`, `targets`")


def mooring_lines(results: Path) -> str:
    m = _load(results, "mooring_line")
    fw, tg, sl = m["forward"], m["targets"], m["single_line"]

    def rt(key):
        r = fw[key]
        return f"{r['realtime_factor']:.2f}x ({r['realtime_factor_cpu']:.2f}x CPU), {r['steps']} steps"

    rows = [
        ["lumped-mass lines, 19 segments: Tsit5 + PID", rt("lumped_tsit5_pid"), ""],
        ["the same, Dopri8 + PID", rt("lumped_dopri8_pid"), ""],
        ["the same, Bosh3 at a constant step below its stability bound", rt("lumped_bosh3_constant"),
         f">= {tg['lumped_realtime_min']:g}x: {_met(fw['lumped_bosh3_constant']['realtime_factor_cpu'], tg['lumped_realtime_min'])}"],
        ["10 / 5 segments (Bosh3)",
         f"{fw['lumped_bosh3_constant_10_segments']['realtime_factor']:.1f}x / "
         f"{fw['lumped_bosh3_constant_5_segments']['realtime_factor']:.1f}x; fairlead tension within "
         f"{fw['lumped_bosh3_constant_5_segments']['vs_19_segments']['line1_max_abs_diff_N']:.1e} N of 19 segments", ""],
        [f"implicit Kvaerno5 + PID ({fw['lumped_kvaerno5_pid']['simulated_s']:g} s stretch)",
         f"{fw['lumped_kvaerno5_pid']['realtime_factor']:.2f}x", ""],
        ["quasi-static lines: Tsit5 + PID", rt("quasi_static_tsit5_pid"), ""],
        ["quasi-static lines: Dopri8 + PID", rt("quasi_static_dopri8_pid"),
         f">= {tg['quasi_static_realtime_min']:g}x: "
         f"{_met(fw['quasi_static_dopri8_pid']['realtime_factor_cpu'], tg['quasi_static_realtime_min'])}"],
        ["one line, prescribed fairlead motion, MoorDyn-C (RK4) vs fpvjax Bosh3",
         f"MoorDyn {sl['moordyn_one_line_s']:.2f} s (stepping alone {sl['moordyn_steps_s']:.2f} s) vs fpvjax "
         f"{sl['fpvjax_bosh3']['median_s']:.2f} s; tension RMS difference {_pct(sl['fpvjax_bosh3']['rms_rel_diff_vs_moordyn'])}", ""],
        [f"`vmap` batch of {sl['batch']['size']} line variants vs sequential MoorDyn runs",
         f"{sl['batch']['median_s']:.1f} s vs {sl['batch']['moordyn_sequential_s_scaled']:.0f} s: "
         f"**{sl['batch']['speedup_vs_moordyn']:.1f}x** ({sl['batch']['speedup_vs_moordyn_steps_only']:.1f}x against "
         "MoorDyn's stepping alone)", "batch ahead: " + ("met" if tg.get("batch_ahead_of_moordyn") is not False
                                                          and m["targets_met"]["batch_ahead_of_moordyn"] else "**not met**")],
    ]
    return _table(["60 s of WR3, ropes + four lines", "real-time factor (wall, CPU)", "target"], rows) + _source(
        "mooring_line", "`forward.*`, `single_line`, `targets`")


def line_models(results: Path) -> str:
    m = _load(results, "mooring_line")
    rows = []
    for case, c in m["comparison"].items():
        d = c["difference_qs_minus_lumped"]
        rows.append([case, *(f"{100 * d[k]['amplitude_rel']:+.1f} %" for k in ("surge1", "line1_tension", "line3_tension")),
                     f"{1e3 * d['surge1']['mean']:+.2f} mm"])
    return _table(["case", "float 1 surge amplitude", "line 1 tension amplitude", "line 3 tension amplitude",
                   "mean surge"], rows) + _source("mooring_line", "`comparison.*.difference_qs_minus_lumped`")


def explicit_floor(results: Path) -> str:
    e = _load(results, "explicit_floor")
    c = e["cases"]
    fo, lu, qs = c["floats_only"], c["lumped"], c["quasi-static"]
    lf, qf = lu["spectrum"]["fastest"][0], qs["spectrum"]["fastest"][0]
    rows = [
        ["floats only", f"{fo['rhs_us']:.1f} us", "-", f"Tsit5 takes {fo['tsit5_steps_per_s']:.0f} steps per simulated s", ""],
        [f"ropes + lumped lines ({lu['spectrum']['states']} states)",
         f"{lu['rhs_us']:.1f} us (floats + ropes {lu['floats_plus_ropes_us']:.1f}, floats + lines {lu['floats_plus_mooring_us']:.1f})",
         f"{lf['abs']:.0f} rad/s (damping ratio {lf.get('damping_ratio', abs(lf['re']) / lf['abs']):.1e})",
         f"**{lu['explicit_bound_realtime_factor']:.1f}x** real time ({lu['explicit_bound_min_rhs_evaluations']:.3g} right-hand sides)",
         f"{e['targets']['lumped_realtime_min']:g}x"],
        [f"ropes + quasi-static lines ({qs['spectrum']['states']} states)",
         f"{qs['rhs_us']:.1f} us (floats + ropes {qs['floats_plus_ropes_us']:.1f}, floats + lines {qs['floats_plus_mooring_us']:.1f})",
         f"{qf['abs']:.1f} rad/s (damping ratio {qf.get('damping_ratio', abs(qf['re']) / qf['abs']):.1e})",
         f"{qs['explicit_bound_realtime_factor']:.0f}x by stability; **{qs['accuracy_floor_realtime_factor']:.0f}x** by accuracy",
         f"{e['targets']['quasi_static_realtime_min']:g}x"],
    ]
    return _table(["model (60 s WR3)", "right-hand side", "fastest mode at rest", "any explicit RK at best", "target"],
                  rows) + _source("explicit_floor", "`cases.*`, `targets`")


def sweep_throughput(results: Path) -> str:
    s = _load(results, "sweep")
    b, bs, two = s["batches"], s["batches_shared_steps"], s["two_host_devices"]
    rows = [
        ["batch " + " / ".join(b) + ", one device, independent steps",
         " / ".join(f"{v['throughput']:.1f}" for v in b.values())],
        ['the same, `steps="shared"` (batch ' + " / ".join(bs) + ")", " / ".join(f"{v['throughput']:.1f}" for v in bs.values())],
        [f"Python loop of {s['loop']['n']} single jitted runs (the peer)", f"{s['loop']['throughput']:.1f}"],
        ["batch 64 over the loop, one device", f"{s['speedup_batch_over_loop']:.2f}x independent, "
                                               f"{s['speedup_shared_batch_over_loop']:.2f}x shared"],
        ["batch 64 on 2 host devices over the loop",
         f"**{s['speedup_two_devices_over_loop']:.2f}x** independent ({two['2']['throughput']:.0f}), "
         f"**{s['speedup_two_devices_shared_over_loop']:.2f}x** shared ({two['2_shared']['throughput']:.0f}); "
         f"target {s['target_speedup']:g}x: {_met(s['speedup_two_devices_over_loop'], s['target_speedup'])}"],
        ["solver steps per member", f"mean {s['steps']['mean']:.0f}, max {s['steps']['max']}: a vmapped batch pays the "
                                    f"max ({100 * s['steps']['vmap_efficiency_mean_over_max']:.0f} % efficiency)"],
        [f"constant step {1e3 * s['fixed_step']['dt']:g} ms (Tsit5, {s['fixed_step']['steps']} steps), batch 64",
         f"{s['fixed_step']['throughput']:.1f}; error vs adaptive: tensions {s['fixed_step']['error_rel']['tension']:.0e}"],
        ["host statistics per member", f"{1e3 * s['summary_per_member_s']:.0f} ms (overlapped with the next chunk)"],
    ]
    acc = s["shared_steps_accuracy"]
    note = (f"\n\nShared-step members against their own solves: tensions {acc['shared_vs_independent']['tension']:.1e}, "
            f"rotations {acc['shared_vs_independent']['rotation']:.1e}, translations "
            f"{acc['shared_vs_independent']['translation']:.1e} of each quantity's largest value; against an "
            f"rtol {acc['tight']['rtol']:g} solve the shared members' error is {acc['shared_vs_tight']['tension']:.1e} "
            f"(tensions), their own solves' {acc['independent_vs_tight']['tension']:.1e}.")
    return (f"{s['case']}, {s['duration_s']:g} s per member, swept `{s['parameter']}`, ropes + quasi-static lines, "
            f"rtol {s['settings']['rtol']:g}; throughput in simulated seconds per wall second.\n\n"
            + _table(["quantity", "measured"], rows) + note + _source("sweep", "`batches*`, `loop`, `two_host_devices`, "
                                                                           "`steps`, `fixed_step`, `shared_steps_accuracy`"))


def calibration(results: Path) -> str:
    c = _load(results, "calibration")
    g = c["gradient_vs_nelder_mead"]
    p = g["problem"]
    gr, pl, nm, nmp, j = g["gradient"], g["gradient_plain"], g["nelder_mead"], g["nelder_mead_profiled"], c["joint_fit"]
    fitted = " / ".join(f"{gr['fitted'][k]:.5g}" for k in p["truth"])
    truth = " / ".join(f"{v:g}" for v in p["truth"].values())
    rows = [
        [f"degraded {p['case']} run ({p['duration_s']:g} s), {len(p['truth'])} parameters + lag: `calibrate` (defaults)",
         f"{gr['iterations']} iterations, {gr['n_jacobian']} Jacobians + {gr['n_forward']} forwards: "
         f"**{gr['simulations_to_reach']:.1f} forward-equivalents** to reach the optimum; fitted {fitted} "
         f"(truth {truth}), lag {1e3 * gr['time_offsets'][p['case']]:.2f} ms ({1e3 * p['time_offset_s']:g})", ""],
        ["the same with the three accelerations off", f"{pl['iterations']} iterations, {pl['n_jacobian']} Jacobians: "
                                                      f"{pl['simulations_to_reach']:.1f} forward-equivalents", ""],
        [f"Nelder-Mead (SciPy, adaptive), same start and loss, {nm['unknowns']} unknowns",
         f"**{nm['evaluations_to_reach']} evaluations** to reach the same loss", ""],
        ["Nelder-Mead / gradient", f"**{g['ratio_nelder_mead_over_gradient']:.1f}x** "
                                   f"({g['ratio_nelder_mead_over_gradient_plain']:.1f}x against the plain method)",
         f">= {c['targets']['nelder_mead_over_gradient_min']:g}x: "
         f"{_met(g['ratio_nelder_mead_over_gradient'], c['targets']['nelder_mead_over_gradient_min'])}"],
        [f"Nelder-Mead given the profiled problem ({nmp['unknowns']} unknowns)", f"{nmp['evaluations_to_reach']} evaluations", ""],
        ["Nelder-Mead (profiled) / gradient", f"**{g['ratio_nelder_mead_profiled_over_gradient']:.1f}x**", ""],
        [f"joint fit of {len(j['cases'])} regular cases, {j['duration_s']:g} s runs (one batch), "
         f"{len(j['truth'])} parameters + {len(j['cases'])} lags",
         f"**{j['with_compile']['wall_s']:.0f} s** with compilation ({j['with_compile']['iterations']} iterations), "
         f"{j['warm']['wall_s']:.0f} s warm; " + ", ".join(
             f"{j['warm']['fitted'][k]:.5g} +- {j['warm']['std_errors'][k]:.2g} (truth {v:g})" for k, v in j["truth"].items()),
         f"< {c['targets']['joint_fit_wall_s_max']:g} s: "
         f"{_met(j['with_compile']['wall_s'], c['targets']['joint_fit_wall_s_max'], False)}"],
    ]
    return (f"A Jacobian costs {g['jacobian_cost_forwards']:.2f} forward solves here (ratio of measured medians); "
            "simulations are counted in forward-equivalents.\n\n" + _table(["quantity", "measured", "target"], rows)
            + _source("calibration", "`gradient_vs_nelder_mead`, `joint_fit`, `targets`"))


def large_arrays_bem(results: Path) -> str:
    la = _load(results, "large_arrays")["bem"]
    costs, fd = la["costs"], la["rao_frequency_domain_error_vs_full"]
    rows = []
    full = [costs[k] for k in ("full_3x2", "full_3x3", "full_4x4")]
    rows.append(["full 3x2 / 3x3 / 4x4 (" + " / ".join(str(c["panels"]) for c in full) + " panels)",
                 " / ".join(f"{c['time_s']:.0f} s" for c in full), " / ".join(f"{c['peak_rss_gib']:.2f}" for c in full),
                 "reference", "reference"])
    for label, cost, key in (("neighbourhood (3x3 cluster)", costs["neighbourhood_4x4"], "neighbourhood"),
                             ("none (one float)", costs["none_1float"], "none")):
        e = fd[f"{key}_T>=1.0s"]
        rows.append([label, f"{cost['time_s']:.1f} s", f"{cost['peak_rss_gib']:.2f}", _pct(e["body1"]["surge"]),
                     f"{_pct(e['body6']['heave'])} / {_pct(e['body6']['pitch'])}"])
    st = la["settings"]
    return (f"4x4 array at {1e3 * st['panel_size_m']:g} mm panels and {st['n_omega']} frequencies; errors are "
            "max |RAO - RAO_full| / max |RAO_full| over the periods T >= 1 s.\n\n"
            + _table(["model", "BEM time", "peak RSS (GiB)", "float 1 surge RAO vs full", "float 6 (interior) heave / pitch RAO vs full"], rows)
            + _source("large_arrays", "`bem.costs`, `bem.rao_frequency_domain_error_vs_full`"))


def large_arrays_time(results: Path) -> str:
    td = _load(results, "large_arrays")["time_domain"]
    rows = []
    for r in td["rows"]:
        hydro = "shipped full database, dense fit" if r["hydro"] == "full-shipped" else r["hydro"]
        rows.append([f"{r['floats']} ({r['shape'][0]}x{r['shape'][1]}, {hydro})", r["radiation_order"], r["forward"]["n_steps"],
                     f"{r['forward']['wall_per_simulated_s']:.3f}", f"{r['gradient']['wall_per_simulated_s']:.2f}",
                     f"{r['jax_bytes_model'] / 2**20:.2f} MiB"])
    ex = td["exponents"]["none"]
    note = ("\n\nGrowth exponents (least squares over the `none` rows): " + ", ".join(
        f"{k.replace('_', ' ')} {v:.2f}" for k, v in ex.items()) + ".")
    return (f"Ropes + quasi-static corner moorings, WR3, {td['duration_s']:g} s simulated, per-float radiation.\n\n"
            + _table(["floats", "radiation states", "solver steps", "forward, wall s per simulated s",
                      "gradient (all damping leaves), wall s per simulated s", "model arrays"], rows) + note
            + _source("large_arrays", "`time_domain.rows`, `time_domain.exponents`"))


def _load_study(results: Path, name: str) -> dict:
    return json.loads((results.parents[1] / "calibrate" / "studies" / "results" / f"{name}.json").read_text())


def _study_source(name: str, keys: str) -> str:
    return (f"\n\n<small>Generated from `calibrate/studies/results/{name}.json` ({keys}); rerun "
            f"`python calibrate/studies/{name}.py`.</small>\n")


def rope_stiffness_study(results: Path) -> str:
    st = _load_study(results, "rope_stiffness")
    rows = []
    for case, sweeps in st["cases"].items():
        for kind, sw in sweeps.items():
            v = sw["values_N_per_mm"]
            rope = sw["ropes"]["diagonal"]["rope"] if "ropes" in sw else "rope15"
            ev = sw["snatch_events"].get(rope) if "snatch_events" in sw else sw["ropes"]["diagonal"]["snatch_events"]
            total = sw.get("snatch_events_diagonal_total")
            tmax = sw["ropes"]["diagonal"]["tension_max_N"]
            rows.append([f"{case}, {kind} {v[0]:g} -> {v[-1]:g} N/mm ({sw['duration_s']:g} s)", " ".join(str(e) for e in ev),
                         " ".join(str(e) for e in total) if total is not None else "-",
                         f"{1e3 * tmax[0]:.0f} -> {1e3 * tmax[-1]:.0f} mN"])
    return _table(["case, swept", "snatch events of rope15 (diagonal, floats 1-5)", "all four diagonals",
                   "rope15 max tension"], rows) + _study_source(
        "rope_stiffness", "`cases.*.*.snatch_events`, `snatch_events_diagonal_total`, `ropes.diagonal.tension_max_N`")


def damping_study(results: Path) -> str:
    st = _load_study(results, "damping")
    rows = []
    for case, c in st["cases"].items():
        ch = c["channels"]
        rows.append([case, f"{c['values_N_per_mm_s2'][0]:.2g} -> {c['values_N_per_mm_s2'][-1]:.2g}",
                     f"{1e3 * ch['body1_surge']['amplitude'][0]:.1f} -> {1e3 * ch['body1_surge']['amplitude'][-1]:.1f} mm",
                     f"{1e3 * ch['body1_heave']['amplitude'][0]:.1f} -> {1e3 * ch['body1_heave']['amplitude'][-1]:.1f} mm",
                     f"{1e3 * ch['line1_tension']['amplitude'][0]:.1f} -> {1e3 * ch['line1_tension']['amplitude'][-1]:.1f} mN",
                     " ".join(str(e) for e in c["snatch_events_total"])])
    return _table(["case", "quadratic surge damping (N/(mm/s)^2)", "float 1 surge amplitude",
                   "float 1 heave amplitude", "line 1 tension amplitude", "snatch events, all ropes"], rows) + _study_source(
        "damping", "`cases.*.values_N_per_mm_s2`, `channels.*.amplitude`, `snatch_events_total`")


def _sig(x: float) -> str:
    return f"{x:.4g}"


#: Row order of the discovery proofs' table (the keys ``tests/test_discover.py`` records under).
PROOF_ORDER = ("single.pulley_friction", "single.drag_surge", "single.cubic_mooring", "single.rope_slack",
               "single.wave_height", "single.absorption", "two_effects", "ten_seeds", "outside_library",
               "backward_elimination", "reference_study")


def discovery_proofs(results: Path) -> str:
    """The slow discovery proofs (``tests/test_discover.py -m slow``) as they last ran, with their outcome."""
    proofs = _load(results, "discovery_proofs")["proofs"]
    rows = []
    for key in [k for k in PROOF_ORDER if k in proofs] + sorted(set(proofs) - set(PROOF_ORDER)):
        r = proofs[key]
        added = ", then ".join(r.get("effects") or []) or "nothing"
        if r.get("dropped"):
            added += f" (dropped {', '.join(r['dropped'])})"
        fitted = "; ".join(f"{n} {_sig(f['value'])} ± {f['std_error']:.2g}"
                           + (f" (flagged: the fit's ± {f['std_error_fit']:.2g} times the runs' Birge ratio "
                              f"{f['birge_ratio']:.2g})" if f.get("birge_ratio") else "")
                           + f" (truth {_sig(f['truth'])})"
                           for n, f in r.get("fitted", {}).items() if f.get("value") is not None) or "-"
        if key == "outside_library" and r.get("heldout_after") is not None:
            fitted = (f"learned correction, library R^2 {r['library_r2']:.2f}, generic terms R^2 {r['full_r2']:.2f}"
                      f"{'' if r.get('named') is None else ', named ' + str(r['named'])}")
        held = "-"
        if r.get("heldout_before") is not None:
            held = f"{_sig(r['heldout_before'])} -> {_sig(r['heldout_after'])}"
            if r.get("true_model") is not None:
                held += f" (true model {_sig(r['true_model'])})"
            if r.get("per_case_damping") is not None:
                held += f"; per-case damping oracle {_sig(r['per_case_damping'])}"
        outcome = "passed" if r["outcome"] == "passed" else f"**{r['outcome']}**"
        rows.append([r["hidden"], added, fitted, held, outcome, f"{r['seconds']:.0f} s"])
    return _table(["hidden in the truth", "added (in order)", "recovered (± std error)",
                   "held-out error before -> after", "proof", "time"], rows) + (
        "\n\n<small>Generated from `benchmarks/results/discovery_proofs.json` (`proofs.*`), which "
        "`FPVJAX_PROOF_RECORD=benchmarks/results/discovery_proofs.json python -m pytest -m slow -n 0 "
        "tests/test_discover.py` rewrites.</small>\n")


def calibration_coverage(results: Path) -> str:
    """How often the truth lies within 1 and 2 standard errors of the fit (``calibrate/coverage.py``)."""
    data = _load(results, "calibration_coverage")
    rows = []
    for s in data["sets"]:
        rms = ", ".join(f"{k.split('.')[-2]} {v['rms_z']:.2f}" for k, v in s["per_parameter"].items())
        inside = "inside" if s["inside_bands"] else "**outside**"
        rows.append([s["set"], ", ".join(s["cases"]), f"{s['duration_s']:g} s", f"{s['seeds']} x {len(s['fit'])}",
                     f"{100 * s['within_1se']:.0f} % ({100 * s['band_1se'][0]:.0f}-{100 * s['band_1se'][1]:.0f} %)",
                     f"{100 * s['within_2se']:.0f} % ({100 * s['band_2se'][0]:.0f}-{100 * s['band_2se'][1]:.0f} %)",
                     inside, rms, f"{s['wall_s'] / 60:.0f} min"])
    return _table(["set", "runs", "record", "seeds x parameters", "within 1 SE (95 % band)", "within 2 SE (95 % band)",
                   "coverage", "rms z per parameter", "time"], rows) + (
        "\n\n<small>Generated from `benchmarks/results/calibration_coverage.json` (`sets.*`); rerun "
        "`python calibrate/coverage.py --set wr3 --duration 30` and `python calibrate/coverage.py --set demo`.</small>\n")


def fpv_design_sizes(results: Path) -> str:
    d = _load(results, "fpv_designs")
    rows = [[f"{r['size']} ({r['floats']})", r["hinged_steps"], f"{r['hinged_wall_per_simulated_s']:.3f}",
             f"{r['ropes_wall_per_simulated_s']:.3f}", f"{r['hinged_over_ropes_median_pair_ratio']:.2f}",
             f"{r['load_before']:.1f}"] for r in d["sizes"]]
    m = d["machine"]
    threads = ("single-threaded XLA" if "multi_thread_eigen=false" in str(m.get("threads_env", {}).get("XLA_FLAGS") or "")
               else "XLA's threads")
    return (f"Operational case, {d['sizes'][0]['duration_s']:g} s simulated from rest, explicit {d['settings']['solver']} "
            f"at rtol {d['settings']['rtol']:g}, median of {d['settings']['repeats']} runs, on {m.get('affinity')} "
            f"core(s) ({threads}).\n\n"
            + _table(["array (floats)", "hinged: solver steps", "hinged, wall s per simulated s",
                      "ropes peer, wall s per simulated s", "hinged / ropes (pairs)", "load average"], rows)
            + ("" if not d.get("growth_exponent") else "\n\nGrowth of the wall time with the floats (least-squares exponent): "
               + ", ".join(f"{k} {v:.2f}" for k, v in d["growth_exponent"].items()) + ".")
            + _source("fpv_designs", "`sizes`, `growth_exponent`"))


def fpv_design_derivative(results: Path) -> str:
    g = _load(results, "fpv_designs")["design_gradient"]
    words = {"ropes": "the example (cross-row ropes)", "no_ropes": "rows joined by fenders only"}
    rows = []
    for key, v in g["variants"].items():
        c = v["check"]
        fds = ", ".join(f"{d:.4g} (step {h})" for h, d in c["central"].items())
        step = (f"{c['x']:.3g} -> {v['k_r1_Nm_per_rad']:.3g}: worst DEL {c['value']:.4g} -> {v['del1_Nm']:.4g} N m "
                f"(first order {v['predicted_del1_Nm']:.4g}; largest hinge after {v['worst_del1_Nm']:.4g})"
                if "k_r1_Nm_per_rad" in v else "none (refused)")
        rows.append([words.get(key, key), v["worst_hinge"], f"{c['value']:.4g}", f"{c['derivative']:.4g}", fds,
                     "passes" if c["smooth"] else "**refused**", step])
    return (f"2x3 array, {g['duration_s']:g} s, constant {g['solver_step_s'] * 1e3:g} ms step; d(Dirlik DEL of the worst "
            "hinge moment about its line)/d(hinge rotational stiffness), m.\n\n"
            + _table(["array", "worst hinge", "DEL [N m]", "autodiff", "central differences", "check (5 %)",
                      "first-order step of k_r [N m/rad]"], rows)
            + _source("fpv_designs", "`design_gradient.variants`; `--design-only` reruns it"))


from bench_tables_calibration import calibration_long_records, calibration_solvers  # noqa: E402  (uses the helpers above)

TABLES = {
    "discovery_proofs": discovery_proofs,
    "calibration_coverage": calibration_coverage,
    "rope_stiffness_study": rope_stiffness_study,
    "damping_study": damping_study,
    "mesh_convergence": mesh_convergence,
    "database_build": database_build,
    "time_domain": time_domain,
    "mooring_lines": mooring_lines,
    "line_models": line_models,
    "explicit_floor": explicit_floor,
    "sweep_throughput": sweep_throughput,
    "calibration": calibration,
    "calibration_solvers": calibration_solvers,
    "calibration_long_records": calibration_long_records,
    "large_arrays_bem": large_arrays_bem,
    "large_arrays_time": large_arrays_time,
    "fpv_design_sizes": fpv_design_sizes,
    "fpv_design_derivative": fpv_design_derivative,
}
