r"""Fitted parameters and their reparametrisation.

The optimisers work on an unconstrained vector :math:`u` (one entry per fitted
parameter, then one per fitted time offset); each entry maps to a physical value:

* ``log`` (default for a parameter whose start value is > 0):
  :math:`p = p_0 e^{u}` - positive by construction, and a step in :math:`u` is a
  relative change, so damping [N/(m/s)^2], stiffness [N/m] and mass [kg] are on one
  footing;
* ``linear`` (default for a start value <= 0 of a parameter that may be 0 or
  negative): :math:`p = p_0 + s\,u` with scale :math:`s` (``scale``; default
  :math:`|p_0|`, or 1 in SI when :math:`p_0 = 0`);
* bounded, when ``bounds = (lo, hi)`` are given: :math:`p = lo + (hi - lo)\,\sigma(u)`
  (``linear``) or :math:`\ln p = \ln lo + (\ln hi - \ln lo)\,\sigma(u)` (``log``,
  needs lo > 0), with :math:`\sigma` the logistic function, so the value never
  leaves the interval;
* time offsets: :math:`\tau = 10\,\mathrm{ms}\cdot u`.

Every :math:`u` starts at the value that maps to the start value.  Standard errors
are computed for :math:`u` and carried to :math:`p` by the derivative
:math:`dp/du` (delta method); correlations are those of :math:`u`.

Calibration and discovery both map their vectors with :class:`ParameterMap`, the
traceable form of a list of :class:`FitParameter` (start values, scales and bounds are
leaves, so fits from other starts share one compiled solve; the kinds are static).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import equinox as eqx
import jax.numpy as jnp
import numpy as np

#: Scale of the fitted time offsets [s] in the unconstrained vector.
TIME_OFFSET_SCALE = 0.01
TRANSFORMS = ("log", "linear")


class CalibrationError(ValueError):
    """Bad calibration input (names, runs, channels, options); the message says how to fix it."""


@dataclass(frozen=True)
class FitParameter:
    """One fitted model leaf.

    Attributes:
        name: the parameter's name in the model's naming scheme.
        unit: its SI unit.
        initial: start value [SI].
        transform: ``log`` or ``linear``.
        lower, upper: bounds [SI] (both None: unbounded).
        scale: linear transform's scale [SI].
    """

    name: str
    unit: str
    initial: float
    transform: str = "log"
    lower: float | None = None
    upper: float | None = None
    scale: float = 1.0

    @property
    def bounded(self) -> bool:
        return self.lower is not None

    def to_physical(self, u):
        """Physical value (JAX-traceable) of the unconstrained ``u``: the same map as :class:`ParameterMap`."""
        return ParameterMap.of([self]).value(jnp.reshape(u, (1,)), 0)

    def start(self) -> float:
        """The unconstrained value of ``initial``."""
        return self.unconstrained(self.initial)

    def unconstrained(self, value: float) -> float:
        """The unconstrained ``u`` of a physical ``value`` (the inverse of :meth:`to_physical`, host)."""
        if self.bounded:
            if self.transform == "log":
                lo, hi = math.log(self.lower), math.log(self.upper)
                f = (math.log(value) - lo) / (hi - lo)
            else:
                f = (value - self.lower) / (self.upper - self.lower)
            return math.log(f / (1.0 - f))
        if self.transform == "log":
            return math.log(value / self.initial)
        return (value - self.initial) / self.scale

    def derivative(self, u: float) -> float:
        """dp/du at ``u`` (host)."""
        if self.bounded:
            s = 1.0 / (1.0 + math.exp(-u))
            ds = s * (1.0 - s)
            if self.transform == "log":
                lo, hi = math.log(self.lower), math.log(self.upper)
                return math.exp(lo + (hi - lo) * s) * (hi - lo) * ds
            return (self.upper - self.lower) * ds
        if self.transform == "log":
            return self.initial * math.exp(u)
        return self.scale


class ParameterMap(eqx.Module):
    r"""The fitted parameters' transforms as a pytree: :math:`u \mapsto p` for every entry (module doc).

    Attributes:
        initial, scale, lower, upper: (P,) start values, linear scales and bounds [SI] (unbounded: 0).
        names: (static) parameter names; log, bounded: (static) per parameter the transform's kind.
    """

    initial: jnp.ndarray
    scale: jnp.ndarray
    lower: jnp.ndarray
    upper: jnp.ndarray
    names: tuple = eqx.field(static=True)
    log: tuple = eqx.field(static=True)
    bounded: tuple = eqx.field(static=True)

    @classmethod
    def of(cls, params) -> "ParameterMap":
        params = list(params)
        def leaf(values):
            return jnp.asarray(values, dtype=float).reshape(len(params))
        return cls(initial=leaf([p.initial for p in params]), scale=leaf([p.scale for p in params]),
                   lower=leaf([p.lower if p.bounded else 0.0 for p in params]),
                   upper=leaf([p.upper if p.bounded else 0.0 for p in params]),
                   names=tuple(p.name for p in params), log=tuple(p.transform == "log" for p in params),
                   bounded=tuple(p.bounded for p in params))

    def value(self, u, i: int):
        """Physical value of entry ``i`` at the unconstrained ``u[i]`` (traceable; as :meth:`FitParameter.to_physical`)."""
        if self.bounded[i]:
            s = 1.0 / (1.0 + jnp.exp(-u[i]))
            if self.log[i]:
                lo, hi = jnp.log(self.lower[i]), jnp.log(self.upper[i])
                return jnp.exp(lo + (hi - lo) * s)
            return self.lower[i] + (self.upper[i] - self.lower[i]) * s
        if self.log[i]:
            return self.initial[i] * jnp.exp(u[i])
        return self.initial[i] + self.scale[i] * u[i]

    def values(self, u) -> dict:
        """{name: physical value} for the unconstrained vector ``u`` (P,) (traceable)."""
        return {name: self.value(u, i) for i, name in enumerate(self.names)}


def make_fit_parameters(model, names, *, initial=None, bounds=None, transforms=None, scales=None) -> list[FitParameter]:
    """The :class:`FitParameter` list for ``names`` of ``model`` (start values: ``initial`` or the model's)."""
    from ..model import model_parameters

    table = model_parameters(model)
    names = [names] if isinstance(names, str) else list(names)
    initial, bounds, transforms, scales = dict(initial or {}), dict(bounds or {}), dict(transforms or {}), dict(scales or {})
    if not names:
        raise CalibrationError("nothing to fit. Suggested solution: name at least one parameter, e.g. fit=['damping.quadratic.surge'] "
                               "(`fpvjax params` lists the names).")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise CalibrationError(f"parameters named more than once: {dup}. Suggested solution: name each once.")
    for what, d in (("initial", initial), ("bounds", bounds), ("transforms", transforms), ("scales", scales)):
        extra = sorted(set(d) - set(names))
        if extra:
            raise CalibrationError(f"{what} given for {extra}, which are not fitted. Suggested solution: add them to fit or drop them.")
    out = []
    for name in names:
        if name not in table:
            close = [n for n in table if n.split(".")[0] == name.split(".")[0]][:8]
            raise CalibrationError(f"unknown parameter {name!r}. Suggested solution: run `fpvjax params` for the list"
                                   + (f"; similar names: {close}" if close else "") + ".")
        p = table[name]
        v0 = float(initial[name]) if name in initial else float(np.asarray(p.get(model)))
        if not math.isfinite(v0):
            raise CalibrationError(f"{name}: the start value must be finite, got {v0!r}.")
        transform = transforms.get(name, "log" if v0 > 0 else "linear")
        if transform not in TRANSFORMS:
            raise CalibrationError(f"{name}: transform {transform!r} is unknown; use one of {TRANSFORMS}.")
        if p.positive and v0 <= 0:
            raise CalibrationError(f"{name} must be > 0 [{p.unit}], but its start value is {v0!r}. "
                                   "Suggested solution: give a positive initial value.")
        if transform == "log" and v0 <= 0:
            raise CalibrationError(f"{name}: the log transform needs a start value > 0, got {v0!r}. Suggested solution: "
                                   "give a positive initial value, or transforms={name: 'linear'}.")
        if p.positive and transform == "linear" and name not in bounds:
            raise CalibrationError(f"{name} must stay > 0: fit it with the log transform or give bounds.")
        lo = hi = None
        if name in bounds:
            try:
                lo, hi = (float(b) for b in bounds[name])
            except (TypeError, ValueError):
                raise CalibrationError(f"{name}: bounds must be a pair (lower, upper) [{p.unit}], got {bounds[name]!r}.") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < v0 < hi):
                raise CalibrationError(f"{name}: bounds must be finite with lower < start value < upper; got ({lo}, {hi}) "
                                       f"and start {v0} [{p.unit}].")
            if transform == "log" and lo <= 0:
                raise CalibrationError(f"{name}: log bounds need lower > 0, got {lo}. Suggested solution: a positive lower "
                                       "bound, or transforms={name: 'linear'}.")
            if p.positive and lo <= 0:
                raise CalibrationError(f"{name} must be > 0: its lower bound must be > 0, got {lo}.")
        scale = float(scales.get(name, abs(v0) if v0 != 0 else 1.0))
        if not (math.isfinite(scale) and scale > 0):
            raise CalibrationError(f"{name}: scale must be > 0, got {scale!r}.")
        out.append(FitParameter(name, p.unit, v0, transform, lo, hi, scale))
    return out
