r"""Wave spectra (one-sided, in angular frequency, :math:`\int S\,d\omega = m_0 = H_s^2/16`)."""

from __future__ import annotations

import numpy as np


def pierson_moskowitz(omega, hs: float, tp: float):
    r"""Pierson-Moskowitz spectrum [m^2 s/rad] (DNV-RP-C205, eq. 3.5.5.1):
    :math:`S(\omega) = \frac{5}{16} H_s^2 \omega_p^4 \omega^{-5} \exp(-\frac54 (\omega/\omega_p)^{-4})`."""
    omega = np.asarray(omega, dtype=float)
    wp = 2.0 * np.pi / tp
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = 5.0 / 16.0 * hs**2 * wp**4 * omega**-5 * np.exp(-1.25 * (omega / wp) ** -4)
    return np.where(omega > 0, s, 0.0)


def jonswap(omega, hs: float, tp: float, gamma: float = 3.3, sigma_a: float = 0.07, sigma_b: float = 0.09):
    r"""JONSWAP spectrum with the DNV normalisation (DNV-RP-C205, eq. 3.5.5.4):
    :math:`S_J = A_\gamma S_{PM}\,\gamma^{\exp(-(\omega-\omega_p)^2/(2\sigma^2\omega_p^2))}`,
    :math:`A_\gamma = 1 - 0.287\ln\gamma`, :math:`\sigma = \sigma_a` for
    :math:`\omega\le\omega_p` else :math:`\sigma_b`.  The normalisation is
    approximate (about 1 % on :math:`m_0` for 1 <= gamma <= 7); use
    :func:`scale_to_hs` for an exact :math:`H_s`."""
    if not 1.0 <= gamma <= 20.0:
        raise ValueError(f"JONSWAP gamma = {gamma} is outside 1 to 20. Suggested solution: use 1 (Pierson-Moskowitz) to 7.")
    omega = np.asarray(omega, dtype=float)
    wp = 2.0 * np.pi / tp
    sigma = np.where(omega <= wp, sigma_a, sigma_b)
    peak = gamma ** np.exp(-((omega - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    return (1.0 - 0.287 * np.log(gamma)) * pierson_moskowitz(omega, hs, tp) * peak


def spectral_moment(omega, s, n: int = 0) -> float:
    """:math:`m_n = \\int \\omega^n S(\\omega) d\\omega` (trapezoidal)."""
    omega = np.asarray(omega, dtype=float)
    y = omega**n * np.asarray(s)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(omega)))
