r"""Hinges: pin joints along the edge two floats share (stateless force element).

A hinge is a :class:`~fpvjax.model._joint.Joints` joint at the middle of its hinge line
with axes (hinge line, horizontal normal, vertical normal): a penalty stiffness
:math:`k_t` [N/m] in all three directions, a bending stiffness :math:`k_b` [N m/rad]
about the two normals (the pin's resistance to the floats folding across it out of its
line), and a rotational spring :math:`k_r` [N m/rad] about the hinge line (0: a free
hinge), each with its damping.  The relative rotation about the line may be large (the
full float rotations are used; the restoring moment is :math:`k_r \sin\alpha`).

Stiff penalties make the equations stiff: an explicit solver's step is bound by the
fastest joint mode :math:`\sqrt{k / m}`; soft penalties (a few hundred times the floats'
hydrostatic stiffness) keep the hinge's relative motions within a fraction of a percent of
the ideal pin while an explicit solver stays affordable.

Output channels per hinge (joint axes; x along the hinge line, y horizontal across it,
z vertical): ``<hinge>_force_x|y|z`` [N] and ``<hinge>_moment_x|y|z`` [N m], the
reaction on float ``a``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..array import ArrayDefinition, hinge_line
from ._forces import Param
from ._joint import Joints, local_points, orthonormal_axes

_GROUPS = (  # (name, unit, what, columns)
    ("translational_stiffness", "N/m", "penalty stiffness of the pin in all three directions", slice(0, 3)),
    ("rotational_stiffness", "N m/rad", "rotational spring about the hinge line (0: free)", 3),
    ("bending_stiffness", "N m/rad", "stiffness about the two axes normal to the hinge line", slice(4, 6)),
)


class Hinges(Joints):
    """All hinges of an array (see the module docstring)."""

    def parameters(self):
        out = []
        for key, unit, what, cols in _GROUPS:
            damp = key.replace("stiffness", "damping")
            dunit = unit.replace("/m", " s/m").replace("/rad", " s/rad")
            out.append(Param(key, unit, f"{what}, every hinge", lambda e: e.stiffness, (slice(None), cols), positive=False))
            out.append(Param(damp, dunit, f"damping of the {key.replace('_', ' ')}, every hinge", lambda e: e.damping,
                             (slice(None), cols), positive=False))
            for i, n in enumerate(self.joint_names):
                out.append(Param(f"{n}.{key}", unit, f"{what} of {n}", lambda e: e.stiffness, (i, cols), positive=False))
        return out


def hinges_from_array(array: ArrayDefinition, *, name: str = "hinges") -> Hinges | None:
    """The :class:`Hinges` element of an array definition (None if it has no hinges)."""
    hinges = [c for c in array.connectors if c.kind == "hinge"]
    if not hinges:
        return None
    pa, pb, axes, k, c = [], [], [], [], []
    for h in hinges:
        ia, ib = array.float_index(h.a), array.float_index(h.b)
        p0, p1 = (np.asarray(p) for p in hinge_line(array, h))
        la, lb = local_points(array, ia, ib, 0.5 * (p0 + p1))
        pa.append(la)
        pb.append(lb)
        axes.append(orthonormal_axes(p1 - p0))
        k.append([h.translational_stiffness] * 3 + [h.rotational_stiffness] + [h.bending_stiffness] * 2)
        c.append([h.translational_damping] * 3 + [h.rotational_damping] + [h.bending_damping] * 2)
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    return Hinges(name=name, joint_names=tuple(h.name for h in hinges),
                  body_a=tuple(array.float_index(h.a) for h in hinges), body_b=tuple(array.float_index(h.b) for h in hinges),
                  point_a=f64(pa), point_b=f64(pb), axes=f64(axes), stiffness=f64(k), damping=f64(c))
