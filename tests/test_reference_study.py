"""The reference study's programme end to end (slow: about 3 minutes in quick mode on 2 cores)."""

import json

import pytest


@pytest.mark.slow
def test_reference_study_quick(tmp_path):
    from fpvjax.study import reference_study

    figures = reference_study(tmp_path, quick=True)
    data = json.loads((tmp_path / "figures.json").read_text())
    assert set(data["regular"]) == {f"WR{i}" for i in range(1, 11)} and set(data["irregular"]) == {"WIRR1", "WIRR2", "WIRR3"}
    for name in figures["plots"]:
        assert (tmp_path / name).stat().st_size > 5000
    # heave follows these long waves (RAO ~ 1); the moored surge/sway decays ring near the 1.33 s mooring mode
    assert all(0.95 < d["rao_body1"]["heave"]["amplitude"] < 1.05 for d in data["regular"].values())
    assert data["decay"]["moored_surge"]["natural_period_s"] == pytest.approx(1.33, rel=0.03)
    assert data["modes"][0]["description"].startswith("collective s")
    # the reference study's finding: fewer diagonal-rope snatch events with softer diagonal ropes
    rows = data["rope_stiffness_WR10"]
    assert rows[0]["diagonal_snatch_events"] <= rows[-1]["diagonal_snatch_events"]
