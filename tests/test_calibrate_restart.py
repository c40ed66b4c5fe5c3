"""The statistics-first restart of a time fit that stops far above the records' noise (``fpvjax.calibrate._restart``):
the noise floor it compares with, when it runs, and which fit it keeps.  The whole path on a run whose time loss
has a second basin is the slow test ``test_calibrate_uncertainty.py::test_fit_from_the_defaults_reaches_the_fit_from_
the_truth[irregular-20s]``."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fpvjax.calibrate import _restart
from fpvjax.calibrate._noise import difference_noise, noise_floor_loss
from fpvjax.fit._lm import Outcome


def _prep(label, sigmas, scales, weights, n=4000, seed=0):
    """A prepared run whose channels are a smooth signal plus white noise of known sigma."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 20.0, n)
    names = [f"c{i}" for i in range(len(sigmas))]
    y = {c: 0.3 * np.sin(2 * np.pi * 0.8 * t + i) * scales[i] + rng.normal(0.0, sigmas[i], n)
         for i, c in enumerate(names)}
    return SimpleNamespace(label=label, channels=names, y=y, mask={c: np.ones(n, bool) for c in names},
                           scale=dict(zip(names, scales)), weight=dict(zip(names, weights)))


def test_noise_floor_is_the_loss_of_the_noise_alone():
    """sum (w / W) (sigma / scale)^2 over runs and channels, from the records' third differences."""
    preps = [_prep("a", [0.01, 2e-4], [0.1, 1e-3], [1.0, 2.0], seed=1), _prep("b", [0.02], [0.1], [1.0], seed=2)]
    problem = SimpleNamespace(preps=preps, _total_weight=4.0)
    expected = (1.0 / 4 * (0.01 / 0.1) ** 2 + 2.0 / 4 * (2e-4 / 1e-3) ** 2 + 1.0 / 4 * (0.02 / 0.1) ** 2)
    assert noise_floor_loss(problem) == pytest.approx(expected, rel=0.05)
    assert difference_noise(preps[0].y["c0"]) == pytest.approx(0.01, rel=0.05)


def _outcome(x, loss, iterations=3, forward=2, jacobian=4):
    return Outcome(x=np.asarray(x, float), loss=loss, residuals=None, jacobian=None, predictions={},
                   history=[{"iteration": 0, "loss": 10 * loss, "x": np.asarray(x, float), "forward": 0, "jacobian": 1,
                             "gradient": 0}],
                   iterations=iterations, counts={"forward": forward, "jacobian": jacobian, "gradient": 0},
                   converged=True, reason="stub")


class _Problem(SimpleNamespace):
    """The parts of a CalibrationProblem the restart reads: names, x0, losses, rounding state and a loss."""

    def loss(self, x, count=True):
        return self.loss_at(np.asarray(x))


def _stub(monkeypatch, floor, stats_x, refit_loss):
    calls = {"stats": 0, "refit": []}

    class Stats:
        def __init__(self, runs, fit, **kw):
            assert kw["loss"] == "statistics"
            self.x0 = np.zeros(3)

        def values(self, x):
            return {"k": float(x[0])}

    def optimise(problem, method, x0, progress=False, **options):
        calls["stats"] += 1
        return _outcome(stats_x, 1e-6, iterations=5)

    monkeypatch.setattr("fpvjax.calibrate._problem.CalibrationProblem", Stats)
    monkeypatch.setattr("fpvjax.calibrate._optimise.optimise", optimise)
    monkeypatch.setattr(_restart, "noise_floor_loss", lambda problem: floor)

    def refit(x0):
        calls["refit"].append(np.asarray(x0))
        return _outcome(x0, refit_loss, iterations=2)

    problem = _Problem(names=["k"], x0=np.array([0.0, 0.0, 0.0]), losses=(("time", 1.0),), groups=[], rounding=[],
                       loss_at=lambda x: 0.07 if x[0] > 1.5 else refit_loss)
    return problem, refit, calls


def test_a_fit_near_the_noise_floor_is_not_restarted(monkeypatch):
    problem, refit, calls = _stub(monkeypatch, floor=0.002, stats_x=[1.0, 0.0, 0.0], refit_loss=0.0022)
    first = _outcome([2.0, 0.01, -0.01], 0.0025)  # 1.25 floors: within RESTART_RATIO
    kept, record = _restart.statistics_restart(None, ["k"], {}, problem, first, "lm", {}, False, refit)
    assert kept is first and record == {} and calls["stats"] == 0 and not calls["refit"]


def test_a_fit_far_above_the_floor_restarts_from_the_statistics_fit_and_keeps_the_better(monkeypatch):
    problem, refit, calls = _stub(monkeypatch, floor=0.002, stats_x=[1.2, 0.5, 0.5], refit_loss=0.0022)
    first = _outcome([2.0, 0.01, -0.01], 0.0706)  # 35 floors: a second basin
    kept, record = _restart.statistics_restart(None, ["k"], {}, problem, first, "lm", {}, False, refit)
    assert calls["stats"] == 1
    # the time fit restarts at the statistics fit's parameters with the run offsets back at 0
    np.testing.assert_array_equal(calls["refit"][0], [1.2, 0.0, 0.0])
    assert record["kept"] == "restart" and record["restarted_loss"] == pytest.approx(0.0022)
    assert record["first_loss_same_residual"] == pytest.approx(0.07) and record["statistics_values"] == {"k": 1.2}
    assert kept.loss == pytest.approx(0.0022) and kept.iterations == 3 + 5 + 2
    assert kept.counts == {"forward": 2 + 2 + 2, "jacobian": 4 + 4 + 4, "gradient": 0}
    assert kept.history[0]["loss"] == pytest.approx(0.706)  # the path starts at the user's start


def test_a_restart_that_does_no_better_is_discarded(monkeypatch):
    problem, refit, calls = _stub(monkeypatch, floor=0.002, stats_x=[1.2, 0.0, 0.0], refit_loss=0.09)
    problem.loss_at = lambda x: 0.0706
    first = _outcome([2.0, 0.01, -0.01], 0.0706)
    kept, record = _restart.statistics_restart(None, ["k"], {}, problem, first, "lm", {}, False, refit)
    assert record["kept"] == "first" and kept.loss == pytest.approx(0.0706)
    np.testing.assert_array_equal(kept.x, first.x)
    assert kept.counts["jacobian"] == 12  # the restart's cost is still counted


def test_only_time_fits_that_calibrate_built_are_restarted():
    time_only = SimpleNamespace(losses=(("time", 1.0),))
    assert _restart.restart_allowed(time_only, "lm", built_here=True)
    assert not _restart.restart_allowed(time_only, "lm", built_here=False)  # a given problem: no runs to rebuild from
    assert not _restart.restart_allowed(time_only, "adam", built_here=True)
    assert not _restart.restart_allowed(SimpleNamespace(losses=(("time", 1.0), ("spectral", 0.5))), "lm", built_here=True)
    assert math.isfinite(_restart.RESTART_RATIO) and _restart.RESTART_RATIO > 1
