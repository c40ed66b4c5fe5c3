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
