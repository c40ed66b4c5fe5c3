"""The diffraction load at the wave phase of each float's instantaneous position (``wave_loads="nonlinear-phase"``).

No solve in the default tests: the element is checked against the physics it claims.  A float moved by
Delta along the wave meets the wave kDelta later in phase, so with the element the diffraction load of a
displaced float is the mean-position load at t - k Delta / omega; at rest it adds nothing; its size is first
order in the displacement; its components are the database's diffraction up to the quadrature's
Froude-Krylov load; the switch binds it and an unbound one carries nothing.
"""

import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.model import (
    DiffractionPhase,
    bind_wave_field,
    diffraction_components,
    diffraction_phase,
    wave_load_elements,
)
from fpvjax.model._diffraction_phase import bind_diffraction
from fpvjax.waves import IrregularWave, RegularWave

WR10 = RegularWave(height=0.255, period=1.55, heading_deg=0.0)


def _mean_position_load(element, t):
    """Re sum_c D_c e^{i w_c t} r(t): the diffraction load the linear model applies at the mean positions."""
    from fpvjax.model._excitation import ramp

    wt = np.asarray(element.omega) * t
    d_re, d_im = np.asarray(element.d_re), np.asarray(element.d_im)
    return float(ramp(t, element.ramp_duration)) * np.sum(d_re * np.cos(wt)[:, None, None] - d_im * np.sin(wt)[:, None, None],
                                                          axis=0)


@pytest.mark.parametrize("heading", [0.0, 30.0])
def test_a_displaced_float_meets_the_diffraction_load_later_by_k_delta(db, array, heading):
    wave = RegularWave(height=WR10.height, period=WR10.period, heading_deg=heading)
    element = bind_diffraction(diffraction_phase(), wave, db, array)
    k, w = float(element.wavenumber[0]), float(element.omega[0])
    e = np.array([np.cos(np.radians(heading)), np.sin(np.radians(heading))])
    rng = np.random.default_rng(0)
    q = np.zeros((array.n_floats, 6))
    q[:, :2] = rng.uniform(-0.17, 0.17, (array.n_floats, 2))  # WR10's surge range, and sway
    q[:, 2:] = rng.uniform(-0.05, 0.05, (array.n_floats, 4))  # heave and rotations move no reference point
    for t in (6.0, 6.37, 7.1):  # after the ramp
        total = _mean_position_load(element, t) + np.asarray(element(t, jnp.asarray(q), None, None, None)[0])
        delay = k * (q[:, :2] @ e) / w  # each float's own
        for b in range(array.n_floats):
            expected = _mean_position_load(element, t - delay[b])[b]
            assert np.allclose(total[b], expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max()), (t, b)


def test_it_adds_nothing_at_rest_and_is_first_order_in_the_displacement(db, array):
    element = bind_diffraction(diffraction_phase(), WR10, db, array)
    q = np.zeros((array.n_floats, 6))
    assert np.all(np.asarray(element(6.2, jnp.asarray(q), None, None, None)[0]) == 0.0)
    sizes = []
    for dx in (2e-4, 1e-4):  # k dx ~ 3e-4: the second-order term is below 1e-3 of the first
        q[:, 0] = dx
        sizes.append(np.abs(np.asarray(element(6.2, jnp.asarray(q), None, None, None)[0])).max())
    assert sizes[0] / sizes[1] == pytest.approx(2.0, rel=1e-3)
    assert float(jnp.asarray(element.blend)) == 1.0
    off = DiffractionPhase(name=element.name, blend=jnp.asarray(0.0), omega=element.omega, wavenumber=element.wavenumber,
                           direction=element.direction, d_re=element.d_re, d_im=element.d_im,
                           ramp_duration=element.ramp_duration)
    q[:, 0] = 0.1
    assert np.all(np.asarray(off(6.2, jnp.asarray(q), None, None, None)[0]) == 0.0)  # blend 0 is neutral


