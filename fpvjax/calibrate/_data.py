"""From measured runs to what the loss needs (host side): wave, model, start state, channels, windows, weights.

Each run is checked against the model before anything is traced: its channels must
be channels the model produces (same floats, same rope and line names; otherwise it
is a run of another array), the channels the loss needs must be there with usable
samples, and its wave must be known (a wave given by the caller, the run's regular
wave attributes, or its case by name).
"""

from __future__ import annotations

import fnmatch
import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import jax
import numpy as np

from ..array import DOF_NAMES
from ..cases import CaseError, LoadCase, load_case
from ..io import Run, read_run
from ..fit import CalibrationError

#: The calibration's loss kinds.
LOSSES = ("time", "spectral", "statistics")

LOG = logging.getLogger("fpvjax.calibrate")


@dataclass
class PreparedRun:
    """One run ready for the loss (SI, host arrays).

    Attributes:
        label: name in messages and results (file stem or ``run<i>``).
        run: the measured run.
        case: its load case (reconstructed from the attributes where it is not a known name).
        wave: the fpvjax wave driving the simulation (None: calm water, e.g. a decay).
        model: the calibration model of this run (case reference parameters, then ``params``).
        q0: (nbody, 6) start offset from the static position [m, rad].
        channels: names used by the loss.
        t, y, mask: per channel: sample times [s], values [SI] (NaN -> 0), usable samples.
        scale: per channel: spread (standard deviation in the window) [SI].
        weight: per channel: user weight.
        t_start, t_end: the fitted window [s].
        duration: simulated time [s] (record end plus the offset margin).
    """

    label: str
    run: Run
    case: LoadCase
    wave: object
    model: object
    q0: np.ndarray
    channels: tuple
    t: dict = field(default_factory=dict)
    y: dict = field(default_factory=dict)
    mask: dict = field(default_factory=dict)
    scale: dict = field(default_factory=dict)
    weight: dict = field(default_factory=dict)
    t_start: float = 0.0
    t_end: float = 0.0
    duration: float = 0.0
    excluded: tuple = ()


def as_runs(runs) -> list[tuple[str, Run]]:
    """``(label, Run)`` pairs from a Run, a path, or a list of them."""
    if isinstance(runs, (Run, str, Path)):
        runs = [runs]
    out = []
    for i, r in enumerate(runs):
        if isinstance(r, (str, Path)):
            out.append((Path(r).stem, read_run(r)))
        elif isinstance(r, Run):
            out.append((str(r.attrs.get("case", f"run{i + 1}")), r))
        else:
            raise CalibrationError(f"run {i + 1}: expected a fpvjax.io.Run or a file path, got {type(r).__name__}.")
    if not out:
        raise CalibrationError("no runs given. Suggested solution: pass one or more measured runs (Run objects or files).")
    labels = [lab for lab, _ in out]
    return [(f"{lab}#{labels[:i].count(lab) + 1}" if labels.count(lab) > 1 else lab, r) for i, (lab, r) in enumerate(out)]


def model_channel_names(model) -> list[str]:
    """The measured-run channel names ``model`` produces (motions of every float, element tensions)."""
    import jax
    import jax.numpy as jnp

    names = [f"body{i + 1}_{d}" for i in range(model.n_bodies) for d in DOF_NAMES]
    if model.forces:
        def outputs():
            state = model.initial_state()
            zeros = jnp.zeros((model.n_bodies, 6))
            out = {}
            for e, s in zip(model.forces, state.elements):
                out.update(e.outputs(0.0, zeros, zeros, s, model))
            return out

        # Traced abstractly (names only): evaluating the outputs would compile each operation.
        names += [k for k in jax.eval_shape(outputs) if k.endswith("_tension")]
    return names


def check_same_array(label: str, run: Run, model, produced: list[str]) -> None:
    """Refuse a run whose channels say it comes from another array (floats, ropes or lines the model lacks)."""
    n_run = max((int(m.group(1)) for n in run.names if (m := re.fullmatch(r"body(\d+)_\w+", n))), default=0)
    truth = run.attrs.get("truth")
    n_truth = truth.get("n_bodies") if isinstance(truth, dict) else None
    if n_run > model.n_bodies or (n_truth is not None and n_truth != model.n_bodies):
        n = n_truth if n_truth is not None and n_truth != model.n_bodies else n_run
        raise CalibrationError(
            f"run {label!r} has {n} floats but the model has {model.n_bodies}: it is a run of a different array. "
            "Suggested solution: pass the array definition it was measured on (array=..., --array FILE).")
    unknown = [n for n in run.names if n.endswith("_tension") and n not in produced]
    if unknown:
        have = [n for n in produced if n.endswith("_tension")]
        raise CalibrationError(
            f"run {label!r} has tension channels {unknown} that the model does not produce (it has {have[:6]}"
            f"{' ...' if len(have) > 6 else ''}): it is a run of a different array (other ropes or lines). "
            "Suggested solution: pass the array definition it was measured on (array=..., --array FILE).")


