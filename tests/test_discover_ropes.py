"""The learned rope term's steady part: what the records see of it, and why its runs are compared there.

The ropes and the mooring lines of the 3x2 array form a statically indeterminate network, so an extra
steady tension in one rope is mostly taken back out of it by the floats' shift and spread over the
others (:mod:`fpvjax.discover._learned_ropes`, module doc). These tests check the observation map
against the full nonlinear statics, and the naming rules built on it.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest


@pytest.fixture(scope="module")
def moored(db, array):
    from fpvjax.model import assemble, quasi_static_mooring, ropes_from_array
    from fpvjax.sim import static_equilibrium

    model = assemble(array, db, forces=(ropes_from_array(array), quasi_static_mooring(array)))
    return model, static_equilibrium(model)


def _recorded(model, q):
    return np.asarray(model.element("ropes").tension(q, jnp.zeros_like(q), model))


def test_the_steady_observation_map_equals_the_nonlinear_statics_of_shortened_ropes(moored):
    """Ropes 1 and 4 made 0.05 mm shorter (9.15 mN each while taut, the blind suite's truth): the recorded
    tensions of the new static equilibrium (a full Newton solve) change by O (k delta) within 1 % of the largest
    change, and rope 1's own tension by far less than the 9.15 mN put into it (most of it moves to the others);
    the slack ropes' rows are zero for the taut kind."""
    from fpvjax.discover._learned_ropes import steady_observation
    from fpvjax.sim import static_equilibrium

    model, q0 = moored
    ropes = model.element("ropes")
    k = np.asarray(ropes.stiffness)
    short = np.zeros(len(ropes.rope_names))
    short[[0, 3]] = 5e-5
    i = [f.name for f in model.forces].index("ropes")
    shorter = eqx.tree_at(lambda m: m.forces[i].unstretched_length, model, ropes.unstretched_length - short)
    change = _recorded(shorter, static_equilibrium(shorter)) - _recorded(model, q0)
    observe = steady_observation(model, q0)
    predicted = observe["taut"] @ (k * short)
    scale = np.max(np.abs(change))
    assert np.max(np.abs(predicted - change)) <= 0.01 * scale, (predicted, change)
    assert 0.5e-3 < change[0] < 0.3 * k[0] * short[0]  # measured 1.3 mN of the 9.15 mN
    slack = _recorded(model, q0) == 0.0
    assert slack.any() and np.all(observe["taut"][slack] == 0.0)
    assert np.linalg.svd(observe["taut"], compute_uv=False)[2] < 0.2  # two directions near 1, the rest small


def test_a_steady_rope_term_is_compared_between_runs_on_what_the_records_see():
    """Two training runs whose learned steady tensions differ by a pattern the records cannot see (in the null
    space of O) hold as one term when compared on O c, and differ when compared rope by rope; the taut term's
    words give the recorded change, strongest first, and say which ropes carry it is not determined."""
    from fpvjax.discover._learned_ropes import name_tension

    rng = np.random.default_rng(1)
    nr, g = 6, 400
    names = tuple(f"rope{i + 1}" for i in range(nr))
    u, _ = np.linalg.qr(rng.normal(size=(nr, nr)))
    observe = {"taut": u[:, :2] @ u[:, :2].T, "slack": u[:, :2] @ u[:, :2].T}  # records see two directions
    base = 1e-3 * u[:, 0] + 2e-3 * u[:, 1]  # what the records see (O base = base); every rope over 0.19 mN
    hidden = 1e-3 * u[:, 4]  # invisible: O hidden = 0

    def cols():
        x = rng.normal(2e-5, 2e-6, (g, nr))
        return {"taut": np.ones((g, nr)), "extension": x - 2e-5, "rate": rng.normal(0, 1e-3, (g, nr)),
                "T tanh(v/v0)": rng.normal(0, 1e-3, (g, nr)), "slack": np.zeros((g, nr))}

    a, b = cols(), cols()
    runs = [(np.tile(base + hidden, (g, 1)), a), (np.tile(base - hidden, (g, 1)), b)]
    k = np.full(nr, 183.0)
    plain = name_tension(runs, k, names)
    assert plain[0]["kind"] == "taut" and not plain[0]["consistent"]
    named = name_tension(runs, k, names, observe=observe)
    t = named[0]
    assert t["kind"] == "taut" and t["consistent"], t
    np.testing.assert_allclose(t["seen"], observe["taut"] @ base, atol=1e-9)
    assert t["value"] == pytest.approx(float((observe["taut"] @ base)[np.argmax(np.abs(observe["taut"] @ base))]))
    top = np.argsort(-np.abs(observe["taut"] @ base))[0]
    assert t["words"].split("tensions by ")[1].split(", ")[0].endswith(f"in {names[top]}") and "not determined" in t["words"]


def test_the_extension_column_is_taken_about_the_static_extension(moored):
    """On a rope taut throughout, the extension column about its static value is the oscillation alone (zero at
    the equilibrium), so a steady tension is the taut column's; the described element takes off the same value,
    so a described stiffness term gives no load at the equilibrium and k (x - x_ref) away from it."""
    from fpvjax.discover._described import rope_terms
    from fpvjax.discover._learned_ropes import rope_columns, static_ramp

    model, q0 = moored
    ropes = model.element("ropes")
    nr = len(ropes.rope_names)
    q = jnp.stack([q0, q0.at[0, 0].add(2e-5)])
    cols = rope_columns(model, q, jnp.zeros_like(q), q0)
    taut = _recorded(model, q0) > 0
    assert np.max(np.abs(cols["extension"][0][taut])) < 1e-12
    assert np.max(np.abs(cols["extension"][1])) > 1e-6
    described = rope_terms([{"kind": "extension", "per_rope": [50.0] * nr}], nr, 1e-3, static_ramp(model, q0))
    at_rest = described.outputs(0.0, q0, jnp.zeros_like(q0), None, model)
    moved = described.outputs(0.0, q[1], jnp.zeros_like(q0), None, model)
    law0, law1 = _recorded(model, q0), _recorded(model, q[1])
    np.testing.assert_allclose([float(at_rest[f"{n}_tension"]) for n in ropes.rope_names], law0, rtol=0, atol=1e-12)
    np.testing.assert_allclose([float(moved[f"{n}_tension"]) for n in ropes.rope_names],
                               law1 + 50.0 * cols["extension"][1], rtol=1e-9, atol=1e-12)
