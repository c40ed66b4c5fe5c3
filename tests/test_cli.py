"""The command line: --json prints one object and nothing else; bad input exits 2 with a message."""

import json

import numpy as np
import pytest

from fpvjax.cli._main import main
from fpvjax.hydro import body_rao


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_hydro_rao_json(capsys, db):
    code, out, _ = _run(capsys, "hydro", "rao", "--body", "1", "--heading", "0", "--periods", "1.0,1.2,1.65", "--json")
    assert code == 0
    data = json.loads(out)  # the whole of stdout is one JSON object
    assert data["body"] == 1 and data["heading_deg"] == 0.0 and data["period_s"] == [1.0, 1.2, 1.65]
    assert set(data["rao"]) == {"surge", "sway", "heave", "roll", "pitch", "yaw"}
    ref = body_rao(db, 1, 0.0, [1.0, 1.2, 1.65])
    np.testing.assert_allclose(data["rao"]["heave"]["amplitude"], np.abs(ref["heave"]), rtol=1e-12)
    np.testing.assert_allclose(data["rao"]["pitch"]["phase_deg"], np.degrees(np.angle(ref["pitch"])), rtol=1e-12)
    # physics sanity on the way: heave RAO near 1 in these long waves
    assert all(0.9 < a < 1.1 for a in data["rao"]["heave"]["amplitude"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["hydro", "rao", "--body", "1", "--periods", "9.0", "--json"], "outside the hydrodynamic database's range"),
        (["hydro", "rao", "--body", "7", "--json"], "--body 7 does not exist"),
        (["hydro", "rao", "--body", "1", "--heading", "10", "--json"], "heading 10.0 deg is not in the hydrodynamic database"),
        (["hydro", "rao", "--body", "1", "--periods", "1.0,abc"], "--periods must be a comma-separated list"),
        (["demo", "--array", "/nonexistent.toml"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, argv, message):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and out == ""
    assert message in err


@pytest.mark.parametrize("window", ["5:1", "3:3", "1:nan", "0:inf", "1:2:3", "a:b", "7"])
def test_compare_refuses_a_bad_window_before_reading_any_file(capsys, window):
    code, _, err = _run(capsys, "compare", "/nonexistent/sim.nc", "/nonexistent/meas.nc", "--window", window)
    assert code == 2 and f"--window {window!r}: write T0:T1 in seconds with finite T0 < T1" in err


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_compare_window_check_survives_python_O():
    """``python -O`` strips assert statements: the --window check must not be one."""
    import subprocess
    import sys

    code = "import sys; from fpvjax.cli._main import main; sys.exit(main(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-O", "-c", code, "compare", "/nonexistent/sim.nc", "/nonexistent/meas.nc",
                           "--window", "5:1"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "--window '5:1': write T0:T1" in done.stderr, done.stderr


def test_params_json_lists_the_naming_scheme(capsys):
    code, out, _ = _run(capsys, "params", "--json")
    table = json.loads(out)
    assert table["damping.quadratic.surge"]["unit"] == "N/(m/s)^2"
    assert table["ropes.straight.stiffness"]["value"] == pytest.approx(183.0)
    assert table["ropes.diagonal.stiffness"]["value"] == pytest.approx(130.0)
    assert table["mooring.pretension"]["value"] == pytest.approx(0.245)
    assert table["body.mass"]["value"] == pytest.approx(0.0135)


def test_simulate_wr3_json(capsys):
    # the WR3 run that `fpvjax demo` used to print (the demo now calibrates; see tests/test_calibrate.py)
    code, out, _ = _run(capsys, "simulate", "--case", "WR3", "--duration", "6", "--json")
    data = json.loads(out)
    assert code == 0 and data["case"] == "WR3" and set(data["ropes"]) == {f"rope{k}" for k in range(1, 19)}
    assert data["solver"] == "tsit5" and data["wave_loads"] == "linear"
    # heave of float 1 follows the 45 mm wave (RAO ~ 1 at T = 1.2 s): amplitude near 22.5 mm
    assert data["channels"]["body1_heave"]["amplitude"] == pytest.approx(0.0225, rel=0.1)
    # mooring lines stay near their 0.245 N pretension
    assert 0.2 < data["channels"]["line1_tension"]["min"] < 0.245 < data["channels"]["line1_tension"]["max"] < 0.3


def test_hydro_build_json_loads_the_shipped_database(capsys, tmp_path, db):
    out_file = tmp_path / "db.nc"
    code, out, _ = _run(capsys, "hydro", "build", "--out", str(out_file), "--json")
    assert code == 0
    info = json.loads(out)
    assert info["bodies"] == [f"body{i}" for i in range(1, 7)] and info["n_periods"] == 48
    assert info["period_range_s"] == pytest.approx([0.2, 3.0])
    assert info["panels_per_float"] == 326 and info["cache_key"] == db.attrs["cache_key"]
    from fpvjax.hydro import HydroDatabase

    assert HydroDatabase.from_netcdf(out_file).checksum() == db.checksum()
