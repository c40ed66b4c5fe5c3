r"""The assembled time-domain model of the array and its equations of motion.

For the generalised coordinates :math:`q` (6 per float) Cummins' equation of the
coupled floats is

.. math::
    (M + s_A A_\infty)\ddot q + C_r z + C q + B_1\dot q + B_2\,\dot q|\dot q|
    = F_{wave}(t) + \sum_e F_e(t, q, \dot q, y_e),
    \qquad \dot z = A_r z + B_r \dot q,

with :math:`(A_r, B_r, C_r)` the radiation state-space model
(:mod:`fpvjax.model._radiation`), :math:`B_1, B_2` the linear and quadratic "other"
damping per float and DOF, and :math:`F_e` the force elements (ropes, lines,
effects; :mod:`fpvjax.model._forces`), each with its own state :math:`y_e`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._forces import ForceElement


def _float_blocks(matrix, nb: int):
    """The (nb, 6, 6) diagonal float blocks of an (6 nb, 6 nb) matrix."""
    i = jnp.arange(nb)
    return matrix.reshape(nb, 6, nb, 6)[i, :, i, :]


class Radiation(eqx.Module):
    """Radiation memory in real modal form: :math:`\\dot z = A z + B \\dot q`, :math:`F = -C z`,
    with A block diagonal (2x2 blocks [[sigma, omega], [-omega, sigma]] for pole pairs,
    1x1 for real poles), so the update costs O(order).

    Attributes:
        pair_sigma, pair_omega: (np,) real and imaginary parts of the pole pairs [1/s].
        real_poles: (nx,) real poles [1/s].
        b: (2 np + nx, n); c: (n, 2 np + nx).
    """

    pair_sigma: jnp.ndarray
    pair_omega: jnp.ndarray
    real_poles: jnp.ndarray
    b: jnp.ndarray
    c: jnp.ndarray

    @property
    def order(self) -> int:
        return self.b.shape[0]

    @property
    def a(self) -> jnp.ndarray:
        """The dense (order, order) state matrix (for linear analysis and peers; not used in the ODE)."""
        npair = self.pair_sigma.shape[0]
        top = jnp.concatenate([jnp.diag(self.pair_sigma), jnp.diag(self.pair_omega)], axis=1)
        mid = jnp.concatenate([-jnp.diag(self.pair_omega), jnp.diag(self.pair_sigma)], axis=1)
        pairs = jnp.concatenate([top, mid], axis=0)
        nx = self.real_poles.shape[0]
        out = jnp.zeros((2 * npair + nx, 2 * npair + nx))
        out = out.at[: 2 * npair, : 2 * npair].set(pairs)
        return out.at[2 * npair :, 2 * npair :].set(jnp.diag(self.real_poles))

    def state_derivative(self, z, v):
        npair = self.pair_sigma.shape[0]
        zr, zi, zx = z[:npair], z[npair : 2 * npair], z[2 * npair :]
        dz = jnp.concatenate([
            self.pair_sigma * zr + self.pair_omega * zi,
            -self.pair_omega * zr + self.pair_sigma * zi,
            self.real_poles * zx,
        ])
        return dz + self.b @ v

    def output(self, z):
        """C z (the radiation memory force is its negative)."""
        return self.c @ z


class State(eqx.Module):
    """Dynamic state: coordinates q and velocities v (nbody, 6), radiation states z, element states."""

    q: jnp.ndarray
    v: jnp.ndarray
    z: jnp.ndarray
    elements: tuple | None


class Model(eqx.Module):
    """Immutable pytree of the whole array.  Counts and names are static; every number is a leaf.

    Attributes:
        body_names: float names (static).
        body_position: (nb, 3) reference points at rest [m].
        body_mass: (nb,) [kg]; body_com: (nb, 3) centre of mass in the float frame [m];
        body_inertia: (nb, 3) principal moments about the centre of mass [kg m^2].
        added_mass_inf: (n, n) [kg, kg m, kg m^2]; added_mass_scale: scalar multiplier.
        hydrostatic_stiffness: (n, n).
        radiation: the fitted radiation memory (:class:`Radiation`, or the per-float
            :class:`~fpvjax.model.PieceRadiation` of large arrays).
        damping_linear: (nb, 6) [N/(m/s), N m/(rad/s)].
        damping_quadratic: (nb, 6) [N/(m/s)^2, N m/(rad/s)^2].
        forces: the force elements.
        rho, g: water density [kg/m^3] and gravity [m/s^2].
        block_mass, block_stiffness: static; the total mass matrix / hydrostatic stiffness
            has no cross-float terms, so the equations use its 6x6 float blocks (cost
            linear in the number of floats; set by ``assemble(..., radiation="per-float")``).
    """

    body_names: tuple = eqx.field(static=True)
    body_position: jnp.ndarray
    body_mass: jnp.ndarray
    body_com: jnp.ndarray
    body_inertia: jnp.ndarray
    added_mass_inf: jnp.ndarray
    added_mass_scale: jnp.ndarray
    hydrostatic_stiffness: jnp.ndarray
    radiation: Radiation
    damping_linear: jnp.ndarray
    damping_quadratic: jnp.ndarray
    forces: tuple
    rho: jnp.ndarray
    g: jnp.ndarray
    block_mass: bool = eqx.field(static=True, default=False)
    block_stiffness: bool = eqx.field(static=True, default=False)

    @property
    def n_bodies(self) -> int:
        return len(self.body_names)

    @property
    def n_dofs(self) -> int:
        return 6 * len(self.body_names)

    def element(self, name: str) -> ForceElement:
        for e in self.forces:
            if e.name == name:
                return e
        raise KeyError(f"the model has no force element {name!r}; it has {[e.name for e in self.forces]}")

    def with_forces(self, *elements: ForceElement) -> Model:
        """A model with these elements added (replacing elements of the same name)."""
        names = {e.name for e in elements}
        kept = tuple(e for e in self.forces if e.name not in names)
        return eqx.tree_at(lambda m: m.forces, self, kept + tuple(elements))

    def without_forces(self, *names: str) -> Model:
        """A model without the elements of these names (each must exist)."""
        for n in names:
            self.element(n)  # a clear KeyError naming the elements it has
        return eqx.tree_at(lambda m: m.forces, self, tuple(e for e in self.forces if e.name not in names))

    def rigid_body_mass_matrix(self) -> jnp.ndarray:
        r"""Block-diagonal (n, n) rigid-body mass matrix about the reference points (Fossen 2011, eq. 3.44)."""

        def block(m, r, inertia):
            s = jnp.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
            top = jnp.concatenate([m * jnp.eye(3), -m * s], axis=1)
            bottom = jnp.concatenate([m * s, jnp.diag(inertia) - m * s @ s], axis=1)
            return jnp.concatenate([top, bottom], axis=0)

        blocks = jax.vmap(block)(self.body_mass, self.body_com, self.body_inertia)
        return jax.scipy.linalg.block_diag(*[blocks[i] for i in range(self.n_bodies)])

    def total_mass_matrix(self) -> jnp.ndarray:
        return self.rigid_body_mass_matrix() + self.added_mass_scale * self.added_mass_inf

    def inverse_mass_matrix(self) -> jnp.ndarray:
        """Inverse of the total mass matrix: dense (n, n), or its float blocks (nb, 6, 6) if ``block_mass``."""
        if self.block_mass:
            return jnp.linalg.inv(_float_blocks(self.total_mass_matrix(), self.n_bodies))
        return jnp.linalg.inv(self.total_mass_matrix())

    def initial_state(self, q0=None, v0=None) -> State:
        """State at rest, or with initial offsets ``q0`` and velocities ``v0`` (nbody, 6)."""
        nb = self.n_bodies
        q = jnp.zeros((nb, 6)) if q0 is None else jnp.asarray(q0, dtype=float).reshape(nb, 6)
        v = jnp.zeros((nb, 6)) if v0 is None else jnp.asarray(v0, dtype=float).reshape(nb, 6)
        z = jnp.zeros((self.radiation.order,))
        # An empty tuple in the state trips diffrax's buffers: use None without elements.
        elements = tuple(e.initial_state(self, q) for e in self.forces) if self.forces else None
        return State(q=q, v=v, z=z, elements=elements)

    def element_forces(self, t, q, v, states):
        total = jnp.zeros((self.n_bodies, 6))
        if not self.forces:
            return total, None
        derivs = []
        for e, s in zip(self.forces, states):
            f, ds = e(t, q, v, s, self)
            total = total + f
            derivs.append(ds)
        return total, tuple(derivs)

    def vector_field(self, t, y: State, args) -> State:
        """dy/dt.  ``args = (wave_load, inverse_mass_matrix())`` (dense (n, n) or float blocks (nb, 6, 6))."""
        load, minv = args
        nb = self.n_bodies
        qf, vf = y.q.reshape(-1), y.v.reshape(-1)
        f_elem, d_elem = self.element_forces(t, y.q, y.v, y.elements)
        if self.block_stiffness:
            restoring = jnp.einsum("bij,bj->bi", _float_blocks(self.hydrostatic_stiffness, nb), y.q).reshape(-1)
        else:
            restoring = self.hydrostatic_stiffness @ qf
        force = (
            (load.force(t) if load is not None else 0.0)
            - restoring
            - self.radiation.output(y.z)
            - (self.damping_linear * y.v + self.damping_quadratic * y.v * jnp.abs(y.v)).reshape(-1)
            + f_elem.reshape(-1)
        )
        acc = minv @ force if minv.ndim == 2 else jnp.einsum("bij,bj->bi", minv, force.reshape(nb, 6)).reshape(-1)
        dz = self.radiation.state_derivative(y.z, vf)
        return State(q=y.v, v=acc.reshape(nb, 6), z=dz, elements=d_elem)

    def mechanical_energy(self, y: State) -> jnp.ndarray:
        r"""Kinetic + hydrostatic energy :math:`\tfrac12\dot q^T (M + A_\infty)\dot q + \tfrac12 q^T C q` [J]
        (element potential energies not included)."""
        qf, vf = y.q.reshape(-1), y.v.reshape(-1)
        return 0.5 * vf @ self.total_mass_matrix() @ vf + 0.5 * qf @ self.hydrostatic_stiffness @ qf


def with_element_states(y0, elements):
    """``y0`` with the element states replaced (e.g. by the lines' static shapes); None keeps them."""
    if elements is None or y0.elements is None:
        return y0
    return eqx.tree_at(lambda y: y.elements, y0, elements, is_leaf=lambda x: x is None)
