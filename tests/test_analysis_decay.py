"""Free-decay analysis against the linear oscillator and a linear + quadratic ODE."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fpvjax.analysis import decay_analysis, fit_linear_quadratic_damping


def _linear_decay(zeta, period_n, t):
    """Exact free decay of a linear oscillator released from x = 1 at rest."""
    wn = 2 * np.pi / period_n
    wd = wn * math.sqrt(1 - zeta**2)
    return np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


@pytest.mark.parametrize("kind", ["positive", "negative", "both"])
def test_linear_oscillator_exact(kind):
    # Successive peaks one damped period apart with ratio exp(2 pi zeta / sqrt(1 - zeta^2)).
    zeta, period_n = 0.04, 2.0
    t = np.arange(0.0, 40.0, 0.01)
    d = decay_analysis(t, 0.3 * _linear_decay(zeta, period_n, t), kind=kind)
    assert d["period"] == pytest.approx(period_n / math.sqrt(1 - zeta**2), rel=1e-5)
    assert d["undamped_period"] == pytest.approx(period_n, rel=1e-5)
    np.testing.assert_allclose(d["damping_ratio"], zeta, rtol=1e-4)
    assert d["mean_decrement"] == pytest.approx(2 * np.pi * zeta / math.sqrt(1 - zeta**2), rel=1e-4)
    signs = {"positive": [1], "negative": [-1], "both": [-1, 1]}[kind]
    assert sorted(set(np.sign(d["peak_value"]).astype(int))) == signs


def test_equilibrium_offset():
    t = np.arange(0.0, 40.0, 0.01)
    x = 0.25 + 0.1 * _linear_decay(0.03, 1.5, t)
    d = decay_analysis(t, x, equilibrium=0.25)
    np.testing.assert_allclose(d["damping_ratio"], 0.03, rtol=1e-4)


def test_noisy_decay_with_hysteresis():
    # Noise of 0.1 % of the release amplitude crosses zero many times per crossing of the
    # signal; the 5 % hysteresis level keeps one lobe per half cycle. Peak picking on noisy
    # samples biases small peaks up, so zeta comes out ~1 % low: tolerance 3 %.
    zeta, period_n = 0.03, 2.0
    t = np.arange(0.0, 60.0, 0.01)
    x = _linear_decay(zeta, period_n, t) + 0.001 * np.random.default_rng(0).standard_normal(t.size)
    d = decay_analysis(t, x, kind="both", min_amplitude=0.05)
    assert d["period"] == pytest.approx(period_n / math.sqrt(1 - zeta**2), rel=0.005)
    assert d["mean_damping_ratio"] == pytest.approx(zeta, rel=0.03)
    # Peaks alternate in sign, one per half damped period, down to the 5 % level.
    assert np.all(np.diff(np.sign(d["peak_value"])) != 0)
    expected_half_cycles = math.log(1 / 0.05) / (zeta * 2 * np.pi / period_n) / (period_n / 2)
    assert abs(d["peak_value"].size - expected_half_cycles) <= 2


# m x'' + B1 x' + B2 x'|x'| + K x = 0: zeta_1 = 2 % linear, plus 3 % quadratic at 0.5 m.
MASS, STIFFNESS = 10.0, 100.0
B1 = 0.02 * 2 * math.sqrt(STIFFNESS * MASS)
B2 = 0.03 * MASS / (0.5 * 4 / (3 * math.pi))


def _simulate(b1, b2, x0=0.5, n_periods=25):
    period = 2 * math.pi * math.sqrt(MASS / STIFFNESS)

    def rhs(_, y):
        return [y[1], -(b1 * y[1] + b2 * y[1] * abs(y[1]) + STIFFNESS * y[0]) / MASS]

    sol = solve_ivp(rhs, (0.0, n_periods * period), [x0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13,
                    dense_output=True)
    t = np.arange(0.0, n_periods * period, period / 200)
    return t, sol.sol(t)[0], period


@pytest.fixture(scope="module")
def quadratic_decay():
    return _simulate(B1, B2)


@pytest.mark.parametrize("kind", ["positive", "both"])
@pytest.mark.parametrize("known", ["mass", "stiffness", "both"])
def test_recover_linear_and_quadratic_damping(quadratic_decay, kind, known):
    t, x, period = quadratic_decay
    d = decay_analysis(t, x, kind=kind)
    assert d["undamped_period"] == pytest.approx(period, rel=0.02)
    kw = {"mass": {"mass": MASS}, "stiffness": {"stiffness": STIFFNESS},
          "both": {"mass": MASS, "stiffness": STIFFNESS}}[known]
    fit = fit_linear_quadratic_damping(d, **kw)
    assert fit["linear_damping"] == pytest.approx(B1, rel=0.02)
    assert fit["quadratic_damping"] == pytest.approx(B2, rel=0.02)
    assert fit["critical_damping"] == pytest.approx(2 * math.sqrt(STIFFNESS * MASS), rel=0.02)
    # The amplitude-dependent decrement is what separates the two: it nearly halves over the decay.
    assert d["decrement"][0] / d["decrement"][-1] > 1.8


def test_linear_decay_has_no_quadratic_part():
    t, x, _ = _simulate(B1, 0.0)
    fit = fit_linear_quadratic_damping(decay_analysis(t, x), mass=MASS)
    assert fit["linear_damping"] == pytest.approx(B1, rel=0.01)
    # Quadratic damping equivalent at the largest amplitude is < 1 % of the linear one.
    assert abs(8 / (3 * math.pi) * fit["omega_n"] * 0.5 * fit["quadratic_damping"]) < 0.01 * B1


def test_bad_input_messages():
    t = np.arange(0.0, 10.0, 0.01)
    with pytest.raises(ValueError, match="fewer than two same-sign peaks"):
        decay_analysis(t, np.exp(-t))
    with pytest.raises(ValueError, match="kind must be one of"):
        decay_analysis(t, np.cos(t), kind="up")
    with pytest.raises(ValueError, match="mismatched lengths"):
        decay_analysis(t, np.cos(t)[:-2])
    with pytest.raises(ValueError, match="strictly increasing"):
        decay_analysis(np.r_[t[:10], t[5:]], np.cos(np.r_[t[:10], t[5:]]))
    d = decay_analysis(t, _linear_decay(0.05, 1.0, t))
    with pytest.raises(ValueError, match="give mass="):
        fit_linear_quadratic_damping(d)
