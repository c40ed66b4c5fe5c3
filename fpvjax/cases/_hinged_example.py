"""The hinged full-scale FPV example: an N x M array of hinged pontoons with fenders, panels and corner
catenary moorings, with load cases that combine JONSWAP waves, wind and current.

The pontoon is the reference 1:60 float at full scale (Froude: 4.70 m x 2.90 m, 0.214 m draft,
2.92 t in sea water of 1025 kg/m^3); neighbours along x are joined by hinges (hinge line along y),
neighbours along y by two straight ropes across the 1 m gap, every facing edge has a fender, and each panel carries
8 m^2 of modules tilted 12 deg, 1 m above the water line.  The four outer corners are moored to anchors 40 m out along the
array diagonal with chain-like catenaries resting on the seabed (water depth 15 m).
This is data and a builder, not a new physics model: everything is the elements of :mod:`fpvjax.model`.
"""

from __future__ import annotations

import math

from ..array import AnchorLine, Environment, FloatType, Panels, corner_holes, lattice_array, reference_float_type
from ._cases import LoadCase

SCALE = 60.0
WATER_DEPTH = 15.0
RHO = 1025.0


def full_scale_pontoon() -> FloatType:
    """The reference pontoon at full scale (Froude factor 60, sea water): SI units."""
    ref = reference_float_type()
    s = SCALE
    length, width, height = ref.length * s, ref.width * s, ref.height * s
    mass = RHO * length * width * ref.draft * s
    inertia = tuple(i * s**5 * RHO / 1000.0 for i in ref.inertia)
    return FloatType(name="pontoon", length=length, width=width, height=height, draft=ref.draft * s, mass=mass,
                     center_of_mass=tuple(c * s for c in ref.center_of_mass), inertia=inertia,
                     holes=corner_holes(length, width, inset=0.0075 * s, z=(ref.height - ref.draft) * s))


def hinged_array(n_rows: int = 10, n_cols: int = 10, *, hinge_stiffness: float = 5.0e6, hinge_bending: float = 2.0e7,
                 hinge_rotational: float = 1.0e5, fender_stiffness: float = 2.0e6, fender_damping: float = 2.0e4,
                 rope_stiffness: float = 2.0e6, gap: float = 1.0):
    """The hinged full-scale array definition (see the module docstring; stiffness in N/m, N m/rad)."""
    env = Environment(water_depth=WATER_DEPTH, rho=RHO, g=9.81, kinematic_viscosity=1.19e-6)
    arr = lattice_array(
        n_rows, n_cols, float_type=full_scale_pontoon(), gap=gap, straight_stiffness=rope_stiffness, mooring=False,
        environment=env, scale=1.0, connectors="hinged", fenders=True, name=f"hinged-{n_rows}x{n_cols}",
        hinge_properties=dict(translational_stiffness=hinge_stiffness, bending_stiffness=hinge_bending,
                              rotational_stiffness=hinge_rotational, translational_damping=0.02 * hinge_stiffness,
                              bending_damping=0.02 * hinge_bending, rotational_damping=0.02 * hinge_rotational),
        fender_properties=dict(stiffness=fender_stiffness, damping=fender_damping, max_penetration=0.25,
                               smoothing=2e-3, height=0.0))
    arr = arr.replace(panels=Panels(area=8.0, tilt_deg=12.0, height=1.0, shielding=0.5))
    return arr.replace(anchor_lines=tuple(AnchorLine(**ln) for ln in corner_anchor_lines(arr)))


def corner_anchor_lines(array, *, reach: float = 40.0, slack: float = 6.0, ea: float = 5.0e8, weight: float = 1.0e3):
    """Four corner catenaries (for :func:`fpvjax.model.anchored_mooring`): anchors ``reach`` [m] out along the
    array diagonal on the seabed, each line ``slack`` [m] longer than the anchor-fairlead chord; chain of
    submerged weight ``weight`` [N/m] and axial stiffness ``ea`` [N]."""
    n = array.n_floats
    names = [f.name for f in array.floats]
    first, last = names[0], names[-1]
    n_cols = sum(1 for f in array.floats if abs(f.x - array.floats[0].x) < 1e-9)
    corners = [f"{first}.sw", f"{names[n_cols - 1]}.nw", f"{last}.ne", f"{names[n - n_cols]}.se"]
    lines = []
    for j, ref in enumerate(corners):
        fx, fy, fz = array.hole_global_position(ref)
        norm = math.hypot(fx, fy)
        anchor = (fx + reach * fx / norm, fy + reach * fy / norm, -array.environment.water_depth)
        chord = math.dist((fx, fy, fz), anchor)
        lines.append({"name": f"anchor{j + 1}", "fairlead": ref, "anchor": anchor, "length": chord + slack,
                      "ea": ea, "weight": weight})
    return lines


def hinged_cases() -> list[LoadCase]:
    """Full-scale load cases of the example (SI, scale 1): an operational sea and a storm, wind and current
    each with its own heading."""
    return [
        LoadCase("FPV-OPER", "irregular", wave_height=1.0, wave_period=5.0, heading_deg=0.0, duration=600.0,
                 wind_speed=10.0, wind_heading_deg=15.0, wind_spectrum="npd", current_speed=0.3, current_heading_deg=30.0),
        LoadCase("FPV-STORM", "irregular", wave_height=2.0, wave_period=6.5, heading_deg=0.0, duration=1200.0,
                 wind_speed=22.0, wind_heading_deg=15.0, wind_spectrum="npd", current_speed=0.6, current_heading_deg=30.0),
    ]
