"""Hinges, links and fenders: two-body hinge mode, Newton's third law, fender contact and energy, bad input.

The two-float system is floats body1 and body4 of the shipped 3x2 database (a 2x1 pair along x,
their own A_inf and hydrostatics, the coupling between them kept) with the radiation memory
removed, so "hydrostatics and A_inf" is the whole linear hydrodynamics and the analytic values
below are exact for it.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fpv_pairs import pair as _pair

from fpvjax.array import (
    ArrayDefinitionError,
    Fender,
    Hinge,
    Link,
    array_from_dict,
    array_to_dict,
    lattice_array,
    load_array,
    save_array,
)
from fpvjax.model import (
    dof_spring,
    model_parameters,
)
from fpvjax.sim import SimulationError, SolverSettings, simulate

K_T, K_B, K_R = 2.0e3, 0.2, 0.02  # pin penalty [N/m], bending [N m/rad], spring about the line [N m/rad]


def _constrained_modes(model):
    """Eigenvalues and modes of the ideal hinge: the pin (3) and the two bending rotations (2) as constraints,
    the rotational spring about the line (y) as stiffness; M = M_rb + A_inf, C = hydrostatics."""
    h = model.element("hinges")
    ra, rb = np.asarray(h.point_a[0]), np.asarray(h.point_b[0])
    def skew(r):
        return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    g = np.zeros((5, 12))
    g[:3, 0:3], g[:3, 3:6] = -np.eye(3), skew(ra)  # -(x_a + theta_a x r_a)
    g[:3, 6:9], g[:3, 9:12] = np.eye(3), -skew(rb)
    g[3, 3], g[3, 9], g[4, 5], g[4, 11] = -1, 1, -1, 1  # relative roll and yaw (the hinge line is along y)
    _, _s, vt = np.linalg.svd(g)
    null = vt[5:].T
    k = np.asarray(model.hydrostatic_stiffness).copy()
    k[np.ix_([4, 10], [4, 10])] += K_R * np.array([[1, -1], [-1, 1]])
    m = np.asarray(model.total_mass_matrix())
    lam, phi = np.linalg.eig(np.linalg.solve(null.T @ m @ null, null.T @ k @ null))
    return lam.real, null @ phi.real


def test_hinge_relative_pitch_period_matches_the_two_body_value(db):
    """Two floats on a hinge along y with a rotational spring: started in the ideal hinge's folding mode, the
    penalty hinge's relative pitch oscillates at the constrained two-body period within 2 %."""
    _arr, model = _pair(db, Hinge("hinge1", "body1", "body2", translational_stiffness=K_T, bending_stiffness=K_B,
                                 rotational_stiffness=K_R))
    lam, modes = _constrained_modes(model)
    rel = modes[10] - modes[4]
    k = int(np.argmax(np.abs(rel) / np.linalg.norm(modes, axis=0)))  # the mode with most relative pitch
    period = 2 * np.pi / np.sqrt(lam[k])
    q0 = (0.02 / rel[k]) * modes[:, k].reshape(2, 6)  # 0.02 rad of relative pitch
    sim = simulate(model, None, duration=6 * period, q0=q0, motion_rate=1000, tension_rate=10,
                   settings=SolverSettings(rtol=1e-7, atol=1e-10))
    x = sim.q[:, 1, 4] - sim.q[:, 0, 4]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    t_up = sim.t[up] - x[up] * (sim.t[up + 1] - sim.t[up]) / (x[up + 1] - x[up])
    measured = np.mean(np.diff(t_up))
    assert len(t_up) >= 5
    assert measured == pytest.approx(period, rel=0.02)
    # the relative pitch is the V-fold, not a rigid rotation of the pair: both floats pitch, opposite ways
    assert np.sign(q0[0, 4]) == -np.sign(q0[1, 4])


def _origin_balance(loads, q, rest):
    """Total force and moment about the global origin of per-float loads (nb, 6) at reference points rest + q."""
    c = rest + q[:, :3]
    return np.concatenate([loads[:, :3].sum(0), (loads[:, 3:] + np.cross(c, loads[:, :3])).sum(0)])


