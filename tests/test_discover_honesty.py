"""Discovery that stays honest: physical ranges, significance, consistency, the noise floor, sensor artifacts,
the learned correction's regression, and bad input refused before any fit.

These are the fast checks of the pieces (no simulation, or one tiny one); the workflow itself on
seeded truths it does not see is the blind suite (``benchmarks/discovery_blind.py`` and the
``-m slow`` tests of ``tests/test_discover_blind.py``).
"""


import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from fpvjax.discover import EFFECTS
from fpvjax.discover._admissible import BoundedView, consistency, difference_noise, gap_closed, start_inside, verdict
from fpvjax.discover._library import EffectError, EffectSpec, admissible_range, candidate_elements, register


def test_every_library_parameter_has_a_physical_range_holding_its_neutral_value(array):
    for name, spec in EFFECTS.items():
        for param in spec.scales:
            lo, hi = spec.admissible_range(param, array)
            assert lo <= 0.0 <= hi and hi > lo, (name, param, lo, hi)
            assert hi - lo >= spec.scales[param], (name, param)  # the typical size fits in the range
    # One-sided physics: no negative drag, friction, uptake, hardening or push.
    for name in ("drag_surge", "drag_pitch", "pulley_friction", "absorption", "cubic_mooring", "rope_slack", "drift"):
        assert next(iter(EFFECTS[name].bounds.values())) == EFFECTS[name].bounds[next(iter(EFFECTS[name].scales))]
        assert EFFECTS[name].admissible_range(next(iter(EFFECTS[name].scales)), array)[0] == 0.0, name
    assert EFFECTS["rope_slack"].admissible_range("compression_fraction", array) == (0.0, 1.0)


def test_absorption_limit_is_the_water_that_sinks_the_float(array):
    """At f_max the float's weight (1 + f) m0 g equals the buoyancy of its whole box, rho L W H g."""
    _, f_max = admissible_range("effect.absorption.mass_fraction", array)
    t = array.type_of(0)
    assert (1.0 + f_max) * t.mass == pytest.approx(array.environment.rho * t.length * t.width * t.height, rel=1e-12)
    assert f_max == pytest.approx(1000 * 0.0783 * 0.0483 * 0.010 / 0.0135 - 1, rel=1e-3)  # 1.80 for the reference
    # Friction cannot exceed the tension that pulls the line over its pulley.
    assert admissible_range("effect.pulley_friction.friction_force", array)[1] == min(m.pretension for m in array.mooring_lines)


def test_register_refuses_an_effect_without_a_range():
    spec = EffectSpec("unbounded_thing", lambda array, k=0.0: None, "a test effect", {"k": 1.0})
    with pytest.raises(EffectError, match=r"parameters \['k'\] have no physical range. Suggested solution: declare"):
        register(spec)
    assert "unbounded_thing" not in EFFECTS


def test_verdict_edge_significance_and_support():
    assert verdict(-0.0012 * 0 + 1e-6, 1e-4, (0.0, 1.0), 1.0)["edge"]  # the rope_slack at ~0: at the edge
    v = verdict(1e-6, 1e-4, (0.0, 1.0), 1.0)
    assert not v["supported"] and "lower edge" in v["reason"]
    v = verdict(0.3, 0.2, (0.0, 1.0), 1.0)
    assert not v["supported"] and v["significance"] == pytest.approx(1.5) and "not significant" in v["reason"]
    v = verdict(0.3, 0.1, (0.0, 1.0), 1.0)
    assert v["supported"] and v["significance"] == pytest.approx(3.0)
    assert not verdict(0.999, 0.01, (0.0, 1.0), 1.0)["supported"]  # at the upper edge
    assert verdict(-0.2, 0.05, (-0.5, 0.5), 0.1)["supported"]  # two-sided range: a negative gain is fine


def test_consistency_chi_square_matches_the_definition():
    per_run = {"a": {"p": (1.0, 0.1)}, "b": {"p": (1.3, 0.2)}, "c": {"p": (0.9, 0.1)}}
    out = consistency(per_run)
    w = np.array([100.0, 25.0, 100.0])
    v = np.array([1.0, 1.3, 0.9])
    mean = float(np.sum(w * v) / w.sum())
    chi2 = float(np.sum(w * (v - mean) ** 2))
    assert out["mean"]["p"] == pytest.approx(mean) and out["chi2"] == pytest.approx(chi2) and out["dof"] == 2
    assert out["p_value"] == pytest.approx(stats.chi2.sf(chi2, 2))
    # A term that fits unrelated structure: +1 on one run, -1 on the other, each +-0.1.
    assert consistency({"a": {"p": (1.0, 0.1)}, "b": {"p": (-1.0, 0.1)}})["p_value"] < 1e-40
    assert consistency({"a": {"p": (1.0, 0.1)}})["p_value"] == 1.0  # one run: nothing to compare


