"""The standard PNG set of one run, as ``fpvjax simulate --plots DIR`` writes it."""

from __future__ import annotations

import os
import re
import secrets
from functools import partial
from pathlib import Path

import numpy as np

from ..analysis import detect_snatch, run_design_statistics, statistics, welch_spectrum
from ._decay import plot_decay
from ._design import plot_design_statistics
from ._plan import plot_array_plan
from ._spectra import plot_spectra
from ._tension import plot_snatch, plot_tension_statistics
from ._timeseries import plot_time_series

#: Motion channels of the standard set, in plotting order.
MAIN_MOTIONS = ("body1_surge", "body1_heave", "body1_pitch", "wave_elevation")


def _numbered(run, entity: str) -> list[str]:
    pattern = re.compile(rf"{entity}([1-9][0-9]*)_tension")
    found = [(int(m[1]), name) for name in run.names if (m := pattern.fullmatch(name))]
    return [name for _, name in sorted(found)]


def _clean(run, name: str):
    """``(t, x)`` of a channel when it is complete (no NaN) and uniformly sampled, else None."""
    t, x = run.channel(name)
    if t.size < 16 or not np.all(np.isfinite(x)):
        return None
    steps = np.diff(t)
    if np.max(np.abs(steps - steps.mean())) > 1e-3 * steps.mean():
        return None
    return t, x


def _spectra(run, names):
    period = run.attrs.get("wave_period")
    out = {}
    for name in names:
        clean = _clean(run, name)
        if clean is None:
            continue
        t, x = clean
        duration = float(t[-1] - t[0])
        segment = min(0.5 * duration, 8.0 * float(period)) if period else duration / 8.0
        if segment / float(np.mean(np.diff(t))) < 16:
            continue
        out[name] = welch_spectrum(t, x, segment_duration=segment)
    return out


def _figures(run, array, decay_channel):
    """``[(file name, figure builder)]`` of the standard set for this run (data bound now, drawn later)."""
    case = run.attrs.get("case")
    head = f"{case}: " if case else ""
    motions = [c for c in MAIN_MOTIONS if c in run.channels]
    ropes, lines = _numbered(run, "rope"), _numbered(run, "line")
    jobs = []
    if motions:
        jobs.append(("motions.png", partial(plot_time_series, run, motions, title=f"{head}motions and wave")))
        spectra = _spectra(run, motions)
        if spectra:
            jobs.append(("spectra.png", partial(plot_spectra, spectra, title=f"{head}spectral densities (Welch)")))
    groups = [tuple(g) for g in (ropes, lines) if g]
    if groups:
        jobs.append(("tensions.png", partial(plot_time_series, run, groups, title=f"{head}rope and line tensions")))
        stats = {n: statistics(run.channel(n)[1]) for n in ropes + lines if np.any(np.isfinite(run.channel(n)[1]))}
        kinds = {r.name: r.kind for r in array.ropes} if array is not None else None
        if stats:
            jobs.append(("tension_statistics.png",
                         partial(plot_tension_statistics, stats, rope_kinds=kinds, title=f"{head}tension statistics")))
        snatch = []
        for name in ropes + lines:
            clean = _clean(run, name)
            if clean is not None and np.median(clean[1]) > 0.0:
                events = detect_snatch(*clean)
                snatch.append((len(events), float(np.max(clean[1])), name, clean, events))
        if snatch:
            _, _, name, (t, x), events = max(snatch, key=lambda item: item[:2])
            jobs.append(("snatch.png", partial(plot_snatch, t, x, events, channel=name)))
        if array is not None:
            peak = {n: float(np.nanmax(run.channel(n)[1])) for n in stats}
            jobs.append(("plan.png", partial(
                plot_array_plan, array, rope_tensions={n: v for n, v in peak.items() if n.startswith("rope")},
                line_tensions={n: v for n, v in peak.items() if n.startswith("line")},
                title=f"{head}maximum tensions")))
    design = run_design_statistics(run)
    if design:
        jobs.append(("design_statistics.png", partial(plot_design_statistics, design,
                                                      title=f"{head}fatigue DEL and most probable maximum")))
    if decay_channel is not None:
        if decay_channel not in run.channels:
            raise ValueError(
                f"decay_channel {decay_channel!r} is not a channel of the run (it has {list(run.names)}). "
                "Suggested solution: name the decaying motion, e.g. 'body1_surge'."
            )
        t, x = run.channel(decay_channel)
        keep = np.isfinite(x)
        jobs.append(("decay.png", partial(plot_decay, t[keep], x[keep], channel=decay_channel)))
    return jobs


def plot_run(run, out_dir, *, array=None, decay_channel=None, prefix: str = "", dpi: float = 100.0) -> list[Path]:
    """Write the standard PNG set of a run into ``out_dir`` and return their paths.

    The set, each file written only when the run holds its channels:

    - ``motions.png``: body 1 surge, heave and pitch and the wave elevation against time;
    - ``spectra.png``: their Welch spectral densities (segments of 8 wave periods for a
      run with a ``wave_period``, else an eighth of the record; complete, uniformly
      sampled channels only);
    - ``tensions.png``: all rope tensions in one panel, all line tensions in another;
    - ``tension_statistics.png``: max / mean / significant tension per rope and line,
      ropes coloured by kind when ``array`` is given;
    - ``snatch.png``: the rope or line with the most snatch events (ties: the highest
      tension), events marked;
    - ``plan.png`` (with ``array``): the plan view with each rope and line coloured by its
      maximum tension;
    - ``design_statistics.png``: the fatigue DEL and the most probable maximum of every
      connector load (tensions, joint reactions, fender forces;
      :func:`fpvjax.analysis.run_design_statistics` over the whole record);
    - ``decay.png`` (with ``decay_channel``): the free-decay plot of that channel.

    All figures are rendered to hidden temporary files in ``out_dir`` first and moved to
    their names only when every one succeeded: on an error no new file is left behind
    and existing files keep their old contents.

    Args:
        run: :class:`fpvjax.io.Run` (simulated or measured).
        out_dir: directory [created if missing].
        array: optional :class:`fpvjax.array.ArrayDefinition` of the run (rope kinds, plan view).
        decay_channel: channel to analyse as a free decay (``body1_surge``), or None.
        prefix: prepended to every file name (e.g. ``"WR3_"``).
        dpi: resolution of the PNGs.

    Returns:
        the written paths, in the order above.

    Raises:
        ValueError: the run has none of the channels of the set, or a bad ``decay_channel``.
    """
    jobs = _figures(run, array, decay_channel)
    if not jobs:
        raise ValueError(
            f"the run has none of the channels plot_run draws ({', '.join(MAIN_MOTIONS)}, rope<k>_tension, "
            f"line<j>_tension); it has {list(run.names)}. Suggested solution: plot its channels with "
            "plot_time_series."
        )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[tuple[Path, Path]] = []
    try:
        for name, build in jobs:
            final = out_dir / f"{prefix}{name}"
            tmp = out_dir / f".{final.name}.{secrets.token_hex(6)}.tmp"
            written.append((tmp, final))
            build().savefig(tmp, format="png", dpi=dpi)
        for tmp, final in written:
            os.replace(tmp, final)
    except BaseException:
        for tmp, _ in written:
            tmp.unlink(missing_ok=True)
        raise
    return [final for _, final in written]
