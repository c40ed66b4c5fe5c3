r"""Backward elimination of the base fudge parameters (the workflow's step 5, :mod:`._workflow`).

After an effect is added, each base parameter that is a fudge term with a neutral value
of zero (the ``damping.*`` leaves) is pinned at zero and the rest refitted to convergence;
it is dropped when the held-out error does not rise without it (with no held-out runs:
when the training BIC falls).  A stiffness or a mass is physics, not a fudge term, and
is never eliminated.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass

from ..sim import SimulationError
from ._fit import fit, fit_on, heldout

LOG = logging.getLogger("fpvjax.discover")


@dataclass
class Drop:
    """A base parameter tested for elimination after an accepted addition (see the module doc, step 5)."""

    parameter: str
    after_effect: str
    value_before: float
    heldout_error_before: float
    heldout_error_after: float
    delta_bic: float
    dropped: bool

    def to_dict(self) -> dict:
        return asdict(self)


def neutral_value(param) -> float | None:
    """The unconstrained value at which a base parameter is switched off (zero), or None when it has no neutral
    value (a stiffness or a mass is physics, not a fudge term) and cannot be eliminated."""
    if not param.name.startswith("damping."):
        return None
    if param.bounded:  # a bound at zero on a linear scale is reached at the sigmoid's far end; any other is no zero
        return -40.0 if param.transform == "linear" and param.lower == 0 else None
    if param.transform == "log":
        return math.log(1e-9)  # 1e-9 of its start: zero to every digit that matters, and a vanishing column
    return -param.initial / param.scale


def stays_out(with_heldout: bool, err: float, err_new: float, d_bic: float) -> bool:
    """The elimination's rule: a term is left out when the held-out error does not rise without it (without held-out
    runs, the only judge is the information criterion: the training BIC falls)."""
    return err_new <= err if with_heldout else d_bic < 0


def eliminate(problem, current, held, err, effect: str, *, iterations: int = 6, progress: bool = False, refit=None):
    """Backward elimination after adding ``effect`` (module doc, step 5).

    ``refit(active, x)`` -> a converged fit of entries ``active`` from ``x`` (default: the plain fit, fitted on once);
    the workflow passes one that keeps the chosen effects inside their physical ranges.

    Returns (fit, held-out, error, [Drop, ...]) of the model with the dropped parameters pinned at zero (the inputs
    when nothing is dropped).
    """
    records = []
    for name in problem.base_fit:
        i = problem.names.index(name)
        u0 = neutral_value(problem.params[i])
        if u0 is None or i not in current.active:
            continue
        x = current.x.copy()
        x[i] = u0
        active = [j for j in current.active if j != i]
        value = float(problem.params[i].to_physical(current.x[i]))
        try:
            # Judged converged: the drag coefficient (say) the fudge term had held down needs more than one round
            # to take its place, and a half-finished trial would keep a term the data no longer need.
            trial = (refit(active, x) if refit is not None else
                     fit_on(problem, fit(problem, active, x, max_iterations=iterations, progress=progress), iterations))
            held_new = heldout(problem, trial.x) if held is not None else None
        except SimulationError:
            LOG.info("drop: the model without %s cannot be simulated; kept", name)
            continue
        err_new = held_new.error if held_new is not None else trial.error
        d_bic = trial.bic - current.bic
        keep_out = stays_out(held is not None, err, err_new, d_bic)
        records.append(Drop(name, effect, value, err, err_new, d_bic, bool(keep_out)))
        if keep_out:
            LOG.info("drop: %s (was %.4g) is no longer needed after %s (held-out %.4g -> %.4g, dBIC %.4g)", name, value,
                     effect, err, err_new, d_bic)
            current, held, err = trial, held_new, err_new
        else:
            LOG.info("drop: %s is still needed after %s (held-out %.4g -> %.4g without it)", name, effect, err, err_new)
    return current, held, err, records