def test_noise_floor_from_third_differences_recovers_the_noise():
    """A 1 Hz wave (amplitude 1) sampled at 50 Hz with white noise 0.05: sigma recovered within 4 % (3000 samples:
    the estimator's relative error is about sqrt(35 / 20^2 / 3000) ~ 0.5 %; the signal leaks (2 sin(pi/50))^6 ~ 4e-6)."""
    rng = np.random.default_rng(0)
    t = np.arange(3000) / 50.0
    clean = np.sin(2 * np.pi * t) + 0.3 * np.sin(2 * np.pi * 2 * t + 0.4)
    y = clean + rng.normal(0, 0.05, t.size)
    assert difference_noise(y) == pytest.approx(0.05, rel=0.04)
    assert difference_noise(clean) < 2e-3  # no noise: the smooth signal alone leaks almost nothing
    spiky = y.copy()
    spiky[::300] += 5.0  # ten snatch transients are left out, not counted as noise
    assert difference_noise(spiky) == pytest.approx(0.05, rel=0.06)
    assert gap_closed(0.486, 0.460, 0.05) == pytest.approx(0.026 / 0.436)  # the rope_slack step: 6 % of the gap



def test_noise_floor_is_tightened_by_a_residual_that_has_lost_the_ringing():
    """A rope tension that rings at 20 Hz after every snatch (sampled at 50 Hz: the third differences pass it almost
    whole) leaks into the record's estimate, several times the 5 % noise; the residual of a model that reproduces
    the ringing is the noise alone and brings the floor back to it; a model that misses the ringing leaves the
    record's estimate (the smaller of two upper bounds is kept)."""
    from types import SimpleNamespace

    from fpvjax.discover._admissible import noise_floor

    rng = np.random.default_rng(3)
    t = np.arange(1500) / 50.0
    ring = np.zeros_like(t)
    for t0 in np.arange(0.3, 30.0, 1.0):  # one snatch per 1 s wave, ringing for 0.6 s
        on = (t >= t0) & (t < t0 + 0.6)
        ring[on] = 0.3 * np.exp(-(t[on] - t0) / 0.3) * np.sin(2 * np.pi * 20.0 * (t[on] - t0))
    clean = np.sin(2 * np.pi * t) + ring
    noise = rng.normal(0, 0.05, t.size)
    a = np.full((1, t.size), 2.0)
    kern = SimpleNamespace(streams=[[0]], a=[a], y=[(clean + noise)[None, :]], channels=["rope1_tension"])
    problem = SimpleNamespace(holdout_runs=[0], train_runs=[], kernels=[kern], labels=["WR3"],
                              preps=[SimpleNamespace(scale={"rope1_tension": 1.0})])
    exact = float(np.sqrt(np.sum(a**2)) * 0.05)
    record = noise_floor(problem)
    assert record["error"] > 2.0 * exact and record["tightened"] == []
    good = noise_floor(problem, residuals={0: (a * -noise).ravel()})  # a model that reproduces the ringing
    assert good["error"] == pytest.approx(exact, rel=0.06) and good["tightened"] == ["WR3:rope1_tension"]
    assert good["per_channel"]["WR3:rope1_tension"] == pytest.approx(0.05, rel=0.06)
    missing = noise_floor(problem, residuals={0: (a * -(noise + ring)).ravel()})  # a model without it
    assert missing["error"] <= record["error"] and missing["error"] > 2.0 * exact

class _Linear:
    """A toy discovery problem: residuals r = A x - b (one run), candidate entry 1 with scale 0.5."""

    class _P:
        def __init__(self, scale):
            self.scale = scale

    def __init__(self):
        self.A = np.array([[1.0, 2.0], [0.5, -1.0], [2.0, 0.3]])
        self.b = np.array([1.0, -2.0, 0.5])
        self.params = [self._P(1.0), self._P(0.5)]

    def jacobian(self, x, k, columns=None):
        return self.A @ x - self.b, self.A.copy(), None, True

    def derivative(self, x, i):
        return self.params[i].scale


def test_bounded_view_chain_rule_matches_finite_differences_and_stays_in_range():
    prob = _Linear()
    view = BoundedView(prob, {1: (0.0, 2.0)})  # p = 0.5 u in [0, 2]
    z = np.array([0.3, -0.7])
    r, jac, _, _ = view.jacobian(z, 0)
    h = 1e-6
    fd = np.stack([(view.jacobian(z + h * e, 0)[0] - view.jacobian(z - h * e, 0)[0]) / (2 * h) for e in np.eye(2)], axis=1)
    np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-9)
    for zz in (-50.0, -3.0, 0.0, 3.0, 50.0):
        p = view.to_problem(np.array([0.0, zz]))[1] * 0.5
        assert 0.0 <= p <= 2.0
    x = np.array([0.2, 1.5])  # p = 0.75 inside: round trip exact
    np.testing.assert_allclose(view.to_problem(view.from_problem(x)), x, rtol=1e-12)
    assert view.derivative(z, 1) == pytest.approx(0.5 * view.dudz(z, 1))
    # A start on (or beyond) the bound is moved inside by a quarter of the typical size.
    assert start_inside(prob, {1: (0.0, 2.0)}, np.array([0.0, -3.0]))[1] * 0.5 == pytest.approx(0.125)


