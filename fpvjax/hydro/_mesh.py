"""Meshing of the floats for capytaine (host side only)."""

from __future__ import annotations

import logging
import math

import numpy as np

from ..array import ArrayDefinition, FloatType

LOG = logging.getLogger(__name__)


def first_irregular_frequency(ft: FloatType, g: float = 9.81) -> float:
    r"""Lowest irregular frequency [rad/s] of a rectangular pontoon's hull mesh.

    The interior Dirichlet eigenvalue of a box of plan size :math:`L\times B` and
    draft :math:`d` (as capytaine's estimate):
    :math:`\omega^2 = \pi g p / \tanh(\pi d p)` with :math:`p = \sqrt{1/L^2 + 1/B^2}`.
    For the reference pontoon this is 53.1 rad/s (T = 0.118 s), below the default
    database's shortest period of 0.2 s, so no lid is needed there.
    """
    p = math.hypot(1.0 / ft.length, 1.0 / ft.width)
    return math.sqrt(math.pi * g * p / math.tanh(math.pi * ft.draft * p))


def _count(extent: float, panel_size: float, minimum: int) -> int:
    return max(minimum, int(math.ceil(extent / panel_size - 1e-9)))


def float_hull_mesh(ft: FloatType, center_xy: tuple[float, float], panel_size: float, name: str):
    """The wetted hull of a rectangular pontoon at rest (bottom and four sides, no deck).

    Panels are at most ``panel_size`` [m] along each edge (at least 2 along the
    length and width, 1 over the draft).
    """
    import capytaine as cpt

    nx = _count(ft.length, panel_size, 2)
    ny = _count(ft.width, panel_size, 2)
    nz = _count(ft.draft, panel_size, 1)
    return cpt.mesh_parallelepiped(
        size=(ft.length, ft.width, ft.draft),
        center=(center_xy[0], center_xy[1], -0.5 * ft.draft),
        resolution=(nx, ny, nz),
        missing_sides={"top"},
        name=f"{name}_mesh",
    )


def float_lid_mesh(ft: FloatType, center_xy: tuple[float, float], panel_size: float, name: str):
    """A lid in the waterplane, for irregular-frequency removal."""
    import capytaine as cpt

    nx = _count(ft.length, panel_size, 2)
    ny = _count(ft.width, panel_size, 2)
    return cpt.mesh_rectangle(
        size=(ft.length, ft.width),
        resolution=(nx, ny),
        center=(center_xy[0], center_xy[1], 0.0),
        normal=(0.0, 0.0, -1.0),
        name=f"{name}_lid",
    )


def float_body(array: ArrayDefinition, index: int, panel_size: float, lid: bool, *, at_origin: bool = False):
    """A capytaine ``FloatingBody`` for float ``index`` with six rigid-body DOFs.

    The DOFs rotate about the float's waterplane centre, the reference point of the
    whole of fpvjax.  With ``at_origin`` the float is meshed at (0, 0) (for the
    ``interaction = "none"`` database, whose coefficients are then placed by phase).
    """
    import capytaine as cpt

    flt = array.floats[index]
    ft = array.type_of(index)
    cx, cy = (0.0, 0.0) if at_origin else (flt.x, flt.y)
    hull = float_hull_mesh(ft, (cx, cy), panel_size, flt.name)
    lid_mesh = float_lid_mesh(ft, (cx, cy), panel_size, flt.name) if lid else None
    cog = np.array(ft.center_of_mass) + np.array([cx, cy, 0.0])
    return cpt.FloatingBody(
        mesh=hull,
        lid_mesh=lid_mesh,
        dofs=cpt.rigid_body_dofs(rotation_center=(cx, cy, 0.0)),
        center_of_mass=cog,
        mass=ft.mass,
        name=flt.name,
    )


def panel_count(ft: FloatType, panel_size: float) -> int:
    nx, ny, nz = _count(ft.length, panel_size, 2), _count(ft.width, panel_size, 2), _count(ft.draft, panel_size, 1)
    return nx * ny + 2 * nz * (nx + ny)
