"""The discrepancy workflow: effect library (neutrality, gradients, physics), CLI, and discovery of hidden effects.

The discovery tests share one candidate model, one record length and one set of cases, so the
whole file compiles the truth solve, the residual and its Jacobian once.  The default suite
runs the short versions (6 s records, two training cases and one held-out case, six
candidates); ``-m slow`` runs the exhaustive ones (every effect, two at once, ten noise seeds,
an effect outside the library, the reference study's situation).
"""

import json

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.discover import EFFECTS, EffectError, apply_model_changes, bind_drive, case_drive, effect_table, make_effect, parse_effect

#: Candidates of the discovery tests: the library effects with a signature in 6 s head-sea records.
CANDIDATES = ("drag_surge", "absorption", "pulley_friction", "cubic_mooring", "rope_slack", "wave_height")
DURATION = 6.0
TRAIN, HOLDOUT = ("WR2", "WR5"), ("WR3",)
#: One quadratic surge damping in every truth (the cases' reference values differ; a shared truth keeps the
#: base model right apart from the hidden effect).
TRUTH_DAMPING = {"damping.quadratic.surge": 4.5}
NOISE = 0.05


def _nonzero(name):
    return {p: 0.7 * s for p, s in EFFECTS[name].scales.items()}


@pytest.fixture(scope="module")
def neutral_setup(array, db):
    """Base model (WR3) and the same model with every library effect at its neutral value, drive bound."""
    from fpvjax.cases import load_case
    from fpvjax.sim import case_model, force_elements

    case = load_case("WR3")
    base, _ = case_model(array, case, db=db)
    effects = tuple(make_effect(n, array) for n in EFFECTS)
    full, _ = case_model(array, case, db=db, forces=force_elements(array, mooring="quasi-static") + effects)
    drive = case_drive(case, db, array, 10.0)
    return base, bind_drive(full, drive), drive


def _state(model, seed=0):
    rng = np.random.default_rng(seed)
    q = jnp.asarray(rng.normal(0, 1, (model.n_bodies, 6)) * np.array([3e-3, 3e-3, 3e-3, 0.03, 0.03, 0.03]))
    v = jnp.asarray(rng.normal(0, 1, (model.n_bodies, 6)) * np.array([0.03, 0.03, 0.03, 0.3, 0.3, 0.3]))
    return 4.7, q, v


def test_every_effect_is_exactly_neutral_at_its_initial_value(neutral_setup):
    base, full, _ = neutral_setup
    t, q, v = _state(full)
    state = full.initial_state(q).elements
    for e, s in zip(full.forces, state):
        if not e.name.startswith("effect."):
            continue
        f, ds = e(t, q, v, s, full)
        assert ds is None
        assert np.all(np.asarray(f) == 0.0), e.name  # exactly zero, not merely small
    changed = apply_model_changes(full)
    for leaf in ("body_mass", "body_com", "body_inertia"):
        assert np.array_equal(np.asarray(getattr(changed, leaf)), np.asarray(getattr(base, leaf))), leaf
    # Tension channels the connector effects rewrite are the base model's, bit for bit.
    base_out, full_out = {}, {}
    for e, s in zip(base.forces, base.initial_state(q).elements):
        base_out.update(e.outputs(t, q, v, s, base))
    for e, s in zip(full.forces, state):
        full_out.update(e.outputs(t, q, v, s, full))
    assert set(base_out) == set(full_out)
    for k in base_out:
        assert float(full_out[k]) == float(base_out[k]), k
    # The whole equation of motion: the same right-hand side to the last bit.
    y_base, y_full = base.initial_state(q, v), full.initial_state(q, v)
    load = None
    d_base = base.vector_field(t, y_base, (load, jnp.eye(base.n_dofs)))
    d_full = changed.vector_field(t, y_full, (load, jnp.eye(full.n_dofs)))
    assert np.array_equal(np.asarray(d_base.v), np.asarray(d_full.v))


@pytest.mark.parametrize("name", list(EFFECTS))
def test_effect_force_gradient_matches_finite_differences(neutral_setup, name):
    """d(force)/d(parameter) by forward-mode AD against central differences, at a non-neutral value."""
    from fpvjax.model import model_parameters, set_parameters

    _, full, _ = neutral_setup
    t, q, v = _state(full, seed=3)
    pname = f"effect.{name}.{next(iter(EFFECTS[name].scales))}"
    p = model_parameters(full)[pname]
    p1 = 0.7 * EFFECTS[name].scales[pname.rsplit(".", 1)[1]]

    def total(value):
        m = apply_model_changes(set_parameters(full, {pname: value}))
        states = m.initial_state(q).elements
        f, _ = m.element_forces(t, q, v, states)
        # The mass change enters through the mass matrix: include it as M(p) @ 1.
        return jnp.concatenate([f.ravel(), m.total_mass_matrix() @ jnp.ones(m.n_dofs)])

    ad = np.asarray(jax.jacfwd(total)(jnp.asarray(p1)))
    h = 1e-4 * abs(p1)
    f_plus, f_minus = np.asarray(total(p1 + h)), np.asarray(total(p1 - h))
    fd = (f_plus - f_minus) / (2 * h)
    assert np.max(np.abs(ad)) > 0, f"{name}: the force does not depend on {pname}"
    # Central differences carry round-off of order eps |f| / h, and f includes the ropes' and lines' forces
    # (0.1-1 N) next to effects of a few uN (drift): bound that term too, not only the truncation.
    roundoff = 100 * np.finfo(float).eps * np.max(np.abs(f_plus)) / h
    assert np.max(np.abs(ad - fd)) <= 1e-6 * np.max(np.abs(ad)) + roundoff, (name, np.max(np.abs(ad - fd)), roundoff)
    assert p.unit and p.description


