r"""Records that a sensor rounds to a step: the expected recorded value, and the noise under the rounding.

A load cell that reports in steps :math:`q` records :math:`y = q\,\mathrm{round}((x + e)/q)`
for the true tension :math:`x` and its sensor noise :math:`e \sim N(0, \sigma^2)`.  When
:math:`\sigma` is not small against :math:`q` the rounding is dithered: :math:`y - x` is
zero-mean noise of variance :math:`\sigma^2 + q^2/12` and a least-squares fit of :math:`x`
to :math:`y` is unbiased.  When :math:`\sigma \ll q` (a tension whose spread is a few steps,
with 5 % noise) it is not: :math:`y - x` is a deterministic sawtooth of :math:`x`, the same
in every noise realisation, whose correlation with a parameter's sensitivity biases the fit
by an amount that does not shrink with the record's length (on a 30 s WR3 record, 2-4
standard errors; without the rounding, under one).

The remedy keeps least squares and makes its residual zero-mean again: the model is
compared with the *expected recorded value*

.. math::
    E[y \mid x] = q\Bigl(r + \sum_{j=1}^{J}\bigl[\Phi\bigl(\tfrac{x/q - r - j + 1/2}{s}\bigr)
    - \Phi\bigl(\tfrac{r - j + 1/2 - x/q}{s}\bigr)\bigr]\Bigr),\qquad s = \sigma/q,

:math:`r` the nearest level to :math:`x/q` (any nearby integer gives the same value, so the
choice carries no derivative) and :math:`J` levels either side (the tails beyond are below
:math:`\Phi(-(J - 1/2)/s)`).  It is a smoothed staircase: flat between level boundaries,
where a sample carries no information about :math:`x`, and rising by one step across each
boundary over a width :math:`\sim\sigma`, where it does.  :math:`y - E[y \mid x]` has zero
conditional mean at the true :math:`x`, so the fit is consistent (an M-estimator whose
estimating equation is unbiased), and its sandwich covariance uses the residuals as they are.

The noise under the rounding, :math:`\sigma`, is estimated per channel by maximum likelihood
of the interval-censored record given a model fit (:func:`rounding_noise`):
:math:`\max_\sigma \sum_i \log[\Phi((y_i + q/2 - x_i)/\sigma) - \Phi((y_i - q/2 - x_i)/\sigma)]`.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

#: Levels summed either side of the nearest one: the tails beyond are below Phi(-(J - 1/2)/s) (3e-7 at s = 1).
LEVELS = 5
#: Relative noise s = sigma / q at and above which a channel is treated as dithered (no expected-rounding model):
#: there the staircase's ripple, q exp(-2 pi^2 s^2) / pi, is below 1e-9 of a step.
DITHERED = 1.0


def expected_rounding(x, step, s):
    r"""The expected recorded value :math:`E[y \mid x]` of a record rounded to ``step`` with relative noise ``s``
    (module doc); ``x`` (C, n), ``step`` and ``s`` (C, 1).  Rows with ``step == 0`` or ``s >= DITHERED`` pass
    through unchanged.  Traceable and differentiable in ``x``."""
    on = (step > 0) & (s < DITHERED)
    q = jnp.where(on, step, 1.0)
    w = jnp.where(on, s, 1.0)
    u = x / q
    r = jnp.round(u)  # piecewise constant: no derivative, and the value does not depend on the choice
    j = jnp.arange(1, LEVELS + 1, dtype=x.dtype)
    up = ndtr((u[..., None] - r[..., None] - j + 0.5) / w[..., None])
    down = ndtr((r[..., None] - j + 0.5 - u[..., None]) / w[..., None])
    return jnp.where(on, q * (r + jnp.sum(up - down, axis=-1)), x)


def interval_loglik(y, x, step: float, sigma: float) -> float:
    """Log-likelihood of a record ``y`` rounded to ``step`` given the true values ``x`` and the noise ``sigma``."""
    from scipy.special import log_ndtr

    hi = (y + 0.5 * step - x) / sigma
    lo = (y - 0.5 * step - x) / sigma
    # log(Phi(hi) - Phi(lo)) = log Phi(hi) + log(1 - exp(log Phi(lo) - log Phi(hi))), stable in both tails
    a, b = log_ndtr(hi), log_ndtr(lo)
    flip = lo > 0  # both bounds in the upper tail: the mirror image, Phi(-lo) - Phi(-hi), keeps the digits
    a2, b2 = log_ndtr(-lo), log_ndtr(-hi)
    a, b = np.where(flip, a2, a), np.where(flip, b2, b)
    return float(np.sum(a + np.log1p(-np.exp(np.minimum(b - a, -1e-300)))))


def rounding_noise(y, x, step: float) -> float:
    """Maximum-likelihood noise sigma [units of y] under the rounding of a record ``y`` to ``step``, given model
    values ``x`` at the same samples (module doc).  Searched on log sigma over [1e-3, 10] steps (golden section)."""
    from scipy.optimize import minimize_scalar

    y, x = np.asarray(y, float), np.asarray(x, float)
    if step <= 0 or y.size < 8:
        return math.nan
    res = minimize_scalar(lambda ls: -interval_loglik(y, x, step, step * math.exp(ls)),
                          bounds=(math.log(1e-3), math.log(10.0)), method="bounded", options={"xatol": 1e-3})
    return float(step * math.exp(res.x))