@pytest.mark.parametrize("kind", ["hinge", "link"])
def test_joint_reaction_obeys_newtons_third_law(db, kind):
    """At a large, arbitrary relative displacement and rotation (0.3 rad) the joint loads on the two floats sum
    to zero in force and in moment about the origin, to 1e-10 of their size."""
    c = (Hinge("j1", "body1", "body2", translational_stiffness=K_T, bending_stiffness=K_B, rotational_stiffness=K_R,
               translational_damping=3.0, bending_damping=0.1) if kind == "hinge" else
         Link("j1", "body1", "body2", stiffness=(1e4, 2e4, 3e4, 5.0, 6.0, 7.0), damping=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3)))
    _, model = _pair(db, c)
    rng = np.random.default_rng(4)
    q = jnp.asarray(rng.normal(size=(2, 6)) * np.array([0.01, 0.01, 0.01, 0.3, 0.3, 0.3]))
    v = jnp.asarray(rng.normal(size=(2, 6)))
    el = model.forces[0]
    loads, _ = el(0.0, q, v, None, model)
    loads = np.asarray(loads)
    total = _origin_balance(loads, np.asarray(q), np.asarray(model.body_position))
    assert np.abs(loads).max() > 1.0  # not vacuous: large reactions
    assert np.abs(total).max() < 1e-10 * np.abs(loads).max()
    # the reaction outputs are the load on float a: its force is the generalised force of float a
    f, _, (_d, e) = el.joint_loads(q, v, model)
    np.testing.assert_allclose(np.asarray(e[0] @ f[0]), loads[0, :3], rtol=1e-12)


def _fender_pair(db, **kw):
    return _pair(db, Fender("fender1", "body1", "body2", **kw))


def _impact_depth(model, u, k, eps):
    """Analytic peak penetration of an undamped impact at approach speed u: the effective mass of the gap
    coordinate (1/m_eff = J M^-1 J^T, J the mean of the two points' gap rates: their yaw levers cancel) meets
    the two contact points' penalty energy 2 k int s_eps."""
    fd = model.element("fenders")
    j = np.asarray(jax.jacfwd(lambda v: jnp.mean(fd._contact(jnp.zeros((2, 6)), v.reshape(2, 6), model)[1]))(jnp.zeros(12)))
    m_eff = 1.0 / (j @ np.linalg.solve(np.asarray(model.total_mass_matrix()), j))
    # 0.5 m u^2 = 2 k (0.5 (d - eps/2)^2 + eps^2 / 24) for d >= eps
    return eps / 2 + np.sqrt(0.5 * m_eff * u**2 / k - eps**2 / 12), m_eff


def test_fender_penetration_matches_impact_and_stays_within_its_depth(db):
    k, eps, u = 1.0e3, 1.0e-5, 0.2
    _, model = _fender_pair(db, stiffness=k, smoothing=eps, max_penetration=2e-3)
    # start 0.4 mm apart, closing at u: the approach speed at contact is read off the gap just before it
    # (the floats' surge-pitch coupling changes it a little on the way)
    q0, v0 = np.zeros((2, 6)), np.zeros((2, 6))
    q0[0, 0], q0[1, 0] = 0.5 * (0.0167 - 4e-4), -0.5 * (0.0167 - 4e-4)
    v0[0, 0], v0[1, 0] = 0.5 * u, -0.5 * u
    run = {"duration": 0.03125, "q0": q0, "v0": v0, "tension_rate": 64000, "motion_rate": 64, "settings": SolverSettings(rtol=1e-8, atol=1e-11)}
    sim = simulate(model, None, **run)
    t, gap, force = sim.t_tension, sim.outputs["fender1_gap"], sim.outputs["fender1_force"]
    i = int(np.flatnonzero(gap < 0)[0])
    approach = -(gap[i - 1] - gap[i - 3]) / (t[i - 1] - t[i - 3])
    assert approach == pytest.approx(u, rel=0.05)
    depth, _ = _impact_depth(model, approach, k, eps)
    assert -gap.min() == pytest.approx(depth, rel=0.02)
    assert -gap.min() < 2e-3
    assert force[gap > 0].max() == 0.0  # exactly no force while apart
    assert force.max() == pytest.approx(2 * k * (depth - eps / 2), rel=0.03)
    # a fender stated to hold the edges within half that depth fails the simulation with the time and the pair
    _, soft = _fender_pair(db, stiffness=k, smoothing=eps, max_penetration=0.5 * depth)
    with pytest.raises(SimulationError, match=r"fender fender1 \(floats body1 and body2\).*at t = 0\.00[0-9]+ s.*stiffness"):
        simulate(soft, None, **run)


