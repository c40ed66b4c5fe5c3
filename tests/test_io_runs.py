"""Measured-run container and files (shared/spec/measured-data.md).

Round trips are checked bit for bit (float64 survives netCDF and repr-written CSV
exactly); unit conversions against the single correctly rounded operation the
reader documents; bad files against the exact error the reader must give.
"""

from __future__ import annotations

import math
import os
import pickle

import netCDF4
import numpy as np
import pytest
import xarray as xr

import fpvjax.io._csv as io_csv
import fpvjax.io._netcdf as io_netcdf
from fpvjax.io import UNITS, Run, RunError, RunFileError, UnitError, read_run, write_run

T_MOTION = np.arange(600) / 120.0  # 5 s at 120 Hz (the tank's motion rate)
T_TENSION = np.arange(250) / 50.0  # 5 s at 50 Hz (the tank's tension rate)
ATTRS = {
    "case": "WR3",
    "kind": "regular",
    "wave_height": 0.045,
    "wave_period": 1.2,
    "heading": 0.0,
    "scale": 1.0,
    "source": "synthetic: fpvjax test fixture",
    "truth": {"surge_quadratic_damping": 4.5, "seed": 7, "converged": True, "note": None},
    "seeds": [1, 2, 3],
}


def _gappy(x: np.ndarray, gap: slice) -> np.ndarray:
    x = x.copy()
    x[gap] = np.nan
    return x


@pytest.fixture
def run() -> Run:
    w = 2.0 * np.pi / 1.2
    return Run(
        {
            "body1_surge": (T_MOTION, _gappy(0.012 * np.sin(w * T_MOTION), slice(100, 110))),
            "body1_pitch": (T_MOTION, 0.05 * np.cos(w * T_MOTION)),
            "wave_elevation": (T_MOTION, 0.0225 * np.cos(w * T_MOTION)),
            "line1_tension": (T_TENSION, _gappy(0.245 + 0.05 * np.sin(w * T_TENSION), slice(40, 45))),
            "rope3_tension": (T_TENSION, 0.1 + 0.02 * np.cos(w * T_TENSION)),
        },
        ATTRS,
        {"wave_elevation": {"x": -1.0, "y": 0.25}},
    )


def _assert_same(a: Run, b: Run) -> None:
    assert a.names == b.names
    for name in a.names:
        (ta, xa), (tb, xb) = a.channel(name), b.channel(name)
        assert tb.dtype == xb.dtype == np.float64
        np.testing.assert_array_equal(ta, tb, strict=True)
        np.testing.assert_array_equal(xa, xb, strict=True)  # NaN only where NaN
    assert dict(b.attrs) == dict(a.attrs)
    assert {k: dict(v) for k, v in b.channel_attrs.items()} == {k: dict(v) for k, v in a.channel_attrs.items()}


def test_netcdf_round_trip_is_exact_with_two_rates_and_gaps(run, tmp_path):
    path = tmp_path / "wr3.nc"
    write_run(run, path)
    back = read_run(path)
    _assert_same(run, back)
    assert np.count_nonzero(np.isnan(back.channel("body1_surge")[1])) == 10
    assert np.count_nonzero(np.isnan(back.channel("line1_tension")[1])) == 5
    with xr.open_dataset(path, decode_times=False) as ds:
        assert dict(ds.sizes) == {"time": 600, "time_50hz": 250}
        assert ds["body1_surge"].dims == ("time",) and ds["line1_tension"].dims == ("time_50hz",)
        assert (ds["body1_pitch"].attrs["units"], ds["rope3_tension"].attrs["units"]) == ("rad", "N")
        assert ds["time_50hz"].attrs["units"] == "s" and ds.attrs["case"] == "WR3"


