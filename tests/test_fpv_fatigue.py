"""Design statistics: rainflow (ASTM E1049), damage-equivalent loads, most probable maxima, Dirlik and its gradient."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fpv_pairs import pair

from fpvjax.analysis import (
    contact_events,
    damage_equivalent_load,
    dirlik_del,
    gumbel_mpm,
    most_probable_maximum,
    periodogram,
    pot_weibull_mpm,
    rainflow_cycles,
    rayleigh_mpm,
    spectral_moments,
)
from fpvjax.array import Hinge


def test_rainflow_reproduces_the_astm_e1049_example():
    """ASTM E1049-85 (2017) sec. 5.4.4, Fig. 6/Table 4: ranges 3, 4, 6, 8, 9 counted 0.5, 1.5, 0.5, 1.0, 0.5."""
    cyc = rainflow_cycles([-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0])
    counts = {}
    for rng, _, n in cyc:
        counts[rng] = counts.get(rng, 0.0) + n
    assert counts == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}


@pytest.mark.parametrize("slope", [3.0, 5.0, 9.0])
def test_damage_equivalent_load_of_a_sine_is_its_range(slope):
    amp, cycles, per = 2.5, 40, 64
    x = 1.0 + amp * np.cos(2 * np.pi * np.arange(cycles * per + 1) / per)  # peaks sampled exactly
    assert damage_equivalent_load(x, slope=slope) == pytest.approx(2 * amp, rel=1e-12)
    # over twice the reference cycles the equivalent range falls by 2^(-1/m) (Miner's rule)
    assert damage_equivalent_load(x, slope=slope, reference_cycles=2 * cycles) == pytest.approx(
        2 * amp * 2 ** (-1 / slope), rel=1e-12)


def _gaussian_process(rng, f0, rel_width, duration, dt, n=400):
    """Sum of cosines with random phases and frequencies (one per bin) from a Gaussian-shaped spectrum of
    unit variance around f0 [Hz]; returns (t, x, f, S) with S the one-sided target spectrum."""
    df = 6 * rel_width * f0 / n
    edges = f0 * (1 - 3 * rel_width) + df * np.arange(n)
    f = edges + rng.uniform(0, df, n)
    s = np.exp(-0.5 * ((f - f0) / (rel_width * f0)) ** 2)
    s /= np.sum(s * df)
    amp = np.sqrt(2 * s * df)
    t = np.arange(0.0, duration, dt)
    x = np.zeros_like(t)
    for a, fk, ph in zip(amp, f, rng.uniform(0, 2 * np.pi, n)):
        x += a * np.cos(2 * np.pi * fk * t + ph)
    return t, x, f, s


def test_most_probable_maximum_of_a_narrow_band_gaussian_is_rayleighs():
    """200 blocks of 300 s of a narrow-band Gaussian process (spectral width 10 % of the peak frequency,
    bandwidth epsilon ~ 0.2): the mode of the block maxima (Gumbel fit), the Rice MPM of the records and the
    peak-over-threshold Weibull MPM are each within 5 % of Rayleigh's sigma sqrt(2 ln N), N = 300 s / Tz.
    (Much narrower bands cluster their peaks in slow envelope groups, and the block maxima fall below the
    Rayleigh value, which assumes independent peaks: 10 % low at a 2 % width.)"""
    rng = np.random.default_rng(11)
    block, n_blocks, dt = 300.0, 200, 0.1
    t, x, _, _ = _gaussian_process(rng, 0.5, 0.1, block * n_blocks, dt, n=200)
    sigma = np.std(x)
    y = x - x.mean()
    tz = (t[-1] - t[0]) / np.count_nonzero((y[:-1] <= 0) & (y[1:] > 0))
    assert tz == pytest.approx(2.0, rel=0.01)
    expected = rayleigh_mpm(sigma, block / tz)
    per = round(block / dt)
    blocks = x[: n_blocks * per].reshape(n_blocks, per)
    assert gumbel_mpm(blocks.max(axis=1)) == pytest.approx(expected, rel=0.05)
    one = most_probable_maximum(t[:per], blocks[0], duration=block)
    assert one["method"] == "rice"
    rice = np.mean([most_probable_maximum(t[:per], b, duration=block)["value"] for b in blocks[:20]])
    assert rice == pytest.approx(expected, rel=0.05)
    assert pot_weibull_mpm(x, block / tz) == pytest.approx(expected, rel=0.05)


def test_skewed_loads_get_the_peak_over_threshold_mpm():
    rng = np.random.default_rng(2)
    t, x, _, _ = _gaussian_process(rng, 0.5, 0.1, 3600.0, 0.1)
    load = np.maximum(x, 0.0) ** 2  # a one-sided, skewed load (like a fender or a snatching rope)
    mpm = most_probable_maximum(t, load)
    assert mpm["method"] == "pot-weibull"
    # the peaks of x^2 are the squares of Rayleigh peaks: the tail MPM is close to the square of x's
    assert mpm["value"] == pytest.approx(rayleigh_mpm(np.std(x), 3600.0 / 2.0) ** 2, rel=0.1)


def test_dirlik_matches_rainflow_on_a_gaussian_record():
    """Dirlik's DEL from the target spectrum's moments vs the rainflow DEL of a realisation (slope 3): within
    5 % for a broad band (rel. width 25 %) and for a narrow one, where both tend to 2 sqrt(2 m0) Gamma(1+m/2)^(1/m)."""
    for rel_width in (0.25, 0.02):
        rng = np.random.default_rng(5)
        t, x, f, s = _gaussian_process(rng, 0.5, rel_width, 20000.0, 0.1)
        df = f[1] - f[0]
        w = 2 * np.pi * f
        m0, m1, m2, m4 = (np.sum(w**k * s * df) for k in (0, 1, 2, 4))
        n_eq = 20000.0
        d = float(dirlik_del(m0, m1, m2, m4, slope=3.0, duration=t[-1], reference_cycles=n_eq))
        assert d == pytest.approx(damage_equivalent_load(x, slope=3.0, reference_cycles=n_eq), rel=0.05)
    narrow = 2 * math.sqrt(2 * m0) * math.gamma(2.5) ** (1 / 3) * (math.sqrt(m2 / m0) / (2 * np.pi) * t[-1] / n_eq) ** (1 / 3)
    assert d == pytest.approx(narrow, rel=0.02)


def test_contact_events_count_rises():
    f = np.array([0.0, 0.0, 1.0, 2.0, 0.0, 0.0, 3.0, 0.0, 5.0, 4.0])
    assert contact_events(f) == 3
    assert contact_events(f, threshold=2.5) == 2


@pytest.mark.slow  # five solves and a reverse pass of a stiff-ish hinge: ~35 s on an idle core
def test_gradient_of_a_hinge_fatigue_del_matches_central_differences(db):
    """Dirlik DEL (slope 3) of the moment about the hinge line in an irregular sea, as a function of the hinge's
    rotational spring: jax.grad through the simulation, the periodogram and Dirlik's formula agrees with central
    differences within 1e-3.  Rainflow counting itself is not differentiable; Dirlik is the smooth estimate."""
    import equinox as eqx
    from fpv_pairs import pair_db

    from fpvjax.model import set_parameters
    from fpvjax.sim import SolverSettings
    from fpvjax.sim._simulate import solve
    from fpvjax.waves import IrregularWave, wave_load

    _, model = pair(db, Hinge("hinge1", "body1", "body2", translational_stiffness=200.0, bending_stiffness=0.02,
                              rotational_stiffness=0.02, translational_damping=0.5, rotational_damping=1e-4))
    # the memory-free pair gets heave and pitch damping in its place, so that the response settles
    model = eqx.tree_at(lambda m: m.damping_linear, model, jnp.tile(jnp.array([0.05, 0.05, 0.3, 1e-4, 2e-4, 1e-4]), (2, 1)))
    duration, rate = 3.0, 64.0
    load = wave_load(IrregularWave(0.02, 0.8, seed=3), pair_db(db), duration=duration)
    t_out = jnp.arange(1.0, duration, 1.0 / rate)
    settings = SolverSettings(rtol=1e-8, atol=1e-11)

    def fatigue(k_r):
        m = set_parameters(model, {"hinges.rotational_stiffness": k_r})
        (states,), _, _ = solve(m, load, m.initial_state(), (t_out,), duration, settings, 100000)
        mx = jax.vmap(lambda q, v: m.element("hinges").joint_loads(q, v, m)[1][0, 0])(states.q, states.v)
        f, s = periodogram(mx, 1.0 / rate)
        m0, m1, m2, m4 = spectral_moments(f, s)
        return dirlik_del(m0, m1, m2, m4, slope=3.0, duration=duration - 1.0, reference_cycles=duration - 1.0)

    k0, h = 0.02, 2e-3
    g = float(jax.grad(fatigue)(k0))
    # fourth-order central differences (Richardson), so the truncation error is far below the tolerance
    f = {d: float(fatigue(k0 + d * h)) for d in (-2, -1, 1, 2)}
    fd = (8 * (f[1] - f[-1]) - (f[2] - f[-2])) / (12 * h)
    assert abs(g) * k0 > 0.1 * f[1]  # a real sensitivity: 1 % more spring changes the DEL by more than 0.1 %
    assert g == pytest.approx(fd, rel=1e-3)


def test_run_summary_reports_design_statistics_of_every_connector_load():
    """The summary behind ``simulate --json``: a rope tension (a sine of range 2 N about 5 N at 1 Hz) gets its DEL
    (1 Hz reference cycles: the range itself) and MPM (Rice: 5 N + 1 N for a sine); a fender force its contacts."""
    from fpvjax.analysis import run_summary
    from fpvjax.io import Run

    t = np.arange(0.0, 60.0 + 1e-9, 1.0 / 64.0)
    tension = 5.0 + np.cos(2 * np.pi * t)
    force = np.maximum(np.sin(2 * np.pi * 0.25 * t), 0.0)  # 15 contacts in 60 s
    gap = -force
    run = Run(channels={"rope1_tension": (t, tension), "fender1_force": (t, force), "fender1_gap": (t, gap),
                        "hinge1_moment_x": (t, 2.0 * np.cos(2 * np.pi * 0.5 * t))}, attrs={"kind": "irregular"})
    design = run_summary(run)["design"]
    assert design["rope1_tension"]["del"] == pytest.approx(2.0, rel=1e-9)
    assert design["hinge1_moment_x"]["del"] == pytest.approx(4.0 * 0.5 ** (1 / 3), rel=1e-3)  # 30 cycles over 60
    assert design["fender1_force"]["contact_events"] == 15
    assert "fender1_gap" not in design