def _attr(run: Run, key: str):
    v = run.attrs.get(key)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def run_case_and_wave(label: str, run: Run, given=None, cases_file=None) -> tuple[LoadCase, object]:
    """The load case and the wave of a run: ``given`` > regular-wave attributes > case by name > a decay.

    A run whose case is not a known name gets a case made from its attributes (kind,
    wave height and period), used for its default window only.
    """
    from ..waves import MeasuredWave, RegularWave

    name = str(run.attrs.get("case", label))
    kind = run.attrs.get("kind")
    height, period, heading = _attr(run, "wave_height"), _attr(run, "wave_period"), _attr(run, "heading") or 0.0
    t_end = max(float(t[-1]) for t, _ in run.channels.values())
    known = None
    try:
        known = load_case(name, cases_file)
    except CaseError:
        pass
    kind = kind or (known.kind if known else None)
    if isinstance(given, str) and given == "measured":
        if "wave_elevation" not in run.channels:
            raise CalibrationError(f"run {label!r}: wave='measured' needs a wave_elevation channel, and the run has none.")
        t, eta = run.channel("wave_elevation")
        probe = run.channel_attrs.get("wave_elevation", {})
        wave = MeasuredWave(t, eta, (float(probe.get("x", 0.0)), float(probe.get("y", 0.0))), heading)
    elif given is not None:
        wave = given
    elif kind == "decay":
        wave = None
    elif kind == "regular" and height and period:
        wave = RegularWave(height, period, heading)
    elif known is not None:
        wave = known.wave()
    else:
        raise CalibrationError(
            f"run {label!r}: its case {name!r} is unknown and no wave is given, so there is nothing to drive the simulation. "
            "Suggested solution: give the wave (waves={label: RegularWave(...)} or 'measured' to replay its wave_elevation "
            "channel), define the case in a TOML file (cases_file=, --cases), or set the run attributes kind='regular', "
            "wave_height [m] and wave_period [s].")
    if known is not None and (kind is None or known.kind == kind):
        return known, wave
    if wave is None:
        return LoadCase(name, "decay", duration=t_end), None
    period = period or getattr(wave, "period", None) or getattr(wave, "tp", None)
    height = height or getattr(wave, "height", None) or getattr(wave, "hs", None)
    if kind not in ("regular", "irregular") or not (period and height):
        # A replayed record without wave attributes: fit the second half by default.
        return LoadCase(name, "irregular", 1.0, 0.05 * t_end, heading, duration=t_end), wave
    return LoadCase(name, kind, height, period, heading, duration=t_end), wave


def start_offset(label: str, run: Run, case: LoadCase, n_bodies: int) -> np.ndarray:
    """Start offset of a decay run: its ``initial_offset`` attribute, else the first sample of each motion channel."""
    from ._synth import SynthesisError, offset_array

    if case.kind != "decay":
        return np.zeros((n_bodies, 6))
    given = run.attrs.get("initial_offset")
    if given is not None:
        try:
            return offset_array(given, n_bodies)
        except SynthesisError as err:
            raise CalibrationError(f"run {label!r}: attribute initial_offset: {err}") from None
    q0 = np.zeros((n_bodies, 6))
    for i in range(n_bodies):
        for j, d in enumerate(DOF_NAMES):
            name = f"body{i + 1}_{d}"
            if name in run.channels:
                x = run.channel(name)[1]
                good = np.flatnonzero(np.isfinite(x))
                q0[i, j] = float(x[good[0]]) if good.size else 0.0
    LOG.info("run %s: decay start offset taken from the first samples (no initial_offset attribute)", label)
    return q0


def select_channels(label: str, run: Run, produced: list[str], channels=None) -> tuple[list[str], set]:
    """Channel names for the loss: ``channels`` (names or glob patterns) or every channel the model produces,
    and the set of channels named exactly (a constant one of those is an error; one matched by a pattern is skipped)."""
    available = [n for n in run.names if n in produced]
    if channels is None:
        if not available:
            raise CalibrationError(f"run {label!r} has no channel the model produces (it has {list(run.names)}).")
        return available, set()
    out, exact = [], set()
    for pattern in [channels] if isinstance(channels, str) else channels:
        hits = [n for n in available if fnmatch.fnmatchcase(n, pattern)] if any(c in pattern for c in "*?[") else \
            ([pattern] if pattern in available else [])
        if not hits:
            raise CalibrationError(
                f"run {label!r} has no channel {pattern!r}, which the loss needs (its channels: "
                f"{', '.join(run.names)}). Suggested solution: fit channels the run has, or give a run that measured it.")
        out += [h for h in hits if h not in out]
        if not any(c in pattern for c in "*?["):
            exact.add(pattern)
    return out, exact