def test_sensor_measurement_model_gain_offset_and_lag(array):
    """recorded = (1 + g)(x - tau x') + b; a motion channel's rate is the float's velocity, a tension's the central
    difference; applied by the simulation's channel assembly."""
    from collections import namedtuple

    from fpvjax.discover._effects_sensor import sensor_model
    from fpvjax.sim._pure import channels_from_states

    _, elements, owned = candidate_elements(["sensor.line1_tension.gain", "sensor.line1_tension.offset",
                                                "sensor.body1_surge.lag"], array)
    assert [e.name for e in elements] == ["sensor"] and owned["sensor.body1_surge.lag"][0][0] == "sensor.body1_surge.lag"
    sensor = sensor_model([("line1_tension", "gain"), ("line1_tension", "offset"), ("body1_surge", "lag")],
                          [0.05, 2e-3, 0.02])
    t = jnp.linspace(0.0, 2.0, 401)
    w = 2 * np.pi / 1.2
    State = namedtuple("State", "q v elements")
    q = jnp.zeros((t.size, 1, 6)).at[:, 0, 0].set(0.01 * jnp.sin(w * t))
    v = jnp.zeros((t.size, 1, 6)).at[:, 0, 0].set(0.01 * w * jnp.cos(w * t))
    motion = State(q, v, (None,))
    Model = namedtuple("Model", "n_bodies forces")

    class _Tension(type(sensor).__mro__[1]):  # a ForceElement that records a tension 0.2 + 0.05 sin(w t)
        def __call__(self, t, q, v, state, model):
            return jnp.zeros((1, 6)), None

        def outputs(self, t, q, v, state, model):
            return {"line1_tension": 0.2 + 0.05 * jnp.sin(w * t)}

    model = Model(1, (_Tension(name="line"), sensor))
    motion = State(q, v, (None, None))
    out = channels_from_states(model, t, motion, motion, jnp.zeros((1, 6)))
    tension = 0.2 + 0.05 * np.sin(w * np.asarray(t))
    np.testing.assert_allclose(np.asarray(out["line1_tension"]), 1.05 * tension + 2e-3, rtol=1e-12)
    lagged = 0.01 * np.sin(w * np.asarray(t)) - 0.02 * 0.01 * w * np.cos(w * np.asarray(t))
    np.testing.assert_allclose(np.asarray(out["body1_surge"]), lagged, rtol=0, atol=1e-15)
    # First order in the lag: x(t - tau) to (w tau)^2 / 2 = 0.5 % of the amplitude for 20 ms at 1.2 s.
    exact = 0.01 * np.sin(w * (np.asarray(t) - 0.02))
    assert np.max(np.abs(lagged - exact)) <= 0.5 * (w * 0.02) ** 2 * 0.01 * 1.01
    with pytest.raises(EffectError, match="sensor.<channel>.<kind>"):
        candidate_elements(["sensor.line1_tension.scale"], array)


def test_bounded_sparse_regression_refuses_a_negative_uptake_and_names_a_steady_load():
    """The issue's wind: a steady surge force of 1.5 mN per float and a pitch moment of 30 uN m.  The library's
    absorption column (a constant heave weight at f = 0.1) cannot take the negative coefficient an upward force
    would need; the generic terms are named in words and units."""
    from fpvjax.discover._regress import bounded_stlsq, describe_term, name_force, stlsq

    rng = np.random.default_rng(1)
    n, nb = 200, 6
    vel = rng.normal(0, 0.03, (n, nb, 6))
    target = np.zeros((n, nb, 6))
    target[:, :, 0] = 1.5e-3
    target[:, :, 4] = 30e-6
    target[:, :, 2] = 0.2e-3  # an upward (negative-weight) heave part
    weight = np.zeros((n, nb, 6))
    weight[:, :, 2] = -0.1 * 0.0135 * 9.81  # absorption at its typical size: -f m0 g in heave
    X = weight.reshape(-1, 1)
    y = target.ravel()
    assert stlsq(X, y)[0] < 0  # unconstrained: a negative water uptake
    assert bounded_stlsq(X, y, [0.0], [18.0])[0] == 0.0  # held to its physical range: none
    generic = {}
    for kind, arr in (("constant", np.ones_like(vel)), ("v|v|", vel * np.abs(vel))):
        for j in range(6):
            col = np.zeros_like(arr)
            col[:, :, j] = arr[:, :, j]
            generic[(kind, j)] = col.ravel()
    dof = np.broadcast_to(np.arange(6), (n, nb, 6)).ravel()
    out = name_force(y, {"absorption (mass_fraction = 0.1 -)": (weight.ravel(), (0.0, 18.0))}, generic, dof)
    assert out["named"] is None and out["library_r2"] < 0.8
    words = [t["words"] for t in out["generic_terms"]]
    # Rows weigh in units of 1 mN and 10 uN m: pitch 3 units, surge 1.5, heave 0.2 (forces and moments alike).
    assert words == ["a steady pitch moment of 30 uN m per float", "a steady surge force of 1.5 mN per float",
                     "a steady heave force of 200 uN per float"], words
    assert out["full_r2"] == pytest.approx(1.0, abs=1e-12)
    assert describe_term("v|v|", 0, 0.012) == "a quadratic surge damping of 12 mN/(m/s)^2"


