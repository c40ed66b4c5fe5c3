r"""A design derivative that is checked before anyone steps along it.

Autodiff through a simulation returns the exact derivative of the computed trajectory,
however that trajectory depends on the parameter.  When the response is *chaotic* (a
small change of the parameter changes the trajectory by a finite amount after a while:
tension-only ropes that snatch between slack and taut, repeated contacts), the
finite-horizon derivative grows like :math:`e^{\lambda t}` and says nothing about how a
statistic of the record (a fatigue damage-equivalent load, a standard deviation) responds
to a design change: the statistic is then a noisy function of the parameter, and central
differences scatter with their step.

Measured on the full-scale hinged 2x3 example (``benchmarks/fpv_designs.py``, 20 s,
Dirlik DEL of the worst hinge against the hinges' rotational stiffness, constant 5 ms
step): with its cross-row ropes snatching, central differences at relative steps 1e-4,
1e-3 and 1e-2 gave 11.6, 0.55 and 0.31 m and autodiff 464 m; the same array without the
ropes gave 0.0820, 0.0821 and 0.0822 m and autodiff 0.08207 m.

:func:`checked_derivative` therefore takes the autodiff derivative together with central
differences at two relative steps a decade apart and calls the objective *smooth* only
when all three agree within ``rtol``.  A smooth function passes at any pair of small
steps (the central difference's truncation error is :math:`O(h^2)`); a chaotic or noisy
one fails, because its differences change with the step and autodiff follows none of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import numpy as np

__all__ = ["CheckedDerivative", "checked_derivative", "first_order_step"]


@dataclass(frozen=True)
class CheckedDerivative:
    """The derivative of a scalar objective at ``x`` with its check (module doc).

    Attributes:
        x: where it was taken; value: the objective there; derivative: autodiff.
        central: {relative step: central difference}; smooth: all agree within ``rtol``.
        rtol: the agreement asked for; reason: the verdict in words.
    """

    x: float
    value: float
    derivative: float
    central: dict
    smooth: bool
    rtol: float
    reason: str

    def to_dict(self) -> dict:
        return {"x": self.x, "value": self.value, "derivative": self.derivative,
                "central": {f"{h:g}": d for h, d in self.central.items()}, "smooth": self.smooth, "rtol": self.rtol,
                "reason": self.reason}


def checked_derivative(fun, x: float, *, rel_steps=(1e-3, 1e-2), rtol: float = 0.05) -> CheckedDerivative:
    """d fun / d x at ``x`` by ``jax.value_and_grad``, checked against central differences (module doc).

    Args:
        fun: scalar JAX function of one scalar (a simulation and a statistic of its record).
        x: the design point (non-zero: the steps are relative to it).
        rel_steps: two or more relative steps of the central differences, e.g. a decade apart.
        rtol: autodiff and every central difference must agree within this fraction of the largest of them.
    Cost: one reverse-mode gradient and ``2 len(rel_steps)`` evaluations.
    """
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        raise ValueError(f"checked_derivative needs a finite non-zero x (its steps are relative to it), got {x!r}.")
    steps = tuple(float(h) for h in rel_steps)
    if len(steps) < 2 or any(not 0.0 < h < 0.5 for h in steps):
        raise ValueError(f"rel_steps must hold at least two relative steps in (0, 0.5), got {rel_steps!r}: e.g. (1e-3, 1e-2).")
    value, grad = jax.value_and_grad(fun)(x)
    value, grad = float(value), float(grad)
    central = {h: (float(fun(x * (1.0 + h))) - float(fun(x * (1.0 - h)))) / (2.0 * x * h) for h in steps}
    every = [grad, *central.values()]
    finite = all(math.isfinite(v) for v in every + [value])
    scale = max(abs(v) for v in every) if finite else math.inf
    spread = max(every) - min(every) if finite else math.inf
    smooth = finite and spread <= rtol * scale if scale > 0 else finite
    fds = ", ".join(f"{d:.4g} (step {h:g})" for h, d in central.items())
    if smooth:
        reason = f"autodiff {grad:.4g} and central differences {fds} agree within {rtol:g}"
    elif not finite:
        reason = f"not finite: objective {value}, autodiff {grad}, central differences {fds}"
    else:
        reason = (f"autodiff {grad:.4g} and central differences {fds} disagree by {spread / scale:.2g} of the largest: "
                  "the objective is not a smooth function of the parameter at these scales (a chaotic response, such "
                  "as ropes snatching between slack and taut or repeated contacts, or solver noise); do not step along "
                  "this derivative; average the objective over longer records or more seeds, or remove the cause")
    return CheckedDerivative(x, value, grad, central, bool(smooth), float(rtol), reason)


def first_order_step(check: CheckedDerivative, *, target: float, limits=(0.5, 2.0)) -> float | None:
    """The parameter that moves the objective to ``target`` to first order, clipped to ``limits`` times ``x``;
    None when the derivative did not pass its check (or is zero)."""
    if not check.smooth or check.derivative == 0.0:
        return None
    x1 = check.x + (target - check.value) / check.derivative
    lo, hi = sorted((limits[0] * check.x, limits[1] * check.x))
    return float(np.clip(x1, lo, hi))
