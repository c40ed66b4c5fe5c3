"""The blind suite: the discrepancy workflow on seeded truths it does not see (issue thresholds).

The truths are force elements in ``tests/discover_truths.py`` (out of the library) or library
effects at magnitudes and on cases the other proofs do not use; each scenario is the blind-suite
script's (``benchmarks/discovery_blind.py``), which also records every run for the docs table.
All are ``-m slow`` (the shortest, the issue's own failing case with its one tempting candidate, is
a whole discovery of about 90 s); the default suite holds the honesty rules' quick cases
(``tests/test_discover_honesty.py``, ``test_discover_ropes.py``, ``test_discover_direct.py``).
"""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.mark.slow  # a whole discovery run (~90 s on two idle cores); the honesty rules' quick cases are in test_discover_honesty.py
def test_steady_wind_is_not_explained_by_an_unphysical_rope_slack(db, array):
    """The issue's case: a steady horizontal load of 1.5 mN per float and its pitch moment (not in the library),
    WR5 trained, WR3 held out, 6 s, 5 % noise.  The old workflow accepted rope_slack with a compression fraction of
    -0.0012 for a 5 % held-out gain; now the fit stays in [0, 1] and rope_slack is not added, and the noise floor
    estimated from the records lies where the true model's held-out error does on such runs (0.05-0.075: 5 % noise
    on every channel plus the load cell's rounding; ``NOISE_FLOOR`` in test_discover.py)."""
    import discovery_blind as blind
    from discover_truths import make

    from fpvjax.discover import discover

    element, _ = make("wind", array)
    train, hold = blind._runs({}, (("WR5",), ("WR3",)), 0, db, extra=element)
    result = discover(train, hold, candidates=("rope_slack",), db=db, max_steps=1)
    assert result.effects == [], [s.to_dict() for s in result.steps]
    rej = result.rejected
    assert rej is not None and rej.effect == "rope_slack"
    if rej.checks:  # fitted fully: its value stayed in the range, and a rule the data do not pass says why
        check = rej.checks["rope_slack"]
        assert 0.0 <= check["parameters"]["effect.rope_slack.compression_fraction"]["value"] <= 1.0
        assert not check["accepted"] and any(w in check["reason"] for w in ("not supported", "BIC", "gap", "inconsistent"))
    fitted = result.ranking[0].parameters["effect.rope_slack.compression_fraction"]
    assert 0.0 <= fitted <= 1.0, fitted  # the screen's estimate is held in the range too
    floor = result.base["noise_floor"]
    assert 0.8 * 0.05 <= floor <= 1.2 * 0.075, floor  # measured 0.0570
    assert result.base["heldout_error"] > 5 * floor  # the wind leaves a gap the library cannot close
    print(f"wind / rope_slack: base held-out {result.base['heldout_error']:.4g}, floor {floor:.4g}; not added: "
          f"{rej.explained}")


def _scenario(name, db, array, seed=0):
    import discovery_blind as blind

    return blind.run_scenario(name, seed, db, array, learned_steps=40)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wind", "rope_lengths", "rope_hysteresis", "reflection", "sum_frequency",
                                  "turning_current"])
def test_out_of_library_truth(db, array, name):
    """No library effect outside its range is ever accepted; the learned correction runs without a NaN; and what
    it names is right or nothing is named: a description whose terms, simulated alone, close half the learned
    correction's gap names the truth's DOF.  (The issue's counts - at least half the gap closed and the right DOF
    and kind in four of six - are over the six truths together: the table in docs/discovery-honesty.md.)"""
    e = _scenario(name, db, array)
    assert e["accepted_in_range"], e
    assert e["training_loss_finite"], e
    assert not e["description_holds"] or e["right_dof"], (e["top_term"], e["description"])
    print(name, e["accepted"], e["learned_gap_closed"], e["top_term"], e["right_dof"], e["right_kind"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["friction_1mN", "absorption_8pc", "cubic_2e4", "absorption_friction"])
def test_in_library_truth_at_new_magnitudes_and_cases(db, array, name):
    e = _scenario(name, db, array)
    assert e["named_first"], e
    assert all(e["within_15pc"].values()), e
    assert e["accepted_in_range"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sensor_gain", "sensor_lag"])
def test_measurement_artifact_is_named_as_a_sensor_effect(db, array, name):
    e = _scenario(name, db, array)
    assert e["first"] is not None and e["first"].startswith("sensor."), e
    assert e["named_first"] and not e["physics_before_sensor"], e
    assert all(e["within_15pc"].values()), e


@pytest.mark.slow
def test_no_effect_over_twenty_noise_seeds(db, array):
    false = []
    for seed in range(20):
        e = _scenario("no_effect", db, array, seed=seed)
        false += e["accepted"]
    assert len(false) <= 1, false
    assert math.isfinite(e["noise_floor"])