def test_components_are_the_databases_diffraction_up_to_the_quadratures_froude_krylov(db, array):
    """D = a (X - X_FK,quadrature); the database's own diffraction is a (X - X_FK,capytaine).  They differ by the
    two Froude-Krylov integrals' difference, which tests/test_nonlinear_waves.py bounds; here the horizontal force
    rows, where the diffraction is largest, agree within 10 % of its size."""
    omega, k, direction, d, _ = diffraction_components(WR10, db, array)
    amp = 0.5 * WR10.height
    ih = db.heading_index(0.0)
    ref = amp * db.interp("diffraction", omega)[:, ih].reshape(omega.size, array.n_floats, 6)
    assert d.shape == (1, array.n_floats, 6) and np.allclose(direction, [1.0, 0.0])
    assert k[0] == pytest.approx((2 * np.pi / WR10.period) ** 2 / 9.81, rel=0.05)  # near deep water
    scale = np.abs(ref[..., 0]).max()
    assert np.abs(d[..., 0] - ref[..., 0]).max() < 0.1 * scale
    irregular = IrregularWave(hs=0.05, tp=1.2, seed=2, n_components=64)
    omega_i, k_i, _, d_i, ramp_i = diffraction_components(irregular, db, array)
    assert d_i.shape == (64, array.n_floats, 6) and np.all(np.diff(omega_i) > 0) and ramp_i == pytest.approx(2.4)


def test_the_switch_builds_it_unbound_and_binding_gives_it_the_wave(db, array):
    from fpvjax.model import assemble

    pressure, phase = wave_load_elements(array, "nonlinear-phase")
    assert pressure.name == "wave_loads.pressure" and isinstance(phase, DiffractionPhase) and not phase.bound
    q = jnp.full((array.n_floats, 6), 0.05)
    assert np.all(np.asarray(phase(3.0, q, None, None, None)[0]) == 0.0)  # unbound: calm water
    model = assemble(array, db, forces=(pressure, phase))
    bound = bind_wave_field(model, WR10, db, array, duration=8.0)
    element = bound.element("wave_loads.diffraction_phase")
    assert element.bound and np.asarray(element.d_re).shape == (1, array.n_floats, 6)
    assert bind_wave_field(model, None, db, array) is model
    assert "wave_loads.diffraction_phase.blend" in __import__("fpvjax.model", fromlist=["model_parameters"]).model_parameters(bound)


def test_its_mean_over_a_harmonic_surge_is_the_second_order_drift_term(db, array):
    """Along a prescribed surge Delta(t) = Re(X e^{i w t}) the element's mean over a period is the second-order mean
    force of the moving diffraction load, (k / 2) Im(D conj(X)) per degree of freedom (the diffraction counterpart of
    Pinkster's motion-times-pressure-gradient term), to second order: within 1 % at |X| = 1 mm (k |X| = 2e-3)."""
    element = bind_diffraction(diffraction_phase(), WR10, db, array)
    k, w = float(element.wavenumber[0]), float(element.omega[0])
    d = np.asarray(element.d_re)[0] + 1j * np.asarray(element.d_im)[0]  # (nb, 6)
    x_hat = 1e-3 * np.exp(1j * np.linspace(0.3, 2.8, array.n_floats))  # each float its own phase
    period = 2 * np.pi / w
    ts = 10.0 + np.arange(256) * period / 256

    def load(t):
        q = np.zeros((array.n_floats, 6))
        q[:, 0] = (x_hat * np.exp(1j * w * t)).real
        return np.asarray(element(t, jnp.asarray(q), None, None, None)[0])

    mean = np.mean([load(t) for t in ts], axis=0)
    expected = 0.5 * k * (d * np.conj(x_hat)[:, None]).imag
    big = np.abs(expected) > 0.05 * np.abs(expected).max()
    assert np.allclose(mean[big], expected[big], rtol=1e-2), (mean[big], expected[big])
