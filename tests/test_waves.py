"""Wave spectra, realisations and loads."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.analysis import welch_spectrum
from fpvjax.hydro import HydroDatabaseError, wavenumber
from fpvjax.waves import (
    IrregularWave,
    MeasuredWave,
    RegularWave,
    WaveError,
    irregular_components,
    jonswap,
    pierson_moskowitz,
    spectral_moment,
    wave_load,
)


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0])
def test_jonswap_hs_and_peak(gamma):
    hs, tp = 0.05, 1.2
    w = np.linspace(0.01, 60.0, 200001)
    s = jonswap(w, hs, tp, gamma)
    assert 4 * np.sqrt(spectral_moment(w, s)) == pytest.approx(hs, rel=0.01)  # DNV normalisation
    assert w[np.argmax(s)] == pytest.approx(2 * np.pi / tp, rel=1e-3)
    if gamma == 1.0:
        np.testing.assert_allclose(s, pierson_moskowitz(w, hs, tp), rtol=1e-12)


def test_realisation_matches_target_spectrum(db):
    wave = IrregularWave(hs=0.04, tp=1.19, seed=3, n_components=400, ramp_duration=0.0)
    omega, eta_c, lost = irregular_components(wave, db)
    assert lost < 0.01
    # frequencies inside their bins at random offsets: no common repeat period within the run
    spacing = np.diff(omega)
    assert np.std(spacing) > 0.1 * np.mean(spacing)
    duration = 1200.0
    t = np.arange(0.0, duration, 0.02)
    eta = (np.exp(1j * np.outer(t, omega)) @ eta_c).real
    assert 4 * np.std(eta) == pytest.approx(wave.hs * np.sqrt(1 - lost), rel=0.03)
    f, s = welch_spectrum(0.02, eta, segment_duration=40.0)
    target = 2 * np.pi * wave.density(2 * np.pi * f)  # S(f) = 2 pi S(omega)
    band = (f > 0.6) & (f < 1.3)
    ratio = np.trapezoid(s[band], f[band]) / np.trapezoid(target[band], f[band])
    assert ratio == pytest.approx(1.0, rel=0.05)
    assert f[np.argmax(s)] == pytest.approx(1 / wave.tp, rel=0.08)


def test_measured_replay_equals_regular_path(db):
    period = float(db.period[np.argmin(np.abs(db.period - 1.2))])
    wave = RegularWave(height=0.03, period=period, ramp_duration=0.0)
    probe = (-0.5, 0.1)
    k = float(wavenumber(2 * np.pi / period, db.water_depth, db.g))
    dt = period / 64
    t = np.arange(0.0, 64 * period, dt)  # a whole number of periods
    eta_probe = 0.015 * np.cos(2 * np.pi / period * t - k * probe[0])  # heading 0: only x matters
    replay = wave_load(MeasuredWave(t=t, eta=eta_probe, probe_xy=probe), db)
    direct = wave_load(wave, db)
    ts = jnp.asarray(t[len(t) // 4 : 3 * len(t) // 4])  # away from the zero-padding edges
    f_replay = np.asarray(jax.vmap(replay.force)(ts))
    f_direct = np.asarray(jax.vmap(direct.force)(ts))
    # every channel, relative to the largest force of its kind (forces N, moments N m)
    for dofs in ([0, 1, 2], [3, 4, 5]):
        cols = np.array([6 * b + d for b in range(6) for d in dofs])
        err = np.abs(f_replay[:, cols] - f_direct[:, cols]).max() / np.abs(f_direct[:, cols]).max()
        assert err < 2e-3


def test_bad_waves_are_refused(db):
    with pytest.raises(WaveError, match=r"steepness H/lambda = .* > 1/7: it would break"):
        wave_load(RegularWave(height=0.5, period=1.0), db)
    with pytest.raises(HydroDatabaseError, match="outside the hydrodynamic database"):
        wave_load(RegularWave(height=0.01, period=5.0), db)
    with pytest.raises(HydroDatabaseError, match="not in the hydrodynamic database"):
        wave_load(RegularWave(height=0.01, period=1.0, heading_deg=20.0), db)
    with pytest.raises(WaveError, match="must be a positive number"):
        wave_load(RegularWave(height=-0.01, period=1.0), db)
    with pytest.raises(WaveError, match="uniform and increasing"):
        wave_load(MeasuredWave(t=np.array([0.0, 0.1, 0.3, 0.4]), eta=np.zeros(4)), db)
    with pytest.raises(WaveError, match="needs the simulation duration"):
        wave_load(IrregularWave(hs=0.04, tp=1.2), db)


def test_mean_drift_regular_and_newman(db):
    from fpvjax.waves._waves import drift_coefficients

    period = 0.5
    wave = RegularWave(height=0.02, period=period, ramp_duration=0.0)
    plain, drifting = wave_load(wave, db), wave_load(wave, db, drift=True)
    ts = jnp.linspace(0.0, 10 * period, 2001)[:-1]
    mean_extra = np.asarray(jax.vmap(drifting.force)(ts) - jax.vmap(plain.force)(ts)).mean(axis=0)
    expected = 0.01**2 * drift_coefficients(db, 2 * np.pi / period, 0.0)[0]
    np.testing.assert_allclose(mean_extra, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
    assert expected[0] > 0  # waves push the upwave float downwave (+x)
    # irregular sea: the time mean of Newman's force is sum a_i^2 D(omega_i)
    sea = IrregularWave(hs=0.03, tp=0.5, n_components=64, seed=2, ramp_duration=0.0)
    duration = 400.0
    f0 = wave_load(sea, db, duration=duration)
    f1 = wave_load(sea, db, duration=duration, drift=True)
    omega, eta_c, _ = irregular_components(sea, db)
    target = (np.abs(eta_c)[:, None] ** 2 * drift_coefficients(db, omega, 0.0)).sum(axis=0)
    mean = np.asarray(f1.values - f0.values).mean(axis=0)
    surge = np.arange(6) * 6
    np.testing.assert_allclose(mean[surge], target[surge], rtol=0.02)