def test_learned_force_is_neutral_and_its_inputs_are_relative_to_the_base_equilibrium():
    from fpvjax.discover import learned_force

    q_ref = jnp.zeros((6, 6)).at[:, 2].set(-3.57e-3)
    f = learned_force(6, q_ref)
    Model = type("M", (), {"n_bodies": 6})
    x = f.features(0.0, q_ref, jnp.zeros((6, 6)), Model())
    assert x.shape == (6, 15 + 6)
    np.testing.assert_array_equal(np.asarray(x[:, :15]), 0.0)  # at the base equilibrium at rest: zero input
    np.testing.assert_array_equal(np.asarray(x[:, 15:]), np.eye(6))  # the per-float bias input
    assert float(jnp.max(jnp.abs(f.raw(0.0, q_ref, jnp.ones((6, 6)), Model())))) == 0.0  # exactly neutral


def _run(names, n=600, dt=0.01, attrs=None):
    from fpvjax.io import Run

    t = np.arange(n) * dt
    return Run({c: (t, np.sin(t + i)) for i, c in enumerate(names)}, dict(attrs or {}), {})


def test_bad_input_is_refused_before_any_fit_with_the_run_and_the_fix():
    from fpvjax.discover._inputs import DiscoveryInputError, check_runs

    six = [f"body{i}_surge" for i in range(1, 7)] + ["line1_tension"]
    eight = [f"body{i}_surge" for i in range(1, 9)] + ["line1_tension"]
    a, b = _run(six, attrs={"case": "WR2", "wave_period": 1.2}), _run(eight, attrs={"case": "WR5", "wave_period": 1.2})
    with pytest.raises(DiscoveryInputError, match=r"different arrays \(WR2: array \? with 6 floats; WR5: array \? with 8 "
                                                  r"floats\). Suggested solution: discover on the runs of one array"):
        check_runs([a], [b])
    short = _run(six, n=300, attrs={"case": "WR9", "wave_period": 2.0})  # 2.99 s recorded, window from 2 s
    with pytest.raises(DiscoveryInputError, match=r"run 'WR9' is too short for its case: 0.99 s after the window start "
                                                  r"\(2 s\) hold 0.5 wave periods of 2 s; at least 2 are needed. "
                                                  r"Suggested solution: record at least 6 s"):
        check_runs([short])
    with pytest.raises(DiscoveryInputError, match=r"run 'WR2' has no channel\(s\) \['line3_tension'\].*Suggested solution"):
        check_runs([a], channels=["body1_surge", "line3_tension"])
    check_runs([a], [_run(six, attrs={"case": "WR3", "wave_period": 1.2})], channels=["body1_surge"])  # fine: no error


def test_spread_verdict_keeps_a_one_signed_effect_and_withdraws_one_that_fits_run_to_run_structure():
    """The recheck's rule for an effect whose per-run values disagree: the Birge-scaled standard error of the mean."""
    from fpvjax.discover._admissible import spread_verdict

    # A real friction whose per-run fits claim too little uncertainty: 1.4, 1.5, 1.6 mN each +-0.01 (chi2 200 on 2).
    real = consistency({r: {"f": (v, 1e-5)} for r, v in zip("abc", (1.4e-3, 1.5e-3, 1.6e-3))})
    out = spread_verdict(real)
    assert out["stands"] and out["birge"] == pytest.approx(10.0)
    se = out["per_parameter"]["f"]["std_error"]
    assert se == pytest.approx(10.0 * 1e-5 / np.sqrt(3.0))  # the mean's own SE, times the Birge ratio
    assert out["per_parameter"]["f"]["significance"] == pytest.approx(1.5e-3 / se)
    # A term that changes sign between runs falls however small each fit's error...
    flip = spread_verdict(consistency({"a": {"p": (1.0, 0.01)}, "b": {"p": (-0.5, 0.01)}, "c": {"p": (0.8, 0.01)}}))
    assert not flip["stands"] and "changes sign" in flip["reason"]
    # ... and so does one whose one-signed values scatter widely about a mean the scatter makes insignificant:
    # 0.1, 3.0, 0.2 +- 0.05: mean 1.1, Birge ratio 33, scaled SE 0.95: 1.15 SE from 0.
    wide = spread_verdict(consistency({r: {"p": (v, 0.05)} for r, v in zip("abc", (0.1, 3.0, 0.2))}))
    assert not wide["stands"] and wide["per_parameter"]["p"]["significance"] < 2.0


