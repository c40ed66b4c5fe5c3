r"""Wind and current descriptions (host side) and the wind gust spectra.

Gusts are the along-wind turbulence :math:`u(t)` added to the mean speed :math:`U`, one
random realisation per seed like the irregular waves: :math:`u(t) = \sum_k a_k
\cos(2\pi f_k t + \phi_k)` with :math:`a_k = \sqrt{2 S(f_k)\Delta f_k}`, one frequency per
logarithmic bin at a random position inside it, uniform phases.

* Kaimal (IEC 61400-1 ed. 3, annex B):
  :math:`S(f) = \sigma^2\,\frac{4 L/U}{(1 + 6 f L/U)^{5/3}}` with
  :math:`\sigma = I\,U` and the integral length ``length_scale`` :math:`L` [m].
* NPD / Froya (DNV-RP-C205 (2021) eq. 2.3.4 ff.; Andersen & Lovseth 2006):
  :math:`S(f) = \frac{320\,(U_0/10)^2 (z/10)^{0.45}}{(1 + \tilde f^{\,n})^{5/(3n)}}`,
  :math:`\tilde f = 172 f (z/10)^{2/3}(U_0/10)^{-3/4}`, :math:`n = 0.468`, with :math:`U_0`
  the 1-hour mean speed at 10 m [m/s] and :math:`z` the height [m] (S in m^2/s^2/Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WIND_SPECTRA = ("none", "kaimal", "npd")


def kaimal_spectrum(f, mean_speed: float, sigma: float, length_scale: float):
    """Kaimal one-sided spectrum S(f) [m^2/s^2/Hz] of the along-wind gust at f [Hz]."""
    f = np.asarray(f, dtype=float)
    r = length_scale / mean_speed
    return sigma**2 * 4.0 * r / (1.0 + 6.0 * f * r) ** (5.0 / 3.0)


def npd_spectrum(f, mean_speed: float, height: float = 10.0):
    """NPD (Froya) one-sided spectrum S(f) [m^2/s^2/Hz]; ``mean_speed`` is the 1-hour mean at 10 m [m/s]."""
    f = np.asarray(f, dtype=float)
    n = 0.468
    ft = 172.0 * f * (height / 10.0) ** (2.0 / 3.0) * (mean_speed / 10.0) ** -0.75
    return 320.0 * (mean_speed / 10.0) ** 2 * (height / 10.0) ** 0.45 / (1.0 + ft**n) ** (5.0 / (3.0 * n))


@dataclass(frozen=True)
class Wind:
    """Mean wind plus gusts.

    Attributes:
        speed: mean speed U [m/s] at the panels (NPD: the 1-hour mean at 10 m).
        heading_deg: direction the wind blows towards [deg] (0 = +x, as the waves).
        spectrum: ``"none"`` (steady), ``"kaimal"`` or ``"npd"``.
        turbulence_intensity: sigma / U for Kaimal [-]; length_scale: Kaimal's L [m] (IEC: 8.1 x 42 m).
        height: reference height of the NPD spectrum [m].
        seed: random frequencies and phases of the realisation.
        n_components: gust components; f_min, f_max: band [Hz] (f_min default 1 / duration).
    """

    speed: float
    heading_deg: float = 0.0
    spectrum: str = "none"
    turbulence_intensity: float = 0.1
    length_scale: float = 340.2
    height: float = 10.0
    seed: int = 0
    n_components: int = 200
    f_min: float | None = None
    f_max: float = 1.0

    def __post_init__(self):
        if self.spectrum not in WIND_SPECTRA:
            raise ValueError(f"wind spectrum {self.spectrum!r} is unknown. Suggested solution: use one of {WIND_SPECTRA}.")
        for key in ("speed", "turbulence_intensity", "length_scale", "height", "f_max"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"wind.{key} must be a finite number >= 0, got {v!r}. Suggested solution: a value in SI units.")

    def spectral_density(self, f):
        """The target gust spectrum S(f) [m^2/s^2/Hz] (zeros for a steady wind)."""
        if self.spectrum == "kaimal":
            return kaimal_spectrum(f, self.speed, self.turbulence_intensity * self.speed, self.length_scale)
        if self.spectrum == "npd":
            return npd_spectrum(f, self.speed, self.height)
        return np.zeros_like(np.asarray(f, dtype=float))

    def components(self, duration: float):
        """(frequencies [Hz], amplitudes [m/s], phases [rad]) of the gust realisation (empty for a steady wind)."""
        if self.spectrum == "none" or self.speed == 0:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        f_min = self.f_min if self.f_min is not None else 1.0 / duration
        if not 0 < f_min < self.f_max:
            raise ValueError(f"wind gust band [{f_min}, {self.f_max}] Hz is empty. Suggested solution: f_min < f_max.")
        edges = np.geomspace(f_min, self.f_max, self.n_components + 1)
        rng = np.random.default_rng(self.seed)
        f = edges[:-1] + rng.uniform(0.0, 1.0, self.n_components) * np.diff(edges)
        amp = np.sqrt(2.0 * self.spectral_density(f) * np.diff(edges))
        return f, amp, rng.uniform(0.0, 2.0 * np.pi, self.n_components)


@dataclass(frozen=True)
class Current:
    """A uniform current of ``speed`` [m/s] towards ``heading_deg`` [deg]."""

    speed: float
    heading_deg: float = 0.0

    def __post_init__(self):
        if not (isinstance(self.speed, (int, float)) and math.isfinite(self.speed) and self.speed >= 0):
            raise ValueError(f"current speed must be a finite number >= 0 m/s, got {self.speed!r}.")
