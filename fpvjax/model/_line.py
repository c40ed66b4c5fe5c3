r"""One lumped-mass mooring line (MoorDyn's formulation, Hall & Goupee 2015), as pure JAX kernels.

The line runs from a moving end A (node 0: the fairlead) to a fixed end B (node
:math:`N`: a pulley or an anchor) and is cut into :math:`N` segments of equal
unstretched length :math:`l = \ell/N`, :math:`\ell` the unstretched length between
the ends.  Interior node :math:`i` carries the mass of half of each adjacent segment,
:math:`m_i = \mu l`, and its equation of motion is

.. math::
    \bigl[m_i I + \rho V_i \sigma_i (C_{an}(I - \hat q_i\hat q_i^T) + C_{at}\hat q_i\hat q_i^T)\bigr]\ddot r_i
    = T_{i}\hat e_{i} - T_{i-1}\hat e_{i-1} + W_i + D_i,

with :math:`\hat e_i` the unit vector of segment :math:`i` (node :math:`i` to :math:`i+1`),
:math:`\hat q_i` the tangent at the node (:math:`r_{i+1} - r_{i-1}`), :math:`V_i = \pi d^2 l/4`,
:math:`\sigma_i \in [0, 1]` the submerged fraction of the node (a C1 smoothstep of its
height over one line diameter, so a line above the water, as in the reference tank,
has no buoyancy, drag or added mass), :math:`W_i = -(w - b\,\sigma_i)\,l\,\hat z` (weight
:math:`w` and buoyancy :math:`b` per length) and the Morison drag of the still water

.. math::
    D_i = -\tfrac12\rho\, l\,\sigma_i\bigl(C_{dn} d\,|v_p| v_p + C_{dt}\pi d\,|v_q| v_q\bigr),

:math:`v_q, v_p` the tangential and transverse parts of the node velocity.  The segment
tension acts only while the segment is stretched (a slack segment carries nothing):

.. math::
    T_i = \max\bigl(EA\, s_\epsilon(\varepsilon_i) + BA\,\dot\varepsilon_i\, s'_\epsilon(\varepsilon_i),\ 0\bigr),
    \qquad \varepsilon_i = \frac{\lambda_i}{l} - 1,

with :math:`\lambda_i` the stretched length, :math:`BA` MoorDyn's internal damping [N s]
and :math:`s_\epsilon` a C1 ramp that is exact (:math:`s_\epsilon(\varepsilon) = \varepsilon`) for strains above
the smoothing width :math:`\epsilon` (default 1e-6) and zero in compression.  Unlike the ropes' ramp
(:func:`~fpvjax.model._smooth.smooth_ramp`, shifted by :math:`\epsilon/2` when taut), this keeps the taut law
equal to MoorDyn's.  The damping acts only while taut (MoorDyn applies it always).

Far end over a pulley: beyond the frictionless pulley a fixed-length wire leads to a
linear spring whose other end is fixed.  Pulley friction being nil, the line tension
at B pulls line over the pulley against the spring: the unstretched length
:math:`\ell` between the ends is a state,

.. math::
    m_w \ddot\ell = T_{N-1} - k_s\,s_\delta(x),\qquad x = \frac{P}{k_s} + \ell - \ell_0 - (L_w - L_{w,0}),

with :math:`m_w = \mu L_w` the wire's mass (taken as the line's cord), :math:`P` the
spring preload when :math:`\ell = \ell_0` and the wire has its rest length :math:`L_{w,0}`
(a longer wire leaves the spring less stretched), and the new or lost length spread
evenly over the segments (as MoorDyn does when a line's unstretched length changes).
Why a state and not a quasi-static constraint: the pay-out mode,
:math:`\omega = \sqrt{EA/(\ell m_w)}` (about 290 rad/s for the reference line), sits well above the
waves and the floats but far below the axial modes (~8000 rad/s), so its inertia costs no
step size, and it keeps the slack branch (a fully retracted spring) and the damping
term explicit, where a constraint would be implicit and non-smooth there.  An
anchored far end keeps :math:`\ell` fixed.

The force of the line on the fairlead is MoorDyn's end-node force
:math:`T_0\hat e_0 + W_0 + D_0` (its half-segment weight and drag included, its inertia
not: 2.5e-5 kg for the reference line, 0.2 % of a float).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._text import plain_text
from ._catenary import solve_catenary
from ._kinematics import safe_norm
from ._smooth import smooth_positive, smooth_step, spring_tension, submerged_fraction

FAR_ENDS = ("pulley", "anchor")


class LumpedLine(eqx.Module):
    """Properties of one lumped-mass line (or of several, stacked on a leading axis for ``vmap``).

    Attributes:
        segments: number of segments N (static).
        far_end: ``"pulley"`` or ``"anchor"`` (static).
        unstretched_length: l0 [m]: pulley end: the length between the ends at which the spring
            carries ``pretension`` (wire at its rest length); anchor end: the line's length.
        ea: axial stiffness [N].
        internal_damping: BA [N s].
        mass_per_length: [kg/m].
        weight_per_length: in air [N/m].
        buoyancy_per_length: submerged [N/m].
        diameter: [m] (drag, added mass, submergence).
        cd_normal, cd_axial, ca_normal, ca_axial: Morison coefficients (axial drag on pi d).
        spring_stiffness: [N/m] (pulley end only).
        pretension: spring preload P [N] (pulley end only).
        wire_length: L_w [m] (pulley end only).
        wire_rest_length: L_w0 [m] (pulley end only).
        smoothing: strain width of the slack/taut transition [-].
        rho: water density [kg/m^3].
    """

    segments: int = eqx.field(static=True)
    far_end: str = eqx.field(static=True)
    unstretched_length: jnp.ndarray
    ea: jnp.ndarray
    internal_damping: jnp.ndarray
    mass_per_length: jnp.ndarray
    weight_per_length: jnp.ndarray
    buoyancy_per_length: jnp.ndarray
    diameter: jnp.ndarray
    cd_normal: jnp.ndarray
    cd_axial: jnp.ndarray
    ca_normal: jnp.ndarray
    ca_axial: jnp.ndarray
    spring_stiffness: jnp.ndarray
    pretension: jnp.ndarray
    wire_length: jnp.ndarray
    wire_rest_length: jnp.ndarray
    smoothing: jnp.ndarray
    rho: jnp.ndarray

    def spring_force(self, length):
        """Spring tension [N] at unstretched line length ``length`` between the ends (pulley end)."""
        return spring_tension(length, self.spring_stiffness, self.pretension, self.unstretched_length,
                              self.wire_length - self.wire_rest_length)


def make_line(*, segments: int, unstretched_length, ea, mass_per_length, weight_per_length, diameter,
              far_end: str = "anchor", internal_damping=0.0, buoyancy_per_length=None, cd_normal=1.2,
              cd_axial=0.008, ca_normal=1.0, ca_axial=0.0, spring_stiffness=1.0, pretension=0.0,
              wire_length=1.0, wire_rest_length=None, smoothing=1e-6, rho=1000.0, g=9.81) -> LumpedLine:
    """A :class:`LumpedLine` from plain numbers (SI); checks them first.

    ``buoyancy_per_length`` defaults to rho g pi d^2 / 4; ``wire_rest_length`` to ``wire_length``.
    The default Morison coefficients are those of a smooth circular cylinder (Cd 1.2, Ca 1) with
    skin-friction axial drag (0.008 on pi d), as MoorDyn's examples use for synthetic rope.
    """
    if not isinstance(segments, int) or isinstance(segments, bool) or segments < 2:
        raise ValueError(f"segments must be an integer >= 2, got {segments!r}. Suggested solution: use 19 (the reference).")
    if far_end not in FAR_ENDS:
        raise ValueError(f"far_end = {far_end!r} is unknown. Suggested solution: use one of {FAR_ENDS}.")
    for name, value in (("unstretched_length", unstretched_length), ("ea", ea), ("mass_per_length", mass_per_length),
                        ("diameter", diameter), ("smoothing", smoothing), ("spring_stiffness", spring_stiffness),
                        ("wire_length", wire_length)):
        if not float(value) > 0.0:
            raise ValueError(f"{name} must be positive, got {plain_text(value)}. Suggested solution: give it in SI units, > 0.")
    for name, value in (("internal_damping", internal_damping), ("weight_per_length", weight_per_length),
                        ("cd_normal", cd_normal), ("cd_axial", cd_axial), ("ca_normal", ca_normal),
                        ("ca_axial", ca_axial), ("pretension", pretension)):
        if float(value) < 0.0:
            raise ValueError(f"{name} must be >= 0, got {plain_text(value)}.")
    buoy = rho * g * jnp.pi * diameter**2 / 4.0 if buoyancy_per_length is None else buoyancy_per_length
    f = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    return LumpedLine(
        segments=segments, far_end=far_end, unstretched_length=f(unstretched_length), ea=f(ea),
        internal_damping=f(internal_damping), mass_per_length=f(mass_per_length),
        weight_per_length=f(weight_per_length), buoyancy_per_length=f(buoy), diameter=f(diameter),
        cd_normal=f(cd_normal), cd_axial=f(cd_axial), ca_normal=f(ca_normal), ca_axial=f(ca_axial),
        spring_stiffness=f(spring_stiffness), pretension=f(pretension), wire_length=f(wire_length),
        wire_rest_length=f(wire_length if wire_rest_length is None else wire_rest_length),
        smoothing=f(smoothing), rho=f(rho))


def _inverse_norm(x, y, z):
    """(|v|, 1/|v|) of component arrays, with finite (zero) gradients at v = 0 (double-where).

    Kernels multiply by the reciprocal instead of dividing by the norm: XLA fuses cheap
    multiplications into every consumer but gives each shared division or square root its own
    loop, and on these tiny arrays the number of loops is the cost."""
    sq = x * x + y * y + z * z
    pos = sq > 0.0
    inv = jnp.where(pos, jax.lax.rsqrt(jnp.where(pos, sq, 1.0)), 0.0)
    return sq * inv, inv


def _leaf(x):
    return jnp.asarray(x)[..., None]


def _components(line: LumpedLine, r, v, length, length_rate):
    """Node forces in components.  The kernel works on separate x, y, z arrays of shape (..., N+1)
    (any leading batch of lines), so every norm and dot product is elementwise."""
    n = line.segments
    inv_seg = n / _leaf(length)
    seg = _leaf(length) / n
    rate_ratio = _leaf(length_rate) / _leaf(length)  # d(seg)/dt / seg
    d = [c[..., 1:] - c[..., :-1] for c in r]
    lam, inv_lam = _inverse_norm(*d)
    e = [c * inv_lam for c in d]
    lam_rate = sum(ec * (c[..., 1:] - c[..., :-1]) for ec, c in zip(e, v))
    ratio = lam * inv_seg
    strain = ratio - 1.0
    strain_rate = lam_rate * inv_seg - ratio * rate_ratio
    eps = _leaf(line.smoothing)
    tension = jnp.maximum(_leaf(line.ea) * smooth_positive(strain, eps)
                          + _leaf(line.internal_damping) * strain_rate * smooth_step(strain, eps), 0.0)
    pad = jnp.zeros_like(tension[..., :1])
    node_t = [jnp.concatenate([tension * ec, pad], -1) - jnp.concatenate([pad, tension * ec], -1) for ec in e]
    ends = jnp.ones(n + 1).at[0].set(0.5).at[-1].set(0.5)
    share = seg * ends  # unstretched length per node
    sigma = submerged_fraction(r[2], _leaf(line.diameter))
    dc = [c[..., 2:] - c[..., :-2] for c in r]
    inv_dc = _inverse_norm(*dc)[1]
    tangent = [jnp.concatenate([ec[..., :1], c * inv_dc, ec[..., -1:]], -1) for ec, c in zip(e, dc)]
    uq_mag = -sum(tc * vc for tc, vc in zip(tangent, v))  # relative water velocity u = -v (still water)
    up = [-vc - uq_mag * tc for vc, tc in zip(v, tangent)]
    k = 0.5 * _leaf(line.rho) * _leaf(line.diameter) * share * sigma
    kn = k * _leaf(line.cd_normal) * _inverse_norm(*up)[0]
    kt = k * _leaf(line.cd_axial) * jnp.pi * jnp.abs(uq_mag) * uq_mag
    weight = -(_leaf(line.weight_per_length) - _leaf(line.buoyancy_per_length) * sigma) * share
    force = [nt + kn * upc + kt * tc for nt, upc, tc in zip(node_t, up, tangent)]
    force[2] = force[2] + weight
    return force, tension, tangent, sigma, seg


def line_dynamics(line: LumpedLine, position, velocity, length, length_rate, fairlead, fairlead_velocity, far_end):
    """Accelerations of a line's interior nodes and pay-out, and its force on the fairlead.

    Works on one line or on a batch (leading axes on every argument and on the line's leaves).

    Args:
        position, velocity: (..., N-1, 3) interior nodes [m, m/s]; length, length_rate: (...) [m, m/s];
        fairlead, fairlead_velocity: (..., 3) end A; far_end: (..., 3) fixed end B [m].
    Returns:
        (node accelerations (..., N-1, 3), length acceleration (...), force on the fairlead (..., 3) [N],
        segment tensions (..., N) [N]).
    """
    r = [jnp.concatenate([fairlead[..., j, None], position[..., j], far_end[..., j, None]], -1) for j in range(3)]
    v = [jnp.concatenate([fairlead_velocity[..., j, None], velocity[..., j], jnp.zeros_like(far_end[..., j, None])], -1)
         for j in range(3)]
    force, tension, tangent, sigma, seg = _components(line, r, v, length, length_rate)
    mass = _leaf(line.mass_per_length) * seg
    vol = 0.25 * jnp.pi * _leaf(line.diameter) ** 2 * seg * _leaf(line.rho) * sigma[..., 1:-1]
    inv_n = 1.0 / (mass + vol * _leaf(line.ca_normal))
    inv_t = 1.0 / (mass + vol * _leaf(line.ca_axial))
    f = [c[..., 1:-1] for c in force]
    q = [c[..., 1:-1] for c in tangent]
    fq = sum(fc * qc for fc, qc in zip(f, q))
    acc = jnp.stack([(fc - fq * qc) * inv_n + fq * qc * inv_t for fc, qc in zip(f, q)], -1)
    if line.far_end == "pulley":
        wire_mass = line.mass_per_length * line.wire_length
        length_acc = (tension[..., -1] - line.spring_force(length)) / wire_mass
    else:
        length_acc = jnp.zeros_like(length)
    return acc, length_acc, jnp.stack([c[..., 0] for c in force], -1), tension


def _march(x, line: LumpedLine, fairlead):
    """Static node positions (N+1, 3) and segment tensions (N,) from the tension vector t0 = x[:3] [N]
    of the first segment and the length x[3] [m]: node by node, t_i = t_{i-1} - W_i, and each segment
    lies along its tension, stretched to l (1 + |t_i| / EA) (the taut law inverted)."""
    n = line.segments
    seg = x[3] / n

    def node(carry, i):
        r, t = carry
        tension = safe_norm(t)
        r_next = r + seg * (1.0 + tension / line.ea) * t / jnp.maximum(tension, 1e-300)
        share = jnp.where(i == n - 1, 0.5, 1.0) * seg
        w = (line.weight_per_length - line.buoyancy_per_length * submerged_fraction(r_next[2], line.diameter)) * share
        return (r_next, t + jnp.array([0.0, 0.0, 1.0]) * w), (r_next, tension)

    _, (nodes, tension) = jax.lax.scan(node, (fairlead, x[:3]), jnp.arange(n))
    return jnp.concatenate([fairlead[None], nodes]), tension


def _static_residual(x, line: LumpedLine, fairlead, far_end, mode: str):
    nodes, tension = _march(x, line, fairlead)
    scale = line.pretension + line.weight_per_length * line.unstretched_length
    if mode == "pretension":
        end = (tension[-1] - line.pretension) / scale
    elif line.far_end == "pulley":
        end = (tension[-1] - line.spring_force(x[3])) / scale
    else:
        end = x[3] / line.unstretched_length - 1.0
    return jnp.concatenate([(nodes[-1] - far_end) / line.unstretched_length, end[None]])


def _newton(fun, x0, args, iterations):
    frozen = jax.lax.stop_gradient(args)

    def step(x, a):
        return x - jnp.linalg.solve(jax.jacfwd(fun)(x, *a), fun(x, *a))

    x = jax.lax.fori_loop(0, iterations, lambda _, x: step(x, frozen), jax.lax.stop_gradient(x0))
    return step(jax.lax.stop_gradient(x), args)


@eqx.filter_jit
def static_shape(line: LumpedLine, fairlead, far_end, *, mode: str = "spring", iterations: int = 12):
    """Static equilibrium of the discrete line between its end points (still water, taut segments).

    At rest each interior node balances its two segment tensions and its weight, so the
    tension vector of segment i is that of segment 0 minus the weights of nodes 1..i, and the
    nodes follow by marching from the fairlead.  Newton's method finds the first segment's tension
    vector and the length between the ends that land the last node on the far end and satisfy
    the far end's condition (4 unknowns, started from the elastic catenary of
    :mod:`fpvjax.model._catenary`); the derivatives are those of the implicit function theorem
    (one differentiable Newton step at the solution).

    Args:
        fairlead, far_end: (3,) end positions [m].
        mode: ``"spring"`` (pulley end: the line tension at B balances the spring; anchor end: the
            length is ``unstretched_length``) or ``"pretension"`` (the tension at B equals
            ``pretension``: the length at which the spring carries its preload).
    Returns:
        (interior node positions (N-1, 3) [m], unstretched length between the ends [m]).
    """
    if mode not in ("spring", "pretension"):
        raise ValueError(f"mode = {mode!r} is unknown. Suggested solution: 'spring' or 'pretension'.")
    fairlead, far_end = jnp.asarray(fairlead, dtype=float), jnp.asarray(far_end, dtype=float)
    d = far_end - fairlead
    span_x = safe_norm(d[:2])
    horizontal = d[:2] / jnp.maximum(span_x, 1e-12)
    sigma = submerged_fraction(0.5 * (fairlead[2] + far_end[2]), line.diameter)
    w = line.weight_per_length - line.buoyancy_per_length * sigma
    chord = safe_norm(d)
    if mode == "pretension":
        guess_length = chord / (1.0 + line.pretension / line.ea)
    elif line.far_end == "pulley":
        guess_length = line.unstretched_length + line.wire_length - line.wire_rest_length
    else:
        guess_length = line.unstretched_length
    h, va = solve_catenary(span_x, d[2], guess_length, line.ea, w)
    x0 = jnp.concatenate([h * horizontal, va[None], guess_length[None]])
    sol = _newton(lambda x_, ln, a, b: _static_residual(x_, ln, a, b, mode), x0, (line, fairlead, far_end), iterations)
    return _march(sol, line, fairlead)[0][1:-1], sol[3]
