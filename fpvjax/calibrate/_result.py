"""The result of a calibration: values, uncertainty, path and cost."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


#: The ``restart`` record's ``kept`` in the table's words.
_KEPT = {"first": "first", "restart": "restarted", "scan": "scanned"}


@dataclass
class CalibrationResult:
    """A finished calibration (SI units).

    Attributes:
        parameters: {name: fitted value}; initial: {name: start value}; units: {name: SI unit}.
        std_errors: {name: standard error} (Gauss-Newton sandwich, see :mod:`fpvjax.fit._uncertainty`).
        correlation: (p, p) correlation of the fitted parameters, in the order of ``names``.
        names: fitted parameter names.
        time_offsets, time_offset_std_errors: {run label: offset [s]} (empty when not fitted).
        loss_initial, loss_final: sum of squared residuals at the start and at the optimum.
        loss_history: loss after each iteration (index 0: the start).
        history: per iteration {iteration, loss, parameters, simulations, counts} (simulation-equivalents
            and the counts of forwards, Jacobians and gradients, cumulative).
        iterations: accepted iterations; converged, stop_reason: how it ended; criterion: the stopping rule that
            ended it (``"standard-errors"``: the Gauss-Newton step below ``step_tolerance`` standard errors;
            ``"precision"``: no decrease along the exact Gauss-Newton step at any length; ``"max-iterations"``,
            ``"exact"``, or the gradient methods' rules).
        step_se: the Gauss-Newton step still on offer at the end, its largest entry in white-noise standard
            errors; relative_offset: its length against the noise (Bates & Watts 1981); stalls: stall remedies
            applied (:mod:`fpvjax.fit._lm`).
        uncertainty: how the standard errors were formed and what limits them (:func:`fpvjax.fit.covariance`:
            lag windows, effective sample sizes, quantised channels); bootstrap: a parametric bootstrap's
            standard errors when one was run (:func:`fpvjax.calibrate.bootstrap`); restart: the records' noise floor and the
            first fit's loss; when that stayed far above the floor, the fit restarted from a fit of the channels' means
            and standard deviations, then from scans of each parameter (:mod:`fpvjax.calibrate._restart`): the losses,
            what was tried and which fit was kept.
        n_forward, n_jacobian, n_gradient: problem-level evaluations of each kind (each simulates every run).
        jacobian_cost, gradient_cost: measured cost of one Jacobian / reverse gradient in forward evaluations.
        n_simulations: forward-simulation equivalents of the whole fit (per run, at the measured costs).
        n_runs: runs fitted; method; warnings: identifiability and other warnings; condition_number:
            of the scaled Gauss-Newton Hessian; wall_s: wall time [s] including compilation.
        runs: per run {label, case, channels, window_s, excluded_channels}.
        timings: wall time [s] of every forward / Jacobian / gradient evaluation (the first of each
            kind includes its compilation).
        predictions_initial, predictions_final: {run: {channel: (t, x)}} model values at the
            measured times (for overlays; not in :meth:`to_dict`).
        measured: {run label: the measured Run}; problem: the :class:`CalibrationProblem` (not in :meth:`to_dict`).
    """

    names: list
    parameters: dict
    initial: dict
    units: dict
    std_errors: dict
    correlation: np.ndarray
    time_offsets: dict
    time_offset_std_errors: dict
    loss_initial: float
    loss_final: float
    loss_history: list
    history: list
    iterations: int
    converged: bool
    stop_reason: str
    n_forward: int
    n_jacobian: int
    n_gradient: int
    jacobian_cost: float | None
    gradient_cost: float | None
    n_simulations: float
    n_runs: int
    method: str
    warnings: list
    condition_number: float
    wall_s: float
    runs: list
    losses: tuple = ()
    criterion: str = ""
    step_se: float = math.nan
    relative_offset: float = math.nan
    stalls: int = 0
    uncertainty: dict = field(default_factory=dict)
    bootstrap: dict = field(default_factory=dict)
    restart: dict = field(default_factory=dict)
    predictions_initial: dict = field(default_factory=dict, repr=False)
    predictions_final: dict = field(default_factory=dict, repr=False)
    measured: dict = field(default_factory=dict, repr=False)
    problem: object = field(default=None, repr=False)
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain JSON-able dict (the ``fpvjax calibrate --json`` object)."""
        return {
            "parameters": {n: {"value": _num(self.parameters[n]), "std_error": _num(self.std_errors[n]),
                               "initial": _num(self.initial[n]), "unit": self.units[n]} for n in self.names},
            "loss": {"initial": _num(self.loss_initial), "final": _num(self.loss_final),
                     "kinds": {k: w for k, w in self.losses}, "history": [_num(v) for v in self.loss_history]},
            "iterations": int(self.iterations),
            "simulations": _num(self.n_simulations),
            "simulation_counts": {"runs": self.n_runs, "forward": self.n_forward, "jacobian": self.n_jacobian,
                                  "gradient": self.n_gradient, "jacobian_cost_forwards": _num(self.jacobian_cost or math.nan),
                                  "gradient_cost_forwards": _num(self.gradient_cost or math.nan)},
            "time_offsets_s": {k: {"value": _num(v), "std_error": _num(self.time_offset_std_errors.get(k, math.nan))}
                               for k, v in self.time_offsets.items()},
            "correlation": {"names": list(self.names),
                            "matrix": [[_num(v) for v in row] for row in np.asarray(self.correlation)]},
            "converged": bool(self.converged),
            "stop_reason": self.stop_reason,
            "stopping": {"criterion": self.criterion, "step_standard_errors": _num(self.step_se),
                         "relative_offset": _num(self.relative_offset), "stalls": int(self.stalls)},
            "uncertainty": self.uncertainty,
            "bootstrap": self.bootstrap,
            "restart": self.restart,
            "method": self.method,
            "solver": None if self.problem is None else {"name": self.problem.settings.solver_name,
                                                         "rtol": self.problem.settings.rtol, "atol": self.problem.settings.atol},
            "condition_number": _num(self.condition_number),
            "warnings": list(self.warnings),
            "wall_s": _num(self.wall_s),
            "timings_s": {k: [_num(v) for v in vals] for k, vals in self.timings.items()},
            "runs": self.runs,
            "history": [{"iteration": h["iteration"], "loss": _num(h["loss"]), "simulations": _num(h["simulations"]),
                         "counts": h["counts"], "parameters": {k: _num(v) for k, v in h["parameters"].items()}}
                        for h in self.history],
        }

    def table(self, truth: dict | None = None) -> str:
        """A text table of the fit (with a truth column and errors when ``truth`` is given)."""
        head = f"{'parameter':32s} {'unit':12s} {'initial':>11s} {'fitted':>11s} {'std error':>10s}"
        if truth:
            head += f" {'truth':>11s} {'error':>8s} {'|err|/se':>8s}"
        lines = [head]
        for n in self.names:
            v, se = self.parameters[n], self.std_errors[n]
            line = f"{n:32s} {self.units[n]:12s} {self.initial[n]:11.5g} {v:11.5g} {se:10.3g}"
            if truth and n in truth:
                err = (v - truth[n]) / truth[n] if truth[n] else math.nan
                line += f" {truth[n]:11.5g} {100 * err:7.2f}% {abs(v - truth[n]) / se if se > 0 else math.nan:8.2f}"
            lines.append(line)
        for k, v in self.time_offsets.items():
            lines.append(f"{'time offset ' + k:32s} {'s':12s} {0.0:11.5g} {v:11.5g} {self.time_offset_std_errors.get(k, math.nan):10.3g}")
        if math.isfinite(self.n_simulations):
            cost = (f"{self.n_simulations:.1f} simulation-equivalents over {self.n_runs} run(s) "
                    f"(Jacobian = {self.jacobian_cost or math.nan:.2f} forwards)")
        else:
            cost = f"{self.n_jacobian} Jacobians, {self.n_forward} forwards, {self.n_gradient} gradients over {self.n_runs} run(s)"
        lines.append(f"loss {self.loss_initial:.6g} -> {self.loss_final:.6g} in {self.iterations} iterations; {cost}; {self.wall_s:.1f} s")
        lines.append(f"stopped: {self.stop_reason}" + (f"; final Gauss-Newton step {self.step_se:.3g} standard errors"
                                                       if math.isfinite(self.step_se) and self.criterion != "standard-errors" else "")
                     + (f"; {self.stalls} stall(s) remedied" if self.stalls else ""))
        r = self.restart
        if r.get("tried"):
            lines.append(f"restart: the time fit stopped at {r['first_loss']:.6g}, {r['first_loss'] / r['noise_floor_loss']:.1f} "
                         f"times the records' noise floor ({r['noise_floor_loss']:.3g}); refitted from a fit of the channels' "
                         f"means and standard deviations to {r['restarted_loss']:.6g}"
                         + (f", then from scans of each parameter ({r['scans']['forwards']} forwards)"
                            + (f" to {r['scans']['fit_loss']:.6g}" if "fit_loss" in r["scans"] else ": none lowered the loss")
                            if "scans" in r else "")
                         + f"; kept the {_KEPT[r['kept']]} fit")
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)
