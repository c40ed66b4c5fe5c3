r"""Synthetic experiments: simulate a "true" model, then degrade the record as a tank does.

:func:`synthesize` runs a load case on a truth model (the array's model with chosen
parameters, optionally with hidden extra force elements the calibration model
lacks), samples it as the reference tank did and degrades it:

* **sampling**: motions and the wave probe at ``motion_rate`` (120 Hz), tensions at
  ``tension_rate`` (50 Hz), each on its own time axis starting at 0;
* **time offset**: the response channels (motions, tensions) lag the wave channel by
  ``time_offset`` :math:`\tau` [s]: the sample recorded at time :math:`t_k` holds the
  response at :math:`t_k - \tau` (before the start the floats are at rest, or held at
  their decay offset);
* **sensor noise**: independent Gaussian noise on every channel with standard deviation
  ``noise_frac`` times that channel's clean standard deviation over the record;
* **load-cell resolution**: tension channels are rounded to multiples of
  ``tension_resolution`` [N] after the noise, so the record steps between levels as
  the tank's did.

The run records its truth in its attributes: ``source`` (a sentence) and ``truth``
(the values of every named model parameter, the noise, the seed, the offset, the
resolution, the rates, the hidden elements), so a synthetic file documents the model
it was made from.
"""

from __future__ import annotations

import math
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._text import plain_text
from ..array import DOF_NAMES, ArrayDefinition, default_array
from ..cases import DECAY_DAMPING, LoadCase, load_case
from ..hydro import load_database
from ..io import Run
from ..model import DEFAULT_MOORING, bind_wave_field, model_parameters, set_parameters
from ..sim import SolverSettings, case_model, check_result, default_max_steps
from ..sim import channels as simulated_channels
from ..waves import wave_load

#: Default load-cell resolution [N]: 0.1 mN (a 16-bit converter over +-3.3 N), a quarter of the
#: smallest rope tension spread of the reference cases (0.4 mN in WR3): the rope records step
#: between levels.  A coarser 0.2 mN, with 5 % noise too small to dither it, biased a fitted
#: surge damping by about one standard error (+0.17 %, 5 seeds); 0.1 mN did not.
DEFAULT_TENSION_RESOLUTION = 1.0e-4
#: Solver settings of the truth simulation when none are given: a reference solution.  A fit at the
#: calibration's own tolerances must not share the truth's numerical error (at equal tolerances
#: the model at the true values reproduces that error exactly, a match no measurement gives).
TRUTH_SETTINGS = SolverSettings(rtol=1e-10, atol=1e-13)
#: When ``time_offset`` is None it is drawn uniformly from +-MAX_RANDOM_OFFSET [s] (seeded).
MAX_RANDOM_OFFSET = 0.02


class SynthesisError(ValueError):
    """Bad input to :func:`synthesize`."""


def decay_case(name: str = "DECAY", *, duration: float = 20.0, quadratic_surge_damping: float = DECAY_DAMPING) -> LoadCase:
    """A moored free-decay case (calm water) with the reference study's decay damping [N/(m/s)^2]."""
    return LoadCase(name, "decay", duration=duration, quadratic_surge_damping=quadratic_surge_damping)


def offset_array(offset, n_bodies: int) -> np.ndarray:
    """``{"surge": 0.3}`` (every float displaced alike, m or rad) or an (nbody, 6) array -> (nbody, 6)."""
    if offset is None:
        return np.zeros((n_bodies, 6))
    if isinstance(offset, dict):
        out = np.zeros((n_bodies, 6))
        for dof, value in offset.items():
            if dof not in DOF_NAMES:
                raise SynthesisError(f"initial_offset: unknown DOF {dof!r}; use one of {DOF_NAMES}.")
            if not math.isfinite(float(value)):
                raise SynthesisError(f"initial_offset[{dof!r}] must be finite, got {plain_text(value)}.")
            out[:, DOF_NAMES.index(dof)] = float(value)
        return out
    arr = np.asarray(offset, dtype=float)
    if arr.shape != (n_bodies, 6) or not np.all(np.isfinite(arr)):
        raise SynthesisError(f"initial_offset must be a dict DOF -> value or a finite ({n_bodies}, 6) array, got shape {arr.shape}.")
    return arr