def test_csv_round_trip_is_exact_per_rate(run, tmp_path):
    for names, n in ((["body1_surge", "body1_pitch", "wave_elevation"], 600), (["line1_tension", "rope3_tension"], 250)):
        part = run.select(names)
        path = tmp_path / f"part{n}.csv"
        write_run(part, path)
        back = read_run(path)
        _assert_same(part, back)
        assert back.channel(names[0])[0].size == n


def test_csv_refuses_more_than_one_time_axis(run, tmp_path):
    with pytest.raises(RunError, match=r"CSV holds one time axis, but the run's channels are on 2: .*line1_tension"):
        write_run(run, tmp_path / "mixed.csv")
    assert list(tmp_path.iterdir()) == []


def test_netcdf_units_read_as_si_with_the_exact_factor(tmp_path):
    raw_mm = np.array([12.5, -3.0, np.nan, 0.1])
    raw_deg = np.array([90.0, 1.0, -45.0, np.nan])
    raw_kn = np.array([0.245, np.nan, 1.5, 0.001])
    ds = xr.Dataset(
        {
            "body2_heave": ("time", raw_mm, {"units": "mm"}),
            "body2_roll": ("time", raw_deg, {"units": "deg"}),
            "line4_tension": ("time", raw_kn, {"units": "kN"}),
        },
        coords={"time": ("time", np.array([0.0, 20.0, 40.0, 60.0]), {"units": "ms"})},
    )
    path = tmp_path / "tank.nc"
    ds.to_netcdf(path)
    back = read_run(path)
    t, heave = back.channel("body2_heave")
    np.testing.assert_array_equal(t, np.arange(4) / 50.0)  # 20 ms steps = 50 Hz, exactly
    np.testing.assert_array_equal(heave, raw_mm / 1000.0)
    assert heave[0] == 0.0125 and heave[1] == -0.003  # nearest doubles to the true metres
    np.testing.assert_array_equal(back.channel("body2_roll")[1], raw_deg * (math.pi / 180.0))
    assert back.channel("body2_roll")[1][0] == math.pi / 2
    np.testing.assert_array_equal(back.channel("line4_tension")[1], raw_kn * 1000.0)
    np.testing.assert_allclose(back.channel("line4_tension")[1], [245.0, np.nan, 1500.0, 1.0], rtol=1e-15)


def test_csv_units_header_reads_as_si(tmp_path):
    path = tmp_path / "tank.csv"
    path.write_text(
        "# tank export\n# units: time=ms, body1_surge=mm, body1_yaw=deg, rope2_tension=mN\n"
        "time,body1_surge,body1_yaw,rope2_tension\n0,12.5,180,245\n8.33,,-90,nan\n16.66,-1,0.5,1\n"
    )
    back = read_run(path)
    np.testing.assert_array_equal(back.channel("body1_surge")[0], [0.0, 8.33 / 1000, 16.66 / 1000])
    np.testing.assert_array_equal(back.channel("body1_surge")[1], [0.0125, np.nan, -0.001])
    np.testing.assert_array_equal(back.channel("body1_yaw")[1], [math.pi, -math.pi / 2, 0.5 * math.pi / 180])
    np.testing.assert_array_equal(back.channel("rope2_tension")[1], [0.245, np.nan, 0.001])


def test_one_unit_table_for_files_and_parameter_values():
    from fpvjax.model import UnitError as ParameterUnitError, parse_quantity

    assert ParameterUnitError is UnitError
    si = {"length": "m", "angle": "rad", "force": "N", "time": "s", "moment": "N m"}
    for quantity, table in UNITS.items():
        for unit, (num, den) in table.items():  # a file's factor is the parameter parser's, to the last bit
            assert parse_quantity(f"1 {unit}", si[quantity]) == num / den
    assert UNITS["length"]["mm"] == (1.0, 1000.0) and UNITS["angle"]["deg"] == (math.pi / 180.0, 1.0)