def test_a_flagged_effect_is_reported_with_the_runs_scatter_not_its_joint_standard_error():
    """A flagged effect keeps its value; its reported standard error is the joint fit's times the runs' Birge ratio
    (the reference study's drag: per-run values 1.96-1.98 at +-0.0005, Birge ratio 17), the fit's own beside it;
    every other parameter is left as fitted."""
    from fpvjax.discover._admissible import spread_verdict
    from fpvjax.discover._workflow import spread_scaled

    cons = consistency({r: {"f": (v, 1e-5)} for r, v in zip("abc", (1.4e-3, 1.5e-3, 1.6e-3))})
    birge = spread_verdict(cons)["birge"]
    table = {"effect.pulley_friction.friction_force": {"value": 1.5e-3, "std_error": 5.8e-6, "unit": "N"},
             "ropes.straight.stiffness": {"value": 160.0, "std_error": 0.4, "unit": "N/m"}}
    out = spread_scaled(table, {"effect.pulley_friction.friction_force": birge})
    row = out["effect.pulley_friction.friction_force"]
    assert row["value"] == 1.5e-3 and row["std_error_fit"] == 5.8e-6 and row["birge_ratio"] == pytest.approx(10.0)
    assert row["std_error"] == pytest.approx(5.8e-5)
    # the scaled error covers the runs' scatter about their mean (0.1 mN), which the fit's own does not
    scatter = np.std([1.4e-3, 1.5e-3, 1.6e-3], ddof=1) / np.sqrt(3.0)
    assert row["std_error"] >= 0.9 * scatter > 5.8e-6
    assert out["ropes.straight.stiffness"] == table["ropes.straight.stiffness"]
    assert "std_error_fit" not in table["effect.pulley_friction.friction_force"]  # the input is not changed
    # a ratio below 1 (runs that agree better than their errors) never shrinks the reported error
    assert spread_scaled(table, {"ropes.straight.stiffness": 0.5})["ropes.straight.stiffness"]["std_error"] == 0.4


def _run_fit(values: dict, errors: dict, loss: float, rows: int = 1000):
    from fpvjax.discover._fit import Fit

    return Fit(x=np.zeros(4), active=[0, 1], residuals=np.zeros(rows), jacobian=np.zeros((rows, 4)),
               block_id=np.zeros(rows, int), loss=loss, bic=0.0, n_model_params=1, values=dict(values),
               std_errors=dict(errors))


def test_leave_one_out_measures_each_run_against_the_others_mean():
    """Run a's value 1.968 +- 0.0004 against b and c (2.000 +- 0.0017, 2.001 +- 0.0017): the others' inverse-variance
    mean 2.0005 +- 0.0012, so z = 0.0325 / sqrt(0.0004^2 + 0.0012^2) = 26.6; b against the mean of a and c."""
    from fpvjax.discover._consensus import leave_one_out

    fits = {0: _run_fit({"c": 1.968}, {"c": 4e-4}, 1.0), 1: _run_fit({"c": 2.000}, {"c": 1.7e-3}, 1.0),
            2: _run_fit({"c": 2.001}, {"c": 1.7e-3}, 1.0)}
    out = leave_one_out(fits, ["c"])
    assert out[0][0]["c"] == pytest.approx(2.0005)
    assert out[0][1] == pytest.approx(0.0325 / np.sqrt(4e-4 ** 2 + 1.7e-3 ** 2 / 2), rel=1e-9)
    w = np.array([1 / 4e-4 ** 2, 1 / 1.7e-3 ** 2])
    mean_b = float(w @ [1.968, 2.001] / w.sum())
    assert out[1][0]["c"] == pytest.approx(mean_b)
    assert out[1][1] == pytest.approx(abs(2.000 - mean_b) / np.sqrt(1.7e-3 ** 2 + 1 / w.sum()), rel=1e-9)


def test_a_run_far_from_the_others_is_refitted_from_their_mean_and_kept_only_in_another_basin(monkeypatch):
    """Consensus restarts: every run more than RESTART_Z standard errors from the others' mean is refitted from that
    mean, in the problem's coordinates (here all three: run a's tight wrong value pulls b's and c's reference too);
    a refit is kept when its loss falls by more than one noise variance (loss / rows: run a, from another basin),
    and discarded when it lands in the same minimum (b and c, a smaller fall); a run within RESTART_Z is left."""
    from types import SimpleNamespace

    from fpvjax.discover import _consensus

    class Param:
        scale = 2.0

        def unconstrained(self, value):
            return value / self.scale

    problem = SimpleNamespace(names=["c"], params=[Param()], labels=["a", "b", "c"], n_params=1,
                              offset_index=lambda k: 1 + k)
    fits = {0: _run_fit({"c": 1.968}, {"c": 4e-4}, 9.4e-4), 1: _run_fit({"c": 2.000}, {"c": 1.7e-3}, 6.5e-4),
            2: _run_fit({"c": 2.001}, {"c": 1.7e-3}, 6.0e-4)}
    falls = {0: 1.8e-4, 1: 5e-7, 2: 2e-8}  # one variance is loss / 998 rows: 9.4e-7, 6.5e-7, 6.0e-7
    starts = {}

    def refit(problem, active, x, bounded, iterations, runs=None, **_):
        (k,) = runs
        starts[k] = x[0] * Param.scale
        return _run_fit({"c": 1.9997 if k == 0 else fits[k].values["c"]}, {"c": 4e-4}, fits[k].loss - falls[k])

    monkeypatch.setattr(_consensus, "bounded_fit", refit)
    out = _consensus.consensus_restarts(problem, fits, [0], [0], 4)
    loo = _consensus.leave_one_out(fits, ["c"])
    assert starts == pytest.approx({k: loo[k][0]["c"] for k in fits}) and starts[0] == pytest.approx(2.0005)
    assert out[0].restarted and out[0].values["c"] == 1.9997 and out[0].loss == pytest.approx(7.6e-4)
    assert out[1] is fits[1] and out[2] is fits[2] and not fits[0].restarted
    starts.clear()  # runs that agree (b and c within 3 standard errors of the others) are not refitted
    agree = {k: _run_fit({"c": v}, {"c": 1.7e-3}, 6e-4) for k, v in enumerate((1.998, 2.000, 2.002))}
    assert _consensus.consensus_restarts(problem, agree, [0], [0], 4) == agree and not starts


