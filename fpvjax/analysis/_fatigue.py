r"""Fatigue of connector loads: rainflow damage-equivalent loads and Dirlik's spectral estimate.

Rainflow counting is the ``rainflow`` package's (ASTM E1049-85 four-point method, half
cycles for the residue).  For an S-N curve :math:`N = K S^{-m}` (Miner's rule) the
damage-equivalent load over :math:`N_{eq}` reference cycles is

.. math::
    S_{eq} = \Bigl(\frac{\sum_i n_i S_i^m}{N_{eq}}\Bigr)^{1/m},

so a pure sine of range :math:`2A` counted over as many reference cycles as it has has
:math:`S_{eq} = 2A` for every slope.  Rainflow counting is not differentiable (the cycle
set jumps with the signal); for gradients :func:`dirlik_del` gives the same quantity from
the one-sided spectrum of the load (Dirlik 1985; Halfpenny 1999), a smooth function of the
spectral moments :math:`m_0, m_1, m_2, m_4`.  It is written with plain arithmetic, so it runs
on NumPy arrays and, unchanged, on JAX arrays under ``jax.grad``.
"""

from __future__ import annotations

import math

import numpy as np

from ._stats import _as_signal


def rainflow_cycles(x) -> np.ndarray:
    """Rainflow cycles of a load history: (n, 3) rows of (range, mean, count) with count 1 or 0.5 (``rainflow``)."""
    import rainflow

    x = _as_signal(x, "load", min_size=2)
    rows = [(rng, mean, count) for rng, mean, count, _, _ in rainflow.extract_cycles(x)]
    return np.asarray(rows, dtype=float).reshape(-1, 3)


def damage_equivalent_load(x, *, slope: float = 3.0, reference_cycles: float | None = None) -> float:
    """Damage-equivalent load range :math:`S_{eq}` [unit of x] of a history for S-N slope ``slope``.

    Args:
        x: load history (n,) (e.g. a tension [N]).
        slope: Woehler exponent m (3 for welded steel, 4-5 for bolts, ~9 for synthetic ropes).
        reference_cycles: N_eq; default the number of full cycles counted (the sum of the counts),
            i.e. the constant-range history of the same length and damage.
    """
    if not (isinstance(slope, (int, float)) and slope > 0):
        raise ValueError(f"slope must be a positive S-N exponent, got {slope!r}. Suggested solution: e.g. 3.0 for steel.")
    cyc = rainflow_cycles(x)
    if cyc.size == 0:
        return 0.0
    n_eq = float(np.sum(cyc[:, 2])) if reference_cycles is None else float(reference_cycles)
    if not n_eq > 0:
        raise ValueError(f"reference_cycles must be > 0, got {reference_cycles!r}.")
    return float((np.sum(cyc[:, 2] * cyc[:, 0] ** slope) / n_eq) ** (1.0 / slope))


def spectral_moments(frequency, density, orders=(0, 1, 2, 4)):
    r"""Moments :math:`m_k = \sum_j (2\pi f_j)^k S_j \Delta f` of a one-sided spectrum on a uniform grid
    (f [Hz], S [unit^2/Hz]; moments in rad/s powers).  Plain arithmetic: NumPy or JAX arrays."""
    df = frequency[1] - frequency[0]
    w = 2.0 * math.pi * frequency
    return tuple((w**k * density).sum() * df for k in orders)


def dirlik_del(m0, m1, m2, m4, *, slope: float = 3.0, duration, reference_cycles):
    r"""Dirlik's damage-equivalent load range from spectral moments (angular-frequency moments).

    With :math:`x_m = \frac{m_1}{m_0}\sqrt{m_2/m_4}`, :math:`\gamma = m_2/\sqrt{m_0 m_4}`,
    :math:`D_1 = 2(x_m - \gamma^2)/(1+\gamma^2)`, :math:`R = (\gamma - x_m - D_1^2)/(1 - \gamma - D_1 + D_1^2)`,
    :math:`D_2 = (1 - \gamma - D_1 + D_1^2)/(1 - R)`, :math:`D_3 = 1 - D_1 - D_2`,
    :math:`Q = 1.25(\gamma - D_3 - D_2 R)/D_1`, the expected m-th power of the rainflow range is

    .. math::
        E[S^m] = (2\sqrt{m_0})^m \bigl[D_1 Q^m \Gamma(1+m) + \sqrt2^m\,\Gamma(1+m/2)(D_2 |R|^m + D_3)\bigr],

    the peak rate :math:`\nu_p = \sqrt{m_4/m_2}/(2\pi)`, and
    :math:`S_{eq} = (\nu_p T E[S^m] / N_{eq})^{1/m}`.

    Args:
        m0, m1, m2, m4: moments of the one-sided spectrum over angular frequency.
        slope: S-N exponent m (a Python float: the Gamma functions are constants).
        duration: T [s]; reference_cycles: N_eq.
    """
    xm = m1 / m0 * (m2 / m4) ** 0.5
    gam = m2 / (m0 * m4) ** 0.5
    d1 = 2.0 * (xm - gam**2) / (1.0 + gam**2)
    r = (gam - xm - d1**2) / (1.0 - gam - d1 + d1**2)
    d2 = (1.0 - gam - d1 + d1**2) / (1.0 - r)
    d3 = 1.0 - d1 - d2
    q = 1.25 * (gam - d3 - d2 * r) / d1
    m = float(slope)
    es = (2.0 * m0**0.5) ** m * (d1 * q**m * math.gamma(1.0 + m)
                                 + 2.0 ** (0.5 * m) * math.gamma(1.0 + 0.5 * m) * (d2 * (r * r) ** (0.5 * m) + d3))
    peaks_per_s = (m4 / m2) ** 0.5 / (2.0 * math.pi)
    return (peaks_per_s * duration * es / reference_cycles) ** (1.0 / m)


def periodogram(x, dt: float):
    """One-sided periodogram (f [Hz], S [unit^2/Hz]) of a record with a Hann taper, mean removed.

    Written with the array's own ``fft`` namespace, so it is NumPy for NumPy input and JAX
    (differentiable) for JAX input."""
    xp = _namespace(x)
    n = x.shape[0]
    taper = 0.5 - 0.5 * xp.cos(2.0 * math.pi * xp.arange(n) / n)
    y = (x - x.mean()) * taper
    spec = xp.fft.rfft(y)
    power = (spec.real**2 + spec.imag**2) * (2.0 * dt / (n * (taper**2).mean()))
    return xp.fft.rfftfreq(n, dt), power


def _namespace(x):
    if type(x).__module__.startswith("jax"):
        import jax.numpy as jnp

        return jnp
    return np


def contact_events(force, *, threshold: float = 0.0) -> int:
    """Number of contacts in a fender force record: rises from at most ``threshold`` to above it [N]."""
    f = _as_signal(force, "force", min_size=1)
    on = f > threshold
    return int(on[0]) + int(np.count_nonzero(on[1:] & ~on[:-1]))
