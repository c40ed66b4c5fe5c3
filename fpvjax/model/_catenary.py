r"""The elastic catenary of a suspended line (no seabed contact), in JAX.

A line of unstretched length :math:`L`, axial stiffness :math:`EA` and weight
:math:`w` per unstretched length hangs from end A to end B, with B at horizontal
distance :math:`X \ge 0` and height :math:`Z` above A.  With :math:`H` the
(constant) horizontal tension and :math:`V_A` the vertical component of the
tension at A (along increasing arc length), :math:`V(s) = V_A + w s` and
(Irvine 1981, eq. 2.6; FAST v7 / MoorPy ``Catenary.py`` without seabed)

.. math::
    x(s) = \frac{H}{w}\left[\operatorname{asinh}\frac{V(s)}{H} - \operatorname{asinh}\frac{V_A}{H}\right] + \frac{H s}{EA},\qquad
    z(s) = \frac{H}{w}\left[\sqrt{1 + \tfrac{V(s)^2}{H^2}} - \sqrt{1 + \tfrac{V_A^2}{H^2}}\right] + \frac{V_A s + w s^2/2}{EA}.

Both are evaluated in a form that stays exact as :math:`w s / H \to 0` (a taut or
weightless line), so :math:`w` may be small, zero or negative (a buoyant line).
:math:`(H, V_A)` solve :math:`x(L) = X, z(L) = Z` by Newton's method; the iterations
run on values with their gradients stopped and one last Newton step carries the
derivatives, which are then those of the implicit function theorem
(:math:`dx^*/d\theta = -J^{-1}\partial R/\partial\theta`) at the cost of one step.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ._smooth import spring_tension


def _asinhc(x):
    """asinh(x) / x, exact and smooth at x = 0 (double-where)."""
    small = jnp.abs(x) < 1e-3
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0 - x * x / 6.0 + 3.0 * x**4 / 40.0, jnp.arcsinh(xs) / xs)


def profile(h, va, s, ea, w):
    """Horizontal and vertical position (x(s), z(s)) [m] of arc length s [m] from end A.

    Args:
        h: horizontal tension H > 0 [N]; va: vertical tension at A [N];
        s: unstretched arc length(s) from A [m]; ea [N]; w: weight per length [N/m].
    """
    a = va / h
    delta = w * s / h
    b = a + delta
    ra, rb = jnp.sqrt(1.0 + a * a), jnp.sqrt(1.0 + b * b)
    phi2 = (a + b) / (ra + rb)  # (sqrt(1+b^2) - sqrt(1+a^2)) / delta
    gamma = ra - a * phi2  # asinh(b) - asinh(a) = asinh(delta * gamma)
    small = jnp.abs(delta) < 1e-4
    dsafe = jnp.where(small, 1.0, delta)
    phi1 = jnp.where(small, gamma * _asinhc(delta * gamma), (jnp.arcsinh(b) - jnp.arcsinh(a)) / dsafe)
    x = s * (phi1 + h / ea)
    z = s * (phi2 + (va + 0.5 * w * s) / ea)
    return x, z


def _initial_guess(span_x, span_z, length, ea, w):
    """(log H, V_A, tension scale) guess: the taut straight elastic line or the shallow parabola,
    whichever pulls harder."""
    chord = jnp.sqrt(span_x**2 + span_z**2)
    taut = ea * jnp.maximum(chord / length - 1.0, 0.0)
    sag = jnp.sqrt(3.0 * span_x * jnp.maximum(length - chord, 1e-4 * length) / 8.0)
    parabola = jnp.abs(w) * span_x**2 / (8.0 * sag)
    tension = jnp.maximum(jnp.maximum(taut, parabola), 1e-9 * ea)
    h = tension * span_x / chord + 1e-12 * ea
    va = tension * span_z / chord - 0.5 * w * length
    return jnp.log(h), va, tension + jnp.abs(w) * length


def _residual(x, scale, span_x, span_z, length, ea, w):
    """Unknowns x = (log H, V_A / scale), so that one bounded step means the same for any line."""
    xe, ze = profile(jnp.exp(x[0]), x[1] * scale, length, ea, w)
    return jnp.stack([(xe - span_x) / length, (ze - span_z) / length])


def _newton_step(x, scale, args):
    r = _residual(x, scale, *args)
    jac = jax.jacfwd(_residual)(x, scale, *args)
    return x - jnp.clip(jnp.linalg.solve(jac, r), -1.0, 1.0)


@functools.partial(jax.jit, static_argnames=("iterations",))
def solve_catenary(span_x, span_z, length, ea, w, *, iterations: int = 40):
    """Horizontal tension H and vertical tension at A, V_A [N], of a suspended elastic line.

    Args:
        span_x: horizontal distance A -> B [m] (> 0); span_z: height of B above A [m];
        length: unstretched length [m]; ea: axial stiffness [N]; w: weight per length [N/m]
        (negative: buoyant).  All scalars (``vmap`` for many lines).
        iterations: Newton iterations (static); quadratic convergence from the guess in ~10.
    Returns:
        (H, V_A); the tension at B is (H, V_A + w L).
    """
    args = (span_x, span_z, length, ea, w)
    frozen = jax.lax.stop_gradient(args)
    log_h, va, scale = _initial_guess(*frozen)
    x0 = jnp.stack([log_h, va / scale])
    x = jax.lax.fori_loop(0, iterations, lambda _, x: _newton_step(x, scale, frozen), x0)
    x = jax.lax.stop_gradient(x)
    r = _residual(x, scale, *args)
    x = x - jnp.linalg.solve(jax.jacfwd(_residual)(x, scale, *args), r)
    return jnp.exp(x[0]), x[1] * scale


def _end_jacobian(h, va, length, ea, w):
    """Analytic derivatives of the end point (x(L), z(L)) w.r.t. (H, V_A, L), in forms that stay exact as
    w L / H -> 0 (difference quotients written out; cf. MoorPy ``Catenary.py``'s stiffness terms)."""
    a = va / h
    delta = w * length / h
    b = a + delta
    ra, rb = jnp.sqrt(1.0 + a * a), jnp.sqrt(1.0 + b * b)
    phi2 = (a + b) / (ra + rb)
    gamma = ra - a * phi2
    small = jnp.abs(delta) < 1e-4
    dsafe = jnp.where(small, 1.0, delta)
    phi1 = jnp.where(small, gamma * _asinhc(delta * gamma), (jnp.arcsinh(b) - jnp.arcsinh(a)) / dsafe)
    q = length / h
    x_v = -q * (a + b) / ((ra + rb) * ra * rb)  # = dz/dH
    return {"x_h": q * (phi1 - gamma / (ra * rb)) + length / ea, "x_v": x_v, "x_l": 1.0 / rb + h / ea,
            "z_h": x_v, "z_v": q * gamma / (ra * rb) + length / ea, "z_l": b / rb + (va + w * length) / ea}


def _solve3(j, r):
    """Solution of the 3x3 systems j x = r, elementwise over any batch (j: 3x3 nested list of arrays)."""
    c = [[j[1][1] * j[2][2] - j[1][2] * j[2][1], j[0][2] * j[2][1] - j[0][1] * j[2][2], j[0][1] * j[1][2] - j[0][2] * j[1][1]],
         [j[1][2] * j[2][0] - j[1][0] * j[2][2], j[0][0] * j[2][2] - j[0][2] * j[2][0], j[0][2] * j[1][0] - j[0][0] * j[1][2]],
         [j[1][0] * j[2][1] - j[1][1] * j[2][0], j[0][1] * j[2][0] - j[0][0] * j[2][1], j[0][0] * j[1][1] - j[0][1] * j[1][0]]]
    det = j[0][0] * c[0][0] + j[0][1] * c[1][0] + j[0][2] * c[2][0]
    return [(c[i][0] * r[0] + c[i][1] * r[1] + c[i][2] * r[2]) / det for i in range(3)]


def _spring_residual(x, scale, l_ref, span_x, span_z, ea, w, spring):
    h, va, length = jnp.exp(x[0]), x[1] * scale, x[2] * l_ref
    xe, ze = profile(h, va, length, ea, w)
    tb = jnp.sqrt(h * h + (va + w * length) ** 2)
    return [(xe - span_x) / l_ref, (ze - span_z) / l_ref, (tb - spring_tension(length, *spring)) / scale]


def _spring_jacobian(x, scale, l_ref, ea, w, spring):
    h, va, length = jnp.exp(x[0]), x[1] * scale, x[2] * l_ref
    d = _end_jacobian(h, va, length, ea, w)
    vb = va + w * length
    tb = jnp.sqrt(h * h + vb * vb)
    k, preload, rest, offset = spring
    # d(spring)/dL: k where the spring is stretched (its smoothing is 1 um wide)
    stretched = (preload / k + length - rest - offset) > 0.0
    row = lambda dh, dv, dl, s: [dh * h / s, dv * scale / s, dl * l_ref / s]  # noqa: E731
    return [row(d["x_h"], d["x_v"], d["x_l"], l_ref), row(d["z_h"], d["z_v"], d["z_l"], l_ref),
            row(h / tb, vb / tb, w * vb / tb - jnp.where(stretched, k, 0.0), scale)]


def solve_catenary_spring(span_x, span_z, ea, w, spring, guess_tension, guess_length, *, iterations: int = 2):
    """Catenary whose unstretched length is paid out over a pulley at B against a spring.

    Solves :math:`x(\\ell) = X, z(\\ell) = Z` and :math:`T_B = F(\\ell)` for :math:`(H, V_A, \\ell)`, with
    :math:`F` the spring law :func:`~fpvjax.model._smooth.spring_tension` of ``spring`` =
    (stiffness, preload, rest_length, offset).  Newton's method with the analytic Jacobian,
    elementwise over any batch of lines (every argument broadcast), started from the straight
    line at ``guess_tension`` [N] and ``guess_length`` [m]; from the spring's tension at the rest
    length plus the chord's change, two steps reach round-off for offsets of 0.2 m on the
    reference lines.  Derivatives by one last differentiable step (implicit function theorem).

    Returns:
        (H, V_A, length) [N, N, m].
    """
    args = (span_x, span_z, ea, w, spring)
    frozen = jax.lax.stop_gradient(args)
    t0, l0 = jax.lax.stop_gradient((guess_tension, guess_length))
    chord = jnp.sqrt(frozen[0] ** 2 + frozen[1] ** 2)
    scale = t0 + jnp.abs(frozen[3]) * l0
    x = [jnp.log(t0 * frozen[0] / chord), (t0 * frozen[1] / chord - 0.5 * frozen[3] * l0) / scale, jnp.ones_like(l0)]

    def step(x, a, clip):
        # x stacked (3, ...): one array per step keeps XLA's fused loops few
        xs = [x[0], x[1], x[2]]
        r = _spring_residual(xs, scale, l0, *a)
        j = jax.lax.stop_gradient(_spring_jacobian(xs, scale, l0, a[2], a[3], a[4]))
        dx = jnp.stack(_solve3(j, r))
        return x - (jnp.clip(dx, -1.0, 1.0) if clip else dx)

    x = jnp.stack(jnp.broadcast_arrays(*x))
    for _ in range(iterations):  # unrolled: a few steps, evaluated at every right-hand side
        x = step(x, frozen, True)
    x = step(jax.lax.stop_gradient(x), args, False)
    return jnp.exp(x[0]), x[1] * scale, x[2] * l0
