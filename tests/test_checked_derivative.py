"""A design derivative is checked against central differences before a step is taken along it."""

import math

import jax
import jax.numpy as jnp
import pytest

from fpvjax.sweep import checked_derivative, first_order_step


def test_a_smooth_objective_passes_with_its_exact_derivative():
    f = lambda x: x**3 + jnp.sin(x)  # noqa: E731
    c = checked_derivative(f, 1.3)
    assert c.smooth and c.derivative == pytest.approx(3 * 1.3**2 + math.cos(1.3), rel=1e-12)
    for h, d in c.central.items():  # truncation error h^2 x^2 f'''/6 relative: below 1e-4 at h = 1e-2
        assert d == pytest.approx(c.derivative, rel=2e-4), h
    # one step that halves it to first order, inside the limits
    x1 = first_order_step(c, target=0.5 * c.value)
    assert x1 == pytest.approx(1.3 - 0.5 * c.value / c.derivative) and 0.65 <= x1 <= 2.6


def test_a_noisy_objective_is_refused_and_no_step_is_offered():
    """A slope of 1 under fine-scale ripple (what step-sequence noise or a chaotic record does to a statistic):
    autodiff follows the ripple (1 + 100 cos), central differences do not, and their value changes with the step."""
    f = lambda x: x + 1e-3 * jnp.sin(1e5 * x)  # noqa: E731
    c = checked_derivative(f, 1.0)
    assert not c.smooth and "do not step" in c.reason
    assert abs(c.derivative - 1.0) > 10.0  # autodiff: the ripple's slope
    assert c.central[1e-2] == pytest.approx(1.0, abs=0.1)  # the wide difference sees the trend
    assert first_order_step(c, target=0.0) is None


def test_a_chaotic_map_is_refused_where_a_short_horizon_passes():
    """The logistic map at r = 3.9: after 40 iterations the derivative of the state with respect to the start grows
    like e^(0.5 t) and central differences scatter; after 3 iterations the same check passes."""
    def orbit(x0, n):
        def step(x, _):
            return 3.9 * x * (1.0 - x), None
        return jax.lax.scan(step, x0, None, length=n)[0]

    assert checked_derivative(lambda x: orbit(x, 3), 0.3, rel_steps=(1e-5, 1e-4)).smooth
    chaotic = checked_derivative(lambda x: orbit(x, 40), 0.3, rel_steps=(1e-5, 1e-4))
    assert not chaotic.smooth and abs(chaotic.derivative) > 1e5


def test_bad_arguments_say_what_to_pass():
    with pytest.raises(ValueError, match="non-zero x"):
        checked_derivative(lambda x: x, 0.0)
    with pytest.raises(ValueError, match="at least two relative steps"):
        checked_derivative(lambda x: x, 1.0, rel_steps=(1e-3,))
