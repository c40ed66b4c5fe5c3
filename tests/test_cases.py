"""Load cases, Froude scaling of runs, parameter values with units, and `fpvjax simulate`."""

import json
import math

import numpy as np
import pytest

from fpvjax.cases import CASES, CaseError, load_case, load_cases, scale_run
from fpvjax.cli._main import main
from fpvjax.io import Run, read_run
from fpvjax.model import UnitError, parse_quantity

# spec table: id, full-scale T [s], full-scale H [m], model T [s], model H [mm], damping N/(mm/s)^2
SPEC_REGULAR = [("WR1", 7.8, 1.9, 1.00, 31.67, 2.5e-6), ("WR3", 9.3, 2.7, 1.20, 45, 4.5e-6),
                ("WR7", 11.8, 4.5, 1.52, 75, 6e-6), ("WR10", 12.0, 15.3, 1.55, 255, 7e-8)]


@pytest.mark.parametrize("name, tf, hf, tm, hm, b2", SPEC_REGULAR)
def test_regular_cases_carry_the_spec_numbers(name, tf, hf, tm, hm, b2):
    c = load_case(name)
    assert c.kind == "regular" and c.heading_deg == 0.0
    assert c.wave_height == pytest.approx(hm * 1e-3) and c.wave_period == pytest.approx(tm)
    assert c.quadratic_surge_damping == pytest.approx(b2 * 1e6)  # N/(mm/s)^2 -> N/(m/s)^2
    assert c.parameters() == {"damping.quadratic.surge": pytest.approx(b2 * 1e6)}


def test_spec_full_and_model_scale_columns_agree_by_froude():
    """Every regular case: T_full = T_model sqrt(60) and H_full = 60 H_model within the table's rounding (1.5 %)."""
    for c in CASES.values():
        if c.kind != "regular":
            continue
        assert c.wave_period * math.sqrt(60) == pytest.approx(c.full_scale_period, rel=0.015), c.name
        assert c.wave_height * 60 == pytest.approx(c.full_scale_height, rel=0.015), c.name


def test_irregular_cases_are_scaled_from_full_scale():
    c = load_case("WIRR3")
    assert c.kind == "irregular" and c.wave_height == pytest.approx(7.2 / 60) and c.wave_period == pytest.approx(1.41)
    assert c.wave().hs == pytest.approx(0.12) and c.wave().gamma == 3.3
    assert load_case("wirr1").name == "WIRR1"  # names are case-insensitive


def test_user_cases_from_toml_with_full_scale_input(tmp_path):
    path = tmp_path / "cases.toml"
    path.write_text('[[case]]\nname = "storm"\nkind = "regular"\nwave_height = 6.0\nwave_period = 15.0\nscale = 60\n'
                    '[[case]]\nname = "calm"\nkind = "decay"\nduration = 12.0\n')
    storm, calm = load_cases(path)
    assert storm.wave_height == pytest.approx(0.1) and storm.wave_period == pytest.approx(15.0 / math.sqrt(60))
    assert storm.full_scale_height == 6.0 and storm.duration == pytest.approx(30 * storm.wave_period)
    assert calm.kind == "decay" and calm.wave() is None and calm.duration == 12.0
    assert load_case("storm", path) == storm


