"""The discovery report: a Markdown summary, the JSON result and the plots, written into one folder."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ._locate import channel_residuals, family

OVERLAY_CHANNELS = ("body1_surge", "body1_heave", "body1_pitch", "line1_tension", "line3_tension", "rope15_tension")


def channel_errors(problem, held) -> dict:
    """{"<run>:<channel>": normalised RMS error} of the held-out runs at ``held``."""
    out = {}
    for k, r in held.residuals.items():
        for name, (_, e, _) in channel_residuals(problem, k, r).items():
            out[f"{problem.labels[k]}:{name}"] = float(np.sqrt(np.mean(e**2)) / problem.preps[k].scale[name])
    return out


def family_errors(errors: dict) -> dict:
    fams: dict = {}
    for key, v in errors.items():
        fams.setdefault(family(key.split(":", 1)[1]), []).append(v * v)
    return {f: math.sqrt(float(np.mean(v))) for f, v in fams.items()}


def _residuals_by_family(problem, held, k) -> dict:
    out: dict = {}
    for name, (t, e, _) in channel_residuals(problem, k, held.residuals[k]).items():
        out.setdefault(family(name), (t, []))[1].append(e / problem.preps[k].scale[name])
    return {f: (t, np.array(v)) for f, (t, v) in out.items() if len({len(x) for x in v}) == 1}


def _fmt(v, se=None, unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    text = f"{v:.4g}"
    if se is not None and math.isfinite(se):
        text += f" ± {se:.2g}"
    return f"{text} {unit}".strip()


def summary_markdown(result, errors_before: dict, errors_after: dict) -> str:
    d = result.to_dict()
    lines = ["# Discrepancy workflow", ""]
    p = result.problem
    lines += [f"Training runs: {', '.join(p.labels[k] for k in p.train_runs)}; held-out runs: "
              f"{', '.join(p.labels[k] for k in p.holdout_runs) or 'none'}; candidates: {', '.join(p.candidates)}.", ""]
    lines += ["## Compare (base model)", "", f"Fitted: {', '.join(p.base_fit) or 'nothing (time offsets only)'}.", ""]
    for n, v in d["base"]["parameters"].items():
        lines.append(f"- `{n}` = {_fmt(v['value'], v['std_error'], v['unit'])}")
    lines += ["", f"Training error {d['base']['training_error']:.4g}, held-out error {d['base']['heldout_error']:.4g} "
              f"(normalised RMS over channels); noise floor estimated from the records "
              f"{d['base'].get('noise_floor', math.nan):.3g}.", "", f"Where the residual lives: {d['base']['signature']}.", ""]
    bands = result.signature_before.get("per_family", {})
    if bands:
        lines += ["| channel family | normalised RMS | mean/std | low | wave | 2f | 3f | slack spike ratio |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for fam, f in bands.items():
            b = f["bands"]
            lines.append(f"| {fam} | {f['rms_normalised']:.3g} | {f['mean_over_std']:+.2f} | " + " | ".join(
                f"{100 * b.get(k, 0):.0f} %" for k in ("low", "wave", "2f", "3f")) + f" | {_fmt(f['slack_spike_ratio'])} |")
        lines.append("")
    scaling = result.signature_before.get("scaling", {})
    if scaling:
        lines.append("Scaling of the residual across cases (exponents of RMS vs H and T): " + "; ".join(
            f"{fam}: " + ", ".join(f"{k.split('_')[0]} {v:+.2f}" for k, v in s.items()) for fam, s in scaling.items()) + ".")
        lines.append("")
    lines += ["## Name and add", ""]
    if d["ranking"]:
        lines += ["Ranking at the first step (linearised joint fit; score = predicted held-out error):", "",
                  "| effect | score | held-out error fitted | explained | dBIC | fitted (linearised) |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for s in d["ranking"]:
            lines.append(f"| {s['effect']} | {s['score']:.4g} | {_fmt(s['refitted_heldout_error'])} | "
                         f"{100 * s['explained_fraction']:.0f} % | {s['delta_bic']:.4g} | "
                         + ", ".join(f"{k.rsplit('.', 1)[1]} = {v:.4g}" for k, v in s["parameters"].items()) + " |")
        lines.append("")
    for i, s in enumerate(d["steps"], 1):
        lines += [f"### Step {i}: {s['effect']}", ""]
        for n, v in s["parameters"].items():
            lines.append(f"- `{n}` = {_fmt(v['value'], v['std_error'], v['unit'])}")
        lines += ["", f"Held-out error {s['heldout_error_before']:.4g} -> {s['heldout_error_after']:.4g} "
                  f"({100 * (1 - s['heldout_error_after'] / s['heldout_error_before']):.0f} % less, "
                  f"{100 * s.get('gap_closed', 0.0):.0f} % of the gap to the noise floor closed), dBIC {s['delta_bic']:.4g}.",
                  f"Why: it explained the residual signature: {s['explained']}.", ""]
        refused = {e: c["reason"] for e, c in s.get("checks", {}).items() if not c.get("accepted")}
        if refused:
            lines += ["Refused before it at this step: " + "; ".join(f"{e}: {r}" for e, r in refused.items()) + ".", ""]
        for e in d.get("eliminations", []):
            if e["after_effect"] == s["effect"]:
                verdict = "dropped (pinned at zero)" if e["dropped"] else "kept"
                lines += [f"Backward elimination: `{e['parameter']}` (was {e['value_before']:.4g}) {verdict}: held-out error "
                          f"{e['heldout_error_before']:.4g} with it, {e['heldout_error_after']:.4g} without, "
                          f"dBIC {e['delta_bic']:.4g}.", ""]
    for w in d.get("withdrawn", []):
        lines += [f"Withdrawn after the forward selection: {w['effect']} ({w['explained']}).", ""]
    if d["rejected"]:
        r = d["rejected"]
        lines += [f"Stopped: the best remaining candidate, {r['effect']}, does not earn its parameters (held-out "
                  f"{r['heldout_error_before']:.4g} -> {r['heldout_error_after']:.4g}, dBIC {r['delta_bic']:.4g}; {r['explained']}).", ""]
    f = d["final"]
    lines += ["## Final model", "", f"Effects: {', '.join(f['effects']) or 'none (nothing earned its parameters)'}; "
              f"held-out error {f['heldout_error']:.4g}; residuals white: {'yes' if f['residual_white'] else 'no'} "
              f"({f['signature']}).", ""]
    for n, v in f["parameters"].items():
        lines.append(f"- `{n}` = {_fmt(v['value'], v['std_error'], v['unit'])}")
    if d.get("learned"):
        lines += ["", "## Beyond the library", "", d["learned"]["summary"]]
    fb, fa = family_errors(errors_before), family_errors(errors_after)
    lines += ["", "## Held-out error per channel family", "", "| family | base model | final model |", "| --- | --- | --- |"]
    lines += [f"| {fam} | {fb[fam]:.4g} | {fa.get(fam, math.nan):.4g} |" for fam in fb]
    lines += ["", "| channel | base model | final model |", "| --- | --- | --- |"]
    lines += [f"| {c} | {errors_before[c]:.4g} | {errors_after.get(c, math.nan):.4g} |" for c in errors_before]
    lines += ["", "Plots: `overlay.png` (held-out run, measured vs base vs final), `residual_spectra.png`, "
              "`channel_errors.png`, `steps.png`.", ""]
    return "\n".join(lines)


def write_report(result, directory) -> list[Path]:
    """Write ``summary.md``, ``result.json`` and the plots into ``directory`` (created); returns the paths."""
    from .._json import strict as _strict
    from ..plots._discover import plot_channel_errors, plot_discovery_overlay, plot_discovery_steps, plot_residual_spectra

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    p = result.problem
    first, last = result.heldouts[0], result.heldouts[-1]
    if first is None:
        raise ValueError("the report needs held-out runs. Suggested solution: pass --holdout RUN.nc.")
    before, after = channel_errors(p, first), channel_errors(p, last)
    k = p.holdout_runs[0]
    prep = p.preps[k]
    measured = {c: prep.run.channel(c) for c in prep.channels}
    pred0, pred1 = p.predictions(first.sims[k], first.x, k), p.predictions(last.sims[k], last.x, k)
    chans = [c for c in OVERLAY_CHANNELS if c in prep.channels] or list(prep.channels)[:4]
    plot_discovery_overlay(measured, pred0, pred1, chans, title=f"held-out run {prep.label}", path=out / "overlay.png")
    plot_residual_spectra(_residuals_by_family(p, first, k), _residuals_by_family(p, last, k),
                          wave_period=prep.case.wave_period if prep.case.is_wave else None,
                          title=f"held-out residual spectra, {prep.label}", path=out / "residual_spectra.png")
    plot_channel_errors(before, after, path=out / "channel_errors.png")
    errors = [result.base["heldout_error"]] + [s.heldout_error_after for s in result.steps]
    plot_discovery_steps(errors, ["base"] + [f"+ {s.effect}" for s in result.steps], path=out / "steps.png")
    paths = [out / n for n in ("overlay.png", "residual_spectra.png", "channel_errors.png", "steps.png")]
    (out / "summary.md").write_text(summary_markdown(result, before, after))
    (out / "result.json").write_text(json.dumps(_strict(result.to_dict()), indent=1))
    return paths + [out / "summary.md", out / "result.json"]
