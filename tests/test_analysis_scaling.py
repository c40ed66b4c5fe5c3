"""Froude scaling: dimensional consistency, round trips, and the reference test report's tables."""

import math

import numpy as np
import pytest

from fpvjax.analysis import FROUDE_EXPONENTS, froude_factor, froude_scale

ALPHA = 60.0

# SI dimension (kg, m, s) of each quantity, written out independently of the module.
DIMENSIONS = {
    "length": (0, 1, 0), "area": (0, 2, 0), "volume": (0, 3, 0),
    "time": (0, 0, 1), "period": (0, 0, 1), "frequency": (0, 0, -1), "angular_velocity": (0, 0, -1),
    "velocity": (0, 1, -1), "acceleration": (0, 1, -2), "angle": (0, 0, 0),
    "mass": (1, 0, 0), "force": (1, 1, -2), "moment": (1, 2, -2),
    "stiffness": (1, 0, -2), "rotational_stiffness": (1, 2, -2),
    "linear_damping": (1, 0, -1), "quadratic_damping": (1, -1, 0),
    "pressure": (1, -1, -2), "energy": (1, 2, -2), "power": (1, 2, -3), "inertia": (1, 2, 0),
}


def test_exponents_follow_from_dimensions():
    # Froude + geometric similarity at equal g: m ~ alpha, s ~ alpha^0.5, kg ~ lambda_rho alpha^3.
    assert set(DIMENSIONS) == set(FROUDE_EXPONENTS)
    for quantity, (kg, m, s) in DIMENSIONS.items():
        assert FROUDE_EXPONENTS[quantity] == (kg, 3 * kg + m + 0.5 * s), quantity


def test_field_rules():
    # The spec: time and velocity x alpha^0.5, length x alpha, mass and force x alpha^3, moment x alpha^4.
    assert froude_factor("time", ALPHA) == pytest.approx(math.sqrt(60.0), rel=1e-15)
    assert froude_factor("velocity", ALPHA) == pytest.approx(math.sqrt(60.0), rel=1e-15)
    assert froude_factor("length", ALPHA) == 60.0
    assert froude_factor("force", ALPHA) == pytest.approx(216000.0, rel=1e-15)
    assert froude_factor("moment", ALPHA) == pytest.approx(60.0**4, rel=1e-15)
    assert froude_factor("acceleration", ALPHA) == 1.0
    assert froude_factor("mass", ALPHA, density_ratio=1025 / 1000) == pytest.approx(1.025 * 216000.0, rel=1e-15)
    assert froude_factor("period", ALPHA, density_ratio=1.025) == pytest.approx(math.sqrt(60.0), rel=1e-15)


@pytest.mark.parametrize("quantity", sorted(FROUDE_EXPONENTS))
def test_round_trip(quantity):
    value = np.array([1e-6, 0.245, 3.7e3])
    full = froude_scale(value, quantity, ALPHA, density_ratio=1.025)
    back = froude_scale(full, quantity, ALPHA, direction="to_model", density_ratio=1.025)
    np.testing.assert_allclose(back, value, rtol=2e-16 * 4)
    assert isinstance(froude_scale(0.5, quantity, ALPHA), float)


# Source: /work/shared/spec/upm-3x2-array.md, "Load cases", regular waves table
# (id, full-scale T [s], full-scale H [m], model T [s], model H [mm]).
REGULAR_WAVES = [
    ("WR1", 7.8, 1.9, 1.00, 31.67), ("WR2", 8.6, 2.1, 1.11, 35.0), ("WR3", 9.3, 2.7, 1.20, 45.0),
    ("WR4", 10.0, 3.1, 1.29, 51.67), ("WR5", 10.6, 3.4, 1.37, 56.67), ("WR6", 11.2, 3.9, 1.45, 65.0),
    ("WR7", 11.8, 4.5, 1.52, 75.0), ("WR8", 12.3, 4.8, 1.59, 80.0), ("WR9", 12.8, 5.1, 1.65, 85.0),
    ("WR10", 12.0, 15.3, 1.55, 255.0),
]


@pytest.mark.parametrize("case", REGULAR_WAVES, ids=[c[0] for c in REGULAR_WAVES])
def test_regular_wave_table(case):
    _, t_full, h_full, t_model, h_model_mm = case
    # Heights were computed from H_full / 60 and rounded to 0.01 mm.
    assert froude_scale(h_full, "length", ALPHA, direction="to_model") * 1e3 == pytest.approx(h_model_mm, abs=0.005 + 1e-9)
    # Periods: the full-scale column is rounded to 0.1 s (+-0.05 s, i.e. +-0.0065 s at model
    # scale) and the model column to 0.01 s (+-0.005 s). WR1 needs the combined band:
    # 7.8 s / sqrt(60) = 1.007 s, listed as 1.00 s (7.75 s would give 1.0006 s).
    tolerance = 0.05 / math.sqrt(ALPHA) + 0.005
    assert froude_scale(t_full, "period", ALPHA, direction="to_model") == pytest.approx(t_model, abs=tolerance)


# Source: same file, "Irregular waves" table: the measured model peak period T_M against
# the nominal full-scale period, (full-scale T [s], T_M [s]); measured, so the agreement
# of Froude-scaled nominal and measured periods is to the table's 0.01 s plus 0.5 %.
IRREGULAR_WAVES = [(6.7, 0.86), (9.2, 1.19), (10.9, 1.41)]


@pytest.mark.parametrize("t_full,t_measured", IRREGULAR_WAVES)
def test_irregular_wave_periods(t_full, t_measured):
    assert froude_scale(t_full, "period", ALPHA, direction="to_model") == pytest.approx(t_measured, rel=0.005, abs=0.005)


# Source: same file, "Floats" table, full scale [m] against model scale [mm] (0.01-0.1 mm rounding).
FLOAT_DIMENSIONS = [(4.7, 78.3), (2.9, 48.3), (0.6, 10.0), (0.2142, 3.57), (1.0, 16.7)]


@pytest.mark.parametrize("full_m,model_mm", FLOAT_DIMENSIONS)
def test_float_dimensions(full_m, model_mm):
    assert froude_scale(model_mm * 1e-3, "length", ALPHA) == pytest.approx(full_m, abs=0.05 * 1e-3 * ALPHA + 1e-9)


def test_mooring_spring_stiffness():
    # Source: same file, "Mooring": 950e-6 N/mm = 0.95 N/m model, 3.43 kN/m full scale.
    # 0.95 N/m x 60^2 = 3.42 kN/m; the model value's rounding (0.945-0.955 N/m) spans
    # 3.402-3.438 kN/m, which holds 3.43 kN/m in fresh water (density ratio 1). Sea
    # water (1.025) would give 3.487-3.524 kN/m: the report scaled without a density ratio.
    low, high = (froude_scale(k, "stiffness", ALPHA) for k in (0.945, 0.955))
    assert low <= 3430.0 <= high
    low_sea = froude_scale(0.945, "stiffness", ALPHA, density_ratio=1.025)
    assert low_sea > 3435.0


def test_bad_input_messages():
    with pytest.raises(ValueError, match="unknown quantity 'speed'"):
        froude_scale(1.0, "speed", ALPHA)
    with pytest.raises(ValueError, match="direction must be 'to_full' or 'to_model'"):
        froude_scale(1.0, "length", ALPHA, direction="up")
    with pytest.raises(ValueError, match="alpha must be a positive"):
        froude_scale(1.0, "length", 0.0)
    with pytest.raises(ValueError, match="density_ratio must be positive"):
        froude_scale(1.0, "mass", ALPHA, density_ratio=-1.0)
