r"""Lumped-mass mooring lines as a force element (the line kernel is :mod:`fpvjax.model._line`).

Each line runs from a fairlead hole on a float (node 0, placed by the float's full
rigid-body kinematics) to a frictionless pulley at a fixed point (node N), beyond
which a fixed-length wire leads to a linear spring with a fixed far end.  The
element's state is, per line, the positions and velocities of the N - 1 interior
nodes and the unstretched length between fairlead and pulley with its rate (the
line paid out over the pulley against the spring).  The state at rest is the
static equilibrium of the discrete line for the floats' coordinates
(:func:`~fpvjax.model._line.static_shape`), so a simulation that starts at rest stays
at rest, and the static solve of the whole array sees each line's static force.

Stiffness: the axial modes of a segment reach :math:`\omega \approx (2N/\ell)\sqrt{EA/\mu}`
(about 8000 rad/s for the reference lines at their physical EA); an explicit solver
needs steps below ~3/omega (see ``benchmarks/mooring_line.py`` for the measured
trade-off against ``solver="kvaerno5"``).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..array import ArrayDefinition, MooringLine
from ._forces import ForceElement, Param, self_coupled_jacobian
from ._kinematics import float_loads, float_points
from ._line import LumpedLine, line_dynamics, make_line, static_shape


class LineState(eqx.Module):
    """State of the lines of one element: position, velocity (nl, N-1, 3) [m, m/s] of the interior
    nodes; length, length_rate (nl,) [m, m/s] unstretched length between fairlead and pulley."""

    position: jnp.ndarray
    velocity: jnp.ndarray
    length: jnp.ndarray
    length_rate: jnp.ndarray


class LumpedMassMooring(ForceElement):
    """Lumped-mass mooring lines over pulleys to springs.

    Attributes:
        line_names, body: per line (static).
        fairlead: (nl, 3) fairlead holes in the float frames [m]; pulley: (nl, 3) global [m].
        line: the lines' properties (:class:`~fpvjax.model._line.LumpedLine`, leaves (nl,)).
    """

    line_names: tuple = eqx.field(static=True)
    body: tuple = eqx.field(static=True)
    fairlead: jnp.ndarray
    pulley: jnp.ndarray
    line: LumpedLine

    def _fairleads(self, q, v, model):
        return float_points(model.body_position, q, v, self.body, self.fairlead)

    def initial_state(self, model, q=None):
        """The static shape of every line with the floats at ``q`` (nbody, 6) (None: at rest)."""
        q = jnp.zeros((model.n_bodies, 6)) if q is None else jnp.asarray(q, dtype=float).reshape(model.n_bodies, 6)
        pos, _, _ = self._fairleads(q, jnp.zeros_like(q), model)
        nodes, length = jax.vmap(static_shape)(self.line, pos, self.pulley)
        return LineState(position=nodes, velocity=jnp.zeros_like(nodes), length=length, length_rate=jnp.zeros_like(length))

    def _dynamics(self, q, v, state, model):
        pos, vel, lever = self._fairleads(q, v, model)
        acc, length_acc, force, tension = line_dynamics(
            self.line, state.position, state.velocity, state.length, state.length_rate, pos, vel, self.pulley)
        return acc, length_acc, force, tension, lever

    def __call__(self, t, q, v, state, model):
        acc, length_acc, force, _, lever = self._dynamics(q, v, state, model)
        out = float_loads(model.n_bodies, self.body, force, lever)
        return out, LineState(position=state.velocity, velocity=acc, length=state.length_rate, length_rate=length_acc)

    def jacobian(self, t, q, v, state, model):
        # at fixed node states each line pulls on its own float only (through the fairlead's position and velocity)
        return self_coupled_jacobian(lambda q_, v_: self(t, q_, v_, state, model)[0], q, v)

    def tension(self, q, v, state, model):
        """Fairlead tension of every line (nl,) [N]: the magnitude of the line's force on the float."""
        return jnp.linalg.norm(self._dynamics(q, v, state, model)[2], axis=-1)

    def outputs(self, t, q, v, state, model):
        _, _, force, tension, _ = self._dynamics(q, v, state, model)
        fair = jnp.linalg.norm(force, axis=-1)
        spring = self.line.spring_force(state.length)
        out = {}
        for i, n in enumerate(self.line_names):
            out[f"{n}_tension"] = fair[i]
            out[f"{n}_spring_tension"] = spring[i]
        return out

    def parameters(self):
        out = [
            Param("ea", "N", "axial stiffness of every mooring line", lambda e: e.line.ea),
            Param("internal_damping", "N s", "internal axial damping BA of every mooring line",
                  lambda e: e.line.internal_damping, positive=False),
            Param("spring_stiffness", "N/m", "rate of every mooring spring", lambda e: e.line.spring_stiffness),
            Param("pretension", "N", "spring tension at the built rest length of every line (= the tension at rest as "
                  "built; changing it later moves the rest tension by ~2 % less, the line re-stretching)",
                  lambda e: e.line.pretension),
            Param("wire_length", "m", "length of every pulley-to-spring wire (longer: less preload; sets the wire mass)",
                  lambda e: e.line.wire_length),
            Param("cd_normal", "-", "transverse drag coefficient of the submerged line", lambda e: e.line.cd_normal,
                  positive=False),
            Param("ca_normal", "-", "transverse added-mass coefficient of the submerged line", lambda e: e.line.ca_normal,
                  positive=False),
        ]
        for i, n in enumerate(self.line_names):
            out += [
                Param(f"{n}.ea", "N", f"axial stiffness of {n}", lambda e: e.line.ea, (i,)),
                Param(f"{n}.spring_stiffness", "N/m", f"rate of the spring of {n}", lambda e: e.line.spring_stiffness, (i,)),
                Param(f"{n}.pretension", "N", f"spring preload of {n}", lambda e: e.line.pretension, (i,)),
                Param(f"{n}.wire_length", "m", f"wire length of {n}", lambda e: e.line.wire_length, (i,)),
            ]
        return out


