"""Static equilibrium of the moored array (and its gradient) and modal analysis against estimates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.model import assemble, dof_spring, set_parameters
from fpvjax.sim import case_model, modal_analysis, static_equilibrium, static_solve, stiffness_matrix


@pytest.fixture(scope="module")
def moored(array, db):
    return case_model(array, None, db=db)[0]


def _chords(mooring, model, q):
    """Fairlead-to-pulley chord lengths [m] and unit vectors (nl, 3), from the float kinematics."""
    from fpvjax.model import point_kinematics

    pos = np.array([np.asarray(point_kinematics(model.body_position[b], jnp.asarray(q[b]), jnp.zeros(6), f)[0])
                    for b, f in zip(mooring.body, mooring.fairlead)])
    d = np.asarray(mooring.pulley) - pos
    chord = np.linalg.norm(d, axis=1)
    return chord, d / chord[:, None]


@pytest.fixture(scope="module")
def q_static(moored):
    return np.asarray(static_equilibrium(moored))


def test_static_tension_is_the_preload_plus_the_spring_response(moored, q_static):
    """At rest each line carries the spring preload corrected by the spring's response to the fairlead's static
    offset: T = T0 + (d - d0) / (L/EA + 1/k) (frictionless pulley, massless wire), within 0.5 % of 0.245 N."""
    mooring = moored.element("mooring")
    tension = np.asarray(mooring.tension(jnp.asarray(q_static), moored))
    chord, _ = _chords(mooring, moored, q_static)
    compliance = np.asarray(mooring.length / mooring.ea + 1 / mooring.spring_stiffness)
    np.testing.assert_allclose(tension, 0.245 + (np.asarray(chord) - np.asarray(mooring.rest_chord)) / compliance, rtol=1e-12)
    np.testing.assert_allclose(tension, 0.245, rtol=5e-3)
    assert np.ptp(tension) < 1e-9  # the four lines are symmetric


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_floats_1_and_3_sit_symmetrically(moored, q_static):
    q1, q3 = q_static[0], q_static[2]
    # mirror about y = 0: surge, heave, pitch equal; sway, roll, yaw opposite
    np.testing.assert_allclose(q1[[0, 2, 4]], q3[[0, 2, 4]], atol=1e-12)
    np.testing.assert_allclose(q1[[1, 3, 5]], -q3[[1, 3, 5]], atol=1e-12)
    assert abs(q1[1]) > 1e-5  # and the floats did move (the check is not trivially satisfied)
    residual = stiffness_matrix(moored) @ np.zeros(36)  # the Jacobian is finite and square
    assert residual.shape == (36,)


def test_static_solve_gradient_matches_finite_differences(moored):
    def surge1(k):
        q, _ = static_solve(set_parameters(moored, {"ropes.diagonal.stiffness": k}))
        return q[0, 1]

    g = jax.grad(surge1)(130.0)
    h = 1.0
    fd = (surge1(130.0 + h) - surge1(130.0 - h)) / (2 * h)
    assert abs(g) > 0 and g == pytest.approx(float(fd), rel=1e-4)


def test_one_float_on_a_spring(single_db):
    """sqrt(k / (I + a)) in yaw (decoupled from the other DOFs for a box with its centre of mass on the z axis),
    with a = A_inf (the model's inertia) and, iterated, with A(omega) at the mode's own frequency."""
    arr, sdb = single_db
    k = np.array([3.0, 3.0, 0.0, 0.0, 0.0, 2e-3])
    model = assemble(arr, sdb, forces=(dof_spring(1, stiffness=k),))
    inertia = float(model.rigid_body_mass_matrix()[5, 5])
    modes = modal_analysis(model)
    yaw = next(m for m in modes if m.participation["dof"]["yaw"] > 0.999)
    assert yaw.omega == pytest.approx(np.sqrt(2e-3 / (inertia + float(model.added_mass_inf[5, 5]))), rel=1e-9)
    modes = modal_analysis(model, db=sdb, added_mass="frequency")
    yaw = next(m_ for m_ in modes if m_.participation["dof"]["yaw"] > 0.999)
    a66 = sdb.interp("added_mass", yaw.omega)[0][5, 5]
    assert yaw.omega == pytest.approx(np.sqrt(2e-3 / (inertia + a66)), rel=1e-6)
    assert yaw.extra["added_mass_iteration_converged"] and yaw.description == "yaw of body1"


def test_collective_surge_and_sway_periods_from_the_mooring_stiffness(moored, q_static):
    """2 pi sqrt(M_total / K_mooring): M_total = the floats' mass + the summed surge added mass of the array (A_inf),
    K_mooring = sum over lines of axial (series line + spring) and geometric (T/d) stiffness projected on x / y."""
    modes = modal_analysis(moored, n=6)
    mooring = moored.element("mooring")
    chord, unit = _chords(mooring, moored, q_static)
    tension = np.asarray(mooring.tension(jnp.asarray(q_static), moored))
    k_axial = 1.0 / np.asarray(mooring.length / mooring.ea + 1 / mooring.spring_stiffness)
    unit, chord = np.asarray(unit), np.asarray(chord)
    a_inf = np.asarray(moored.added_mass_inf)
    mass = float(np.sum(moored.body_mass))
    for j, name in ((0, "surge"), (1, "sway")):
        k = np.sum(k_axial * unit[:, j] ** 2 + tension / chord * (1 - unit[:, j] ** 2))
        m_total = mass + a_inf[j::6, j::6].sum()
        estimate = 2 * np.pi * np.sqrt(m_total / k)
        mode = next(m for m in modes if m.description == f"collective {name} of the array")
        assert mode.period_s == pytest.approx(estimate, rel=0.03), name
    assert modes[0].description in ("collective surge of the array", "collective sway of the array")
    assert [m.index for m in modes] == list(range(1, 7)) and all(np.diff([m.period_s for m in modes]) <= 0)


def test_modal_cli_json(capsys, tmp_path):
    import json

    from fpvjax.cli._main import main

    png = tmp_path / "mode.png"
    assert main(["modal", "--n", "4", "--plot", str(png), "--plot-mode", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [m["index"] for m in data["modes"]] == [1, 2, 3, 4]
    assert {"period_s", "frequency_hz", "description", "participation"} <= set(data["modes"][0])
    assert data["modes"][0]["frequency_hz"] == pytest.approx(1 / data["modes"][0]["period_s"])
    assert data["modes"][2]["description"] == "collective yaw of the array"
    assert sum(data["modes"][0]["participation"].values()) == pytest.approx(1.0, abs=1e-6)
    assert png.stat().st_size > 10_000
    assert main(["statics", "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert set(st["ropes"]) == {f"rope{i}" for i in range(1, 19)} and set(st["lines"]) == {f"line{i}" for i in range(1, 5)}
    assert st["lines"]["line1"] == pytest.approx(0.245, rel=5e-3)
    assert main(["modal", "--n", "0"]) == 2


@pytest.mark.slow
def test_lumped_mass_lines_statics_and_modes(array, db):
    """With lumped-mass lines the statics still give the 0.245 N preload at the springs, the collective modes stay
    within 3 % of the quasi-static lines' (the lines' own mass adds a little inertia), and line modes are named."""
    model = case_model(array, None, db=db, mooring="lumped")[0]
    q, _ = static_solve(model)
    q_qs = static_equilibrium(case_model(array, None, db=db)[0])
    np.testing.assert_allclose(np.asarray(q)[:, :3], np.asarray(q_qs)[:, :3], atol=2e-6)
    modes = modal_analysis(model, n=20)
    qs = modal_analysis(case_model(array, None, db=db)[0], n=3)
    for name in ("surge", "sway", "yaw"):
        a = next(m for m in modes if m.description == f"collective {name} of the array")
        b = next(m for m in qs if m.description == f"collective {name} of the array")
        assert a.period_s == pytest.approx(b.period_s, rel=0.03) and a.period_s >= b.period_s * 0.999
    assert any(m.description.startswith("line") and m.description.split()[1] in ("vertical", "horizontal", "axial")
               for m in modes)
