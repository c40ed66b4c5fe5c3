r"""Gradient sensitivities of a run statistic to model leaves: :math:`\partial s / \partial \theta_k` by autodiff.

The statistic is computed in JAX from the channels of :func:`fpvjax.sim.channels`
over the same steady window as the sweep's statistics, with the same definitions as
:func:`fpvjax.analysis.statistics` (population std, rms about zero) and
:func:`fpvjax.analysis.first_harmonic` (least squares over the last whole number of
periods), so a sensitivity can be checked against the finite difference of a sweep.
Reverse mode (``RecursiveCheckpointAdjoint``) through the time integration and the
implicit-function-theorem gradient of the static solve.

Smoothness.  ``mean``, ``std``, ``rms`` and ``amplitude`` are smooth functions of the
samples.  ``max`` and ``min`` are not: their derivative is that of the extreme sample,
which jumps when another sample becomes the extreme (and a tension-only rope's slack
spells add kinks), so a finite difference agrees only while the arg-max stays put.
For extremes use ``softmax`` / ``softmin``,

.. math:: \operatorname{softmax}_\tau(x) = \tau \log \sum_i e^{x_i/\tau},
          \qquad \max x \le \operatorname{softmax}_\tau(x) \le \max x + \tau \ln n,

with a stated temperature :math:`\tau` in the channel's unit (``temperature=``), smooth
for any :math:`\tau > 0` and tending to the max as :math:`\tau \to 0` (and the
gradient to a weighted mean of the near-maximal samples' gradients).
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model import DEFAULT_MOORING

SMOOTH = ("mean", "std", "rms", "amplitude", "softmax", "softmin")
NONSMOOTH = ("max", "min")


@dataclass(frozen=True)
class Sensitivity:
    """d(statistic)/d(leaf) of one statistic.

    Attributes:
        statistic: e.g. ``rope15_tension.std``; value: the statistic [channel unit].
        gradient: {leaf name: derivative [channel unit per leaf unit]}.
        at: {leaf name: value [SI]} where the derivative was taken.
        temperature: tau of softmax/softmin (None otherwise); window: (t0, t1) [s].
    """

    statistic: str
    value: float
    gradient: dict
    at: dict
    temperature: float | None
    window: tuple

    def to_dict(self) -> dict:
        return {"statistic": self.statistic, "value": self.value, "gradient": dict(self.gradient), "at": dict(self.at),
                "temperature": self.temperature, "window": list(self.window)}


def parse_statistic(text: str) -> tuple[str, str]:
    """``"rope15_tension.max"`` -> ("rope15_tension", "max")."""
    if not isinstance(text, str) or "." not in text:
        raise ValueError(f"statistic {text!r}: write CHANNEL.STAT, e.g. 'rope15_tension.std'; STAT one of "
                         f"{SMOOTH + NONSMOOTH}.")
    channel, stat = text.rsplit(".", 1)
    if stat not in SMOOTH + NONSMOOTH:
        raise ValueError(f"statistic {text!r}: unknown STAT {stat!r}; use one of {SMOOTH + NONSMOOTH}.")
    return channel, stat


def window_statistic(x, mask, stat: str, *, temperature=None, harmonic=None):
    """One statistic of samples ``x`` (n,) over the boolean ``mask`` (n,), in JAX.

    ``harmonic``: (cos, sin) columns (n,) of the first-harmonic fit (for ``amplitude``),
    with ``mask`` then the fit window.
    """
    w = jnp.asarray(mask, dtype=x.dtype)
    n = jnp.sum(w)
    mean = jnp.sum(w * x) / n
    if stat == "mean":
        return mean
    if stat == "std":
        return jnp.sqrt(jnp.sum(w * (x - mean) ** 2) / n)
    if stat == "rms":
        return jnp.sqrt(jnp.sum(w * x**2) / n)
    if stat in ("max", "min"):
        sel = jnp.where(mask, x, -jnp.inf if stat == "max" else jnp.inf)
        return jnp.max(sel) if stat == "max" else jnp.min(sel)
    if stat in ("softmax", "softmin"):
        sign = 1.0 if stat == "softmax" else -1.0
        z = jnp.where(mask, sign * x / temperature, -jnp.inf)
        return sign * temperature * jax.scipy.special.logsumexp(z)
    if stat == "amplitude":
        c, s = harmonic
        design = jnp.stack([jnp.ones_like(c), c, s], axis=1) * w[:, None]
        coef = jnp.linalg.solve(design.T @ design, design.T @ (w * x))
        return jnp.sqrt(coef[1] ** 2 + coef[2] ** 2)
    raise ValueError(f"unknown statistic {stat!r}.")


def _masks(case, t, duration, stat, window):
    """(steady-window mask, harmonic columns or None, window) as the sweep's statistics use them."""
    from ..analysis._harmonic import _window_mask

    window = tuple(window) if window is not None else (case.steady_window(float(t[-1])) if case is not None else (0.0, duration))
    mask = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    harmonic = None
    if stat == "amplitude":
        if case is None or case.kind != "regular":
            raise ValueError("statistic 'amplitude' needs a regular-wave case (first harmonic at the wave period).")
        mask = _window_mask(t, case.wave_period, window)
        tw = t[mask]
        omega = 2 * np.pi / case.wave_period
        arg = omega * (t - 0.5 * (tw[0] + tw[-1]))
        harmonic = (jnp.asarray(np.cos(arg)), jnp.asarray(np.sin(arg)))
    return mask, harmonic, window