def weight_of(name: str, weights) -> float:
    w = 1.0
    for pattern, value in (weights or {}).items():
        if fnmatch.fnmatchcase(name, pattern):
            w = float(value)
    if not (math.isfinite(w) and w >= 0):
        raise CalibrationError(f"weight of channel {name!r} must be a finite number >= 0, got {w!r}.")
    return w


def prepare_run(label: str, run: Run, base_model, *, params=None, channels=None, weights=None, t_start=None, t_end=None,
                wave=None, cases_file=None, margin: float = 0.1) -> PreparedRun:
    """Check ``run`` against ``base_model`` and prepare its channels for the loss."""
    from ..model import set_parameters

    produced = model_channel_names(base_model)
    check_same_array(label, run, base_model, produced)
    case, wave = run_case_and_wave(label, run, wave, cases_file)
    model = set_parameters(base_model, {**case.parameters(), **(params or {})})
    names, explicit = select_channels(label, run, produced, channels)
    record_end = max(float(t[-1]) for t, _ in run.channels.values())
    if t_start is None:
        t_start = case.steady_window(record_end)[0] if case.is_wave else 0.0
    t_end = record_end if t_end is None else float(t_end)
    if not (0.0 <= t_start < t_end):
        raise CalibrationError(f"run {label!r}: the window must satisfy 0 <= t_start < t_end, got [{t_start}, {t_end}] s.")
    prep = PreparedRun(label, run, case, wave, model, start_offset(label, run, case, base_model.n_bodies), (),
                       t_start=float(t_start), t_end=float(t_end), duration=float(record_end + margin))
    kept, excluded = [], []
    for name in names:
        t, x = run.channel(name)
        mask = np.isfinite(x) & (t >= t_start) & (t <= t_end)
        if mask.sum() < 4:
            raise CalibrationError(f"run {label!r}: channel {name!r} has {int(mask.sum())} usable samples in the window "
                                   f"[{t_start:.4g}, {t_end:.4g}] s; at least 4 are needed. Suggested solution: widen the window "
                                   "(t_start, t_end) or drop the channel.")
        spread = float(np.std(x[mask]))
        if not spread > 1e-12 * max(1.0, float(np.max(np.abs(x[mask])))):
            if name in explicit:
                raise CalibrationError(f"run {label!r}: channel {name!r} is constant in the window (spread 0), so it cannot "
                                       "be normalised. Suggested solution: drop it from the fitted channels.")
            excluded.append(name)
            continue
        weight = weight_of(name, weights)
        if weight == 0:
            continue
        prep.t[name], prep.y[name], prep.mask[name] = t, np.where(np.isfinite(x), x, 0.0), mask
        prep.scale[name], prep.weight[name] = spread, weight
        kept.append(name)
    if excluded:
        LOG.info("run %s: constant channels left out of the loss: %s", label, ", ".join(excluded))
    if not kept:
        raise CalibrationError(f"run {label!r}: no usable channel with a weight > 0 for the loss.")
    prep.channels, prep.excluded = tuple(kept), tuple(excluded)
    return prep


def _loss_weights(loss) -> tuple:
    items = {loss: 1.0} if isinstance(loss, str) else dict(loss)
    for kind, w in items.items():
        if kind not in LOSSES:
            raise CalibrationError(f"unknown loss {kind!r}; use one of {LOSSES} (or a dict of them with weights).")
        if not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 0):
            raise CalibrationError(f"loss weight of {kind!r} must be a finite number >= 0, got {w!r}.")
    items = tuple((k, float(w)) for k, w in items.items() if w > 0)
    if not items:
        raise CalibrationError("every loss weight is 0: nothing to fit.")
    return items


def _per_run(value, label: str, index: int, what: str):
    if isinstance(value, dict):
        return value.get(label, value.get(index))
    if isinstance(value, (list, tuple)) and not isinstance(value, str):
        if len(value) <= index:
            raise CalibrationError(f"{what} has {len(value)} entries for more runs; give one per run or a dict by label.")
        return value[index]
    return value


def streams_of(prep) -> tuple:
    """The run's fitted channels partitioned by identical sample times: ((names...), ...) in channel order."""
    out: list[list[str]] = []
    for c in prep.channels:
        for members in out:
            if np.array_equal(prep.t[members[0]], prep.t[c]):
                members.append(c)
                break
        else:
            out.append([c])
    return tuple(tuple(m) for m in out)


def _signature(prep, load):
    shapes = tuple((names, prep.t[names[0]].size) for names in streams_of(prep))
    load_sig = None if load is None else (str(jax.tree.structure(load)), tuple(np.shape(x) for x in jax.tree.leaves(load)))
    return (round(prep.duration, 9), shapes, load_sig)