def line_from_definition(m: MooringLine, fairlead, far_end, *, far_end_type: str = "pulley", segments: int | None = None,
                         rho: float = 1000.0, g: float = 9.81, **coefficients) -> LumpedLine:
    """The :class:`LumpedLine` of an array's :class:`~fpvjax.array.MooringLine` between two points [m].

    With a pulley end, the unstretched length between the ends is solved so that the line, at
    rest between ``fairlead`` and ``far_end``, carries the spring preload ``m.pretension`` at the
    pulley; with an anchor end it is ``m.length``.  ``coefficients``: Morison coefficients and
    ``smoothing`` (see :func:`~fpvjax.model._line.make_line`).
    """
    n = m.segments if segments is None else segments
    line = make_line(segments=n, far_end=far_end_type, unstretched_length=m.length, ea=m.ea,
                     internal_damping=m.internal_damping, mass_per_length=m.mass_per_length,
                     weight_per_length=m.weight_per_length, buoyancy_per_length=m.buoyancy_per_length,
                     diameter=m.diameter, spring_stiffness=m.spring_stiffness, pretension=m.pretension,
                     wire_length=m.wire_length, rho=rho, g=g, **coefficients)
    if far_end_type == "pulley":
        _, length = static_shape(line, fairlead, far_end, mode="pretension")
        line = eqx.tree_at(lambda x: x.unstretched_length, line, length)
    return line


def _stack(lines):
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *lines)


def lumped_mass_mooring(array: ArrayDefinition, *, name: str = "mooring", segments: int | None = None,
                        lines: tuple[str, ...] | None = None, **coefficients) -> LumpedMassMooring:
    """The lumped-mass mooring of an array definition.

    Args:
        array: the array (its ``mooring_lines``).
        name: element name (parameter prefix).
        segments: segments per line (default: each line's ``segments``; all lines of one element
            must have the same number).
        lines: names of the lines to include (default: all).
        coefficients: Morison coefficients and ``smoothing`` for every line (see ``make_line``).
    """
    chosen = [m for m in array.mooring_lines if lines is None or m.name in lines]
    if not chosen:
        raise ValueError("the array defines no mooring lines (or none of those named). "
                         "Suggested solution: add [[mooring_lines]] to the array or check the names.")
    counts = {m.segments if segments is None else segments for m in chosen}
    if len(counts) > 1:
        raise ValueError(f"the lumped-mass lines have different segment counts {sorted(counts)}; one element needs one count. "
                         "Suggested solution: pass segments=N, or build one element per count with lines=(...).")
    env = array.environment
    resolved = [array.resolve_hole(m.fairlead) for m in chosen]
    built = [line_from_definition(m, array.hole_global_position(m.fairlead), m.pulley, segments=segments,
                                  rho=env.rho, g=env.g, **coefficients) for m in chosen]
    return LumpedMassMooring(
        name=name,
        line_names=tuple(m.name for m in chosen),
        body=tuple(r[0] for r in resolved),
        fairlead=jnp.asarray([r[1] for r in resolved], dtype=float),
        pulley=jnp.asarray([m.pulley for m in chosen], dtype=float),
        line=_stack(built),
    )


_KINDS = {"lumped": "lumped", "quasi_static": "quasi_static", "quasi-static": "quasi_static"}


def mooring_from_array(array: ArrayDefinition, *, model: str | None = None, name: str = "mooring",
                       segments: int | None = None) -> tuple:
    """The mooring elements of an array: one per line model present.

    Each line is modelled as its definition's ``model`` field says (``"lumped"`` or
    ``"quasi_static"``), or all lines as ``model`` when given (``"quasi-static"`` is accepted too).
    Quasi-static lines carry their elastic-catenary sag.  With both kinds present the elements
    are named ``<name>`` (lumped) and ``<name>_qs``; with one kind, ``<name>``.
    """
    from ._mooring_qs import quasi_static_mooring

    if model is not None and model not in _KINDS:
        raise ValueError(f"model = {model!r} is unknown. Suggested solution: use 'lumped' or 'quasi-static'.")
    if not array.mooring_lines:
        raise ValueError("the array defines no mooring lines. Suggested solution: add [[mooring_lines]] to the array.")
    kind = {m.name: _KINDS[model if model is not None else m.model] for m in array.mooring_lines}
    lumped = tuple(n for n, k in kind.items() if k == "lumped")
    qs = tuple(n for n, k in kind.items() if k == "quasi_static")
    out = []
    if lumped:
        out.append(lumped_mass_mooring(array, name=name, segments=segments, lines=lumped))
    if qs:
        out.append(quasi_static_mooring(array, name=f"{name}_qs" if lumped else name, lines=qs, catenary=True))
    return tuple(out)