def test_write_in_declared_units_reads_back_within_one_ulp(run, tmp_path):
    path = tmp_path / "mm.nc"
    write_run(run, path, units={"body1_surge": "mm", "body1_pitch": "deg", "line1_tension": "kN"})
    with xr.open_dataset(path, decode_times=False) as ds:
        assert ds["body1_surge"].attrs["units"] == "mm"
        np.testing.assert_allclose(ds["body1_surge"].values, run.channel("body1_surge")[1] * 1000.0, rtol=1e-15)
        np.testing.assert_allclose(ds["line1_tension"].values, run.channel("line1_tension")[1] / 1000.0, rtol=1e-15)
    back = read_run(path)
    for name in ("body1_surge", "body1_pitch", "line1_tension"):
        np.testing.assert_array_max_ulp(back.channel(name)[1], run.channel(name)[1], maxulp=2)
    with pytest.raises(UnitError, match=r"channel 'body1_pitch': unit 'mm' is a unit of length, but 'body1_pitch' measures angle"):
        write_run(run, tmp_path / "bad.nc", units={"body1_pitch": "mm"})


def _nc(path, variables: dict, coords: dict) -> None:
    xr.Dataset(variables, coords=coords).to_netcdf(path)


T4 = {"time": ("time", [0.0, 0.1, 0.2, 0.3])}


@pytest.mark.parametrize(
    ("variables", "coords", "match"),
    [
        ({"body1_surgee": ("time", [0.0, 1, 2, 3])}, T4,
         r"unknown channel 'body1_surgee'\. Allowed channel names: body\{i\}_surge\|sway\|heave \[m\]"),
        ({"body0_heave": ("time", [0.0, 1, 2, 3])}, T4, r"unknown channel 'body0_heave'"),
        ({"body1_surge": ("time", [0.0, 1, 2, 3])}, {"time": ("time", [0.0, 0.1, 0.05, 0.3])},
         r"channel 'body1_surge': time axis is not strictly increasing at sample 1 \(t\[1\] = 0\.1 s, t\[2\] = 0\.05 s\)"),
        ({"line2_tension": ("time", [0.0, 1, 2, 3])}, {"time": ("time", [0.0, 0.1, 0.1, 0.3])},
         r"channel 'line2_tension': time axis is not strictly increasing at sample 1"),
        ({"body1_surge": ("time", [0.0, 1, 2, 3], {"units": "furlong"})}, T4,
         r"channel 'body1_surge': unknown unit 'furlong'\. Accepted units are length: m, mm, cm; angle: rad, deg; "
         r"force: N, kN, mN; time: s, ms"),
        ({"body1_roll": ("time", [0.0, 1, 2, 3], {"units": "mm"})}, T4,
         r"channel 'body1_roll': unit 'mm' is a unit of length, but 'body1_roll' measures angle \(accepted: rad, deg\)"),
        ({"body1_surge": ("time", [0.0, 1, 2, 3])}, {"time": ("time", [0.0, 0.1, 0.2, 0.3], {"units": "h"})},
         r"time coordinate 'time': unknown unit 'h'"),
        ({"body1_surge": ("time", [np.nan] * 4), "line1_tension": ("time", [np.nan] * 4)}, T4,
         r"no usable channel, every channel is entirely NaN \(body1_surge, line1_tension\)"),
        ({}, T4, r"no usable channel, the file has no channels"),
        ({"body1_surge": ("sample", [0.0, 1, 2, 3])}, {},
         r"channel 'body1_surge' is on dimension 'sample'; expected 'time' or 'time_<rate>'"),
        ({"body1_surge": ("time_50hz", [0.0, 1, 2, 3])}, {},
         r"channel 'body1_surge': its dimension 'time_50hz' has no time coordinate variable"),
        ({"body1_surge": ("time", [0.0, np.inf, 2, 3])}, T4, r"channel 'body1_surge': infinite value at sample 1"),
        ({"body1_surge": ("time", np.array(["a", "b", "c", "d"]))}, T4, r"channel 'body1_surge' holds <U1 data; expected real numbers"),
    ],
    ids=["unknown", "index0", "backwards", "duplicate", "unit", "wrong-quantity", "time-unit", "all-nan",
         "no-channel", "no-time-dim", "no-time-coord", "inf", "text"],
)
def test_bad_netcdf_is_refused(tmp_path, variables, coords, match):
    path = tmp_path / "bad.nc"
    _nc(path, variables, coords)
    with pytest.raises(RunFileError, match=match):
        read_run(path)