def test_a_learned_term_is_named_only_when_it_holds_with_one_value_in_every_training_run():
    """Two training runs: a steady surge force of 1.5 mN in both (physical: named), and a steady pitch moment of
    60 uN m in one run and 6 uN m in the other (a term standing in for something else: run-dependent, not named);
    a library column that fits both runs with one coefficient keeps its name, one that needs two loses it."""
    from fpvjax.discover._regress import name_force, per_run_consistency

    rng = np.random.default_rng(3)
    n, nb = 150, 6
    dof = np.broadcast_to(np.arange(6), (n, nb, 6)).ravel()

    def run(pitch, uptake):
        target = np.zeros((n, nb, 6))
        target[:, :, 0] = 1.5e-3
        target[:, :, 4] = pitch
        weight = np.zeros((n, nb, 6))
        weight[:, :, 2] = -0.1 * 0.0135 * 9.81 * (1.0 + 0.2 * rng.standard_normal((n, nb)))  # a varying column
        target[:, :, 2] = uptake * weight[:, :, 2]
        generic = {}
        for j in range(6):
            col = np.zeros((n, nb, 6))
            col[:, :, j] = 1.0
            generic[("constant", j)] = col.ravel()
        return target.ravel(), {"absorption (mass_fraction = 0.1 -)": (weight.ravel(), (0.0, 18.0))}, generic, dof

    for uptakes, library_kept in (((0.5, 0.5), True), ((0.9, 0.1), False)):
        runs = [run(60e-6, uptakes[0]), run(6e-6, uptakes[1])]
        y = np.concatenate([r[0] for r in runs])
        lib = {k: (np.concatenate([r[1][k][0] for r in runs]), v[1]) for k, v in runs[0][1].items()}
        gen = {k: np.concatenate([r[2][k] for r in runs]) for k in runs[0][2]}
        out = per_run_consistency(name_force(y, lib, gen, np.concatenate([r[3] for r in runs])), runs)
        terms = {(t["kind"], t["dof"]): t for t in out["generic_terms"]}
        surge, pitch = terms[("constant", "surge")], terms[("constant", "pitch")]
        assert surge["consistent"] and surge["per_run"] == pytest.approx([1.5e-3, 1.5e-3], rel=1e-9)
        assert not pitch["consistent"] and pitch["per_run"] == pytest.approx([60e-6, 6e-6], rel=1e-9)
        assert pitch["value"] == pytest.approx(33e-6, rel=1e-9)  # the joint fit: the mean of the two
        named, _, rest = out["summary_terms"].partition("; run-dependent")
        assert "a steady surge force of 1.5 mN per float" in named and "pitch" not in named
        assert rest.startswith(", so not named: ") and \
            "a steady pitch moment (60 uN m / 6 uN m in the training runs)" in rest, out["summary_terms"]
        assert out["library_consistent"] is library_kept
    # one training run: nothing to compare, every term kept
    single = run(60e-6, 0.5)
    out = per_run_consistency(name_force(single[0], single[1], single[2], single[3]), [single])
    assert all(t["consistent"] for t in out["generic_terms"])


