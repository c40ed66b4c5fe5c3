"""The statistics-first restart of a time fit that stops far above the records' noise (``fpvjax.calibrate._restart``):
the noise floor it compares with, when it runs, and which fit it keeps.  The whole path on a run whose time loss
has a second basin is the slow test ``test_calibrate_uncertainty.py::test_fit_from_the_defaults_reaches_the_fit_from_
the_truth[irregular-20s]``."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fpvjax.calibrate import _restart
from fpvjax.calibrate._noise import channel_noises, difference_noise, noise_floor_loss, periodic_noise
from fpvjax.fit import FitParameter
from fpvjax.fit import Outcome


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


def _snatching(seed, sigma=0.05, period=1.55, rate=50.0, duration=9.3, doubled=True):
    """A period-doubled snatching tension sampled at ``rate``: smooth swell, then a sharp spike every other wave
    (every wave when not ``doubled``), with ringing after it, a slow start-up transient and white noise of ``sigma``."""
    rng = np.random.default_rng(seed)
    t = 10.7 + np.arange(int(duration * rate)) / rate
    w = 2 * np.pi / period
    phase = (t / period) % (2.0 if doubled else 1.0)
    spike = np.exp(-((phase - 0.3) / 0.02) ** 2) * 3.0
    ring = np.where(phase > 0.3, np.exp(-(phase - 0.3) * 2) * np.sin(2 * np.pi * 23.0 * (phase - 0.3) * period), 0.0)
    clean = 1.0 + 0.4 * np.sin(w * t) + spike + ring + 0.3 * np.exp(-(t - 10.7) / 4.0)
    return t, clean, clean + rng.normal(0.0, sigma, t.size)


def test_periodic_noise_sees_through_snatches_that_third_differences_count_as_noise():
    """A regular wave's snatching rope: third differences take the spikes and ringing for noise (an upper bound
    several times the truth); the k T-periodic fit recovers the noise within 12 % (the response repeats every
    second wave), on period-doubled and plain records and over seeds; a clean record leaves almost nothing."""
    for seed in range(4):
        for doubled in (True, False):
            t, clean, y = _snatching(seed, doubled=doubled)
            assert difference_noise(y) > 3 * 0.05
            assert periodic_noise(t, y, 1.55) == pytest.approx(0.05, rel=0.12), (seed, doubled)
            # period doubling is why the subharmonics are tried: with T alone the spikes are not periodic
            if doubled:
                assert periodic_noise(t, y, 1.55, subharmonics=(1,)) > 3 * 0.05
    t, clean, _ = _snatching(0)
    assert periodic_noise(t, clean, 1.55) < 5e-3
    assert math.isnan(periodic_noise(t[:40], clean[:40], 1.55))  # too short for any period: no estimate


def test_channel_noise_takes_the_tighter_bound_on_regular_runs_only():
    t, _, y = _snatching(1)
    prep = SimpleNamespace(channels=("rope",), t={"rope": t}, y={"rope": y}, mask={"rope": np.ones(t.size, bool)},
                           case=SimpleNamespace(kind="regular", wave_period=1.55))
    assert channel_noises(prep)["rope"] == pytest.approx(periodic_noise(t, y, 1.55))
    prep.case = SimpleNamespace(kind="irregular", wave_period=1.55)  # no period to fold on
    assert channel_noises(prep)["rope"] == pytest.approx(difference_noise(y))


def _outcome(x, loss, iterations=3, forward=2, jacobian=4):
    return Outcome(x=np.asarray(x, float), loss=loss, residuals=None, jacobian=None, predictions={},
                   history=[{"iteration": 0, "loss": 10 * loss, "x": np.asarray(x, float), "forward": 0, "jacobian": 1,
                             "gradient": 0}],
                   iterations=iterations, counts={"forward": forward, "jacobian": jacobian, "gradient": 0},
                   converged=True, reason="stub")


class _Problem(SimpleNamespace):
    """The parts of a CalibrationProblem the restart reads: names, parameters, x0, losses, rounding state, a loss and
    its profiled forward (the offsets returned as given)."""

    def loss(self, x, count=True):
        return self.loss_at(np.asarray(x))

    def values(self, x):
        return {p.name: float(p.to_physical(np.asarray(x)[k])) for k, p in enumerate(self.parameters)}

    def profiled_forward(self, x, count=True):
        self.forwards = getattr(self, "forwards", 0) + 1
        return np.asarray(x, float), np.array([math.sqrt(self.loss_at(np.asarray(x)))]), {}, True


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

    problem = _Problem(names=["k"], parameters=[FitParameter("k", "N/m", 1.0)], x0=np.array([0.0, 0.0, 0.0]),
                       losses=(("time", 1.0),), groups=[], rounding=[], loss_at=lambda x: 0.07 if x[0] > 1.5 else refit_loss)
    return problem, refit, calls


def test_a_fit_near_the_noise_floor_is_not_restarted(monkeypatch):
    problem, refit, calls = _stub(monkeypatch, floor=0.002, stats_x=[1.0, 0.0, 0.0], refit_loss=0.0022)
    first = _outcome([2.0, 0.01, -0.01], 0.0025)  # 1.25 floors: within RESTART_RATIO
    kept, record = _restart.statistics_restart(None, ["k"], {}, problem, first, "lm", {}, False, refit)
    assert kept is first and calls["stats"] == 0 and not calls["refit"]
    assert record["tried"] == [] and record["kept"] == "first" and record["noise_floor_loss"] == 0.002
    assert _restart.far_above_the_floor(record) is None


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
    # still far above the floor: every fitted parameter scanned (nothing lower, so no third fit), and a warning
    n_scan = len(_restart.SCAN_FACTORS)
    assert record["tried"] == ["statistics", "scans"] and record["scans"]["forwards"] == n_scan == problem.forwards
    assert record["scans"]["moves"] == [] and len(calls["refit"]) == 1 and kept.counts["forward"] == 6 + n_scan
    warning = _restart.far_above_the_floor(record)
    assert "35.3 times the records' noise floor" in warning and "statistics and scans restarts" in warning


def test_scans_find_a_narrow_well_and_the_fit_from_there_is_kept(monkeypatch):
    """A loss with a well 5 % wide at 0.78 times the first fit's value, which neither the first fit nor the statistics
    restart reached: the scan lands in it, the time fit from there is kept, and the path and costs add up."""
    problem, refit, calls = _stub(monkeypatch, floor=0.002, stats_x=[1.2, 0.0, 0.0], refit_loss=0.09)
    par = problem.parameters[0]
    first = _outcome([par.unconstrained(150.0), 0.01, -0.01], 0.0706, iterations=3)
    well = par.unconstrained(0.78 * 150.0)
    problem.loss_at = lambda x: 0.0021 if abs(x[0] - well) < 0.025 else 0.0706

    def refit_into_the_well(x0):
        calls["refit"].append(np.asarray(x0))
        inside = abs(x0[0] - well) < 0.025
        return _outcome([well, 0.0, 0.0] if inside else x0, 0.0021 if inside else 0.09, iterations=4 if inside else 2)

    kept, record = _restart.statistics_restart(None, ["k"], {}, problem, first, "lm", {}, False, refit_into_the_well)
    assert record["kept"] == "scan" and record["final_loss"] == pytest.approx(0.0021)
    assert record["scans"]["moves"] == [{"parameter": "k", "factor": 0.78, "loss": pytest.approx(0.0021)}]
    # the third fit starts at the scanned value with the offsets back at 0
    np.testing.assert_allclose(calls["refit"][1], [par.unconstrained(0.78 * 150.0), 0.0, 0.0])
    assert kept.loss == pytest.approx(0.0021) and kept.iterations == 3 + 5 + 2 + 4
    n_scan = len(_restart.SCAN_FACTORS)
    assert kept.counts == {"forward": 4 * 2 + n_scan, "jacobian": 4 * 4, "gradient": 0}
    assert kept.history[0]["loss"] == pytest.approx(0.706)  # the path starts at the user's start
    assert kept.history[-1]["jacobian"] == 12 + 1 and kept.history[-1]["iteration"] == 3 + 5 + 2  # its entry: 1 Jacobian
    assert _restart.far_above_the_floor(record) is None


def test_only_time_fits_that_calibrate_built_are_restarted():
    time_only = SimpleNamespace(losses=(("time", 1.0),))
    assert _restart.restart_allowed(time_only, "lm", built_here=True)
    assert not _restart.restart_allowed(time_only, "lm", built_here=False)  # a given problem: no runs to rebuild from
    assert not _restart.restart_allowed(time_only, "adam", built_here=True)
    assert not _restart.restart_allowed(SimpleNamespace(losses=(("time", 1.0), ("spectral", 0.5))), "lm", built_here=True)
    assert math.isfinite(_restart.RESTART_RATIO) and _restart.RESTART_RATIO > 1