def test_undamped_fender_returns_the_energy_of_repeated_contacts(db):
    """Two floats on weak surge springs bump into each other again and again through an undamped fender:
    kinetic + hydrostatic + spring + penalty energy stays within 1 % of its start."""
    _, model = _fender_pair(db, stiffness=500.0, smoothing=2e-5, max_penetration=5e-3)
    spring = dof_spring(2, stiffness=[0.5, 0.5, 0.0, 0.0, 0.0, 0.0])
    model = model.with_forces(spring)
    v0 = np.zeros((2, 6))
    v0[0, 0], v0[1, 0] = 0.15, -0.15
    sim = simulate(model, None, duration=2.0, v0=v0, tension_rate=2000, motion_rate=2000,
                   settings=SolverSettings(rtol=1e-9, atol=1e-12))
    fd = model.element("fenders")
    mass, c = np.asarray(model.total_mass_matrix()), np.asarray(model.hydrostatic_stiffness)
    qf, vf = sim.q.reshape(len(sim.t), -1), sim.v.reshape(len(sim.t), -1)
    pen = np.asarray(jax.vmap(lambda q: fd.potential_energy(q, model))(jnp.asarray(sim.q)))
    energy = (0.5 * np.einsum("ti,ij,tj->t", vf, mass, vf) + 0.5 * np.einsum("ti,ij,tj->t", qf, c, qf)
              + 0.25 * np.sum(qf[:, [0, 6]] ** 2, axis=1) + pen)
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 0.01
    force = sim.outputs["fender1_force"]
    contacts = np.count_nonzero((force[1:] > 0) & (force[:-1] == 0))
    assert contacts >= 3  # repeated contacts, so the check is not vacuous


def test_connector_parameters_join_the_naming_scheme(db):
    _, model = _pair(db, Hinge("hinge1", "body1", "body2", translational_stiffness=K_T, rotational_stiffness=K_R))
    params = model_parameters(model)
    assert float(params["hinges.rotational_stiffness"].get(model)) == pytest.approx(K_R)
    from fpvjax.model import set_parameters

    m2 = set_parameters(model, {"hinges.hinge1.bending_stiffness": 7.0})
    np.testing.assert_allclose(np.asarray(m2.element("hinges").stiffness[0]), [K_T] * 3 + [K_R, 7.0, 7.0])


def test_lattice_connector_patterns_and_toml_round_trip(tmp_path):
    arr = lattice_array(3, 4, connectors="hinged", fenders=True, mooring=False)
    kinds = [c.kind for c in arr.connectors]
    assert kinds.count("hinge") == 2 * 4  # between the 3 rows, in each of the 4 columns
    assert kinds.count("fender") == 2 * 4 + 3 * 3  # every facing edge along x and along y
    assert len(arr.ropes) == 2 * 3 * 3  # two straight ropes per y-neighbour pair, no diagonals
    save_array(arr, tmp_path / "a.toml")
    assert load_array(tmp_path / "a.toml") == arr
    assert array_from_dict(array_to_dict(arr)) == arr


@pytest.mark.parametrize("change, match", [
    ({"b": "body9"}, r"connectors\[c1\]\.b = 'body9' is not a float.*Suggested solution: use one of"),
    ({"b": "body4"}, r"connectors\[c1\]: floats 'body1' and 'body4' do not face each other.*Suggested solution"),
    ({"rotational_stiffness": -1.0}, r"connectors\[c1\]\.rotational_stiffness must be a finite number >= 0"),
    ({"line": [[0.0, -0.02, 0.006], [0.0, 0.02, 0.006]]}, r"connectors\[c1\]\.line point .* is not on the edge shared"),
])
def test_bad_hinges_are_refused_with_the_file_the_connector_and_the_fix(tmp_path, change, match):
    arr = lattice_array(2, 2, mooring=False)
    d = array_to_dict(arr)
    # body3 is body1's neighbour along x in a 2x2 lattice, body4 its diagonal neighbour
    d["connectors"] = [{"name": "c1", "kind": "hinge", "a": "body1", "b": "body3", **change}]
    path = tmp_path / "bad.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(d))
    with pytest.raises(ArrayDefinitionError, match=rf"array file '{path}': .*" + match):
        load_array(path)


def test_other_bad_connectors_are_refused():
    arr = lattice_array(2, 1, mooring=False)
    with pytest.raises(ArrayDefinitionError, match=r"connectors\[f\]\.stiffness must be a finite number >= 0"):
        dataclasses.replace(arr, connectors=(Fender("f", "body1", "body2", stiffness=-5.0),))
    with pytest.raises(ArrayDefinitionError, match=r"connectors\[k\]\.stiffness must be 6 numbers"):
        dataclasses.replace(arr, connectors=(Link("k", "body1", "body2", stiffness=(1.0, 2.0)),))
    with pytest.raises(ArrayDefinitionError, match=r"joins float 'body1' to itself"):
        dataclasses.replace(arr, connectors=(Link("k", "body1", "body1"),))
    with pytest.raises(ArrayDefinitionError, match=r"unknown key\(s\) \['stifness'\] for a fender"):
        array_from_dict({**array_to_dict(arr), "connectors": [{"name": "f", "kind": "fender", "a": "body1", "b": "body2",
                                                                "stifness": 1.0}]})
    # overlapping floats are refused before any connector is looked at
    with pytest.raises(ArrayDefinitionError, match="overlap in plan"):
        dataclasses.replace(arr, floats=(arr.floats[0], dataclasses.replace(arr.floats[1], x=arr.floats[0].x + 0.01)))
