r"""Anchored catenary mooring lines with seabed contact (quasi-static, stateless force element).

A line of unstretched length :math:`L`, axial stiffness :math:`EA` and submerged weight
:math:`w > 0` per length runs from an anchor on a flat, frictionless seabed to a fairlead at
horizontal distance :math:`X` and height :math:`Z` above the anchor.  With :math:`H` the
horizontal and :math:`V_F` the vertical tension at the fairlead, the suspended length is
:math:`L_s = \min(L, V_F / w)` and the vertical tension where it leaves the seabed (or at the
anchor, if none of the line rests on the bottom) :math:`V_A = V_F - w L_s`; the resting part
:math:`L - L_s` lies straight on the seabed, stretched by :math:`H/EA`, and the suspended part
is the elastic catenary of :func:`fpvjax.model._catenary.profile`:

.. math::
    X = (L - L_s)\Bigl(1 + \frac{H}{EA}\Bigr) + x_c(H, V_A, L_s), \qquad Z = z_c(H, V_A, L_s).

With :math:`V_A = 0` these are Jonkman's (2007, eq. 2-2; MoorPy ``Catenary.py``, CB = 0) seabed
equations; with :math:`L_s = L` the suspended ones.  :math:`(H, V_F)` solve them by Newton's
method with the gradients of the implicit function theorem (one differentiable last step).
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._catenary import profile
from ._forces import ForceElement, Param
from ._kinematics import float_loads, float_points, safe_norm


def _residual(x, scale, span_x, span_z, length, ea, w):
    h, vf = jnp.exp(x[0]), x[1] * scale
    ls = jnp.clip(vf / w, 1e-9 * length, length)
    xs, zs = profile(h, vf - w * ls, ls, ea, w)
    xe = (length - ls) * (1.0 + h / ea) + xs
    return jnp.stack([(xe - span_x) / length, (zs - span_z) / length])


def _step(x, scale, args):
    r = _residual(x, scale, *args)
    return x - jnp.clip(jnp.linalg.solve(jax.jacfwd(_residual)(x, scale, *args), r), -0.5, 0.5)


@functools.partial(jax.jit, static_argnames=("iterations",))
def solve_anchored_catenary(span_x, span_z, length, ea, w, *, iterations: int = 60):
    """(H, V_F) [N] of an anchored line: horizontal tension and vertical tension at the fairlead.

    Args:
        span_x: horizontal anchor-fairlead distance [m]; span_z: fairlead height above the anchor [m];
        length [m]; ea [N]; w: submerged weight per length [N/m] (> 0).  Scalars (``vmap`` for many lines).
    """
    args = (span_x, span_z, length, ea, w)
    frozen = jax.lax.stop_gradient(args)
    _, sz, ln, e, ww = frozen
    # guess: the suspended part of an inextensible line just reaching the fairlead with H = w Z
    h0 = jnp.maximum(ww * sz, 1e-6 * e)
    ls0 = jnp.minimum(ln, jnp.sqrt(sz * sz + 2.0 * sz * h0 / ww))
    scale = ww * ln + h0
    x0 = jnp.stack([jnp.log(h0), ww * ls0 / scale])
    x = jax.lax.fori_loop(0, iterations, lambda _, x: _step(x, scale, frozen), x0)
    x = jax.lax.stop_gradient(x)
    x = x - jnp.linalg.solve(jax.jacfwd(_residual)(x, scale, *args), _residual(x, scale, *args))
    return jnp.exp(x[0]), x[1] * scale


class AnchoredMooring(ForceElement):
    """Quasi-static anchored catenaries from float fairleads to seabed anchors.

    Attributes:
        line_names, body (static); fairlead: (nl, 3) in the float frames [m]; anchor: (nl, 3) global [m];
        length [m], ea [N], weight [N/m]: (nl,) each.
    Output channels: ``<line>_tension`` [N], the tension at the fairlead.
    """

    line_names: tuple = eqx.field(static=True)
    body: tuple = eqx.field(static=True)
    fairlead: jnp.ndarray
    anchor: jnp.ndarray
    length: jnp.ndarray
    ea: jnp.ndarray
    weight: jnp.ndarray

    def _forces(self, q, model):
        p, _, lever = float_points(model.body_position, q, jnp.zeros_like(q), self.body, self.fairlead)
        d = self.anchor - p  # fairlead -> anchor
        horizontal = safe_norm(d[:, :2])
        h, vf = jax.vmap(solve_anchored_catenary)(horizontal, -d[:, 2], self.length, self.ea, self.weight)
        unit = d[:, :2] / jnp.maximum(horizontal, 1e-12)[:, None]
        f = jnp.concatenate([h[:, None] * unit, -vf[:, None]], axis=1)
        return f, lever, jnp.sqrt(h * h + vf * vf)

    def __call__(self, t, q, v, state, model):
        f, lever, _ = self._forces(q, model)
        return float_loads(model.n_bodies, self.body, f, lever), None

    def outputs(self, t, q, v, state, model):
        _, _, tension = self._forces(q, model)
        return {f"{n}_tension": tension[i] for i, n in enumerate(self.line_names)}

    def parameters(self):
        out = [Param("ea", "N", "axial stiffness of every anchored line", lambda e: e.ea),
               Param("weight", "N/m", "submerged weight per length of every anchored line", lambda e: e.weight)]
        for i, n in enumerate(self.line_names):
            out.append(Param(f"{n}.length", "m", f"unstretched length of {n}", lambda e: e.length, (i,)))
        return out


def anchored_mooring(array, lines, *, name: str = "anchors") -> AnchoredMooring:
    """An :class:`AnchoredMooring` from ``lines``: dicts with ``name``, ``fairlead`` (``"<float>.<hole>"``),
    ``anchor`` (x, y, z) [m], ``length`` [m], ``ea`` [N] and ``weight`` [N/m] (submerged, > 0)."""
    body, fair = [], []
    for ln in lines:
        for key in ("length", "ea", "weight"):
            if not (isinstance(ln[key], (int, float)) and math.isfinite(ln[key]) and ln[key] > 0):
                raise ValueError(f"anchored line {ln['name']}: {key} must be a positive number, got {ln[key]!r}. "
                                 "Suggested solution: give it in SI units (m, N, N/m).")
        i, local = array.resolve_hole(ln["fairlead"])
        body.append(i)
        fair.append(local)
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    return AnchoredMooring(name=name, line_names=tuple(ln["name"] for ln in lines), body=tuple(body), fairlead=f64(fair),
                           anchor=f64([ln["anchor"] for ln in lines]), length=f64([ln["length"] for ln in lines]),
                           ea=f64([ln["ea"] for ln in lines]), weight=f64([ln["weight"] for ln in lines]))