@eqx.filter_jit
def _truth_channels(model, load, t_motion, t_tension, duration, q0, settings=None):
    return simulated_channels(model, load, t_motion, t_tension, duration=duration, q0=q0, settings=settings)


def _sample_times(duration: float, rate: float) -> np.ndarray:
    return np.arange(int(math.floor(duration * rate + 1e-9)) + 1) / rate


def _margin(offset: float) -> float:
    """Simulated time beyond the record [s]: a multiple of 50 ms covering the lag, so that runs of one
    length share their compiled solve whatever their (small) offsets."""
    return 0.05 * max(1, math.ceil(abs(offset) / 0.05 - 1e-9))


def _check(name, value, *, positive=False, allow_none=False):
    if value is None and allow_none:
        return
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0) or (not positive and value < 0):
        sign = "> 0" if positive else ">= 0"
        raise SynthesisError(f"{name} must be a finite number {sign}, got {plain_text(value)}.")


def synthesize(
    case: LoadCase | str,
    *,
    params: dict | None = None,
    noise_frac: float = 0.05,
    seed: int = 0,
    tension_resolution: float = DEFAULT_TENSION_RESOLUTION,
    time_offset: float | None = None,
    motion_rate: float = 120.0,
    tension_rate: float = 50.0,
    array: ArrayDefinition | None = None,
    duration: float | None = None,
    initial_offset=None,
    model=None,
    effects: tuple = (),
    db=None,
    mooring: str = DEFAULT_MOORING,
    settings=None,
) -> Run:
    """A synthetic tank run of ``case``: the truth simulated, sampled and degraded (see the module doc).

    Args:
        case: a load case or its name (``WR3``; :func:`decay_case` for a free decay).
        params: true parameter values by name (SI), on top of the case's reference damping.
        noise_frac: sensor noise standard deviation as a fraction of each channel's spread (0: none).
        seed: seed of the noise (and of a random ``time_offset``).
        tension_resolution: load-cell step [N] (0: no quantisation).
        time_offset: lag of the response channels behind the wave channel [s]; None draws one
            uniformly from +-``MAX_RANDOM_OFFSET`` with ``seed``.
        motion_rate, tension_rate: sampling rates [Hz].
        array: the array (default the reference 3x2).
        duration: record length [s] (default the case's).
        initial_offset: decay runs: the release offset, ``{"surge": 0.3}`` (every float, m/rad)
            or an (nbody, 6) array, from the static position.
        model: a ready truth model (replaces the assembly from ``array``; ``params`` still apply).
        effects: extra force elements added to the truth model only (hidden physics for the
            discrepancy workflow); their names are recorded in the truth.
        db: hydro database (default loaded for ``array``).
        mooring: mooring model of the assembled truth (``quasi-static``, ``lumped``, ``auto``).
        settings: solver settings of the truth simulation (:class:`fpvjax.sim.SolverSettings`; default
            :data:`TRUTH_SETTINGS`, Tsit5 at rtol 1e-10, atol 1e-13).
    Returns:
        a :class:`fpvjax.io.Run` in the measured-run format with attributes ``source`` and ``truth``.
    Raises:
        SynthesisError: bad numbers or a decay case without an offset.
        fpvjax.sim.SimulationError: the truth simulation failed.
    """
    case = load_case(case)
    array = array or default_array()
    _check_arguments(case, noise_frac=noise_frac, tension_resolution=tension_resolution, motion_rate=motion_rate,
                     tension_rate=tension_rate, duration=duration, time_offset=time_offset, seed=seed,
                     initial_offset=initial_offset)
    duration = float(case.duration if duration is None else duration)
    rng = np.random.default_rng(int(seed))
    offset = _response_lag(rng, time_offset, duration)
    values = {**case.parameters(), **(params or {})}
    model, db = _truth_model(case, array, params, values, model=model, effects=effects, db=db, mooring=mooring)
    # the nonlinear wave loads read the case's incident field (unbound they would see calm water); linear: unchanged
    model = bind_wave_field(model, case.wave() if case.is_wave else None, db, array, duration + _margin(offset) + 1.0)
    q0 = offset_array(initial_offset, model.n_bodies)
    channels, channel_attrs = _sampled_truth(model, case, db, q0, duration=duration, offset=offset,
                                             motion_rate=motion_rate, tension_rate=tension_rate,
                                             settings=TRUTH_SETTINGS if settings is None else settings)
    degraded = _degrade(channels, rng, noise_frac=noise_frac, tension_resolution=tension_resolution)
    truth = {
        "parameters": {n: float(p.get(model)) for n, p in model_parameters(model).items()},
        "set_parameters": {k: float(v) for k, v in values.items()},
        "noise_frac": float(noise_frac),
        "seed": int(seed),
        "time_offset_s": offset,
        "tension_resolution_N": float(tension_resolution),
        "motion_rate_hz": float(motion_rate),
        "tension_rate_hz": float(tension_rate),
        "initial_offset": q0.tolist() if case.kind == "decay" else None,
        "hidden_elements": [e.name for e in effects],
        "force_elements": [e.name for e in model.forces],
        "n_bodies": int(model.n_bodies),
        "mooring": mooring,
    }
    return Run(channels=degraded, attrs=_record_attrs(case, array, values, truth, duration, q0),
               channel_attrs=channel_attrs)