@pytest.mark.parametrize("text, message", [
    ('[[case]]\nname = "x"\nkind = "regular"\nwave_height = 0.1\n', "needs wave_height > 0"),
    ('[[case]]\nname = "x"\nkind = "swell"\n', "kind must be one of"),
    ('[[case]]\nname = "x"\nkind = "regular"\nwave_height = 0.1\nwave_period = 1\ncolour = 3\n', "unknown keys ['colour']"),
    ('[[case]]\nname = "x"\nkind = "regular"\nwave_height = -1\nwave_period = 1\n', "wave_height must be a finite number >= 0"),
    ("x = 1\n", "holds no [[case]] tables"),
])
def test_bad_case_files(tmp_path, text, message):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(CaseError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_cases(path)


def test_unknown_case_lists_the_known_ones():
    with pytest.raises(CaseError, match="Known cases: WR1, WR2"):
        load_case("WR11")


def test_steady_window_is_whole_periods_at_the_end():
    c = load_case("WR3")
    t0, t1 = c.steady_window(30.0)
    assert t1 == 30.0 and (t1 - t0) / c.wave_period == pytest.approx(10.0)


def test_scale_run_round_trips_and_scales_by_froude():
    t = np.arange(0, 2, 0.01)
    run = Run({"body1_surge": (t, 0.01 * np.sin(t)), "body1_pitch": (t, 0.1 * np.cos(t)), "line1_tension": (t, 0.245 + 0 * t)},
              attrs={"case": "WR3", "kind": "regular", "wave_height": 0.045, "wave_period": 1.2, "scale": 1.0})
    full = scale_run(run, 60.0, density_ratio=1.025)
    tf, xf = full.channel("body1_surge")
    assert tf[-1] == pytest.approx(t[-1] * math.sqrt(60)) and xf.max() == pytest.approx(60 * 0.01 * np.sin(t).max())
    assert full.channel("body1_pitch")[1].max() == pytest.approx(0.1)  # angles do not scale
    assert full.channel("line1_tension")[1][0] == pytest.approx(0.245 * 1.025 * 60**3)
    assert full.attrs["wave_period"] == pytest.approx(1.2 * math.sqrt(60)) and full.attrs["scale"] == 60.0
    back = scale_run(full, 60.0, direction="to_model", density_ratio=1.025)
    for name in run.names:
        np.testing.assert_allclose(back.channel(name)[1], run.channel(name)[1], rtol=1e-12)
        np.testing.assert_allclose(back.channel(name)[0], run.channel(name)[0], rtol=1e-12)
    with pytest.raises(ValueError, match="is at scale 60"):
        scale_run(full, 60.0)


@pytest.mark.parametrize("text, unit, value", [
    ("0.183N/mm", "N/m", 183.0), ("4.5e-6N/(mm/s)^2", "N/(m/s)^2", 4.5), ("13.5g", "kg", 0.0135),
    ("1 N m/(deg/s)", "N m/(rad/s)", 180 / math.pi), ("950e-6 N/mm", "N/m", 0.95), ("2.5", "N/m", 2.5),
    ("3kN", "N", 3000.0),
])
def test_parameter_values_with_units(text, unit, value):
    assert parse_quantity(text, unit) == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize("text, unit, message", [
    ("3kg", "N/m", "does not match the parameter's unit"), ("abc", "N", "is not a number"),
    ("3 furlong", "m", "unknown unit 'furlong'"),
])
def test_bad_units(text, unit, message):
    with pytest.raises(UnitError, match=message):
        parse_quantity(text, unit)


def _cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_simulate_json_and_run_file(capsys, tmp_path):
    out_file = tmp_path / "wr3.nc"
    code, out, _ = _cli(capsys, "simulate", "--case", "WR3", "--duration", "8", "--param",
                        "damping.quadratic.surge=3e-6N/(mm/s)^2", "--out", str(out_file), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["case"] == "WR3" and data["parameters"]["damping.quadratic.surge"] == pytest.approx(3.0)
    assert data["ropes"]["rope1"] == "straight" and data["ropes"]["rope15"] == "diagonal" and len(data["ropes"]) == 18
    keys = {"max", "min", "mean", "std", "rms", "amplitude", "mean_peak", "significant"}
    assert keys <= set(data["channels"]["body1_surge"]) and keys <= set(data["channels"]["rope10_tension"])
    assert set(data["snatch"]["rope10"]) == {"events", "max_peak_N", "max_rise_N_per_s"}
    # heave of float 1 follows the 45 mm wave: first-harmonic amplitude near 22.5 mm
    assert data["channels"]["body1_heave"]["amplitude"] == pytest.approx(0.0225, rel=0.1)
    assert data["channels"]["wave_elevation"]["amplitude"] == pytest.approx(0.0225, rel=0.01)
    run = read_run(out_file)
    assert run.attrs["case"] == "WR3" and run.attrs["kind"] == "regular" and run.attrs["wave_period"] == 1.2
    t, x = run.channel("line1_tension")
    assert np.median(np.diff(t)) == pytest.approx(0.02) and x[0] == pytest.approx(0.245, rel=0.02)
    t, x = run.channel("body1_surge")
    assert np.median(np.diff(t)) == pytest.approx(1 / 120) and abs(x[0]) < 1e-9  # from the static position


@pytest.mark.parametrize("argv, message", [
    (["--case", "WR33"], "unknown load case 'WR33'"),
    (["--case", "WR3", "--param", "dampin.quadratic.surge=1"], "unknown parameter 'dampin.quadratic.surge'"),
    (["--case", "WR3", "--param", "ropes.straight.stiffness=3kg"], "does not match the parameter's unit 'N/m'"),
    (["--case", "WR3", "--param", "ropes.straight.stiffness"], "write NAME=VALUE"),
    (["--case", "WR3", "--param", "ropes.straight.stiffness=-1"], "must be > 0"),
    (["--case", "WR3", "--duration", "-2"], "--duration must be > 0"),
    (["--case", "WR3", "--out", "run.txt"], "ending in .nc or .csv"),
])
def test_simulate_bad_input_exits_2_and_writes_nothing(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = _cli(capsys, "simulate", *argv, "--out" if "--out" not in argv else "--json",
                          *(["x.nc"] if "--out" not in argv else []))
    assert code == 2 and out == "" and message in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_simulate_plots_and_compare(capsys, tmp_path):
    """Two simulations that differ only in damping: `compare` sees no lag on the wave and a non-zero surge error."""
    a, b, plots = tmp_path / "a.nc", tmp_path / "b.nc", tmp_path / "plots"
    assert main(["simulate", "--case", "WR3", "--duration", "5", "--out", str(a), "--plots", str(plots), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {p.split("/")[-1] for p in data["plots"]} >= {"motions.png", "tensions.png", "plan.png"}
    assert all((plots / p.split("/")[-1]).stat().st_size > 5000 for p in data["plots"])
    assert main(["simulate", "--case", "WR3", "--duration", "5", "--param", "damping.quadratic.surge=0",
                 "--out", str(b), "--json"]) == 0
    capsys.readouterr()
    assert main(["compare", str(a), str(b), "--plot", str(tmp_path / "cmp.png"), "--json"]) == 0
    cmp = json.loads(capsys.readouterr().out)["channels"]
    assert cmp["wave_elevation"]["rms_error"] == pytest.approx(0.0, abs=1e-12)
    assert cmp["body1_surge"]["rms_error"] > 1e-5 and cmp["body1_heave"]["correlation"] > 0.99
    assert (tmp_path / "cmp.png").stat().st_size > 5000
    assert main(["compare", str(a), str(tmp_path / "missing.nc")]) == 2