def test_netcdf_with_mismatched_time_coordinate_is_refused(tmp_path):
    path = tmp_path / "mismatch.nc"
    with netCDF4.Dataset(path, "w", format="NETCDF3_64BIT_OFFSET") as ds:
        ds.createDimension("time", 12)
        ds.createDimension("time_50hz", 5)
        ds.createVariable("time", "f8", ("time",))[:] = np.arange(12) / 120.0
        ds.createVariable("time_50hz", "f8", ("time",))[:] = np.arange(12) / 50.0  # on the wrong dimension
        ds.createVariable("line1_tension", "f8", ("time_50hz",))[:] = np.arange(5.0)
    with pytest.raises(RunFileError, match=r"channel 'line1_tension': mismatched lengths, 5 samples but its time coordinate 'time_50hz' has shape \(12,\)"):
        read_run(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,body1_surge,line1_tension\n0,1,2\n0.1,1\n", r"mismatched lengths: data row 2 \(line 3\) has 2 fields but the header has 3: no value for channel\(s\) \['line1_tension'\]"),
        ("time,body1_surge\n0,1\n0.1,1,5\n", r"mismatched lengths: data row 2 \(line 3\) has 3 fields .* beyond the last column 'body1_surge'"),
        ("time,rope7_tension\n0,1\n0,2\n", r"channel 'rope7_tension': time axis is not strictly increasing at sample 0"),
        ("time,body1_sway\n0,1\n,2\n", r"channel 'body1_sway': time axis has a missing or infinite value at sample 1"),
        ("time,body1_surge,mooring1\n0,1,2\n", r"unknown channel 'mooring1'"),
        ("# units: body1_surge=inch\ntime,body1_surge\n0,1\n", r"channel 'body1_surge': unknown unit 'inch'"),
        ("# units: body1_surge\ntime,body1_surge\n0,1\n", r"line 1: units item 'body1_surge' is not 'name=unit'"),
        ("# units: body2_surge=mm\ntime,body1_surge\n0,1\n", r"units declared for \['body2_surge'\], which are not columns"),
        ("time,body1_surge\n0,1\n0.1,abc\n", r"channel 'body1_surge': value 'abc' in data row 2 \(line 3\) is not a number"),
        ("time,body1_surge\n0,\n0.1,nan\n", r"no usable channel, every channel is entirely NaN \(body1_surge\)"),
        ("time,body1_surge\n", r"no usable channel: no data rows after the header \(line 1\)"),
        ("t,body1_surge\n0,1\n", r"must have exactly one 'time' column, got \['t', 'body1_surge'\]"),
        ("# attrs: {case: WR3}\ntime,body1_surge\n0,1\n", r"line 1: 'attrs:' is not valid one-line JSON"),
        ('# attrs: {"kind": "steady"}\ntime,body1_surge\n0,1\n', r"attribute 'kind' must be one of \('regular', 'irregular', 'decay', 'calm'\)"),
    ],
    ids=["short-row", "long-row", "duplicate-time", "nan-time", "unknown", "unit", "units-syntax", "units-column",
         "number", "all-nan", "no-rows", "no-time", "attrs-json", "kind"],
)
def test_bad_csv_is_refused(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RunFileError, match=match):
        read_run(path)


