r"""Pressure integrals over the instantaneous wetted surface of box floats (pure JAX).

A float is a box :math:`L \times W \times H` (length along its x, width along y, height), its frame's
origin at the waterplane centre at rest, keel at :math:`z = -d` (draft), deck at :math:`H - d`.
Its six faces are cut into straight *lines* (Gauss-Legendre stations across the face, each line
running along the face): along x on the keel and the deck, up the height on the four walls.  Placed
with the float's full rotation :math:`R = R_z R_y R_x` (:mod:`._kinematics`), each line is wet
where it lies below the incident surface,

.. math::
    g(s) = z(s) - \eta(x(s), y(s), t) < 0, \qquad s \in [0, 1];

the crossing is found from the end values by linear interpolation and one regula-falsi step with
:math:`\eta` at the estimate (exact for a flat surface, whatever the rotation), and the pressure

.. math::
    p = -\rho g z + p_d(x, y, z, t)

(:mod:`._nonlinear_wave`, with its stretching above :math:`z = 0`) is integrated over the wet part
by ``n_along`` Gauss-Legendre points.  Per float,

.. math::
    \mathbf F = -\int_{S_w(t)} p\,\mathbf n\,dS - m g\,\mathbf e_z, \qquad
    \mathbf M = -\int_{S_w(t)} p\,(\mathbf x - \mathbf o)\times\mathbf n\,dS + (R\,\mathbf r_G)\times(-m g\,\mathbf e_z),

about the float's reference point :math:`\mathbf o` (the generalised force of :mod:`._kinematics`).
An emerged keel, an overtopped deck or a float wholly out of (or under) the water is just a line
with an empty (or full) wet interval: the force is defined and finite (wholly out of the water it is
the weight alone).  In calm water the pressure is linear along each line and two points per line
integrate it exactly; the resolution across the faces is set by the convergence test in
``tests/test_nonlinear_waves.py`` (``DEFAULT_RESOLUTION``).  WEC-Sim's nonlinear buoyancy and
Froude-Krylov option (``nonlinearHydro``) integrates the same pressure over a triangulated mesh cut
at the instantaneous surface; a box needs no mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._kinematics import rotation_matrix
from ._nonlinear_field import along_heading


@dataclass(frozen=True)
class Resolution:
    """Gauss-Legendre points: across the length (``n_length``), across the width (``n_width``), along each line."""

    n_length: int = 8
    n_width: int = 4
    n_along: int = 2


#: The resolution the convergence test supports (tests/test_nonlinear_waves.py::test_quadrature_convergence).
DEFAULT_RESOLUTION = Resolution()


class BoxSurfaces(eqx.Module):
    """The faces of every float as lines, in each float's own frame.

    Attributes:
        start: (nb, nl, 3) line starts [m]; direction: (nb, nl, 3) line vectors (start to end) [m];
        normal: (nb, nl, 3) outward unit normals; width: (nb, nl) width each line stands for [m];
        face: static tuple (nl,) of face names (``keel``, ``deck``, ``wall``);
        node, weight: static Gauss-Legendre nodes on [0, 1] and weights along a line (n_along,);
        rest_position: (nb, 3) reference points at rest [m]; mass: (nb,) [kg]; com: (nb, 3) [m].
    """

    start: jnp.ndarray
    direction: jnp.ndarray
    normal: jnp.ndarray
    width: jnp.ndarray
    rest_position: jnp.ndarray
    mass: jnp.ndarray
    com: jnp.ndarray
    face: tuple = eqx.field(static=True)
    node: tuple = eqx.field(static=True)
    weight: tuple = eqx.field(static=True)


def _gauss(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _box_lines(length, width, height, draft, res: Resolution):
    zb, zt = -draft, height - draft
    ul, wl = _gauss(res.n_length)
    uw, ww = _gauss(res.n_width)
    xs, ys = (ul - 0.5) * length, (uw - 0.5) * width
    start, direction, normal, span, face = [], [], [], [], []

    def add(s, d, n, w, f):
        start.append(s), direction.append(d), normal.append(n), span.append(w), face.append(f)

    for z, nz, f in ((zb, -1.0, "keel"), (zt, 1.0, "deck")):
        for y, w in zip(ys, ww):
            add((-0.5 * length, y, z), (length, 0.0, 0.0), (0.0, 0.0, nz), w * width, f)
    for sx in (1.0, -1.0):
        for y, w in zip(ys, ww):
            add((0.5 * sx * length, y, zb), (0.0, 0.0, height), (sx, 0.0, 0.0), w * width, "wall")
    for sy in (1.0, -1.0):
        for x, w in zip(xs, wl):
            add((x, 0.5 * sy * width, zb), (0.0, 0.0, height), (0.0, sy, 0.0), w * length, "wall")
    return np.array(start), np.array(direction), np.array(normal), np.array(span), tuple(face)


def box_surfaces(array, resolution: Resolution = DEFAULT_RESOLUTION) -> BoxSurfaces:
    """The :class:`BoxSurfaces` of every float of ``array`` (host side, from the float types' dimensions)."""
    parts = []
    for i in range(array.n_floats):
        t = array.type_of(i)
        if not (t.length > 0 and t.width > 0 and t.height > t.draft > 0):
            raise ValueError(f"float {array.float_names[i]}: the nonlinear wave loads need a box with length, width > 0 "
                             f"and height > draft > 0 (got L={t.length}, W={t.width}, H={t.height}, d={t.draft}). "
                             "Suggested solution: fix the float type, or use wave_loads='linear'.")
        parts.append(_box_lines(t.length, t.width, t.height, t.draft, resolution))
    node, weight = _gauss(resolution.n_along)
    def f64(x):
        return jnp.asarray(np.asarray(x, dtype=float))
    return BoxSurfaces(
        start=f64([p[0] for p in parts]), direction=f64([p[1] for p in parts]), normal=f64([p[2] for p in parts]),
        width=f64([p[3] for p in parts]), rest_position=f64([[f.x, f.y, 0.0] for f in array.floats]),
        mass=f64([array.type_of(i).mass for i in range(array.n_floats)]),
        com=f64([array.type_of(i).center_of_mass for i in range(array.n_floats)]),
        face=parts[0][4], node=tuple(float(x) for x in node), weight=tuple(float(x) for x in weight))


def _safe_ratio(num, den):
    ok = jnp.abs(den) > 0.0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def incident_near(wave, t, origin):
    """The incident field at time t near the floats' reference points ``origin`` (nb, 3), or None (calm water)."""
    return None if wave is None else wave.near(t, origin)


def _along(field, x):
    """Coordinate along the wave's heading of points or vectors x (..., 3) (the field depends on it and z only)."""
    return along_heading(field.wave.direction, x)


def _wet_part(field, xi0, dxi, z0, dz, refine=None):
    """Wet part (a, b) of lines (xi0 + s dxi, z0 + s dz), s in [0, 1], in the (heading, vertical) plane
    (:func:`wet_interval`); xi0 and dxi are unused in calm water (``field`` None)."""
    def gap(s):
        z = z0 + s * dz
        return z if field is None else z - field.elevation_xi(xi0 + s * dxi)

    g0, g1 = gap(0.0), gap(1.0)
    s = jnp.clip(_safe_ratio(g0, g0 - g1), 0.0, 1.0)
    if field is not None:  # one regula-falsi step with the surface at the estimate (a flat surface needs none)
        sel = slice(None) if refine is None else refine
        sr, g0r, g1r = s[..., sel], g0[..., sel], g1[..., sel]
        zm = z0[..., sel] + sr * dz[..., sel]
        gm = zm - field.elevation_xi(xi0[..., sel] + sr * dxi[..., sel])
        same = (gm > 0) == (g0r > 0)
        upper = sr + (1.0 - sr) * _safe_ratio(gm, gm - g1r)
        lower = sr * _safe_ratio(g0r, g0r - gm)
        s = s.at[..., sel].set(jnp.clip(jnp.where(same, upper, lower), 0.0, 1.0))
    wet0, wet1 = g0 <= 0.0, g1 <= 0.0
    a = jnp.where(wet0, 0.0, jnp.where(wet1, s, 1.0))
    b = jnp.where(wet0, jnp.where(wet1, 1.0, s), 1.0)
    return a, b


def wet_interval(field, start, direction, refine=None):
    r"""Wet part :math:`[a, b] \subset [0, 1]` of lines ``start + s direction`` (global, (nb, nl, 3)) -> (a, b), each (nb, nl).

    ``field``: the incident field near the floats (``IncidentWave.near``), None for calm water.
    ``refine``: static slice of the lines that get the regula-falsi step (default all): the long keel and
    deck lines; along a wall, whose horizontal extent is its height times the tilt, the surface is linear
    to well below the quadrature error and the interpolated crossing is already exact for it.
    """
    if field is None:
        return _wet_part(None, None, None, start[..., 2], direction[..., 2], refine)
    return _wet_part(field, _along(field, start), _along(field, direction), start[..., 2], direction[..., 2], refine)


def _cross(a, b):
    """a x b over the last axis (written out: cheaper than jnp.cross on CPU for these small batches)."""
    return jnp.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                      a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def placed_lines(surfaces: BoxSurfaces, q):
    """Global line starts, vectors, normals (nb, nl, 3) of every float at coordinates q (nb, 6); reference points (nb, 3)
    and rotations (nb, 3, 3)."""
    rot = rotation_matrix(q[:, 3:])
    origin = surfaces.rest_position + q[:, :3]
    def place(x):
        return jnp.einsum("bij,blj->bli", rot, x)
    return origin[:, None, :] + place(surfaces.start), place(surfaces.direction), place(surfaces.normal), origin, rot


def _long_lines(surfaces: BoxSurfaces):
    """The keel and deck lines (listed first), as a static slice."""
    return slice(0, sum(f != "wall" for f in surfaces.face))


def wet_points(surfaces: BoxSurfaces, q, wave, t):
    """Quadrature points (nb, nl, na, 3), area weights (nb, nl, na) [m^2], normals (nb, nl, 3), reference points, rotations."""
    return wet_points_and_field(surfaces, q, wave, t)[:5]


def wet_points_and_field(surfaces: BoxSurfaces, q, wave, t):
    """:func:`wet_points` and the incident field near the floats (None in calm water) that cut them."""
    start, direction, normal, origin, rot = placed_lines(surfaces, q)
    field = incident_near(wave, t, origin)
    a, b = wet_interval(field, start, direction, _long_lines(surfaces))
    node, weight = jnp.asarray(surfaces.node), jnp.asarray(surfaces.weight)
    s = a[..., None] + (b - a)[..., None] * node
    points = start[..., None, :] + s[..., None] * direction[..., None, :]
    length = jnp.sqrt(jnp.sum(surfaces.direction**2, axis=-1))
    area = (surfaces.width * length * (b - a))[..., None] * weight
    return points, area, normal, origin, rot, field


def pressure_loads(surfaces: BoxSurfaces, q, wave, t, rho, g):
    """Generalised force (nb, 6) of pressure and weight on every float at coordinates q (nb, 6) (module doc).

    ``wave`` is an :class:`~fpvjax.model._nonlinear_wave.IncidentWave` or None (calm water).  Computed in
    scalars per point: the field needs only each point's height and its coordinate along the heading (two
    rows of the rotation applied to the lines), and force and moment are summed in the float's frame
    (the normals and the lines' moment arms are fixed there), then rotated once.
    """
    rot = rotation_matrix(q[:, 3:])
    origin = surfaces.rest_position + q[:, :3]
    start, direction = surfaces.start, surfaces.direction

    def row(r, x):  # r (nb, 3) applied to the lines' local vectors x (nb, nl, 3)
        return jnp.sum(r[:, None, :] * x, axis=-1)

    z0, dz = origin[:, 2:] + row(rot[:, 2], start), row(rot[:, 2], direction)
    field = incident_near(wave, t, origin)
    if field is None:
        xi0 = dxi = None
    else:
        d = field.wave.direction
        u = d[0] * rot[:, 0] + d[1] * rot[:, 1]  # the heading in the float's frame
        xi0, dxi = _along(field, origin)[:, None] + row(u, start), row(u, direction)
    a, b = _wet_part(field, xi0, dxi, z0, dz, _long_lines(surfaces))
    node, weight = jnp.asarray(surfaces.node), jnp.asarray(surfaces.weight)
    s = a[..., None] + (b - a)[..., None] * node  # (nb, nl, na)
    z = z0[..., None] + s * dz[..., None]
    p = -z if field is None else field.pressure_xi(xi0[..., None] + s * dxi[..., None], z) - z  # p / (rho g) [m]
    length = jnp.sqrt(jnp.sum(direction**2, axis=-1))
    w = -(rho * g) * p * (surfaces.width * length * (b - a))[..., None] * weight  # -p dS per point [N]
    w_line, ws_line = jnp.sum(w, axis=-1), jnp.sum(w * s, axis=-1)  # (nb, nl)
    normal = surfaces.normal
    force = jnp.einsum("bl,blk->bk", w_line, normal)
    moment = jnp.einsum("bl,blk->bk", w_line, _cross(start, normal)) + jnp.einsum("bl,blk->bk", ws_line,
                                                                                 _cross(direction, normal))
    force, moment = jnp.einsum("bij,bj->bi", rot, force), jnp.einsum("bij,bj->bi", rot, moment)
    weight_force = surfaces.mass[:, None] * g * jnp.array([0.0, 0.0, -1.0])
    moment = moment + _cross(jnp.einsum("bij,bj->bi", rot, surfaces.com), weight_force)
    return jnp.concatenate([force + weight_force, moment], axis=-1)


def float_pressure_load(surfaces: BoxSurfaces, i, q, wave, t, rho, g):
    """Generalised force (6,) of pressure and weight on float ``i`` alone at coordinates q (6,)."""
    return pressure_loads(_one_float(surfaces, i), q[None], wave, t, rho, g)[0]


def _one_float(surfaces: BoxSurfaces, i):
    def sl(x):
        return x[i : i + 1]
    return BoxSurfaces(start=sl(surfaces.start), direction=sl(surfaces.direction), normal=sl(surfaces.normal),
                       width=sl(surfaces.width), rest_position=sl(surfaces.rest_position), mass=sl(surfaces.mass),
                       com=sl(surfaces.com), face=surfaces.face, node=surfaces.node, weight=surfaces.weight)


def hydrostatic_energy(surfaces: BoxSurfaces, i, q, rho, g):
    r"""Potential energy [J] of weight and calm-water buoyancy of float ``i``:
    :math:`m g z_G - \rho g\int_{V_w} z\,dV`, with :math:`\int_{V_w} z\,dV = \int_{S_w}\tfrac12 z^2 n_z\,dS`
    (divergence theorem; the waterplane, at z = 0, adds nothing), so that minus its gradient is the
    calm-water :func:`float_pressure_load` (translations; rotations where the angle rates are the
    angular velocity)."""
    one = _one_float(surfaces, i)
    points, area, normal, origin, rot = wet_points(one, q[None], None, 0.0)
    volume_moment = jnp.sum(0.5 * points[..., 2] ** 2 * area * normal[..., None, 2])
    z_com = origin[0, 2] + (rot[0] @ one.com[0])[2]
    return one.mass[0] * g * z_com - rho * g * volume_moment


def wetting(surfaces: BoxSurfaces, q, wave, t):
    """Wetted fractions per float (nb,) each: deck (overtopped), keel (1 = fully wet), whole surface."""
    face = np.array(surfaces.face)
    start, direction, _, origin, _ = placed_lines(surfaces, q)
    a, b = wet_interval(incident_near(wave, t, origin), start, direction)
    wet = (b - a) * surfaces.width

    def frac(m):
        m = jnp.asarray(m)
        return jnp.sum(jnp.where(m, wet, 0.0), axis=-1) / jnp.sum(jnp.where(m, surfaces.width, 0.0), axis=-1)

    return frac(face == "deck"), frac(face == "keel"), frac(np.ones(face.shape, bool))


def linear_froude_krylov(surfaces: BoxSurfaces, omega, wavenumber, direction, water_depth, rho, g):
    r"""Froude-Krylov force per unit complex amplitude on the mean wetted surface (linear theory), (nc, nb, 6) complex.

    :math:`X_c = -\rho g \int_{S_0} \frac{\cosh k_c(z+h)}{\cosh k_c h} e^{-i k_c \xi}\,\mathbf n\,dS` (and its moment),
    with the same quadrature as the nonlinear load, so that the nonlinear load minus its linearisation
    vanishes to first order exactly.  Host side (numpy) inputs, JAX arithmetic.
    """
    nb = surfaces.start.shape[0]
    k = np.asarray(wavenumber, dtype=float)
    h = float(water_depth)
    points, area, normal, origin, _ = (np.asarray(x) for x in wet_points(surfaces, jnp.zeros((nb, 6)), None, 0.0))
    xi = points[..., :2] @ np.asarray(direction, dtype=float)  # (nb, nl, na)
    z = points[..., 2][..., None]
    f = (np.exp(k * z) + np.exp(-k * (z + 2 * h))) / (1.0 + np.exp(-2 * k * h))
    pc = f * np.exp(-1j * k * xi[..., None]) * area[..., None]  # (nb, nl, na, nc)
    force = -(rho * g) * np.einsum("blac,bld->cbd", pc, normal)
    lever = points - origin[:, None, None, :]
    moment = -(rho * g) * np.einsum("blac,blad->cbd", pc, np.cross(lever, normal[:, :, None, :]))
    return np.concatenate([force, moment], axis=-1)
