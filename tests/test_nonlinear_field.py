"""The local Chebyshev series of the incident field (fpvjax.model._nonlinear_field) against the direct sum.

The series replaces, near each float, the sum over every wave component; these tests hold it to the
direct sum point by point (elevation, stretched pressure, velocity) for an irregular and a regular
sea, through the pressure integral over the moving boxes, and in its derivatives; and check that
the truncation it chooses is the smallest that meets its tolerance.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.array import default_array
from fpvjax.model import box_surfaces, incident_components, incident_wave
from fpvjax.model._nonlinear_box import pressure_loads
from fpvjax.model._nonlinear_field import DEFAULT_TOLERANCE, _horizontal_terms, build_expansion
from fpvjax.model._nonlinear_loads import field_extent
from fpvjax.waves import IrregularWave

G, DEPTH = 9.81, 1.5


def _sea(n=96, seed=0, hs=0.06, tp=1.2):
    """A JONSWAP-like sea of n components with random phases (amplitudes from a Pierson-Moskowitz shape)."""
    rng = np.random.default_rng(seed)
    omega = np.linspace(0.5, 3.0, n) * 2 * np.pi / tp
    wp = 2 * np.pi / tp
    s = (5 / 16) * hs**2 * wp**4 / omega**5 * np.exp(-1.25 * (wp / omega) ** 4)
    amp = np.sqrt(2 * s * (omega[1] - omega[0])) * np.exp(2j * np.pi * rng.random(n))
    return omega, amp


def _waves(omega, amp, stretching, radius=0.3, depth=0.5, tolerance=1e-8):
    kw = dict(heading_deg=20.0, water_depth=DEPTH, g=G, ramp_duration=2.0, stretching=stretching)
    return incident_wave(omega, amp, **kw), incident_wave(omega, amp, radius=radius, depth=depth, tolerance=tolerance, **kw)


def _points(rng, centres, radius, depth, n=200):
    """Points (nb, n, 3) within ``radius`` of each centre horizontally and vertically, none below -depth + radius."""
    d = rng.normal(size=(centres.shape[0], n, 3))
    d *= (radius * rng.random((centres.shape[0], n, 1)) ** (1 / 3)) / np.linalg.norm(d, axis=-1, keepdims=True)
    p = centres[:, None, :] + d
    p[..., 2] = np.clip(p[..., 2], -depth + radius, None)
    return jnp.asarray(p)


@pytest.mark.parametrize("stretching", ["wheeler", "extrapolation"])
@pytest.mark.parametrize("regular", [False, True])
def test_series_equals_the_direct_sum_point_by_point(stretching, regular):
    """Elevation, p_d / (rho g) and velocity at random points near six moving floats, at random times after
    the ramp and on it: the series within 1e-7 of the components' summed amplitudes (its tolerance is 1e-8
    of that sum per field; the stretching adds the elevation's error through the depth)."""
    if regular:
        omega, amp = np.array([2 * np.pi / 1.1]), np.array([0.06 * np.exp(0.4j)])
    else:
        omega, amp = _sea()
    direct, series = _waves(omega, amp, stretching)
    assert series.expansion is not None and direct.expansion is None
    scale = np.abs(amp).sum()
    rng = np.random.default_rng(1)
    centres = np.column_stack([rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-0.05, 0.05, 6)])
    worst = 0.0
    for t in (0.7, 5.3, 17.9):
        pts = _points(rng, centres, 0.3, 0.5)
        near = series.near(t, jnp.asarray(centres))
        for name, ref in (("elevation", direct.elevation(t, pts[..., :2])), ("pressure", direct.pressure(t, pts)),
                          ("velocity", direct.velocity(t, pts))):
            got = getattr(near, name)(pts)
            err = float(jnp.max(jnp.abs(got - ref)))
            assert err < 1e-7 * scale * (1 if name != "velocity" else omega.max()), (name, t, err / scale)
            worst = max(worst, err / scale)
    assert worst > 0.0  # two different computations: equal to the last bit would mean one path was not taken


def test_pressure_integral_over_moving_boxes_equals_the_direct_sum():
    """The nonlinear pressure load of the 3x2 array (floats heaved, pitched and displaced) in an irregular sea,
    through the shipped case path (``incident_components``, the extent of ``field_extent``): series and direct
    sum agree within ten times the series' default tolerance of the load's size, at five random states and times."""
    from fpvjax.hydro import load_database

    array = default_array()
    db = load_database(array)
    wave = IrregularWave(hs=0.05, tp=1.3, spectrum="jonswap", gamma=3.3, seed=3, n_components=128)
    inc, _ = incident_components(wave, db, array, duration=30.0)
    assert inc.expansion is not None
    direct = incident_wave(np.asarray(inc.omega), np.asarray(inc.amplitude_re) + 1j * np.asarray(inc.amplitude_im),
                           heading_deg=wave.heading_deg, water_depth=db.water_depth, g=9.81,
                           ramp_duration=float(inc.ramp_duration))
    surfaces = box_surfaces(array)
    rng = np.random.default_rng(4)
    load = jax.jit(lambda w, q, t: pressure_loads(surfaces, q, w, t, 1000.0, 9.81))
    for _ in range(5):
        q = jnp.asarray(rng.normal(size=(array.n_floats, 6)) * [0.08, 0.08, 0.006, 0.1, 0.1, 0.2])
        t = float(rng.uniform(3.0, 30.0))
        a, b = load(inc, q, t), load(direct, q, t)
        size = float(jnp.max(jnp.abs(b - load(None, q, t))))  # the wave's part of the load
        assert size > 1e-3  # the sea does load the boxes
        assert float(jnp.max(jnp.abs(a - b))) < 10 * DEFAULT_TOLERANCE * size


