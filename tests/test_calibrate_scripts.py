"""The task scripts in ``calibrate/`` run end to end on short synthetic runs and their reports hold the truth.

Each script is a separate program (its own compile), so these are ``slow``: about 1-3 min each on 2 cores.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(script: str, out: Path, *args: str) -> dict:
    res = subprocess.run([sys.executable, str(ROOT / "calibrate" / script), "--out", str(out), *args],
                         capture_output=True, text=True, timeout=1800, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "report:" in res.stdout or (out / "summary.json").exists(), res.stdout[-2000:]
    summary = out / "summary.json"
    return json.loads((summary if summary.exists() else out / "calibration.json").read_text())


@pytest.mark.slow
def test_decay_damping_script_recovers_the_decay_damping(tmp_path):
    _run("decay_damping.py", tmp_path / "decay", "--duration", "6")
    d = json.loads((tmp_path / "decay" / "summary.json").read_text())["decays"]
    assert set(d) == {"surge", "sway"}
    for dof, row in d.items():
        assert row["value"] == pytest.approx(0.5, rel=0.05), (dof, row)
        assert abs(row["value"] - 0.5) <= 3 * row["std_error"] or abs(row["value"] - 0.5) <= 0.01, (dof, row)
        assert (tmp_path / "decay" / dof / "loss_history.png").stat().st_size > 10_000


@pytest.mark.slow
def test_per_case_damping_script_recovers_each_cases_value(tmp_path):
    d = _run("per_case_damping.py", tmp_path / "per_case", "--cases", "WR1", "WR5", "--duration", "6")
    for case, row in d["cases"].items():
        assert row["fitted"] == pytest.approx(row["truth"], rel=0.05), (case, row)


@pytest.mark.slow
def test_joint_damping_script_improves_every_run(tmp_path):
    d = _run("joint_damping.py", tmp_path / "joint", "--cases", "WR1", "WR5", "--duration", "6")
    before, after = d["per_run_misfit"]["before"], d["per_run_misfit"]["after"]
    assert set(before) == {"WR1", "WR5"}
    assert all(after[k] < before[k] for k in before), (before, after)
    assert d["parameters"]["damping.quadratic.surge"]["std_error"] > 0


@pytest.mark.slow
def test_rope_stiffness_script_recovers_both_stiffnesses(tmp_path):
    d = _run("rope_stiffness.py", tmp_path / "ropes", "--duration", "6")
    for name, truth in (("ropes.straight.stiffness", 160.0), ("ropes.diagonal.stiffness", 110.0)):
        assert d["parameters"][name]["value"] == pytest.approx(truth, rel=0.10), (name, d["parameters"][name])


@pytest.mark.slow
def test_discover_hidden_effect_script_names_the_hidden_friction(tmp_path):
    """The end-to-end discovery script on its default scenario (2 mN pulley friction hidden in WR2 + WR5, WR3 held
    out): friction found and nothing else, the report written, the damping kept (it is real in the truth)."""
    out = tmp_path / "discover"
    res = subprocess.run([sys.executable, str(ROOT / "calibrate" / "discover_hidden_effect.py"), "--out", str(out)],
                         capture_output=True, text=True, timeout=1800, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    found = json.loads((out / "hidden.json").read_text())
    assert found == {"hidden": {"pulley_friction": {"friction_force": pytest.approx(2e-3)}}, "found": ["pulley_friction"]}
    result = json.loads((out / "result.json").read_text())
    assert result["dropped"] == [] and result["eliminations"][0]["dropped"] is False
    assert "backward elimination after pulley_friction: damping.quadratic.surge" in res.stdout
    assert (out / "summary.md").read_text().count("Backward elimination") == 1