def _check_arguments(case: LoadCase, *, noise_frac, tension_resolution, motion_rate, tension_rate, duration, time_offset,
                     seed, initial_offset) -> None:
    """Stage 1: refuse bad numbers before anything is assembled or simulated."""
    for name, value, positive in (("noise_frac", noise_frac, False), ("tension_resolution", tension_resolution, False),
                                  ("motion_rate", motion_rate, True), ("tension_rate", tension_rate, True)):
        _check(name, value, positive=positive)
    _check("duration", duration, positive=True, allow_none=True)
    if time_offset is not None and not (isinstance(time_offset, (int, float)) and math.isfinite(time_offset)):
        raise SynthesisError("time_offset must be a finite number of seconds (or None for a random one), "
                             f"got {plain_text(time_offset)}.")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise SynthesisError(f"seed must be an integer, got {plain_text(seed)}.")
    if case.kind == "decay" and initial_offset is None:
        raise SynthesisError(f"case {case.name!r} is a free decay: give initial_offset (e.g. {{'surge': 0.3}} for 300 mm).")


def _response_lag(rng, time_offset, duration: float) -> float:
    """Stage 2: the lag [s] of the response channels behind the wave channel (drawn first from ``rng``)."""
    offset = float(rng.uniform(-MAX_RANDOM_OFFSET, MAX_RANDOM_OFFSET)) if time_offset is None else float(time_offset)
    if abs(offset) >= 0.5 * duration:
        raise SynthesisError(f"time_offset {offset} s is not small against the record ({duration} s).")
    return offset


def _truth_model(case: LoadCase, array, params, values: dict, *, model, effects, db, mooring: str):
    """Stage 3: (truth model with its hidden ``effects`` and parameter ``values``, database)."""
    if model is None:
        db = db if db is not None else load_database(array)
        return case_model(array, case, params=params, db=db, mooring=mooring, extra_forces=tuple(effects))
    db = db if db is not None else (load_database(array) if case.is_wave else None)
    return set_parameters(model.with_forces(*effects) if effects else model, values), db


