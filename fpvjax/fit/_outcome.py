"""What every optimiser of a fit returns and reports (Levenberg-Marquardt, :mod:`._lm`; calibration's Adam and
L-BFGS, :mod:`fpvjax.calibrate._optimise`): the outcome, the progress bar and log line, the history entries."""

from __future__ import annotations

import logging
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from ..sim import SimulationError

LOG = logging.getLogger("fpvjax.fit")


@dataclass
class Outcome:
    """What an optimiser returns: the optimum, its residuals and Jacobian, the path and the counts."""

    x: np.ndarray
    loss: float
    residuals: np.ndarray | None
    jacobian: np.ndarray | None
    predictions: dict | None
    history: list = field(default_factory=list)
    iterations: int = 0
    counts: dict = field(default_factory=lambda: {"forward": 0, "jacobian": 0, "gradient": 0})
    converged: bool = False
    reason: str = ""
    initial_predictions: dict = field(default_factory=dict)
    criterion: str = ""
    step_se: float = math.nan
    relative_offset: float = math.nan
    stalls: int = 0
    #: the projected Jacobian the optimiser held at the end (exact, or a Broyden update of an earlier one): a
    #: continuing fit's first approximation (``jacobian0`` of :func:`levenberg_marquardt`)
    approximate_jacobian: np.ndarray | None = None


class Progress:
    """A tqdm bar on stderr (``enabled``) and one log line per accepted iteration on the problem's logger."""

    def __init__(self, problem, total: int, enabled: bool, method: str):
        from tqdm import tqdm

        self.problem = problem
        self.log = getattr(problem, "logger", LOG)
        self.bar = tqdm(total=total, desc=f"fit ({method})", file=sys.stderr, disable=not enabled, leave=False)

    def update(self, it: int, loss: float, x) -> None:
        values = self.problem.values(x)
        text = ", ".join(f"{n.split('.')[-2] if n.count('.') > 1 else n}={v:.5g}" for n, v in values.items())
        self.bar.set_postfix_str(f"loss {loss:.6g} {text}", refresh=False)
        self.bar.update(1)
        self.log.info("iteration %d: loss %.8g; %s", it, loss, ", ".join(f"{n} = {v:.6g}" for n, v in values.items()))

    def close(self):
        self.bar.close()


def history_entry(it, loss, x, counts) -> dict:
    return {"iteration": it, "loss": float(loss), "x": np.asarray(x, dtype=float).copy(), **{k: int(v) for k, v in counts.items()}}


def start_failed():
    raise SimulationError("the simulation fails (or is not finite) at the start values. Suggested solution: start from "
                          "physical values (positive masses and stiffnesses), or loosen the solver tolerances.")
