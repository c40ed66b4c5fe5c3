"""Energy through repeated slack/taut cycles of tension-only ropes (no radiation, no damping)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from fpvjax.model import assemble, ropes_from_array
from fpvjax.sim import SolverSettings, simulate


def _rope_potential(x, eps):
    """Integral of the C1 switch s_eps from 0 to x (the rope's strain energy per unit stiffness)."""
    x = np.asarray(x)
    inner = x**3 / (6 * eps)
    outer = eps**2 / 6 + (x - eps / 2) ** 2 / 2 - eps**2 / 8
    return np.where(x <= 0, 0.0, np.where(x <= eps, inner, outer))


def test_energy_is_conserved_through_slack_taut_cycles(array, db):
    """The two rows of the array pushed apart (0.05 m/s each) with radiation memory and all damping removed: the
    ropes between the rows stretch, throw the rows back, go slack, re-tension, ... Kinetic + hydrostatic + rope
    strain energy stays within 1 % of its start over many cycles, with the default 2 um smoothing width."""
    ropes = ropes_from_array(array)
    model = assemble(array, db, forces=(ropes,))
    model = eqx.tree_at(lambda m: m.radiation.c, model, jnp.zeros_like(model.radiation.c))
    assert float(jnp.max(ropes.damping)) == 0.0
    v0 = np.zeros((6, 6))
    v0[:3, 0], v0[3:, 0] = -0.05, 0.05
    sim = simulate(model, None, duration=2.0, v0=v0, settings=SolverSettings(rtol=1e-9, atol=1e-12), motion_rate=200)
    mass, c = np.asarray(model.total_mass_matrix()), np.asarray(model.hydrostatic_stiffness)
    k, l0, eps = (np.asarray(x) for x in (ropes.stiffness, ropes.unstretched_length, ropes.smoothing))
    lengths = np.asarray(jax.vmap(lambda q, v: ropes._geometry(q, v, model)[0])(jnp.asarray(sim.q), jnp.asarray(sim.v)))
    qf, vf = sim.q.reshape(len(sim.t), -1), sim.v.reshape(len(sim.t), -1)
    energies = (0.5 * np.einsum("ti,ij,tj->t", vf, mass, vf) + 0.5 * np.einsum("ti,ij,tj->t", qf, c, qf)
                + np.sum(k * _rope_potential(lengths - l0, eps), axis=1))
    assert np.max(np.abs(energies - energies[0])) / energies[0] < 0.01
    # the check is not vacuous: the ropes between the rows go slack and re-tension several times
    tensions = np.stack([np.asarray(sim.outputs[f"{r}_tension"]) for r in ropes.rope_names], axis=1)
    taut = tensions > 0
    retension = np.count_nonzero(taut[1:] & ~taut[:-1])
    assert retension >= 6 and np.count_nonzero(~taut) > 0.1 * taut.size
    assert np.max(tensions) > 0.05
