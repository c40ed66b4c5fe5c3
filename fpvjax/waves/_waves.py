"""Wave descriptions (host side) and their first-order loads on the floats.

Convention (``fpvjax.hydro._convention``): the incident elevation at the array
origin is :math:`\\eta(t) = \\Re(\\hat\\eta e^{i\\omega t})`, and at (x, y)
:math:`\\Re(\\hat\\eta e^{i(\\omega t - k(x\\cos\\beta + y\\sin\\beta))})`; the force
on the floats is :math:`\\Re(\\hat\\eta X(\\omega) e^{i\\omega t})` with X the
database's excitation per unit amplitude.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .._text import plain_text
from ..hydro import HydroDatabase, wavenumber
from ..model._excitation import HarmonicLoad, SampledLoad
from ..model._excitation import ramp as ramp_fn
from ._spectra import jonswap, pierson_moskowitz, spectral_moment

LOG = logging.getLogger(__name__)

BREAKING_STEEPNESS = 1.0 / 7.0


class WaveError(ValueError):
    """A wave that cannot be used with this database or this simulation."""


@dataclass(frozen=True)
class RegularWave:
    """Airy wave of height ``height`` [m] (crest to trough) and period ``period`` [s].

    ``ramp_duration`` [s] defaults to three periods; ``phase`` [rad] shifts the crest.
    """

    height: float
    period: float
    heading_deg: float = 0.0
    ramp_duration: float | None = None
    phase: float = 0.0


@dataclass(frozen=True)
class IrregularWave:
    """A random sea from a JONSWAP (``gamma``) or Pierson-Moskowitz (``spectrum="pm"``) spectrum.

    Frequencies: ``n_components`` equal bins over the band, each component at a
    random frequency inside its bin (seeded), so the realisation has no repeat
    period; phases uniform on [0, 2 pi).  ``ramp_duration`` defaults to two peak periods.
    """

    hs: float
    tp: float
    gamma: float = 3.3
    spectrum: str = "jonswap"
    heading_deg: float = 0.0
    seed: int = 0
    n_components: int = 256
    ramp_duration: float | None = None

    def density(self, omega):
        if self.spectrum == "jonswap":
            return jonswap(omega, self.hs, self.tp, self.gamma)
        if self.spectrum == "pm":
            return pierson_moskowitz(omega, self.hs, self.tp)
        raise WaveError(f"spectrum {self.spectrum!r} is unknown. Suggested solution: use 'jonswap' or 'pm'.")


@dataclass(frozen=True)
class MeasuredWave:
    """A measured elevation history ``eta`` [m] at times ``t`` [s] (uniform) at the probe ``probe_xy`` [m]."""

    t: np.ndarray
    eta: np.ndarray
    probe_xy: tuple[float, float] = (0.0, 0.0)
    heading_deg: float = 0.0
    ramp_duration: float = 0.0


def check_steepness(height: float, period: float, water_depth: float, g: float = 9.81) -> None:
    k = float(wavenumber(2 * np.pi / period, water_depth, g))
    steep = height * k / (2 * np.pi)
    if steep > BREAKING_STEEPNESS:
        raise WaveError(
            f"wave H = {height} m, T = {period} s has steepness H/lambda = {steep:.3f} > 1/7: it would break. "
            f"Suggested solution: lower the height below {BREAKING_STEEPNESS * 2 * np.pi / k:.4g} m or lengthen the period."
        )


def _check_positive(**kw):
    for k, v in kw.items():
        if not (np.isfinite(v) and v > 0):
            raise WaveError(f"wave {k} must be a positive number, got {plain_text(v)}.")


_DRIFT_DOFS = (0, 1, 5)  # the database's drift coefficients are surge, sway, yaw


def drift_coefficients(db: HydroDatabase, omega, heading_deg: float) -> np.ndarray:
    """Mean drift per unit amplitude squared mapped onto the DOF vector: (n_omega, 6 nb) [N/m^2, N m/m^2]."""
    if db.mean_drift is None:
        raise WaveError("this hydrodynamic database has no drift coefficients. Suggested solution: rebuild it with drift=True.")
    ih = db.heading_index(heading_deg)
    d = db.interp("mean_drift", omega)[:, ih]  # (nw, nb, 3)
    out = np.zeros((d.shape[0], db.n_bodies, 6))
    out[:, :, list(_DRIFT_DOFS)] = d
    return out.reshape(d.shape[0], -1)


def regular_load(wave: RegularWave, db: HydroDatabase, drift: bool = False) -> HarmonicLoad:
    """First-order load of a regular wave; with ``drift`` also its constant mean drift a^2 D(omega)
    (as an omega = 0 harmonic, under the same start-up ramp)."""
    _check_positive(height=wave.height, period=wave.period)
    check_steepness(wave.height, wave.period, db.water_depth, db.g)
    w = 2 * np.pi / wave.period
    eta = 0.5 * wave.height * np.exp(1j * wave.phase)
    f = eta * db.excitation_at(w, wave.heading_deg)[0]
    ramp = 3.0 * wave.period if wave.ramp_duration is None else wave.ramp_duration
    omega, f_re, f_im, e_re, e_im = [w], [f.real], [f.imag], [eta.real], [eta.imag]
    if drift:
        mean = abs(eta) ** 2 * drift_coefficients(db, w, wave.heading_deg)[0]
        omega, f_re, f_im, e_re, e_im = omega + [0.0], f_re + [mean], f_im + [np.zeros_like(mean)], e_re + [0.0], e_im + [0.0]
    return HarmonicLoad(
        omega=jnp.asarray(omega), force_re=jnp.asarray(np.array(f_re)), force_im=jnp.asarray(np.array(f_im)),
        eta_re=jnp.asarray(e_re), eta_im=jnp.asarray(e_im), ramp_duration=jnp.asarray(float(ramp)),
    )


def irregular_components(wave: IrregularWave, db: HydroDatabase):
    """Component frequencies [rad/s], complex elevation amplitudes [m] at the origin, and lost energy fraction."""
    _check_positive(hs=wave.hs, tp=wave.tp)
    wp = 2 * np.pi / wave.tp
    lo, hi = max(db.omega[0], 0.3 * wp), min(db.omega[-1], 5.0 * wp)
    if lo >= hi:
        raise WaveError(f"Tp = {wave.tp} s puts the spectrum outside the database band. Suggested solution: widen the database.")
    full = np.linspace(0.05 * wp, 10 * wp, 20000)
    edges = np.linspace(lo, hi, wave.n_components + 1)
    rng = np.random.default_rng(wave.seed)
    omega = edges[:-1] + rng.uniform(0.0, 1.0, wave.n_components) * np.diff(edges)
    amp = np.sqrt(2.0 * wave.density(omega) * np.diff(edges))
    phase = rng.uniform(0.0, 2 * np.pi, wave.n_components)
    m0_full = spectral_moment(full, wave.density(full))
    band = np.linspace(lo, hi, 4000)
    lost = 1.0 - spectral_moment(band, wave.density(band)) / m0_full
    if lost > 0.01:
        LOG.warning("%.1f %% of the sea's energy lies outside the database band %.3g-%.3g rad/s and is left out", 100 * lost, lo, hi)
    return omega, amp * np.exp(1j * phase), lost


def newman_drift(t, omega, eta_c, coefficients):
    r"""Slowly varying drift force by Newman's approximation, (nt, n) [N].

    With per-component amplitudes :math:`a_i e^{i\epsilon_i}` and drift coefficients
    :math:`D_i` (per unit amplitude squared),
    :math:`F(t) = 2\,\Big(\sum_i a_i\,\mathrm{sgn}(D_i)\sqrt{|D_i|}\cos(\omega_i t+\epsilon_i)\Big)
    \Big(\sum_i a_i\sqrt{|D_i|}\cos(\omega_i t+\epsilon_i)\Big)`, which is Newman's
    :math:`2(\sum_i a_i\sqrt{D_i}\cos(\cdot))^2` where D keeps one sign and whose mean is
    :math:`\sum_i a_i^2 D_i` in any case.
    """
    root = np.sqrt(np.abs(coefficients))  # (nc, n)
    e = np.cos(np.outer(t, omega) + np.angle(eta_c)[None, :]) * np.abs(eta_c)[None, :]  # (nt, nc)
    return 2.0 * (e @ (np.sign(coefficients) * root)) * (e @ root)


def irregular_load(wave: IrregularWave, db: HydroDatabase, duration: float, dt: float | None = None,
                   drift: bool = False) -> SampledLoad:
    omega, eta_c, _ = irregular_components(wave, db)
    x = db.excitation_at(omega, wave.heading_deg)  # (nc, n)
    dt = dt or min(0.005, 2 * np.pi / omega.max() / 20)
    t = np.arange(0.0, duration + 2 * dt, dt)
    ramp = 2.0 * wave.tp if wave.ramp_duration is None else wave.ramp_duration
    r = np.asarray(ramp_fn(jnp.asarray(t), ramp))
    e = np.exp(1j * np.outer(t, omega))  # (nt, nc)
    force = (e @ (eta_c[:, None] * x)).real * r[:, None]
    if drift:
        force = force + newman_drift(t, omega, eta_c, drift_coefficients(db, omega, wave.heading_deg)) * (r**2)[:, None]
    eta = (e @ eta_c).real * r
    return SampledLoad(t0=jnp.asarray(0.0), dt=jnp.asarray(dt), values=jnp.asarray(force), eta=jnp.asarray(eta))


def measured_load(wave: MeasuredWave, db: HydroDatabase) -> SampledLoad:
    """Excitation from a measured elevation: FFT, shift from probe to origin, times X(omega), inverse FFT.

    The record is zero-padded to twice its length (no wrap-around of the response
    of the transfer function).  Below the database band X is held at its value at
    omega_min (long waves load the floats quasi-statically); above it X is tapered
    to zero over omega_max to 1.5 omega_max.
    """
    t = np.asarray(wave.t, dtype=float)
    eta = np.asarray(wave.eta, dtype=float)
    if t.ndim != 1 or t.shape != eta.shape or t.size < 4:
        raise WaveError("measured wave: t and eta must be 1-D arrays of the same length (at least 4 samples).")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise WaveError("measured wave: the time axis must be uniform and increasing. Suggested solution: resample it first.")
    if not np.all(np.isfinite(eta)):
        raise WaveError("measured wave: the elevation has NaN or inf samples. Suggested solution: fill or cut the gaps first.")
    h = dt.mean()
    n = t.size
    npad = 2 * n
    spec = np.fft.rfft(eta, npad)
    omega = 2 * np.pi * np.fft.rfftfreq(npad, h)
    lo, hi = db.omega[0], db.omega[-1]
    k = wavenumber(omega, db.water_depth, db.g)
    beta = np.radians(wave.heading_deg)
    shift = np.exp(1j * k * (wave.probe_xy[0] * np.cos(beta) + wave.probe_xy[1] * np.sin(beta)))
    eta0 = spec * shift
    # X inside the band; held at X(omega_min) below it (long waves: quasi-static load);
    # tapered to zero over omega_max..1.5 omega_max (a sharp cut would ring through the record).
    x = db.excitation_at(np.clip(omega, lo, hi), wave.heading_deg)
    taper = np.where(omega <= hi, 1.0, np.cos(0.5 * np.pi * np.clip((omega - hi) / (0.5 * hi), 0.0, 1.0)) ** 2)
    x = x * taper[:, None]
    force = np.fft.irfft(eta0[:, None] * x, npad, axis=0)[:n]
    eta_origin = np.fft.irfft(eta0, npad)[:n]
    r = np.asarray(ramp_fn(jnp.asarray(t - t[0]), wave.ramp_duration))
    return SampledLoad(t0=jnp.asarray(t[0]), dt=jnp.asarray(h), values=jnp.asarray(force * r[:, None]), eta=jnp.asarray(eta_origin * r))


def wave_load(wave, db: HydroDatabase, *, duration: float | None = None, dt: float | None = None, drift: bool = False):
    """The JAX load of a wave on the floats of ``db`` (HarmonicLoad or SampledLoad).

    ``drift`` adds the mean wave drift force (constant for a regular wave, Newman's
    slowly varying approximation for an irregular sea); off by default.
    """
    if wave is None:
        return None
    if isinstance(wave, RegularWave):
        return regular_load(wave, db, drift=drift)
    if isinstance(wave, IrregularWave):
        if duration is None:
            raise WaveError("an irregular wave needs the simulation duration to precompute its load.")
        return irregular_load(wave, db, duration, dt, drift=drift)
    if isinstance(wave, MeasuredWave):
        if drift:
            raise WaveError("drift for measured records is not available: the record has no component amplitudes. "
                            "Suggested solution: use drift=False, or describe the sea as an IrregularWave.")
        return measured_load(wave, db)
    raise TypeError(f"unknown wave type {type(wave).__name__}; use RegularWave, IrregularWave or MeasuredWave.")