def test_unreadable_or_foreign_files_are_refused(tmp_path):
    with pytest.raises(RunFileError, match=r"missing\.nc: cannot open the file"):
        read_run(tmp_path / "missing.nc")
    (tmp_path / "junk.nc").write_bytes(b"\x00\x01garbage")
    with pytest.raises(RunFileError, match=r"junk\.nc: named as netCDF but has no netCDF/HDF5 signature"):
        read_run(tmp_path / "junk.nc")
    (tmp_path / "junk.bin").write_bytes(b"\xff\xfe\x00\x81\x82")
    with pytest.raises(RunFileError, match=r"neither netCDF \(no netCDF/HDF5 signature\) nor CSV \(not UTF-8 text\)"):
        read_run(tmp_path / "junk.bin")
    (tmp_path / "cut.nc").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 64)
    with pytest.raises(RunFileError, match=r"cut\.nc: cannot be read as netCDF"):
        read_run(tmp_path / "cut.nc")


@pytest.mark.parametrize(("module", "suffix"), [(io_netcdf, ".nc"), (io_csv, ".csv")])
def test_failed_write_leaves_no_partial_file(run, tmp_path, monkeypatch, module, suffix):
    part = run if suffix == ".nc" else run.select(["body1_surge"])
    old = tmp_path / f"old{suffix}"
    write_run(part, old)
    old_bytes = old.read_bytes()

    def broken(obj, path, *args):
        path.write_bytes(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(module, "_dump", broken)
    with pytest.raises(OSError, match="disk full"):
        write_run(part, tmp_path / f"new{suffix}")
    with pytest.raises(OSError, match="disk full"):
        write_run(part, old)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"old{suffix}"]  # no new file, no temp file
    assert old.read_bytes() == old_bytes
    umask = os.umask(0)
    os.umask(umask)
    assert old.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's private 0o600


def test_resample_never_fills_gaps():
    run = Run({"line1_tension": ([0.0, 1.0, 2.0, 3.0, 4.0], [0.0, 10.0, np.nan, 30.0, 40.0])})
    tau = np.array([-0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.25, 4.0, 4.5])
    np.testing.assert_array_equal(
        run.resample("line1_tension", tau), [np.nan, 0.0, 5.0, 10.0, np.nan, np.nan, np.nan, 30.0, 32.5, 40.0, np.nan]
    )


def test_resample_tension_onto_motion_axis(run):
    t, x = run.channel("line1_tension")
    on_motion = run.resample("line1_tension", T_MOTION)
    gap = (T_MOTION > t[39]) & (T_MOTION < t[45])  # every motion time that leans on a NaN sample
    assert np.array_equal(np.isnan(on_motion), gap | (T_MOTION > t[-1]))
    np.testing.assert_allclose(on_motion[~np.isnan(on_motion)], np.interp(T_MOTION, t, x)[~np.isnan(on_motion)], rtol=1e-14)
    linear = Run({"rope1_tension": (t, 0.3 + 2.0 * t)}).resample("rope1_tension", T_MOTION[T_MOTION <= t[-1]])
    np.testing.assert_allclose(linear, 0.3 + 2.0 * T_MOTION[T_MOTION <= t[-1]], rtol=1e-14)


def test_window_select_and_with_channel(run):
    w = run.window(1.0, 2.0)
    assert w.channel("body1_surge")[0].size == 121 and w.channel("line1_tension")[0].size == 51
    assert (w.channel("body1_surge")[0][0], w.channel("line1_tension")[0][-1]) == (1.0, 2.0)
    assert run.select(["rope3_tension", "body1_pitch"]).names == ("rope3_tension", "body1_pitch")
    added = run.with_channel("body2_heave", T_TENSION, np.full(250, 0.5))
    assert added.names[-1] == "body2_heave" and added.channel("body2_heave")[1].sum() == 125.0
    replaced = run.with_channel("wave_elevation", T_MOTION, np.zeros(600))
    assert replaced.names == run.names and dict(replaced.channel_attrs["wave_elevation"]) == {"x": -1.0, "y": 0.25}
    with pytest.raises(RunError, match=r"unknown channel 'body1_heading'\. Allowed channel names"):
        run.with_channel("body1_heading", T_MOTION, np.zeros(600))
    with pytest.raises(RunError, match=r"channel 'body2_sway': mismatched lengths, 599 values but 600 time samples"):
        run.with_channel("body2_sway", T_MOTION, np.zeros(599))
    with pytest.raises(KeyError, match=r"no channel\(s\) \['body9_surge'\]"):
        run.select(["body9_surge"])