def test_the_learned_rope_tension_starts_neutral_and_acts_between_the_floats(db, array):
    """Zero at start (loads and channels); once trained, its loads on the floats sum to zero (an internal force along
    each rope) and the rope's tension channel carries the learned increment."""
    import equinox as eqx
    import jax

    from fpvjax.discover._learned_ropes import learned_rope_tension
    from fpvjax.model import assemble, quasi_static_mooring, ropes_from_array

    model = assemble(array, db, forces=(ropes_from_array(array), quasi_static_mooring(array)))
    ropes = model.element("ropes")
    term = learned_rope_tension(len(ropes.rope_names), [1e-5, 1e-3, 1e-3])
    model = model.with_forces(term)
    q = jnp.zeros((6, 6)).at[3, 0].set(1e-3).at[1, 5].set(0.05)
    v = jnp.zeros((6, 6)).at[3, 0].set(0.01)
    f, _ = term(0.0, q, v, None, model)
    assert float(jnp.max(jnp.abs(f))) == 0.0
    base = ropes.outputs(0.0, q, v, None, model)
    assert all(float(term.outputs(0.0, q, v, None, model)[k]) == float(base[k]) for k in base)
    last = term.mlp.layers[-1]
    trained = eqx.tree_at(lambda e: e.mlp.layers[-1].weight, term,
                          jax.random.normal(jax.random.PRNGKey(3), last.weight.shape) * 0.5)
    model = model.with_forces(trained)
    f, _ = trained(0.0, q, v, None, model)
    dt = trained.raw(0.0, q, v, model)
    assert float(jnp.min(jnp.abs(dt))) > 1e-6  # a real increment on every rope
    np.testing.assert_allclose(np.asarray(jnp.sum(f[:, :3], axis=0)), 0.0, atol=1e-15)  # forces cancel pairwise
    out = trained.outputs(0.0, q, v, None, model)
    for i, n in enumerate(ropes.rope_names):
        assert float(out[f"{n}_tension"]) == pytest.approx(float(base[f"{n}_tension"] + dt[i]), rel=1e-12)


def test_only_the_networks_and_gains_train_not_the_reference_or_the_scales():
    """Adam's unit-size steps on the reference equilibrium (mm) or the input scales would move them by centimetres."""
    import equinox as eqx

    from fpvjax.discover import learned_force
    from fpvjax.discover._learned import _trainable
    from fpvjax.discover._learned_ropes import learned_rope_tension

    learned = (learned_force(6, jnp.zeros((6, 6)).at[:, 2].set(-3.57e-3)), learned_rope_tension(10, [1e-5, 1e-3, 1e-3]))
    params, _ = eqx.partition(learned, _trainable(learned))
    assert params[0].q_ref is None and params[0].input_scale is None and params[0].output_scale is None
    assert params[1].input_scale is None and params[1].output_scale is None
    n_mlp = sum(x.size for part in learned for x in jax_leaves(part.mlp))
    assert sum(x.size for x in jax_leaves(params)) == n_mlp + 6 + 1  # and the output gains (6 DOFs; one for the ropes)


def jax_leaves(tree):
    import equinox as eqx
    import jax

    return [x for x in jax.tree.leaves(tree) if eqx.is_inexact_array(x)]


def test_the_rope_terms_name_a_length_error_and_a_hysteresis_and_refuse_a_term_that_changes_between_runs():
    """Synthetic rope signals: three ropes 0.05 mm short (k delta = 9.15 mN while taut) are read back as a length
    error; a tension up by 30 % of itself while stretching as a hysteretic damping; a rate term whose coefficient
    changes sign between the two runs (0.01 and -0.005 N s/m) is run-dependent."""
    from fpvjax.discover._learned_ropes import name_tension

    rng = np.random.default_rng(0)
    names = tuple(f"rope{i + 1}" for i in range(10))
    k = np.full(10, 183.0)

    def cols(n=800):
        x = rng.normal(2e-5, 2e-5, (n, 10))
        taut = (x > 0).astype(float)
        rate = rng.normal(0.0, 3e-3, (n, 10))
        tension = k * np.maximum(x, 0.0)
        v0 = 0.1 * np.std(rate)
        return {"taut": taut, "extension": np.maximum(x, 0.0), "rate": rate * taut,
                "T tanh(v/v0)": tension * np.tanh(rate / v0), "slack": 1.0 - taut}

    short = np.zeros(10)
    short[[0, 3, 5]] = 5e-5
    runs = [(c["taut"] * k * short, c) for c in (cols(), cols())]
    terms = name_tension(runs, k, names)
    assert [t["kind"] for t in terms] == ["taut"] and terms[0]["consistent"]
    np.testing.assert_allclose(terms[0]["per_rope"], k * short, atol=1e-12)
    assert terms[0]["words"] == ("a steady extra tension while taut in rope1, rope4, rope6 of 9.15 mN on average "
                                 "(as if shorter by 0.05 mm)")
    runs = [(0.3 * c["T tanh(v/v0)"], c) for c in (cols(), cols())]
    terms = name_tension(runs, k, names)
    assert terms[0]["kind"] == "T tanh(v/v0)" and terms[0]["value"] == pytest.approx(0.3, rel=1e-9)
    assert terms[0]["words"].endswith("in every rope: the tension up by 30 % of the rope's tension while it stretches, "
                                      "down as much while it relaxes")
    a, b = cols(), cols()
    terms = name_tension([(0.01 * a["rate"], a), (-0.005 * b["rate"], b)], k, names)
    assert terms[0]["kind"] == "rate" and terms[0]["value"] > 0 and not terms[0]["consistent"], terms[0]
    assert terms[0]["per_run"][0] == pytest.approx(0.01) and terms[0]["per_run"][1] == pytest.approx(-0.005)


