r"""Bolted links: a rigid or elastic connection of two floats at one point (stateless force element).

A link is a :class:`~fpvjax.model._joint.Joints` joint with the float-``a`` axes (x, y, z
at rest) and six stiffnesses :math:`(k_x, k_y, k_z, k_{rx}, k_{ry}, k_{rz})`
[N/m, N m/rad] with their dampings: a "rigid" bolt is a stiff penalty (which wants the
implicit solver), an elastic one a soft one.  Output channels per link:
``<link>_force_x|y|z`` [N] and ``<link>_moment_x|y|z`` [N m], the reaction on float ``a``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..array import ArrayDefinition, link_point
from ._forces import Param
from ._joint import Joints, local_points

_AXES = ("x", "y", "z", "rx", "ry", "rz")


class Links(Joints):
    """All bolted links of an array (see the module docstring)."""

    def parameters(self):
        out = []
        for k, ax in enumerate(_AXES):
            unit = "N/m" if k < 3 else "N m/rad"
            out.append(Param(f"stiffness.{ax}", unit, f"link stiffness along/about {ax}, every link", lambda e: e.stiffness,
                             (slice(None), k), positive=False))
            out.append(Param(f"damping.{ax}", unit.replace("/m", " s/m").replace("/rad", " s/rad"),
                             f"link damping along/about {ax}, every link", lambda e: e.damping, (slice(None), k),
                             positive=False))
            for i, n in enumerate(self.joint_names):
                out.append(Param(f"{n}.stiffness.{ax}", unit, f"stiffness of {n} along/about {ax}", lambda e: e.stiffness,
                                 (i, k), positive=False))
        return out


def links_from_array(array: ArrayDefinition, *, name: str = "links") -> Links | None:
    """The :class:`Links` element of an array definition (None if it has no links)."""
    links = [c for c in array.connectors if c.kind == "link"]
    if not links:
        return None
    pa, pb = [], []
    for lk in links:
        la, lb = local_points(array, array.float_index(lk.a), array.float_index(lk.b), link_point(array, lk))
        pa.append(la)
        pb.append(lb)
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    return Links(name=name, joint_names=tuple(lk.name for lk in links),
                 body_a=tuple(array.float_index(lk.a) for lk in links), body_b=tuple(array.float_index(lk.b) for lk in links),
                 point_a=f64(pa), point_b=f64(pb), axes=f64(np.broadcast_to(np.eye(3), (len(links), 3, 3))),
                 stiffness=f64([lk.stiffness for lk in links]), damping=f64([lk.damping for lk in links]))
