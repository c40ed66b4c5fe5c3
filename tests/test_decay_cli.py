"""`fpvjax decay`: the moored array's surge decay against the modal analysis, and its damping fit."""

import json

import pytest

from fpvjax.cli._main import main


def test_moored_surge_decay_matches_the_modal_period(capsys, tmp_path, array, db):
    """The time-domain decay (A_inf + radiation memory) rings at the period of the modal analysis with A(omega)
    iterated at the mode (within 1 %), not at the A_inf period (3.7 % shorter): the memory carries the
    frequency dependence of the added mass."""
    from fpvjax.sim import case_model, modal_analysis

    out = tmp_path / "decay.nc"
    code = main(["decay", "--dof", "surge", "--offset", "300mm", "--duration", "16", "--out", str(out), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["moored"] and data["offset"] == pytest.approx(0.3) and data["n_cycles"] >= 8
    model, _ = case_model(array, None, db=db)
    with_a_omega = modal_analysis(model, db=db, added_mass="frequency", n=2)
    with_a_inf = modal_analysis(model, n=2)
    surge = next(m for m in with_a_omega if m.description == "collective surge of the array")
    surge_inf = next(m for m in with_a_inf if m.description == "collective surge of the array")
    assert data["undamped_period_s"] == pytest.approx(surge.period_s, rel=0.01)
    assert abs(data["undamped_period_s"] / surge_inf.period_s - 1) > 0.02
    # the reference decay damping 5e-7 N/(mm/s)^2 = 0.5 N/(m/s)^2 per float, found again from the decrements within 20 %
    assert data["parameters"]["damping.quadratic.surge"] == pytest.approx(0.5)
    assert data["damping_fit"]["per_float"]["quadratic_damping"] == pytest.approx(0.5, rel=0.2)
    assert out.exists()


def test_decay_bad_input(capsys):
    assert main(["decay", "--dof", "surge", "--offset", "0"]) == 2
    assert "non-zero" in capsys.readouterr().err
    assert main(["decay", "--dof", "heave", "--offset", "3kg"]) == 2
    assert "does not match" in capsys.readouterr().err
