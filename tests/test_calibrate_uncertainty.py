"""Issue 23 on real record lengths (slow): fits that reach the optimum, standard errors that cover the truth.

* Three cases (20-30 s runs, 3-4 parameters, regular and irregular waves, a steep case whose ropes
  snatch): the fit from the model's defaults reaches a loss no higher than the fit started at the
  truth (1e-6 relative) and every parameter within one standard error of it.
* Coverage: ``calibrate/coverage.py`` over 20 seeds of the demo's set and of issue 23's WR3 case
  (10 s records), and of the WR3 case on its own 30 s record: the fraction of truths within 1 and 2
  standard errors inside the 95 % binomial bands around 68.3 % and 95.4 %.

The default suite's quick versions are in ``tests/test_calibrate.py``
(``test_fit_from_the_start_reaches_the_fit_from_the_truth``, the covariance tests).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fpvjax.calibrate._restart import RESTART_RATIO
from fpvjax.calibrate import DEFAULT_TENSION_RESOLUTION, calibrate, synthesize

ROOT = Path(__file__).resolve().parents[1]

CASES = {
    # issue 23's run: `fpvjax synth --case WR3 --param ropes.diagonal.stiffness=100 --param
    # damping.quadratic.surge=3.0 --duration 30 --seed 3`, fitted from the defaults
    "wr3-30s": {"case": "WR3", "duration": 30.0, "seed": 3,
                "truth": {"ropes.diagonal.stiffness": 100.0, "damping.quadratic.surge": 3.0},
                "fit": ["damping.quadratic.surge", "ropes.diagonal.stiffness", "ropes.straight.stiffness"],
                "nominal": {"ropes.straight.stiffness": 183.0}},
    "irregular-20s": {"case": "WIRR2", "duration": 20.0, "seed": 4,
                      "truth": {"damping.quadratic.surge": 3.5, "ropes.straight.stiffness": 160.0,
                                "ropes.diagonal.stiffness": 115.0, "mooring.spring_stiffness": 1.1},
                      "fit": ["damping.quadratic.surge", "ropes.straight.stiffness", "ropes.diagonal.stiffness",
                              "mooring.spring_stiffness"], "nominal": {}},
    "snatch-20s": {"case": "WR10", "duration": 20.0, "seed": 5,
                   "truth": {"damping.quadratic.surge": 0.1, "ropes.straight.stiffness": 160.0,
                             "ropes.diagonal.stiffness": 115.0},
                   "fit": ["damping.quadratic.surge", "ropes.straight.stiffness", "ropes.diagonal.stiffness"], "nominal": {}},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_fit_from_the_defaults_reaches_the_fit_from_the_truth(name):
    spec = CASES[name]
    run = synthesize(spec["case"], params=spec["truth"], duration=spec["duration"], seed=spec["seed"],
                     tension_resolution=DEFAULT_TENSION_RESOLUTION)
    truth = {**spec["nominal"], **spec["truth"]}
    from_defaults = calibrate(run, spec["fit"], measure_cost=False)
    from_truth = calibrate(run, spec["fit"], initial={k: truth[k] for k in spec["fit"]}, measure_cost=False)
    for result in (from_defaults, from_truth):
        assert result.converged and result.criterion == "standard-errors", (name, result.stop_reason)
    assert from_defaults.loss_final <= from_truth.loss_final * (1 + 1e-6), (from_defaults.loss_final, from_truth.loss_final)
    for k in spec["fit"]:
        gap = abs(from_defaults.parameters[k] - from_truth.parameters[k]) / from_truth.std_errors[k]
        assert gap <= 1.0, (name, k, gap)
    # started in the right basin: ends near the noise floor, no restart, no warning
    assert from_truth.restart["tried"] == [] and from_truth.loss_final < RESTART_RATIO * from_truth.restart["noise_floor_loss"]
    assert not any("noise floor" in w for w in from_truth.warnings + from_defaults.warnings)
    r = from_defaults.restart
    if name == "irregular-20s":  # the time loss's second basin: reached only through the statistics-first restart
        assert r["kept"] == "restart" and r["tried"] == ["statistics"], r
        assert r["first_loss"] > RESTART_RATIO * r["noise_floor_loss"]
        assert "restart: the time fit stopped at" in from_defaults.table()
    if name == "snatch-20s":  # a well a few percent wide in the straight ropes: reached only through the scans
        assert r["kept"] == "scan" and r["tried"] == ["statistics", "scans"], r
        assert any(m["parameter"] == "ropes.straight.stiffness" for m in r["scans"]["moves"]), r["scans"]


@pytest.mark.slow
def test_standard_errors_cover_the_truth_over_20_seeds(tmp_path):
    out = tmp_path / "coverage.json"
    res = subprocess.run([sys.executable, str(ROOT / "calibrate" / "coverage.py"), "--seeds", "20", "--duration", "10",
                          "--json", str(out)], capture_output=True, text=True, timeout=7200, cwd=ROOT, check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    data = json.loads(out.read_text())
    for s in data["sets"]:
        assert s["trials"] >= 40
        assert s["band_1se"][0] <= s["within_1se"] <= s["band_1se"][1], s["set"]
        assert s["band_2se"][0] <= s["within_2se"] <= s["band_2se"][1], s["set"]


@pytest.mark.slow  # about 14 minutes: 20 fits of the 30 s record
def test_standard_errors_cover_the_truth_on_the_30_s_record_over_20_seeds(tmp_path):
    out = tmp_path / "coverage.json"
    res = subprocess.run([sys.executable, str(ROOT / "calibrate" / "coverage.py"), "--set", "wr3", "--seeds", "20",
                          "--duration", "30", "--json", str(out)], capture_output=True, text=True, timeout=7200, cwd=ROOT,
                         check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    (s,) = json.loads(out.read_text())["sets"]
    assert s["duration_s"] == 30.0 and s["trials"] >= 60
    assert s["band_1se"][0] <= s["within_1se"] <= s["band_1se"][1]
    assert s["band_2se"][0] <= s["within_2se"] <= s["band_2se"][1]

