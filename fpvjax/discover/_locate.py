r"""Where a residual lives: offsets, frequency bands, harmonics, slack spikes, case scaling, whiteness.

All on host NumPy arrays of residuals :math:`e = \hat x - y` [SI] per run and channel
(model minus measurement, on the measured samples of the fitted window):

* **mean**: :math:`\bar e / \sigma_e` - an offset the model misses (mean drift, current);
* **bands**: fractions of :math:`\sum e^2` (periodogram, mean included as the 0 bin) below
  :math:`0.6 f_w` (slow drift, mooring resonance), around :math:`f_w` (0.6-1.4), around
  :math:`2 f_w`, :math:`3 f_w` (nonlinear forces: quadratic drag and friction feed odd
  harmonics, a one-sided law even ones) and the rest; :math:`f_w` = 1 / wave period;
* **slack spikes** (rope channels): RMS residual where the measured tension is within
  10 % of its range of its minimum (near slack) over the RMS elsewhere;
* **scaling**: per channel family, the slope of :math:`\log \mathrm{RMS}(e)` against
  :math:`\log H` across runs (1: linear in the wave, 2: quadratic) and against :math:`\log T`;
* **whiteness**: Ljung-Box :math:`Q = n(n+2)\sum_{k=1}^{h} \hat\rho_k^2/(n-k)`,
  :math:`\chi^2_h` (Ljung & Box 1978), per channel, :math:`h = 20` lags; a channel is
  white if :math:`p \ge \alpha/n_{ch}` (Bonferroni, :math:`\alpha = 0.01`).  Tension
  channels recorded on a coarse load cell (fewer distinct levels than a quarter of the
  samples) are not tested: their rounding error follows the signal and is never white.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

BANDS = (("low", 0.0, 0.6), ("wave", 0.6, 1.4), ("2f", 1.6, 2.4), ("3f", 2.6, 3.4))


def channel_residuals(problem, k: int, r) -> dict:
    """{channel: (t, e [SI], measured)} of run k from its residual rows ``r`` (masked samples dropped)."""
    kern = problem.kernels[k]
    out, row = {}, 0
    for s, idx in enumerate(kern.streams):
        a, y, t = np.asarray(kern.a[s]), np.asarray(kern.y[s]), np.asarray(kern.t[s])
        n = t.size
        for c_row, c in enumerate(idx):
            rr = np.asarray(r[row: row + n])
            good = a[c_row] > 0
            if good.any():
                out[kern.channels[c]] = (t[good], rr[good] / a[c_row][good], y[c_row][good])
            row += n
    return out


def ljung_box(e, lags: int = 20) -> tuple[float, float]:
    """(Q, p-value) of the Ljung-Box test of ``e`` for ``lags`` lags."""
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = e.size
    lags = min(lags, n // 4)
    if lags < 1:
        return math.nan, math.nan
    denom = float(e @ e)
    if denom <= 0:
        return 0.0, 1.0
    rho = np.array([float(e[:-k] @ e[k:]) / denom for k in range(1, lags + 1)])
    q = n * (n + 2) * float(np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return q, float(stats.chi2.sf(q, lags))


def quantised(y) -> bool:
    return np.unique(np.asarray(y)).size < 0.25 * np.asarray(y).size


def whiteness(series: dict, *, lags: int = 20, alpha: float = 0.01) -> dict:
    """{"white": bool, "channels": {name: {q, p_value, white | tested False}}, "n_tested", "n_rejected"}."""
    tested = {n: v for n, v in series.items() if not (n.endswith("_tension") and quantised(v[2]))}
    limit = alpha / max(len(tested), 1)
    out = {}
    for name, (_, e, y) in series.items():
        if name not in tested:
            out[name] = {"tested": False, "reason": "quantised load cell"}
            continue
        q, p = ljung_box(e, lags)
        out[name] = {"tested": True, "q": q, "p_value": p, "white": bool(p >= limit)}
    rejected = [n for n, v in out.items() if v.get("tested") and not v["white"]]
    return {"white": not rejected and bool(tested), "n_tested": len(tested), "n_rejected": len(rejected),
            "rejected": rejected, "channels": out}


def band_fractions(t, e, f_wave: float | None) -> dict:
    """Fractions of the residual's energy in the bands of the module doc (``mean`` is the 0 bin)."""
    e = np.asarray(e, dtype=float)
    total = float(e @ e)
    if total <= 0 or t.size < 8:
        return {}
    dt = float(np.median(np.diff(t)))
    spec = np.abs(np.fft.rfft(e)) ** 2
    spec[1:] *= 2.0
    f = np.fft.rfftfreq(e.size, dt)
    spec = spec / spec.sum()
    out = {"mean": float(spec[0])}
    if f_wave:
        for name, lo, hi in BANDS:
            sel = (f > lo * f_wave) & (f <= hi * f_wave) if lo > 0 else (f > 0) & (f <= hi * f_wave)
            out[name] = float(spec[sel].sum())
        out["other"] = max(0.0, 1.0 - sum(out.values()))
    return out


