r"""Measurement artifacts as their own effect family: a sensor's gain, zero offset and lag, per channel.

Tank data hide sensor effects next to missing physics: a load cell calibrated 5 % off,
a zero drift, a motion-tracking channel that lags the others.  Each is a nuisance
parameter of one channel, named ``sensor.<channel>.<kind>``
(``sensor.line1_tension.gain``), exactly neutral at 0, that changes what the channel
*records* and nothing of the dynamics:

.. math:: \tilde x_c(t) = (1 + g_c)\,\bigl(x_c(t) - \tau_c\,\dot x_c(t)\bigr) + b_c

with gain :math:`g_c` [-], zero offset :math:`b_c` [channel unit] and lag
:math:`\tau_c` [s] (first order in :math:`\tau_c`: :math:`x_c(t - \tau_c)` to
:math:`(\omega\tau_c)^2/2`, 0.5 % of the signal for a 20 ms lag at a 1.2 s period).  The rate
:math:`\dot x_c` of a motion channel is the float's velocity; that of a tension is the
central difference on the output grid.  All sensor candidates of a model share one
element, ``sensor`` (:class:`SensorModel`), applied by the simulation's channel
assembly (:func:`fpvjax.sim._pure.channels_from_states` calls ``measure``), so a
synthetic truth with a sensor artifact records it and the discovery fits it jointly
with physics, with the same residual and Jacobian.
"""

from __future__ import annotations

import re

import equinox as eqx
import jax.numpy as jnp

from ..array import DOF_NAMES
from ..model import ForceElement, Param
from ._spec import EffectError, EffectSpec

KINDS = ("gain", "offset", "lag")
_PATTERN = re.compile(r"sensor\.(?P<channel>[A-Za-z0-9_]+)\.(?P<kind>gain|offset|lag)")


def channel_unit(channel: str) -> str:
    if channel.endswith("_tension"):
        return "N"
    return "m" if channel.rsplit("_", 1)[-1] in ("surge", "sway", "heave") else "rad"


def typical(channel: str, kind: str) -> float:
    """Typical size (the fit's step) of a sensor parameter [SI]."""
    if kind == "gain":
        return 0.05
    if kind == "lag":
        return 0.01
    return {"N": 1.0e-3, "m": 1.0e-3, "rad": 1.0e-2}[channel_unit(channel)]


def bounds(channel: str, kind: str) -> tuple[float, float]:
    """Physical range: a gain error within +-50 %, a lag within +-0.1 s, a zero offset within 50 typical sizes."""
    if kind == "gain":
        return -0.5, 0.5
    if kind == "lag":
        return -0.1, 0.1
    s = 50.0 * typical(channel, kind)
    return -s, s


class SensorModel(ForceElement):
    """Per-channel sensor parameters (module doc); no force.

    Attributes:
        channels, kinds: (n,) channel name and kind of each entry (static).
        values: (n,) parameter values [SI] (neutral 0).
    """

    channels: tuple = eqx.field(static=True)
    kinds: tuple = eqx.field(static=True)
    values: jnp.ndarray

    def __call__(self, t, q, v, state, model):
        return jnp.zeros((model.n_bodies, 6)), None

    def parameters(self):
        return [Param(f"{c}.{k}", "-" if k == "gain" else ("s" if k == "lag" else channel_unit(c)),
                      _DESCRIPTION[k].format(channel=c), lambda e: e.values, (i,), positive=False)
                for i, (c, k) in enumerate(zip(self.channels, self.kinds))]

    def measure(self, out: dict, t, motion, model) -> dict:
        """The recorded channels: lag, then gain, then offset (module doc); unknown channels are left alone."""
        out = dict(out)
        for c in dict.fromkeys(self.channels):
            if c not in out:
                continue
            x = out[c]
            entries = {k: self.values[i] for i, (cc, k) in enumerate(zip(self.channels, self.kinds)) if cc == c}
            if "lag" in entries:
                x = x - entries["lag"] * _rate(c, x, t, motion, model)
            if "gain" in entries:
                x = x * (1.0 + entries["gain"])
            if "offset" in entries:
                x = x + entries["offset"]
            out[c] = x
        return out


_DESCRIPTION = {"gain": "relative gain error of the {channel} sensor (recorded = (1 + g) x true)",
                "offset": "zero offset of the {channel} sensor", "lag": "lag of the {channel} sensor behind the others"}


def _rate(channel, x, t, motion, model):
    m = re.fullmatch(r"body(\d+)_(\w+)", channel)
    if m and m.group(2) in DOF_NAMES:
        return motion.v[:, int(m.group(1)) - 1, DOF_NAMES.index(m.group(2))]
    return jnp.gradient(x, jnp.asarray(t))


def parse_sensor(name: str) -> tuple[str, str]:
    m = _PATTERN.fullmatch(name)
    if not m:
        raise EffectError(f"unknown sensor effect {name!r}. Suggested solution: write sensor.<channel>.<kind> with kind "
                          f"one of {', '.join(KINDS)} (e.g. sensor.line1_tension.gain).")
    return m.group("channel"), m.group("kind")


def sensor_model(entries, values=None) -> SensorModel:
    """One :class:`SensorModel` for ``entries`` [(channel, kind), ...] (values default neutral)."""
    entries = list(dict.fromkeys(entries))
    vals = [0.0] * len(entries) if values is None else [float(v) for v in values]
    return SensorModel(name="sensor", channels=tuple(c for c, _ in entries), kinds=tuple(k for _, k in entries),
                       values=jnp.asarray(vals, dtype=float))


def sensor_spec(name: str):
    """The library entry of ``sensor.<channel>.<kind>``."""
    channel, kind = parse_sensor(name)

    def build(array, **values):
        return sensor_model([(channel, kind)], [values.get(kind, 0.0)])

    return EffectSpec(name, build, f"sensor artifact: {_DESCRIPTION[kind].format(channel=channel)}",
                      {kind: typical(channel, kind)}, "the channel itself" if kind != "lag" else "the channel's rate",
                      {kind: bounds(channel, kind)}, family="sensor")


def sensor_candidates(channels, kinds=KINDS) -> list[str]:
    """``sensor.<channel>.<kind>`` for every channel and kind (the screen's proposals)."""
    return [f"sensor.{c}.{k}" for c in channels for k in kinds]