def _sampled_truth(model, case: LoadCase, db, q0, *, duration: float, offset: float, motion_rate: float,
                   tension_rate: float, settings=None) -> tuple[dict, dict]:
    """Stage 4: the truth simulated and sampled on the record's clocks: (channels, channel attributes).

    Record sample t_k holds the response at t_k - offset; before the start the floats rest (or are
    held at the decay offset), which is the state at time 0: repeated save times 0 give exactly that.
    """
    t_motion, t_tension = _sample_times(duration, motion_rate), _sample_times(duration, tension_rate)
    sim_m, sim_t = np.maximum(t_motion - offset, 0.0), np.maximum(t_tension - offset, 0.0)
    sim_duration = duration + _margin(offset)
    load = wave_load(case.wave(), db, duration=sim_duration + 1.0) if case.is_wave else None
    out, result = _truth_channels(model, load, jnp.asarray(sim_m), jnp.asarray(sim_t), sim_duration, jnp.asarray(q0),
                                  settings)
    out = {k: np.asarray(v) for k, v in out.items()}
    check_result(result, settings, (settings.max_steps if settings else None) or default_max_steps(sim_duration, settings),
                 values=out)
    channels, channel_attrs = {}, {}
    for name, x in out.items():
        if name.startswith("body"):
            channels[name] = (t_motion, x)
    for name in sorted((n for n in out if n.endswith("_tension")), key=_tension_order):
        channels[name] = (t_tension, out[name])
    if load is not None:
        channels["wave_elevation"] = (t_motion, np.asarray(jax.vmap(load.elevation)(jnp.asarray(t_motion))))
        channel_attrs["wave_elevation"] = {"x": 0.0, "y": 0.0}
    return channels, channel_attrs


def _tension_order(name: str):
    """Tension channels in record order: lines before ropes, each by number, a line's fairlead before its spring
    (``line1_tension``, ``line1_spring_tension``, ..., ``rope1_tension``); any other connector after them."""
    m = re.fullmatch(r"([a-z]+)(\d+)(\w*)_tension", name)
    if m is None:
        return (3, name, 0, "")
    return ({"line": 0, "rope": 1}.get(m[1], 2), m[1], int(m[2]), m[3])


def _degrade(channels: dict, rng, *, noise_frac: float, tension_resolution: float) -> dict:
    """Stage 5: sensor noise (``noise_frac`` of each channel's spread, from ``rng``), then load-cell steps."""
    degraded = {}
    for name, (t, x) in channels.items():
        spread = float(np.std(x))
        y = x + noise_frac * spread * rng.standard_normal(x.size) if noise_frac > 0 else x.copy()
        if name.endswith("_tension") and tension_resolution > 0:
            y = tension_resolution * np.round(y / tension_resolution)
        degraded[name] = (t, y)
    return degraded


def _record_attrs(case: LoadCase, array, values: dict, truth: dict, duration: float, q0) -> dict:
    """Stage 6: the run's attributes: case, wave, a readable ``source`` line and the ``truth``."""
    set_text = ", ".join(f"{k} = {v:.6g}" for k, v in values.items()) or "defaults"
    source = (f"synthetic: fpvjax synthesize of {case.name} on {array.name} ({set_text}; elements "
              f"{', '.join(truth['force_elements']) or 'none'}); noise {truth['noise_frac']:g} of spread, "
              f"seed {truth['seed']}, response lag {truth['time_offset_s']:.6g} s, tension resolution "
              f"{truth['tension_resolution_N']:g} N")
    attrs = {"case": case.name, "kind": case.kind, "scale": 1.0, "array": array.name, "duration_s": duration,
             "source": source, "truth": truth}
    if case.is_wave:
        attrs.update(wave_height=case.wave_height, wave_period=case.wave_period, heading=case.heading_deg)
    if case.kind == "decay":
        # The experimenter knows the release offset; it is part of the record, not only of the truth.
        attrs["initial_offset"] = q0.tolist()
    return attrs