def test_effects_cli_json(capsys):
    from fpvjax.cli._main import main

    assert main(["effects", "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert set(table) == set(EFFECTS) and len(table) == 15
    for name, e in table.items():
        assert e["element"] == f"effect.{name}" and len(e["description"]) > 20
        for pname, p in e["parameters"].items():
            assert p["name"] == f"effect.{name}.{pname}" and p["unit"] and p["neutral"] == 0.0 and p["typical"] > 0
    assert table["pulley_friction"]["parameters"]["friction_force"]["unit"] == "N"
    assert table["cubic_mooring"]["parameters"]["cubic_stiffness"]["unit"] == "N/m^3"
    assert table == effect_table()


def test_parse_effect_units_and_errors(array):
    e = parse_effect("pulley_friction:friction_force=2mN", array)
    assert e.name == "effect.pulley_friction" and float(e.friction_force) == pytest.approx(2e-3)
    assert float(parse_effect("drag_surge:drag_coefficient=1.5", array).drag_coefficient) == 1.5
    assert float(parse_effect("wave_height", array).gain) == 0.0
    with pytest.raises(EffectError, match="unknown effect 'drag'.*drag_surge"):
        parse_effect("drag:drag_coefficient=1", array)
    with pytest.raises(EffectError, match="has no parameter 'force'.*friction_force"):
        parse_effect("pulley_friction:force=1", array)
    with pytest.raises(EffectError, match="write NAME:PARAM=VALUE"):
        parse_effect("pulley_friction:2mN", array)


def test_discover_cli_bad_input(tmp_path, capsys):
    from fpvjax.cli._main import main

    assert main(["discover", "--measured", str(tmp_path / "missing.nc"), "--json"]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "a.nc").write_bytes(b"")
    assert main(["discover", "--measured", str(tmp_path / "a.nc"), "--candidates", "drag,cubic_mooring"]) == 2
    assert "unknown effect(s) ['drag']" in capsys.readouterr().err
    assert main(["discover", "--measured", str(tmp_path / "a.nc"), "--report", str(tmp_path / "r")]) == 2
    assert "--report needs held-out runs" in capsys.readouterr().err


def test_discover_cli_passes_its_workflow_options(tmp_path, capsys, monkeypatch):
    """``--no-backward``, ``--refine``, ``--min-gain`` and ``--max-steps`` reach ``discover``; the text output lists a
    dropped parameter under its step."""
    import fpvjax.discover as disc
    from fpvjax.cli._main import main

    seen = {}

    class _Result:
        def to_dict(self):
            return {"base": {"heldout_error": 0.3, "signature": "s"}, "final": {"effects": ["drag_surge"],
                    "heldout_error": 0.1, "residual_white": True},
                    "steps": [{"effect": "drag_surge", "parameters": {}, "heldout_error_before": 0.3,
                               "heldout_error_after": 0.1}],
                    "eliminations": [{"parameter": "damping.quadratic.surge", "after_effect": "drag_surge",
                                      "heldout_error_before": 0.2, "heldout_error_after": 0.1, "dropped": True}]}

    def fake(train, holdout, **kwargs):
        seen.update(kwargs)
        return _Result()

    monkeypatch.setattr(disc, "discover", fake)
    (tmp_path / "a.nc").write_bytes(b"")
    assert main(["discover", "--measured", str(tmp_path / "a.nc"), "--no-backward", "--refine", "3", "--min-gain", "0.1",
                 "--max-steps", "2"]) == 0
    assert (seen["backward"], seen["n_refine"], seen["min_gain"], seen["max_steps"]) == (False, 3, 0.1, 2)
    assert "damping.quadratic.surge dropped (held-out 0.2 -> 0.1)" in capsys.readouterr().out
    assert main(["discover", "--measured", str(tmp_path / "a.nc")]) == 0 and seen["backward"] is True


def test_particle_velocity_is_airy_at_the_float_centre(array, db):
    """u = a w cosh k(z+h)/sinh kh cos(w t - k x), w = -a w sinh k(z+h)/sinh kh sin(w t - k x) at z = -d/2."""
    from fpvjax.hydro import wavenumber
    from fpvjax.waves import RegularWave
    from fpvjax.discover._drive import regular_drive

    wave = RegularWave(0.045, 1.2, ramp_duration=0.0)
    drive = regular_drive(wave, db, array)
    w = 2 * np.pi / 1.2
    k = float(wavenumber(w, db.water_depth, db.g))
    h, z = db.water_depth, -0.5 * array.type_of(0).draft
    ts = np.linspace(0.0, 1.2, 7)
    for i, f in enumerate(array.floats):
        phase = w * ts - k * f.x
        u = 0.0225 * w * np.cosh(k * (z + h)) / np.sinh(k * h) * np.cos(phase)
        wz = -0.0225 * w * np.sinh(k * (z + h)) / np.sinh(k * h) * np.sin(phase)
        got = np.array([np.asarray(drive.particle_velocity(t, array.n_floats))[i] for t in ts])
        np.testing.assert_allclose(got[:, 0], u, atol=1e-12 + 1e-9 * np.max(np.abs(u)))
        np.testing.assert_allclose(got[:, 2], wz, atol=1e-12 + 1e-9 * np.max(np.abs(u)))
        assert np.max(np.abs(got[:, 1])) < 1e-15  # head seas: no sway velocity


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_synth_cli_hides_a_library_effect(tmp_path, capsys):
    """``fpvjax synth --effect`` puts the effect into the truth and records it.  (The candidates are named in the
    discovery tests' order at the discovery tests' length, so this truth shares their compiled solve.)"""
    from fpvjax.cli._main import main
    from fpvjax.io import read_run

    out = tmp_path / "run.nc"
    effects = ["pulley_friction:friction_force=2mN" if c == "pulley_friction" else c for c in CANDIDATES]
    argv = ["synth", "--case", "WR5", "--duration", str(DURATION), "--seed", "3", "--param", "damping.quadratic.surge=4.5",
            *[a for e in effects for a in ("--effect", e)], "--out", str(out), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["truth"]["hidden_elements"] == [f"effect.{c}" for c in CANDIDATES]
    run = read_run(out)
    truth = run.attrs["truth"]["parameters"]
    assert truth["effect.pulley_friction.friction_force"] == pytest.approx(2e-3)
    assert truth["effect.cubic_mooring.cubic_stiffness"] == 0.0
    # The same truth made through the library function gives the same record.
    from fpvjax.discover import synthetic_run

    again = synthetic_run("WR5", {"pulley_friction": {"friction_force": 2e-3}}, candidates=CANDIDATES, duration=DURATION,
                          seed=3, params=TRUTH_DAMPING)
    np.testing.assert_allclose(run.channel("line1_tension")[1], again.channel("line1_tension")[1], rtol=0, atol=1e-12)
    assert main(["synth", "--case", "WR3", "--effect", "friction", "--out", str(out)]) == 2
    assert "unknown effect 'friction'" in capsys.readouterr().err


@pytest.mark.slow  # a long proof (suite time); rerun with -m slow when the code it proves changes
def test_the_default_grid_interpolates_ringing_rope_tensions_far_below_the_noise(db):
    """Discovery compares the model with the record through Catmull-Rom interpolation from a uniform simulation
    grid.  On the shortest regular wave with the reference study's truth (drag and friction, no fudge damping) the
    ropes ring near 15 Hz; a noise-free record evaluated at its own parameters then misfits by the grid's
    interpolation error alone: 4.9e-3 from a 200 Hz grid (discovery's former default, a 2.5-standard-error bias
    in a fitted drag coefficient), 7.3e-4 from the default 400 Hz (0.2), against 0.05 for 5 % sensor noise."""
    from fpvjax.discover import DiscoveryProblem, synthetic_run
    from fpvjax.discover._eliminate import neutral_value
    from fpvjax.discover._fit import heldout
    from fpvjax.fit import DEFAULT_GRID_RATE

    hidden = {"drag_surge": {"drag_coefficient": 2.0}, "pulley_friction": {"friction_force": 1.5e-3}}
    # a lag that is no multiple of a grid step (at zero lag the 50 Hz tension samples sit on grid points, where the
    # interpolation is exact)
    run = synthetic_run("WR1", hidden, candidates=CANDIDATES, db=db, duration=DURATION, seed=20, noise_frac=0.0,
                        tension_resolution=0.0, time_offset=-0.0088, params={"damping.quadratic.surge": 0.0})
    problem = DiscoveryProblem([run], candidates=CANDIDATES, db=db)
    assert problem.kernels[0].grid_dt == pytest.approx(1.0 / DEFAULT_GRID_RATE) and DEFAULT_GRID_RATE >= 400.0
    x = problem.x0()
    i = problem.names.index("damping.quadratic.surge")
    x[i] = neutral_value(problem.params[i])
    for name, value in (("effect.drag_surge.drag_coefficient", 2.0), ("effect.pulley_friction.friction_force", 1.5e-3)):
        j = problem.names.index(name)
        x[j] = problem.params[j].unconstrained(value)
    held = heldout(problem, x, runs=[0])
    assert held.error < 1.5e-3, held.error
    assert held.offsets["WR1"] == pytest.approx(-0.0088, abs=2e-5)  # the offset search finds the record's lag


def test_water_absorption_sinks_a_wall_sided_float_by_f_times_draft(array, db):
    """The absorbed water's weight f m g sinks the box by f m g / C33 = f d; the mass grows by f m."""
    from fpvjax.sim import case_model, force_elements, static_solve

    f = 0.1
    m0, _ = case_model(array, None, db=db, forces=force_elements(array, mooring="quasi-static") + (make_effect("absorption", array),))
    m1 = apply_model_changes(eqx.tree_at(lambda m: m.forces[-1].mass_fraction, m0, jnp.asarray(f)))
    q0, _ = static_solve(m0)
    q1, _ = static_solve(m1)
    sink = np.asarray(q1)[:, 2] - np.asarray(q0)[:, 2]
    draft = array.type_of(0).draft
    np.testing.assert_allclose(sink, -f * draft, rtol=0.01)
    np.testing.assert_allclose(np.asarray(m1.body_mass), (1 + f) * np.asarray(m0.body_mass), rtol=1e-14)


# ---------------------------------------------------------------------------------------------- discovery
_RUNS: dict = {}


def synthetic(hidden, case, seed, db, *, extra=None, params=None):
    """A cached synthetic run of ``case`` with ``hidden`` {effect: {param: value}} in its truth (5 % noise, the
    default load-cell resolution and a random time offset from the seed); base leaves ``params`` (default
    ``TRUTH_DAMPING``)."""
    from fpvjax.discover import synthetic_run

    params = TRUTH_DAMPING if params is None else params
    key = (json.dumps(hidden, sort_keys=True), case, seed, None if extra is None else extra.name,
           json.dumps(params, sort_keys=True))
    if key not in _RUNS:
        if extra is None and not hidden:
            # The base model alone: every library effect is exactly neutral at its initial value (tested above), so
            # this is the truth synthetic_run builds, on the base model's solve that the other tests compile anyway.
            from fpvjax.calibrate import synthesize

            _RUNS[key] = synthesize(case, db=db, duration=DURATION, seed=seed, noise_frac=NOISE, params=params)
        elif extra is None:
            _RUNS[key] = synthetic_run(case, hidden, candidates=CANDIDATES, db=db, duration=DURATION, seed=seed,
                                       noise_frac=NOISE, params=params)
        else:
            from fpvjax.calibrate import synthesize
            from fpvjax.discover import truth_model

            model, db_ = truth_model(case, (extra,), db=db, params=TRUTH_DAMPING, duration=DURATION)
            _RUNS[key] = synthesize(case, model=model, effects=(model.element(extra.name),), db=db_, duration=DURATION,
                                    seed=seed, noise_frac=NOISE, params=TRUTH_DAMPING)
    return _RUNS[key]


def scenario(hidden, db, *, seed=0, train=TRAIN, holdout=HOLDOUT, extra=None, params=None):
    tr = [synthetic(hidden, c, 10 * seed + i, db, extra=extra, params=params) for i, c in enumerate(train)]
    ho = [synthetic(hidden, c, 10 * seed + 5 + i, db, extra=extra, params=params) for i, c in enumerate(holdout)]
    return tr, ho


def noise_floor(result, hidden, base=TRUTH_DAMPING) -> float:
    """Held-out error of the true model (the hidden values and the truth's damping; offsets re-fitted)."""
    from fpvjax.discover._fit import heldout

    p = result.problem
    x = result.fits[-1].x.copy()
    for name, value in {**base, **{f"effect.{e}.{k}": v for e, params in hidden.items() for k, v in params.items()}}.items():
        i = p.names.index(name)
        prm = p.params[i]
        x[i] = math.log(value / prm.initial) if prm.transform == "log" else (value - prm.initial) / prm.scale
    return heldout(p, x).error


def _found(result, hidden: dict) -> dict:
    """The figures a proof records (before its asserts, so a failing proof records what it found): the effects
    added in order, the dropped base terms, each hidden parameter's fitted value and standard error, the
    held-out error before and after."""
    d = result.to_dict()
    fitted = {}
    for name, params in hidden.items():
        for p, truth in params.items():
            got = d["final"]["parameters"].get(f"effect.{name}.{p}")
            fitted[f"{name}.{p}"] = {"truth": truth, "value": got and got["value"], "std_error": got and got["std_error"],
                                     **{k: got[k] for k in ("std_error_fit", "birge_ratio") if got and k in got}}
    return {"effects": result.effects, "dropped": result.dropped, "fitted": fitted,
            "heldout_before": d["base"]["heldout_error"], "heldout_after": d["final"]["heldout_error"],
            "noise_floor_estimate": d["final"]["noise_floor"]}


def _check_found(result, name, truth: dict, *, tol=0.15):
    """The first effect is ``name``, its parameters within ``tol`` of the truth, the held-out error halved
    or within 1.5x the noise floor (the true model's held-out error)."""
    d = result.to_dict()
    assert d["steps"], f"nothing found; ranking {[(s['effect'], s['score']) for s in d['ranking']]}"
    step = d["steps"][0]
    assert step["effect"] == name, [(s["effect"], s["score"]) for s in d["ranking"]]
    for pname, value in truth.items():
        got = step["parameters"][f"effect.{name}.{pname}"]
        assert abs(got["value"] - value) <= tol * abs(value), (pname, got, value)
        assert got["std_error"] > 0
    before, after = d["base"]["heldout_error"], d["final"]["heldout_error"]
    floor = noise_floor(result, {name: truth})
    assert after <= 0.5 * before or after <= 1.5 * floor, (before, after, floor)
    return step, before, after, floor


#: Normalised RMS held-out error of the true model on these runs (measured 0.05-0.075): 5 % sensor noise on every
#: channel plus the load cell's rounding on tension channels whose spread is only a few 0.2 mN steps.
NOISE_FLOOR = 0.075


@pytest.mark.slow  # about 110 s; notebook 04 runs the same finding in the default suite, the CLI is checked below
def test_discover_cli_finds_hidden_pulley_friction(db, tmp_path, capsys):
    """Hidden Coulomb friction at the mooring pulleys (2 mN): named first, recovered within 15 %, held-out error halved;
    the report is written."""
    from fpvjax.cli._main import main
    from fpvjax.io import write_run

    hidden = {"pulley_friction": {"friction_force": 2.0e-3}}
    tr, ho = scenario(hidden, db)
    paths = []
    for i, run in enumerate(tr + ho):
        paths.append(tmp_path / f"run{i}.nc")
        write_run(run, paths[-1])
    argv = ["discover", "--measured", *map(str, paths[:2]), "--holdout", str(paths[2]), "--candidates", ",".join(CANDIDATES),
            "--report", str(tmp_path / "report"), "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    step = d["steps"][0]
    assert step["effect"] == "pulley_friction" and d["ranking"][0]["effect"] == "pulley_friction"
    got = step["parameters"]["effect.pulley_friction.friction_force"]
    assert abs(got["value"] - 2.0e-3) <= 0.15 * 2.0e-3 and got["std_error"] > 0
    before, after = d["base"]["heldout_error"], d["final"]["heldout_error"]
    assert after <= 0.5 * before, (before, after)
    assert step["delta_bic"] < 0 and {s["effect"] for s in d["ranking"]} == set(CANDIDATES)
    summary = (tmp_path / "report" / "summary.md").read_text()
    assert "### Step 1: pulley_friction" in summary
    for name in ("overlay.png", "residual_spectra.png", "channel_errors.png", "steps.png", "result.json"):
        assert (tmp_path / "report" / name).stat().st_size > 1000
    print(f"friction: found {step['parameters']}, held-out {before:.4g} -> {after:.4g}")


#: The CLI's no-effect run tries three of the candidates (a dissipation, a connector effect, a mass change): each adds a
#: tangent to every Jacobian; ``test_no_false_discovery_in_ten_noise_seeds`` (slow) tries all six on ten seeds.
CLI_CANDIDATES = ("drag_surge", "pulley_friction", "rope_slack")


@pytest.mark.slow  # about 55 s; the CLI wiring stays in the default suite (test_discover_cli_passes_its_workflow_options)
def test_no_hidden_effect_no_discovery_through_the_cli(db, tmp_path, capsys):
    """Truth = the base model: no candidate earns its parameters.  Run as ``fpvjax discover --json --report``: the
    documented keys, no step, the report written."""
    from fpvjax.cli._main import main
    from fpvjax.io import write_run

    tr, ho = scenario({}, db, seed=1, train=TRAIN[:1])
    paths = []
    for i, run in enumerate(tr + ho):
        paths.append(tmp_path / f"run{i}.nc")
        write_run(run, paths[-1])
    argv = ["discover", "--measured", str(paths[0]), "--holdout", *map(str, paths[1:]), "--candidates",
            ",".join(CLI_CANDIDATES), "--report", str(tmp_path / "report"), "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["steps"] == [], [(s["effect"], s["heldout_error_after"]) for s in d["steps"]]
    assert {"heldout_error", "residual_white"} <= set(d["final"])
    assert d["final"]["heldout_error"] <= 1.5 * NOISE_FLOOR
    assert {s["effect"] for s in d["ranking"]} == set(CLI_CANDIDATES) and all("score" in s for s in d["ranking"])
    # The best candidate promises less than the 5 % an effect must bring, so it is not even refitted.
    best = d["ranking"][0]
    assert best["score"] >= 0.975 * d["base"]["heldout_error"], (best["effect"], best["score"])
    assert d["rejected"] is not None and d["rejected"]["effect"] == best["effect"]
    assert (tmp_path / "report" / "summary.md").read_text().startswith("#")
    assert (tmp_path / "report" / "result.json").stat().st_size > 1000
    print(f"no effect: base held-out {d['base']['heldout_error']:.4g}, best candidate {best['effect']} "
          f"predicts {best['score']:.4g}; white {d['final']['residual_white']}")


@pytest.mark.slow  # about 70 s; the narrow basis is opt-in (DiscoveryProblem.fit_width)
def test_a_fits_narrow_sensitivity_equals_the_full_jacobians_columns(db):
    """A fit computes the tangents of its freed entries only (a basis of FIT_WIDTH columns, the rest zero); they are
    the full Jacobian's columns, and a full evaluation at the same point serves any narrow request from the cache."""
    from fpvjax.discover import DiscoveryProblem
    from fpvjax.discover._problem import FIT_WIDTH

    tr, _ = scenario({"drag_surge": {"drag_coefficient": 1.0}}, db, seed=2, train=TRAIN[:1], holdout=())
    problem = DiscoveryProblem(tr, candidates=CANDIDATES[:4], db=db)
    problem.fit_width = FIT_WIDTH  # opt in (off by default until benchmarked)
    assert problem.n_params > FIT_WIDTH
    x = problem.x0()
    x[problem.candidate_index["drag_surge"][0]] = 0.7
    cols = (0, problem.candidate_index["drag_surge"][0])
    r_n, jac_n, _, ok_n = problem.jacobian(x, 0, cols)
    assert problem.n_tangents == FIT_WIDTH
    r_f, jac_f, _, ok_f = problem.jacobian(x, 0)
    assert ok_n and ok_f and problem.n_tangents == FIT_WIDTH + problem.n_params
    np.testing.assert_allclose(r_n, r_f, rtol=0, atol=1e-12)
    scale = np.max(np.abs(jac_f[:, list(cols)]))
    np.testing.assert_allclose(jac_n[:, list(cols)], jac_f[:, list(cols)], rtol=0, atol=1e-9 * scale)
    others = [i for i in range(problem.n_params) if i not in cols]
    assert np.all(jac_n[:, others] == 0.0) and np.max(np.abs(jac_f[:, others])) > 1e-6 * scale
    np.testing.assert_allclose(jac_n[:, -1], jac_f[:, -1], rtol=0, atol=1e-9 * np.max(np.abs(jac_f[:, -1])))
    problem.jacobian(x, 0, (1, 2))  # answered from the full evaluation: no new solve
    assert problem.n_tangents == FIT_WIDTH + problem.n_params


def test_only_damping_leaves_have_a_neutral_value_to_drop():
    """Backward elimination pins a fudge damping at zero; a stiffness or a mass has no neutral value."""
    from fpvjax.fit import FitParameter
    from fpvjax.discover._eliminate import neutral_value

    quad = FitParameter("damping.quadratic.surge", "N/(m/s)^2", 4.5, "log")
    assert quad.to_physical(neutral_value(quad)) == pytest.approx(4.5e-9)
    lin = FitParameter("damping.linear.heave", "N/(m/s)", 0.2, "linear", scale=0.1)
    assert float(lin.to_physical(neutral_value(lin))) == 0.0
    bounded = FitParameter("damping.linear.surge", "N/(m/s)", 0.2, "linear", lower=0.0, upper=1.0)
    assert float(bounded.to_physical(neutral_value(bounded))) < 1e-15
    for p in (FitParameter("ropes.straight.stiffness", "N/m", 183.0), FitParameter("body.mass", "kg", 0.0135),
              FitParameter("damping.quadratic.surge", "N/(m/s)^2", 4.5, "log", lower=1.0, upper=10.0)):
        assert neutral_value(p) is None, p.name


@pytest.mark.slow  # about 110 s; the default suite keeps the neutral values it relies on (above) and notebook 04's run
def test_backward_elimination_drops_the_fudge_damping_a_physical_drag_replaces(db, proof_record):
    """Truth: viscous surge drag (C_d 2.0) and no quadratic damping.  The base fit's quadratic damping stands in for
    the drag; once the drag is added the damping is tested, found unneeded (the held-out error falls without it)
    and dropped, and the drag coefficient fitted without it is the truth within 15 %.  The drag is the only
    candidate (the choice among candidates is proved by the other tests; one candidate keeps this one near a
    minute: 133 s with two)."""
    from fpvjax.discover import discover

    hidden = {"drag_surge": {"drag_coefficient": 2.0}}
    tr, ho = scenario(hidden, db, seed=6, params={"damping.quadratic.surge": 0.0})
    result = discover(tr, ho, candidates=("drag_surge",), db=db, max_steps=1)
    proof_record("backward_elimination", hidden="drag_surge C_d 2.0, no damping; base fits one quadratic damping",
                 **_found(result, hidden))
    assert result.effects == ["drag_surge"], [(s.effect, s.heldout_error) for s in result.ranking]
    assert result.dropped == ["damping.quadratic.surge"], [e.to_dict() for e in result.eliminations]
    drop = result.eliminations[0]
    assert drop.heldout_error_after <= drop.heldout_error_before and drop.value_before > 0
    assert result.final["heldout_error"] <= min(drop.heldout_error_after, 1.5 * NOISE_FLOOR), result.final["heldout_error"]
    params = result.final["parameters"]
    assert "damping.quadratic.surge" not in params and result.final["dropped"] == ["damping.quadratic.surge"]
    cd = params["effect.drag_surge.drag_coefficient"]["value"]
    assert abs(cd - 2.0) <= 0.15 * 2.0, cd
    d = result.to_dict()
    assert d["dropped"] == ["damping.quadratic.surge"] and d["eliminations"][0]["dropped"] is True
    print(f"backward elimination: damping {drop.value_before:.4g} dropped, held-out {drop.heldout_error_before:.4g} -> "
          f"{drop.heldout_error_after:.4g} (final {result.final['heldout_error']:.4g}), C_d {cd:.4g} (truth 2.0)")


# ------------------------------------------------------------------------------- exhaustive (-m slow)
#: Hidden effects and values: each leaves a residual several times the noise in 6 s records.
HIDDEN = {
    "drag_surge": {"drag_coefficient": 2.0},
    "pulley_friction": {"friction_force": 2.0e-3},
    "cubic_mooring": {"cubic_stiffness": 1.0e4},
    "rope_slack": {"compression_fraction": 0.5},
    "wave_height": {"gain": 0.1},
    "absorption": {"mass_fraction": 0.15},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(HIDDEN))
def test_each_hidden_effect_is_named_first(db, name, proof_record):
    from fpvjax.discover import discover

    tr, ho = scenario({name: HIDDEN[name]}, db, seed=2)
    result = discover(tr, ho, candidates=CANDIDATES, db=db)
    proof_record(f"single.{name}", hidden=f"{name} {HIDDEN[name]}", **_found(result, {name: HIDDEN[name]}),
                 true_model=noise_floor(result, {name: HIDDEN[name]}))
    step, before, after, floor = _check_found(result, name, HIDDEN[name])
    print(f"{name}: {step['parameters']}; held-out {before:.4g} -> {after:.4g} (true model {floor:.4g}); "
          f"later steps {result.effects[1:]}")


@pytest.mark.slow
def test_two_hidden_effects_are_both_found(db, proof_record):
    from fpvjax.discover import discover

    hidden = {"drag_surge": HIDDEN["drag_surge"], "cubic_mooring": HIDDEN["cubic_mooring"]}
    tr, ho = scenario(hidden, db, seed=3)
    result = discover(tr, ho, candidates=CANDIDATES, db=db)
    proof_record("two_effects", hidden="drag_surge C_d 2.0 and cubic_mooring 1e4 N/m^3", **_found(result, hidden),
                 true_model=noise_floor(result, hidden))
    assert set(result.effects[:2]) == set(hidden), result.effects
    values = result.final["parameters"]
    for name, params in hidden.items():
        for p, v in params.items():
            got = values[f"effect.{name}.{p}"]["value"]
            assert abs(got - v) <= 0.15 * abs(v), (name, got, v)
    assert result.final["heldout_error"] <= 0.5 * result.base["heldout_error"]
    print(f"two effects: {result.effects}, held-out {result.base['heldout_error']:.4g} -> {result.final['heldout_error']:.4g}")


@pytest.mark.slow
def test_no_false_discovery_in_ten_noise_seeds(db, proof_record):
    from fpvjax.discover import discover

    false = []
    for seed in range(10):
        tr, ho = scenario({}, db, seed=100 + seed, train=TRAIN[:1])
        result = discover(tr, ho, candidates=CANDIDATES, db=db)
        false += result.effects
    proof_record("ten_seeds", hidden="nothing (10 noise seeds, one training case)", effects=false, seeds=10)
    assert len(false) <= 1, false
    print(f"false discoveries in 10 seeds: {false}")


class SumFrequencySurge:
    """Outside the library: a zero-mean second-order (sum-frequency, 2 omega) surge force
    F = c rho A_wp u_x u_z per float, from the incident wave's particle velocities."""

    @staticmethod
    def make(coefficient: float):
        from discover_truths import SumFrequency  # the blind suite's force, with its parameter named for the fit
        from fpvjax.model import Param

        class _Force(SumFrequency):
            def parameters(self):
                return [Param("coefficient", "-", "sum-frequency surge force", lambda e: e.coefficient, positive=False)]

        return _Force(name="outside", coefficient=jnp.asarray(float(coefficient)))


@pytest.mark.slow
def test_effect_outside_the_library_is_not_claimed_and_the_learned_correction_helps(db, proof_record):
    from fpvjax.discover import discover

    extra = SumFrequencySurge.make(0.3)
    tr, ho = scenario({}, db, seed=4, train=TRAIN[1:], extra=extra)
    result = discover(tr, ho, candidates=CANDIDATES, db=db, learned=True)
    learned = result.learned or {}
    proof_record("outside_library", hidden="a sum-frequency surge force (not in the library)", effects=result.effects,
                 heldout_before=learned.get("heldout_error_before"), heldout_after=learned.get("heldout_error_after"),
                 library_r2=learned.get("library_r2"), full_r2=learned.get("full_r2"), named=learned.get("named"),
                 summary=learned.get("summary"), stopped=learned.get("stopped"))
    assert result.steps == [], result.effects  # no library effect claimed
    sig = result.signature_before["per_family"]
    assert max(f["bands"].get("2f", 0.0) for f in sig.values()) > 0.5  # the residual is at twice the wave frequency
    learned = result.learned
    assert learned is not None and learned["named"] is None
    assert learned["heldout_error_after"] <= 0.75 * learned["heldout_error_before"], learned["summary"]
    assert learned["library_r2"] < 0.8 and "not in the library" in learned["summary"]
    print(learned["summary"])


@pytest.mark.slow
def test_reference_study_one_physical_model_beats_per_case_damping(db, proof_record):
    """Truth: viscous (Morison) surge drag and pulley friction, no fudge damping; the base model has one quadratic
    surge damping.  Both effects are named, the damping is dropped once the drag stands in its place (backward
    elimination), both are recovered within 15 % and within 3 standard errors, the held-out error is within 1.5x
    the noise floor, and per-case quadratic damping fitted to each held-out case itself (an oracle) fits worse
    than the discovered model fitted on other cases."""
    from fpvjax.discover import DiscoveryProblem, discover, per_case_baseline, synthetic_run

    hidden = {"drag_surge": {"drag_coefficient": 2.0}, "pulley_friction": {"friction_force": 1.5e-3}}
    make = lambda case, seed: synthetic_run(case, hidden, candidates=CANDIDATES, db=db, duration=DURATION,  # noqa: E731
                                            seed=seed, noise_frac=NOISE, params={"damping.quadratic.surge": 0.0})
    train = [make(c, 20 + i) for i, c in enumerate(("WR1", "WR4", "WR7"))]
    holdout = [make(c, 30 + i) for i, c in enumerate(("WR3", "WR6", "WR9"))]
    problem = DiscoveryProblem(train, holdout, candidates=CANDIDATES, db=db)
    result = discover(None, problem=problem)
    baseline = per_case_baseline(problem)
    proof_record("reference_study", hidden="drag_surge C_d 2.0 + pulley_friction 1.5 mN, no damping (train WR1/WR4/WR7, "
                 "hold out WR3/WR6/WR9)", **_found(result, hidden), per_case_damping=baseline["error"])
    assert set(hidden) <= set(result.effects), result.effects
    assert result.dropped == ["damping.quadratic.surge"], [e.to_dict() for e in result.eliminations]
    values = result.final["parameters"]
    cd = values["effect.drag_surge.drag_coefficient"]["value"]
    assert abs(cd - 2.0) <= 0.15 * 2.0, cd
    friction = values["effect.pulley_friction.friction_force"]["value"]
    assert abs(friction - 1.5e-3) <= 0.15 * 1.5e-3, friction
    # and within 3 of their reported standard errors: WR1's fit alone has a second basin (C_d 1.968), which held
    # the joint fit at C_d 1.9685 +- 0.0082 (3.8 standard errors low, flagged with a Birge ratio of 17.7) until the
    # runs were refitted from their consensus (consensus_restarts, consensus_refit)
    for name, truth in (("drag_surge.drag_coefficient", 2.0), ("pulley_friction.friction_force", 1.5e-3)):
        row = values[f"effect.{name}"]
        assert abs(row["value"] - truth) <= 3.0 * row["std_error"], (name, row)
    assert "birge_ratio" not in values["effect.drag_surge.drag_coefficient"], values  # one value on every run
    assert result.final["heldout_error"] <= 1.5 * NOISE_FLOOR, result.final["heldout_error"]
    assert result.final["heldout_error"] < 0.5 * baseline["error"], (result.final["heldout_error"], baseline)
    print(f"reference study: discovered {result.effects}, dropped {result.dropped}, C_d {cd:.4g}, friction "
          f"{1e3 * friction:.3g} mN; held-out "
          f"{result.final['heldout_error']:.4g}; per-case damping "
          f"(fitted on each held-out case) {baseline['error']:.4g}: {baseline['per_run']}")
