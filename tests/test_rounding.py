"""Records rounded to a step (a load cell's resolution): the expected recorded value, the noise under the rounding,
and the bias that least squares on rounded values carries and the expected-value residual removes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import least_squares

from fpvjax.fit._rounding import expected_rounding, rounding_noise

Q = 1e-4  # the synthetic load cell's 0.1 mN


def _expected(x, s, q=Q):
    return np.asarray(expected_rounding(jnp.asarray(x)[None], jnp.array([[q]]), jnp.array([[s]])))[0]


@pytest.mark.parametrize("s", [0.05, 0.2, 0.5, 0.9])
def test_expected_rounding_is_the_mean_recorded_value(s):
    """Against 200 000 noisy roundings per point (Monte Carlo error about 0.5 / sqrt(2e5) ~ 1e-3 steps)."""
    rng = np.random.default_rng(1)
    x = np.linspace(-3 * Q, 3 * Q, 25)
    mc = (Q * np.round((x[None] + rng.normal(0, s * Q, (200_000, 1))) / Q)).mean(axis=0)
    assert np.max(np.abs(_expected(x, s) - mc)) < 4e-3 * Q


def test_expected_rounding_passes_dithered_and_unrounded_channels_and_has_the_boundary_slope():
    x = jnp.array([[0.3e-4, 1.7e-4]])
    assert np.allclose(expected_rounding(x, jnp.array([[0.0]]), jnp.array([[0.1]])), x)  # not rounded
    assert np.allclose(expected_rounding(x, jnp.array([[Q]]), jnp.array([[1.5]])), x)  # dithered: E[y|x] = x
    # at a level boundary the slope is the noise density across it, 1 / (s sqrt(2 pi)) for s << 1
    slope = jax.grad(lambda v: expected_rounding(v[None], jnp.array([[Q]]), jnp.array([[0.1]]))[0].sum())(
        jnp.array([0.5 * Q, 0.0]))
    assert float(slope[0]) == pytest.approx(1 / (0.1 * np.sqrt(2 * np.pi)), rel=1e-6)
    assert abs(float(slope[1])) < 1e-4  # between boundaries a sample says almost nothing (2 phi(5) / s = 3e-5)


@pytest.mark.parametrize("s", [0.1, 0.3, 0.7])
def test_noise_under_the_rounding_is_recovered(s):
    rng = np.random.default_rng(2)
    t = np.linspace(0, 30, 1500)
    x = 3e-4 * np.sin(2 * np.pi * t) + 1.3e-4
    y = Q * np.round((x + rng.normal(0, s * Q, t.size)) / Q)
    assert rounding_noise(y, x, Q) == pytest.approx(s * Q, rel=0.1)


def test_least_squares_on_rounded_values_is_biased_and_the_expected_value_fit_is_not():
    """x = theta f(t) + c rounded with noise 0.1 steps, 20 seeds: least squares on the recorded values misses theta
    by about three of its own scatters, the same sign every time; against the expected recorded value the mean error
    over the seeds is within three of its standard errors."""
    t = np.linspace(0, 60, 6000)
    f = np.sin(2 * np.pi * t / 3.1) + 0.3 * np.sin(2 * np.pi * t / 1.3)
    theta, c, s = 2.37, 0.21, 0.1
    plain, modelled = [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        y = np.round(theta * f + c + rng.normal(0, s, t.size))  # steps of 1
        design = np.stack([f, np.ones_like(f)], 1)
        ls = np.linalg.lstsq(design, y, rcond=None)[0]
        fit = least_squares(lambda p: _expected(p[0] * f + p[1], s, q=1.0) - y, ls)
        plain.append(ls[0] - theta)
        modelled.append(fit.x[0] - theta)
    plain, modelled = np.array(plain), np.array(modelled)
    assert abs(plain.mean()) > 2.0 * plain.std() and np.all(plain > 0), (plain.mean(), plain.std())
    assert abs(modelled.mean()) < 3.0 * modelled.std() / np.sqrt(modelled.size), (modelled.mean(), modelled.std())


def test_rounding_slopes_scale_the_unrounded_residuals_derivative_into_the_rounded_ones():
    """``fpvjax.calibrate._rounding.rounding_slopes``: per residual row, d E[y | x] / d x at the predictions (1 where
    nothing is rounded).  Checked on a calibration problem's own residual without a solve: along any change of the
    simulated channels, the rounded residual's derivative equals the slopes times the unrounded one's, row by row
    (the layout of loss kinds, streams, runs, channels and samples included)."""
    from fpvjax.calibrate import CalibrationProblem
    from fpvjax.calibrate._residuals import predictions, residual_group
    from fpvjax.calibrate._rounding import model_rounding, rounding_slopes
    from fpvjax.io import Run

    rng = np.random.default_rng(4)
    t_motion, t_tension = np.arange(0.0, 3.0, 1 / 120), np.arange(0.0, 3.0, 1 / 50)
    signals = {"body1_surge": lambda t: 0.01 * np.sin(4.0 * t), "rope1_tension": lambda t: 0.02 + 4 * Q * np.sin(4.0 * t + 1),
               "rope2_tension": lambda t: 0.03 + 3 * Q * np.cos(4.0 * t)}
    channels = {}
    for name, f in signals.items():
        t = t_motion if name.startswith("body") else t_tension
        x = f(t) + (0.2 * Q if name.startswith("rope") else 1e-4) * rng.standard_normal(t.size)
        channels[name] = (t, Q * np.round(x / Q) if name.startswith("rope") else x)
    run = Run(channels, {"case": "WR3", "kind": "regular", "wave_height": 0.0624, "wave_period": 1.0})
    problem = CalibrationProblem(run, ["damping.quadratic.surge"], channels=list(signals), loss={"time": 1.0, "statistics": 0.5})
    group = problem.groups[0]
    grid = np.arange(group.runs.grid_n) * group.runs.grid_dt  # the simulation's output grid (static fields)
    sim = jnp.asarray(np.stack([signals[c](grid) for c in group.channels])[None])
    taus = jnp.zeros(1)
    pred = predictions(sim, taus, group)
    as_dict = {problem.labels[0]: {group.channels[c]: (None, np.asarray(pred[s][0, ci])) for s, idx in enumerate(group.streams)
                                   for ci, c in enumerate(idx)}}
    before = problem.groups[0]
    found = model_rounding(problem, as_dict)
    assert sorted(f["channel"] for f in found if f["modelled"]) == ["rope1_tension", "rope2_tension"]
    after = problem.groups[0]
    slopes = rounding_slopes(problem, as_dict)
    direction = jnp.asarray(rng.standard_normal(sim.shape))
    d0 = np.asarray(jax.jvp(lambda x: residual_group(x, taus, before)[0], (sim,), (direction,))[1])
    d1 = np.asarray(jax.jvp(lambda x: residual_group(x, taus, after)[0], (sim,), (direction,))[1])
    assert slopes.shape == d0.shape
    rounded = slopes != 1.0
    assert rounded.sum() > 0 and slopes.min() >= 0.0
    assert np.allclose(d1, slopes * d0, rtol=1e-9, atol=1e-12 * np.abs(d0).max())
    assert not np.allclose(d1, d0, rtol=1e-3)  # the rounding does change the slope (the check is not vacuous)