def test_derivatives_through_the_series_match_the_direct_sum():
    """d/dt and d/d(centre position) of the pressure at points that move with their float (the way the loads
    move with q): forward and reverse mode through the series equal the direct sum's within 1e-6 relative, and
    a central difference within 1e-5."""
    omega, amp = _sea(n=48, seed=2)
    direct, series = _waves(omega, amp, "wheeler")
    rng = np.random.default_rng(5)
    offsets = np.asarray(_points(rng, np.zeros((1, 3)), 0.25, 0.5, n=40))[0]
    c0 = jnp.array([[0.4, -0.2, 0.01]])

    def total(wave, x):
        t, dx = x[0], x[1:]
        centre = c0 + dx
        pts = (centre[:, None, :] + offsets[None]).reshape(1, -1, 3)
        return jnp.sum(jnp.sin(3.0 * wave.near(t, centre).pressure(pts)))

    x0 = jnp.array([6.1, 0.05, -0.02, 0.003])
    f = jax.jit(lambda x: total(series, x))
    gd = jax.jit(jax.grad(lambda x: total(direct, x)))(x0)
    gs = jax.jit(jax.grad(f))(x0)
    js = jax.jit(jax.jacfwd(f))(x0)
    scale = float(jnp.max(jnp.abs(gd)))
    assert float(jnp.max(jnp.abs(gs - gd))) < 1e-6 * scale
    assert float(jnp.max(jnp.abs(js - gs))) < 1e-10 * scale
    h = 1e-5
    steps = jnp.eye(4) * h
    fd = np.asarray((jax.vmap(f)(x0 + steps) - jax.vmap(f)(x0 - steps)) / (2 * h))
    assert np.max(np.abs(fd - np.asarray(gs))) < 1e-5 * scale


def test_truncation_is_the_smallest_that_meets_the_tolerance():
    """The horizontal series stops at the first M whose tail bound is within tolerance (one term fewer is not);
    a tighter tolerance takes more terms; the field extent covers the box's half-diagonal."""
    omega, amp = _sea()
    from fpvjax.hydro import wavenumber

    k = wavenumber(omega, DEPTH, G)
    w = np.abs(amp)
    m8, _ = _horizontal_terms(k * 0.3, w, 1e-8)
    m5, _ = _horizontal_terms(k * 0.3, w, 1e-5)
    assert m5 < m8
    from scipy.special import jv

    def tail(m):
        j = np.abs(jv(np.arange(m, m + 60)[None, :], (k * 0.3)[:, None]))
        return float(w @ (2 * j.sum(axis=1)) / w.sum())

    assert tail(m8) <= 1e-8 < tail(m8 - 1)
    e8 = build_expansion(omega, k, amp, water_depth=DEPTH, radius=0.3, depth=0.5, tolerance=1e-8)
    e5 = build_expansion(omega, k, amp, water_depth=DEPTH, radius=0.3, depth=0.5, tolerance=1e-5)
    assert e8.terms[0] == m8 and e8.terms[1] > e5.terms[1]
    array = default_array()
    radius, depth = field_extent(array, amp)
    t = array.type_of(0)
    assert radius >= np.hypot(t.length / 2, t.width / 2) and depth > radius + t.height


def test_bad_input_is_refused_with_advice():
    omega, amp = _sea(n=8)
    with pytest.raises(ValueError, match="radius is given without depth"):
        incident_wave(omega, amp, heading_deg=0.0, water_depth=DEPTH, g=G, ramp_duration=1.0, radius=0.3)
    with pytest.raises(ValueError, match="sum the components directly"):  # a float many wavelengths long
        incident_wave(omega, amp, heading_deg=0.0, water_depth=DEPTH, g=G, ramp_duration=1.0, radius=40.0, depth=0.5)


def test_polynomial_sincos_is_exact_to_rounding_and_differentiates():
    """sin and cos within 3e-16 of numpy's on |x| < 1e5 (the phases of a long record), quadrant edges included;
    its derivative is (cos, -sin)."""
    from fpvjax.model._nonlinear_field import sincos

    rng = np.random.default_rng(6)
    x = np.concatenate([rng.uniform(-1e5, 1e5, 20000), rng.uniform(-7, 7, 20000), np.arange(-8, 9) * np.pi / 4])
    s, c = jax.jit(sincos)(jnp.asarray(x))
    assert np.max(np.abs(np.asarray(s) - np.sin(x))) < 3e-16
    assert np.max(np.abs(np.asarray(c) - np.cos(x))) < 3e-16
    ds = jax.vmap(jax.grad(lambda u: sincos(u)[0]))(jnp.asarray(x[:100]))
    dc = jax.vmap(jax.grad(lambda u: sincos(u)[1]))(jnp.asarray(x[:100]))
    np.testing.assert_allclose(ds, np.cos(x[:100]), atol=3e-16)
    np.testing.assert_allclose(dc, -np.sin(x[:100]), atol=3e-16)


def test_shared_basis_is_low_rank_for_a_sea():
    """For 96 components the basis carries all four fields with far fewer columns than the M N coefficients
    of one (the point of the basis), and for one component it has the two a phasor needs."""
    omega, amp = _sea()
    _, series = _waves(omega, amp, "wheeler")
    m, n = series.expansion.terms
    assert series.expansion.rank < 0.4 * m * n
    _, one = _waves(omega[:1], amp[:1], "wheeler")
    assert one.expansion.rank == 2