def sensitivity(model_or_case, statistic, wrt, *, case=None, at: dict | None = None, duration: float | None = None,
                settings=None, max_steps: int | None = None, temperature: float | None = None, window=None,
                params: dict | None = None, array=None, db=None, mooring: str = DEFAULT_MOORING):
    """d(statistic)/d(leaf) for the leaves ``wrt``, by reverse-mode autodiff of one simulated run.

    Args:
        model_or_case: a load case (name or :class:`~fpvjax.cases.LoadCase`) or an assembled model (then ``case=``).
        statistic: ``"CHANNEL.STAT"`` with STAT in mean, std, rms, amplitude, softmax, softmin,
            max, min (see the module docstring on smoothness); or a callable
            ``f(channels: dict name -> (nt,), t_motion, t_tension) -> scalar`` (JAX); or a list
            of these (one run, one reverse pass per statistic; returns {statistic: Sensitivity}).
        wrt: leaf names (``fpvjax params``).
        at: leaf values [SI] to differentiate at (default the model's current values).
        duration: simulated time [s] (default the case's).
        settings: solver settings (reverse mode needs ``adjoint="recursive"``, the default).
        temperature: tau [channel unit] of softmax/softmin.
        window: (t0, t1) [s] (default the case's steady window, as the sweep's statistics).
        params, array, db, mooring: as :func:`fpvjax.sweep.sweep`.
    Raises:
        ValueError: bad names or statistic; SimulationError: the solve failed.
    """
    from ..model import get_parameter, model_parameters, set_parameters
    from ..sim import SolverSettings, channels, check_result, default_max_steps
    from ..waves import wave_load
    from ._sweep import _model_and_case, bind_case_field

    model, case, db = _model_and_case(model_or_case, case, array, db, params, mooring)
    wrt = [wrt] if isinstance(wrt, str) else list(wrt)
    table = model_parameters(model)
    unknown = [n for n in wrt if n not in table]
    if not wrt or unknown:
        raise ValueError(f"wrt: unknown or no parameter names {unknown or wrt}. Suggested solution: `fpvjax params` lists them.")
    duration = float(case.duration if duration is None else duration) if (case is not None or duration is not None) else None
    if duration is None or not duration > 0:
        raise ValueError("a sensitivity needs duration= [s] > 0 (or a load case).")
    model = bind_case_field(model, None, case, db, array, duration)
    settings = settings or SolverSettings()
    if settings.adjoint != "recursive":
        raise ValueError("sensitivity uses reverse mode. Suggested solution: SolverSettings(adjoint='recursive').")
    t_motion = np.arange(0.0, duration + 1e-12, 1.0 / 120.0)
    t_tension = np.arange(0.0, duration + 1e-12, 1.0 / 50.0)
    load = wave_load(case.wave(), db, duration=duration) if (case is not None and case.is_wave) else None
    max_steps = int(max_steps or settings.max_steps or default_max_steps(duration, settings))
    single = isinstance(statistic, str) or callable(statistic)
    statistics = [statistic] if single else list(statistic)
    if not statistics:
        raise ValueError("statistic: give one statistic or a non-empty list of them.")
    names, reducers, windows = [], [], []
    for item in statistics:
        if callable(item):
            names.append(getattr(item, "__name__", "custom"))
            reducers.append(item)
            windows.append(tuple(window) if window is not None else ())
            continue
        channel, stat = parse_statistic(item)
        if stat in ("softmax", "softmin") and not (temperature is not None and temperature > 0):
            raise ValueError(f"{item}: give temperature= tau > 0 in the channel's unit (max <= softmax <= max + tau ln n).")
        t = t_tension if channel.endswith("_tension") else t_motion
        mask, harmonic, used = _masks(case, t, duration, stat, window)
        names.append(item)
        windows.append(used)

        def reduce_(out, tm, tt, channel=channel, stat=stat, mask=mask, harmonic=harmonic, item=item):
            if channel not in out:
                raise ValueError(f"statistic {item!r}: no channel {channel!r}; channels: {sorted(out)}.")
            return window_statistic(out[channel], mask, stat, temperature=temperature, harmonic=harmonic)

        reducers.append(reduce_)

    at = {n: float((at or {}).get(n, get_parameter(model, n))) for n in wrt}
    tm, tt = jnp.asarray(t_motion), jnp.asarray(t_tension)

    @eqx.filter_jit
    def value_and_jacobian(model, load, theta):
        def f(theta):
            out, result = channels(set_parameters(model, theta), load, tm, tt, duration=duration, settings=settings,
                                   max_steps=max_steps)
            if load is not None:
                out = dict(out, wave_elevation=jax.vmap(load.elevation)(tm))
            vec = jnp.stack([jnp.asarray(r(out, tm, tt)) for r in reducers])
            return vec, (vec, result)

        return jax.jacrev(f, has_aux=True)(theta)

    jac, (value, result) = value_and_jacobian(model, load, {n: jnp.asarray(v) for n, v in at.items()})
    value = np.asarray(value)
    check_result(result, settings, max_steps, values=dict(zip(names, value)))
    out = {name: Sensitivity(statistic=name, value=float(value[i]), gradient={n: float(jac[n][i]) for n in wrt}, at=at,
                             temperature=temperature, window=tuple(float(w) for w in windows[i]))
           for i, name in enumerate(names)}
    return out[names[0]] if single else out
