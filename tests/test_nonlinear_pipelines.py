"""Synthetic records, calibration and sweeps with the nonlinear wave loads (``wave_loads="nonlinear"``).

Each binds its run's incident field into the model's nonlinear elements: unbound, those elements see calm water (their
nonlinear hydrostatics only, the Froude-Krylov load staying linear), which is a different model.
"""

import numpy as np
import pytest

from fpvjax.cases import load_case
from fpvjax.calibrate import CalibrationError, CalibrationProblem, calibrate, synthesize
from fpvjax.sim import case_model, run_case
from fpvjax.sweep import sweep

CASE, DURATION = "WR8", 3.0
TRUTH = {"damping.quadratic.surge": 3.2}


@pytest.fixture(scope="module")
def nonlinear_record(db):
    return synthesize(CASE, params=TRUTH, duration=DURATION, noise_frac=0.0, tension_resolution=0.0, time_offset=0.0,
                      db=db, model=case_model(None, CASE, db=db, wave_loads="nonlinear")[0])


@pytest.mark.slow  # about a minute (its nonlinear record and the simulation it is compared with)
def test_a_synthetic_nonlinear_record_is_the_simulated_nonlinear_response(db, nonlinear_record):
    """The record of a nonlinear truth equals ``run_case`` of the same model (which binds the field itself) on the
    record's clock, to the truth solver's tolerance; the linear model's response differs by far more."""
    model, _ = case_model(None, CASE, db=db, params=TRUTH, wave_loads="nonlinear")
    linear, _ = case_model(None, CASE, db=db, params=TRUTH)
    t, x = nonlinear_record.channel("body1_surge")
    got = {}
    for name, m in (("nonlinear", model), ("linear", linear)):
        sim = run_case(CASE, model=m, db=db, duration=DURATION).run
        ts, xs = sim.channel("body1_surge")
        got[name] = np.interp(t, ts, xs)
    scale = np.max(np.abs(x))
    assert scale > 1e-3
    assert np.max(np.abs(got["nonlinear"] - x)) < 2e-3 * scale, np.max(np.abs(got["nonlinear"] - x)) / scale
    assert np.max(np.abs(got["linear"] - x)) > 10 * np.max(np.abs(got["nonlinear"] - x))


@pytest.mark.slow
def test_calibration_with_the_nonlinear_wave_loads_fits_a_nonlinear_record(db, nonlinear_record):
    """Fitted with the nonlinear model, the noise-free record's surge damping comes back within 1 % and the loss at
    the optimum is at the solver's level; the linear model's best fit leaves a loss at least 100 times larger."""
    fits = {}
    for wave_loads in ("nonlinear", "linear"):
        fits[wave_loads] = calibrate([nonlinear_record], ["damping.quadratic.surge"], db=db, wave_loads=wave_loads,
                                     initial={"damping.quadratic.surge": 2.0}, fit_time_offset=False, rounding=False,
                                     measure_cost=False, max_iterations=12)
    got = fits["nonlinear"].parameters["damping.quadratic.surge"]
    assert got == pytest.approx(TRUTH["damping.quadratic.surge"], rel=1e-2)
    assert fits["linear"].loss_final > 100 * fits["nonlinear"].loss_final, (fits["linear"].loss_final, fits["nonlinear"].loss_final)


def test_wave_loads_with_a_given_model_is_refused(db):
    record = synthesize(CASE, duration=1.0, noise_frac=0.0, db=db)  # refused before the record is read
    model, _ = case_model(None, CASE, db=db)
    with pytest.raises(CalibrationError, match="together with model=.*Suggested solution"):
        CalibrationProblem([record], ["damping.quadratic.surge"], model=model, db=db, wave_loads="nonlinear")


@pytest.mark.slow
def test_a_sweep_of_the_nonlinear_model_is_its_simulation(db):
    """A parameter sweep binds the case's field once: its member equals ``run_case`` of the nonlinear model (surge
    standard deviation in the steady window within 1e-3)."""
    model, _ = case_model(None, CASE, db=db, wave_loads="nonlinear")
    ds = sweep(model, {"damping.quadratic.surge": [TRUTH["damping.quadratic.surge"]]}, case=CASE, duration=DURATION, db=db)
    sim = run_case(CASE, model=model, db=db, duration=DURATION, params=TRUTH).run
    t, x = sim.channel("body1_surge")
    lo, hi = load_case(CASE).steady_window(DURATION)
    ref = float(np.std(x[(t >= lo - 1e-9) & (t <= hi + 1e-9)]))
    got = float(np.asarray(ds["statistics"].sel(channel="body1_surge", statistic="std").values).ravel()[0])
    assert ref > 1e-3 and got == pytest.approx(ref, rel=1e-3)


def test_a_sweep_that_varies_the_wave_is_refused_with_the_nonlinear_loads(db):
    """One bound field cannot follow members with different waves: refused before any simulation, with the fix; the
    model of another array is refused too (its field would be built on the wrong floats)."""
    from fpvjax.sweep._sweep import bind_case_field

    model, _ = case_model(None, CASE, db=db, wave_loads="nonlinear")
    with pytest.raises(ValueError, match="one sweep per wave"):
        sweep(model, {"case.wave_height": [0.05, 0.08]}, case=CASE, duration=DURATION, db=db)
    linear, _ = case_model(None, CASE, db=db)
    assert bind_case_field(linear, None, load_case(CASE), db, None, DURATION) is linear
    small = type("A", (), {"floats": (None,) * 4})()
    with pytest.raises(ValueError, match="pass array="):
        bind_case_field(model, None, load_case(CASE), db, small, DURATION)