def test_run_is_immutable_and_picklable(run):
    t, x = run.channel("body1_surge")
    with pytest.raises(ValueError, match="read-only"):
        x[0] = 1.0
    with pytest.raises(TypeError):
        run.attrs["case"] = "WR4"
    _assert_same(run, pickle.loads(pickle.dumps(run)))


def test_time_axis_names_are_unique_and_primary_is_the_largest_group(tmp_path):
    t_a, t_b = np.arange(10) / 50.0, 0.001 + np.arange(10) / 50.0  # same rate, different start
    run = Run({"rope1_tension": (t_a, np.ones(10)), "line1_tension": (t_b, np.ones(10)), "line2_tension": (t_b, np.ones(10))})
    write_run(run, tmp_path / "tensions.nc")
    with xr.open_dataset(tmp_path / "tensions.nc", decode_times=False) as ds:
        assert (ds["line1_tension"].dims, ds["line2_tension"].dims, ds["rope1_tension"].dims) == (
            ("time",), ("time",), ("time_50hz",)
        )
    run = run.with_channel("rope2_tension", 0.002 + t_a, np.ones(10))
    write_run(run, tmp_path / "three.nc")
    with xr.open_dataset(tmp_path / "three.nc", decode_times=False) as ds:
        assert set(ds.sizes) == {"time", "time_50hz", "time_50hz_2"}
    _assert_same(run, read_run(tmp_path / "three.nc"))


def test_a_lumped_line_spring_channel_is_a_force_and_synthetic_tensions_keep_record_order():
    """``line{j}_spring_tension`` (a lumped-mass line's spring, at the pulley) is a run channel in newtons, and a
    synthetic run lists its tensions lines first, each line's fairlead before its spring, then the ropes, by number
    (not by text: rope10 after rope9)."""
    from fpvjax.calibrate._synth import _tension_order
    from fpvjax.io import channel_quantity

    assert channel_quantity("line2_spring_tension") == "force"
    Run({"line1_spring_tension": (np.arange(3.0), np.ones(3))})
    with pytest.raises(RunError, match="line{j}_spring_tension"):
        channel_quantity("line1_springs")
    names = ["rope10_tension", "line2_spring_tension", "rope9_tension", "line2_tension", "line10_tension",
             "line1_spring_tension", "line1_tension", "hinge1_tension"]
    assert sorted(names, key=_tension_order) == ["line1_tension", "line1_spring_tension", "line2_tension",
                                                 "line2_spring_tension", "line10_tension", "rope9_tension",
                                                 "rope10_tension", "hinge1_tension"]


@pytest.mark.slow  # about 30 s (the lumped-mass truth's compile); rerun when synthesis or the run format changes
def test_fpvjax_synth_writes_a_lumped_mass_run_with_its_spring_channels(tmp_path, capsys):
    import json

    from fpvjax.cli import main

    out = tmp_path / "lumped.nc"
    with pytest.raises(SystemExit) as done:
        main(["synth", "--case", "WR3", "--mooring", "lumped", "--duration", "0.5", "--out", str(out), "--json"])
    assert done.value.code == 0
    summary = json.loads(capsys.readouterr().out)
    run = read_run(out)
    assert "line1_spring_tension" in summary["channels"] and "line1_spring_tension" in run.names
    t, x = run.channels["line1_spring_tension"]
    assert t[-1] >= 0.49 and np.all(np.isfinite(x)) and 0.1 < float(np.median(x)) < 1.0  # about the 0.245 N pretension