def test_the_described_terms_as_elements_reproduce_the_loads_they_name(db, array):
    """The description check simulates the named terms as elements: the per-float terms give their coefficients
    (a steady surge force and pitch moment on every float, a heave stiffness about the reference), and the rope
    terms "a steady extra tension k delta while taut" and "T tanh(rate/v0)" give exactly the blind suite's
    rope-length and hysteresis truths, loads and tension channels."""
    from discover_truths import RopeHysteresis, RopeLengthErrors

    from fpvjax.discover._described import float_terms, rope_terms
    from fpvjax.model import assemble, quasi_static_mooring, ropes_from_array

    q_ref = jnp.zeros((6, 6)).at[:, 2].set(-3.57e-3)
    e = float_terms([{"kind": "constant", "dof": "surge", "value": 1.5e-3},
                     {"kind": "constant", "dof": "pitch", "value": 3e-5},
                     {"kind": "x", "dof": "heave", "value": -2.0}], q_ref, np.full(6, 1e-3))
    Model = type("M", (), {"n_bodies": 6})
    q = q_ref.at[:, 2].add(1e-3)
    f, _ = e(0.0, q, jnp.zeros((6, 6)), None, Model())
    np.testing.assert_allclose(np.asarray(f[:, [0, 2, 4]]), np.tile([1.5e-3, -2e-3, 3e-5], (6, 1)), rtol=1e-12)
    assert float(jnp.max(jnp.abs(f[:, [1, 3, 5]]))) == 0.0

    model = assemble(array, db, forces=(ropes_from_array(array), quasi_static_mooring(array)))
    ropes = model.element("ropes")
    assert float(jnp.max(jnp.abs(ropes.damping))) == 0.0  # T here is the law's tension, as in the hysteresis truth
    nr = len(ropes.rope_names)
    short = np.zeros(nr)
    short[[0, 3, 5]] = 5e-5
    q = jnp.zeros((6, 6)).at[3, 0].set(2e-5).at[1, 5].set(0.02).at[4, 1].set(-1e-5)
    v = jnp.zeros((6, 6)).at[3, 0].set(2e-3).at[2, 5].set(0.01)
    pairs = [(RopeLengthErrors(name="truth", shortening=jnp.asarray(short)),
              rope_terms([{"kind": "taut", "per_rope": (np.asarray(ropes.stiffness) * short).tolist()}], nr, 1e-3)),
             (RopeHysteresis(name="truth", eta=jnp.asarray(0.3)),
              rope_terms([{"kind": "T tanh(v/v0)", "per_rope": [0.3] * nr}], nr, 1e-3))]
    for truth, described in pairs:
        ft, _ = truth(0.0, q, v, None, model)
        fd, _ = described(0.0, q, v, None, model)
        assert float(jnp.max(jnp.abs(ft))) > 1e-6
        np.testing.assert_allclose(np.asarray(fd), np.asarray(ft), rtol=1e-12, atol=1e-18)
        ot, od = truth.outputs(0.0, q, v, None, model), described.outputs(0.0, q, v, None, model)
        for k in ot:
            assert float(od[k]) == pytest.approx(float(ot[k]), rel=1e-12, abs=1e-18)


def test_a_named_term_the_records_do_not_see_is_found_by_dropping_it():
    """Each named term's part is what the description loses without it: with the wind's steady surge and pitch
    closing 60 % and 35 % of the gap and a steady heave closing none (it only sinks the floats), the heave term's
    part is zero and it alone is unseen; a single term's part is the whole closure (no extra simulation)."""
    from fpvjax.discover._described import SEEN, term_parts

    share = {"surge": 0.60, "pitch": 0.35, "heave": 0.0}
    calls = []

    def closed_of(some):
        calls.append(len(some))
        return sum(share[t["dof"]] for t in some)

    terms = [{"dof": d} for d in ("pitch", "surge", "heave")]
    closed, parts = term_parts(terms, closed_of)
    assert closed == pytest.approx(0.95) and parts == pytest.approx([0.35, 0.60, 0.0])
    assert calls == [3, 2, 2, 2]
    assert [t["dof"] for t, p in zip(terms, parts) if p < SEEN * closed] == ["heave"]
    calls.clear()
    assert term_parts(terms[:1], closed_of) == (pytest.approx(0.35), [pytest.approx(0.35)]) and calls == [1]


def test_a_learned_correction_that_closed_little_of_the_gap_has_nothing_named():
    """Below LEARNED_MIN of the gap the named terms are not simulated and not named, whatever they would close (the
    checker's held-out simulation must not run: problem and model are None here); the summary says why."""
    from fpvjax.discover._described import LEARNED_MIN, check_description, description_sentence

    terms = [{"kind": "constant", "dof": "surge", "value": 3.8e-4, "words": "a steady surge force of 380 uN per float"}]
    d = check_description(None, object(), None, terms, ropes=False, q_ref=None, model=None, qs=[], vs=[],
                          gap_of=lambda e: 1.0, gap=0.06)
    assert not d["holds"] and d["learned_short"] and d["unseen"] == [] and LEARNED_MIN == 0.5
    assert "closes 6 % of the gap" in description_sentence(d, 0.06) and "not identified" in description_sentence(d, 0.06)