def slack_spike_ratio(e, y) -> float | None:
    """RMS residual near slack over RMS elsewhere (rope channels; module doc)."""
    lo, hi = float(np.min(y)), float(np.max(y))
    if hi - lo <= 0:
        return None
    near = y <= lo + 0.1 * (hi - lo)
    if near.sum() < 3 or (~near).sum() < 3:
        return None
    return float(np.sqrt(np.mean(e[near] ** 2)) / max(np.sqrt(np.mean(e[~near] ** 2)), 1e-300))


def family(name: str) -> str:
    tail = name.rsplit("_", 1)[-1]
    if tail == "tension":
        return "line_tension" if name.startswith("line") else "rope_tension"
    return tail


def signature(problem, residuals: dict) -> dict:
    """The residual's signature over runs ``residuals`` {run index: residual rows} (module doc).

    Returns ``{"per_family": {family: {rms_normalised, mean, bands, slack_spike_ratio}}, "scaling": {...},
    "whiteness": {...}}``, energies averaged over the channels of a family.
    """
    fam: dict = {}
    series_all = {}
    per_run_rms: dict = {}
    for k, r in residuals.items():
        prep = problem.preps[k]
        period = prep.case.wave_period if prep.case.is_wave else None
        f_wave = 1.0 / period if period else None
        series = channel_residuals(problem, k, r)
        for name, (t, e, y) in series.items():
            series_all[f"{problem.labels[k]}:{name}"] = (t, e, y)
            f = fam.setdefault(family(name), {"n": 0, "rms": 0.0, "mean": 0.0, "bands": {}, "spikes": []})
            scale = prep.scale[name]
            f["n"] += 1
            f["rms"] += float(np.mean(e**2)) / scale**2
            f["mean"] += float(np.mean(e) / max(np.std(e), 1e-300))
            for b, v in band_fractions(t, e, f_wave).items():
                f["bands"][b] = f["bands"].get(b, 0.0) + v
            if name.startswith("rope"):
                ratio = slack_spike_ratio(e, y)
                if ratio is not None:
                    f["spikes"].append(ratio)
            per_run_rms.setdefault(family(name), []).append((k, float(np.sqrt(np.mean(e**2)))))
    per_family = {}
    for name, f in fam.items():
        n = f["n"]
        per_family[name] = {"channels": n, "rms_normalised": math.sqrt(f["rms"] / n), "mean_over_std": f["mean"] / n,
                            "bands": {b: v / n for b, v in f["bands"].items()},
                            "slack_spike_ratio": float(np.median(f["spikes"])) if f["spikes"] else None}
    return {"per_family": per_family, "scaling": _scaling(problem, per_run_rms), "whiteness": whiteness(series_all)}


def _scaling(problem, per_run_rms: dict) -> dict:
    out = {}
    for name, items in per_run_rms.items():
        by_run: dict = {}
        for k, v in items:
            by_run.setdefault(k, []).append(v)
        runs = [k for k in by_run if problem.preps[k].case.is_wave]
        if len(runs) < 2:
            continue
        h = np.log([problem.preps[k].case.wave_height for k in runs])
        period = np.log([problem.preps[k].case.wave_period for k in runs])
        rms = np.log([max(np.mean(by_run[k]), 1e-300) for k in runs])
        entry = {}
        if np.ptp(h) > 1e-6:
            entry["height_exponent"] = float(np.polyfit(h, rms, 1)[0])
        if np.ptp(period) > 1e-6:
            entry["period_exponent"] = float(np.polyfit(period, rms, 1)[0])
        if entry:
            out[name] = entry
    return out


def describe(sig: dict) -> str:
    """One sentence naming where the residual is largest (for reports)."""
    fams = sig.get("per_family", {})
    if not fams:
        return "no residual"
    worst = max(fams, key=lambda n: fams[n]["rms_normalised"])
    f = fams[worst]
    bands = f["bands"]
    band = max(bands, key=bands.get) if bands else "?"
    text = (f"largest in {worst} (normalised RMS {f['rms_normalised']:.3g}), mostly in the {band} band "
            f"({100 * bands.get(band, 0):.0f} % of its energy)")
    if f.get("slack_spike_ratio") and f["slack_spike_ratio"] > 1.5:
        text += f", {f['slack_spike_ratio']:.1f}x larger near slack"
    return text
