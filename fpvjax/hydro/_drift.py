r"""Mean (second-order) wave drift loads on each float of an array (host side only).

Everything is per unit wave amplitude squared (load = value x a^2), computed from the
first-order flow of the free-floating floats, whose motions are the coupled RAO
:math:`X = F_{exc} / (-\omega^2 (M + A) + i\omega B + C)` (fpvjax's e^{+i omega t};
conjugated into capytaine's e^{-i omega t} for the post-processing).  Time averages use
:math:`\overline{\Re(A e^{-i\omega t})\Re(B e^{-i\omega t})} = \tfrac12\Re(AB^*)`.
Surge and sway are the mean force [N/m^2], yaw the mean moment [N m/m^2] about the
float's waterplane centre in its *mean* position :math:`\mathbf r_0`
(:math:`\sum_i [M_{z,i} + x_{0,i}F_{y,i} - y_{0,i}F_{x,i}]` is the moment about the origin).

Per float, two methods (``method``):

``"control_surface"`` (default): conservation of mean momentum in the fluid between the
float and a fixed box :math:`S_C` around it that no other float enters (Ferreira & Lee
1994; WAMIT's control-surface option), :math:`\mathbf n` out of the box:

.. math::
    \bar{\mathbf F} = \iint_{S_C}\Big[\tfrac14\rho|\mathbf v|^2\mathbf n
        - \tfrac12\rho\,\Re\big(\mathbf v\,(\mathbf v\cdot\mathbf n)^*\big)\Big]dS
        - \tfrac14\rho g\oint_{S_C\cap\{z=0\}}|\eta|^2\,\mathbf n\,dl ,

and the same with lever :math:`(\mathbf x - \mathbf r_0)\times` for yaw;
:math:`\mathbf v, \eta` are the total first-order velocity and elevation (incident +
diffracted + radiated by all floats).  The undisturbed wave alone has no net flux through a
closed surface, so its self-product is removed point by point.  The box stands
``clearance`` off the hull's bounding box (default: half the gap to the nearest other float,
at most a quarter of the float's smaller plan side; 8.35 mm in the reference array) down
to ``clearance`` below the keel, and each face is integrated by a tensor Gauss-Legendre rule
with nodes at most min(clearance / 2, lambda / 8) apart.  It needs no velocity on the hull,
so it is free of the singular edge flow of a box pontoon; against the far field it agrees
within 1 % at T = 0.18-0.25 s (``tests/test_drift.py``).

``"pressure"``: Pinkster's (1980, ch. 2; Faltinsen 1990, sec. 5.4) integration of the
second-order pressure on the mean wetted hull, :math:`\mathbf n` out of the hull:

.. math::
    \bar{\mathbf F} = -\tfrac12\rho g\oint_{wl}\overline{\zeta_r^2}\,\mathbf n\,dl
    + \iint_{S_0}\tfrac12\rho\,\overline{|\nabla\Phi|^2}\,\mathbf n\,dS
    + \rho\iint_{S_0}\overline{(\mathbf X\cdot\nabla)\Phi_t}\,\mathbf n\,dS
    + \overline{\boldsymbol\alpha\times m\ddot{\mathbf x}_G}

(term V, the second-order potential, has zero mean); :math:`\zeta_r = \eta - X_3` on the
float's own waterline, :math:`X_3 = \xi_3 + \xi_4 (y-y_0) - \xi_5 (x-x_0)`,
:math:`\mathbf X = \boldsymbol\xi + \boldsymbol\alpha\times(\mathbf x-\mathbf r_0)`,
:math:`m\ddot{\mathbf x}_G` = rows 0-2 of the float's inertia matrix times its acceleration.
Sign check: a fixed wall in a standing wave gets :math:`\rho g a^2 - \tfrac12\rho g a^2`
per unit width.  The yaw moment adds :math:`\overline{\boldsymbol\alpha\times\mathbf M_O +
\boldsymbol\xi\times m\ddot{\mathbf x}_G}` (:math:`\mathbf M_O` the first-order pressure
moment about the moving reference point: inertia rows 3-5 times the acceleration less the
gravity moment) and assumes the centres of mass and buoyancy on the vertical through the
reference point.  Velocities are taken on the panel centres (principal value plus the
panel's own jump :math:`\tfrac12\sigma\mathbf n`), the elevation at the waterline-edge
midpoints moved ``waterline_offset`` edge lengths into the fluid (the potential is
continuous there; about 0.35 % per 1 % of an edge).  The hull is taken wall-sided at the
waterline.  With constant panels this converges slowly on sharp-edged hulls (singular edge
velocity), and on a float that rides the waves its O(rho g a^2 B) terms cancel to a small
remainder: against the far field it is 8-29 % high on the held pontoon (2-4 mm panels,
T = 0.5-0.2 s), 80 % (T = 0.2 s) and 240 % (T = 0.25 s) high on the free one (6 mm),
yet within 1-7 % on a floating hemisphere at kR = 0.9-1.5.  It is kept as a cross-check,
not as the default.

Whole array: capytaine's Kochin-function (Maruo-Newman far-field) formula
:func:`capytaine.post_pro.mean_drift_force.far_field_mean_drift_force`, whose diagonal
``wave_direction_k == wave_direction_l`` is the unidirectional mean drift (real), per unit
amplitude squared (capytaine leaves the amplitude out), yaw about the origin (0, 0).  In
finite depth capytaine 3.0.0's formula is low by tanh(kh) (linear term) and tanh(kh)^2
(quadratic term): it fails the optical theorem by that factor, and the control surface,
exact there, disagrees by 25 % at kh = 0.66.  The Kochin functions are therefore scaled by
1 / tanh(kh) before the call (the finite-depth far field of the Green function carries
k / (h (k^2 - nu^2) + nu) and the depth-integrated flux 2n; their product is 1 / tanh kh).
In the tank (h = 2.245 m) finite depth is used only where kh < pi, i.e. T > 1.7 s,
where the drift of the floats is negligible anyway (below 1e-8 of 1/2 rho g a^2 B).
"""

from __future__ import annotations

import numpy as np

from .._text import plain_text

_CPT_DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")
_PER_WAVELENGTH = 8.0  # control-box quadrature: Gauss-Legendre nodes per wavelength (at least)
_CHUNK = 1_500_000  # Green-function entries per evaluation block (memory bound)


def free_floating_rao(omegas, added_mass, radiation_damping, excitation, inertia, stiffness):
    r"""Motion RAO :math:`X = [-\omega^2 (M + A) + i\omega B + C]^{-1} F_{exc}` (e^{+i omega t}).

    Args:
        omegas: (nw,) [rad/s], > 0.
        added_mass, radiation_damping: (nw, n, n).
        excitation: (nw, nh, n) complex per unit wave amplitude [N/m, N m/m].
        inertia, stiffness: (n, n).

    Returns:
        (nw, nh, n) complex [m/m, rad/m].
    """
    w = np.asarray(omegas, dtype=float)[:, None, None]
    z = -(w**2) * (inertia[None] + added_mass) + 1j * w * radiation_damping + stiffness[None]
    return np.linalg.solve(z[:, None], np.asarray(excitation)[..., None])[..., 0]


def _dof_index(body_names, dof_name):
    body, _, dof = dof_name.partition("__")
    if not dof:  # a single FloatingBody: no prefix
        body, dof = body_names[0], dof_name
    return 6 * body_names.index(body) + _CPT_DOFS.index(dof)


def _sort_results(results, names, omegas, headings):
    """Index the results: ``rad[iw][j]`` (global dof j), ``dif[iw][ih]``; omega = inf dropped."""
    import capytaine as cpt

    n = 6 * len(names)
    rad = [[None] * n for _ in omegas]
    dif = [[None] * len(headings) for _ in omegas]
    body = None
    for res in results:
        w = float(res.problem.omega)
        iw = int(np.argmin(np.abs(omegas - w))) if np.isfinite(w) else -1
        if iw < 0 or not np.isclose(omegas[iw], w, rtol=1e-9):
            continue
        if res.sources is None:
            raise ValueError("capytaine results carry no source distribution. Suggested solution: solve with keep_details=True (indirect method).")
        if body is None:
            body = res.body
        elif res.body is not body:
            raise ValueError("All results must be solved on one body (the Multibody of every float). Suggested solution: solve_bodies(..., interaction=True).")
        if isinstance(res.problem, cpt.RadiationProblem):
            rad[iw][_dof_index(names, res.problem.radiating_dof)] = res
        else:
            dh = np.abs(np.angle(np.exp(1j * (headings - float(res.problem.wave_direction)))))
            if dh.min() < 1e-9:
                dif[iw][int(np.argmin(dh))] = res
    missing = [iw for iw in range(len(omegas)) if any(r is None for r in rad[iw] + dif[iw])]
    if missing:
        raise ValueError(
            f"No complete set of radiation and diffraction results at omega = {plain_text(np.asarray(omegas)[missing])} rad/s. "
            "Suggested solution: pass every result of solve_bodies(..., keep_details=True)."
        )
    return body, rad, dif


def _waterline(mesh, tol=1e-7):
    """Waterline edges of a mesh: midpoints (ne, 3), lengths (ne,), face normals (ne, 3)."""
    verts, on_wl = mesh.vertices, np.abs(mesh.vertices[:, 2]) < tol
    mids, lengths, normals = [], [], []
    for f, face in enumerate(mesh.faces):
        idx = list(dict.fromkeys(int(v) for v in face if on_wl[v]))
        if len(idx) == 2:
            a, b = verts[idx[0]], verts[idx[1]]
            mids.append(0.5 * (a + b))
            lengths.append(np.linalg.norm(b - a))
            normals.append(mesh.faces_normals[f])
    if not mids:
        raise ValueError(f"Mesh {mesh.name!r} has no waterline edges at z = 0. Suggested solution: mesh the hull up to the still-water level.")
    return np.array(mids), np.array(lengths), np.array(normals)


class _Flow:
    """Total first-order flow at one frequency, all headings (capytaine's convention)."""

    def __init__(self, solver, full_mesh, rad, dif, omega, xc):
        self.green, self.full, self.dif, self.omega, self.g = solver.engine.green_function, full_mesh, dif, omega, dif[0].g
        self.gf = dict(free_surface=0.0, water_depth=dif[0].water_depth, wavenumber=dif[0].wavenumber)
        # Sources of the scattered flow of each heading: diffraction + sum_j X_j radiation_j.
        self.sigma = np.stack([d.sources for d in dif], 1) + np.stack([r.sources for r in rad], 1) @ xc.T

    def scattered(self, points):
        """Scattered elevation (nh, np) (eta = i omega phi / g, for z = 0) and velocity (nh, np, 3)
        (principal value on the hull's own panel centres: add the jump 1/2 sigma n there)."""
        phi = np.empty((len(points), self.sigma.shape[1]), dtype=complex)
        v = np.empty((len(points), 3, self.sigma.shape[1]), dtype=complex)
        step = max(1, _CHUNK // self.full.nb_faces)
        for s in (slice(i, i + step) for i in range(0, len(points), step)):
            gs, gk = self.green.evaluate(points[s], self.full, **self.gf, early_dot_product=False, diagonal_term_in_double_layer=False)
            phi[s] = gs @ self.sigma
            v[s] = (gk.reshape(-1, gk.shape[-1]) @ self.sigma).reshape(3, len(phi[s]), -1).transpose(1, 0, 2)
        return (1j * self.omega / self.g) * phi.T, v.transpose(2, 0, 1)

    def incident(self, points):
        """Incident elevation at (x, y, 0) (nh, np) and velocity (nh, np, 3)."""
        from capytaine.bem.airy_waves import airy_waves_potential, airy_waves_velocity

        surf = np.column_stack([points[:, :2], np.zeros(len(points))])
        eta = np.stack([(1j * self.omega / self.g) * airy_waves_potential(surf, d.problem) for d in self.dif])
        return eta, np.stack([airy_waves_velocity(points, d.problem) for d in self.dif])


def _flux(v, n, rho):
    """Mean momentum flux out of the box, (..., np, 3): rho/4 |v|^2 n - rho/2 Re(v (v.n)^*)."""
    vn = np.sum(v * n, axis=-1, keepdims=True)
    return 0.25 * rho * np.sum(np.abs(v) ** 2, axis=-1, keepdims=True) * n - 0.5 * rho * np.real(v * np.conj(vn))


def _gauss(a0, a1, n):
    """Gauss-Legendre nodes and weights of order n on [a0, a1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (a0 + a1) + 0.5 * (a1 - a0) * x, 0.5 * (a1 - a0) * w


def _grid(a0, a1, na, b0, b1, nb):
    """Tensor Gauss-Legendre nodes (na*nb, 2) and weights (na*nb,) on [a0, a1] x [b0, b1]."""
    (a, wa), (b, wb) = _gauss(a0, a1, na), _gauss(b0, b1, nb)
    aa, bb = np.meshgrid(a, b, indexing="ij")
    return np.column_stack([aa.ravel(), bb.ravel()]), np.outer(wa, wb).ravel()


def _box(bodies, i, clearance, max_spacing):
    """Control box around float ``i`` (open at z = 0) as Gauss-Legendre nodes per face.

    Returns nodes (np, 3), outward normals (np, 3), weights [m^2] (np,) and the waterline
    (nodes (ne, 3), weights [m] (ne,), normals (ne, 3)).
    """
    verts = [b.mesh.vertices for b in bodies]
    lo, hi = verts[i].min(0), verts[i].max(0)
    # plan separation of the bounding boxes: a box grown by less than it holds no other float
    gaps = [np.max(np.maximum(lo[:2] - v[:, :2].max(0), v[:, :2].min(0) - hi[:2])) for j, v in enumerate(verts) if j != i]
    c = min([0.25 * min(hi[:2] - lo[:2])] + [0.5 * gp for gp in gaps]) if clearance is None else float(clearance)
    if not 0.0 < c < min(gaps, default=np.inf):
        raise ValueError(
            f"No control box around {bodies[i].name!r} with clearance {c:.4g} m: it must be > 0 and below the gap "
            f"to the nearest other float ({min(gaps, default=np.inf):.4g} m). Suggested solution: pass a smaller "
            "clearance, or method='pressure' for floats whose bounding boxes overlap."
        )
    (x0, y0), (x1, y1), zb = lo[:2] - c, hi[:2] + c, lo[2] - c
    h = min(0.5 * c, max_spacing)
    nx, ny, nz = (max(2, int(np.ceil(ext / h))) for ext in (x1 - x0, y1 - y0, -zb))
    bottom, wb = _grid(x0, x1, nx, y0, y1, ny)
    pts, nrm, area = [np.column_stack([bottom, np.full(len(bottom), zb)])], [np.tile([0.0, 0.0, -1.0], (len(wb), 1))], [wb]
    wl_pts, wl_len, wl_nrm = [], [], []
    for axis, at, sign in ((0, x0, -1.0), (0, x1, 1.0), (1, y0, -1.0), (1, y1, 1.0)):
        t0, t1, nt = (y0, y1, ny) if axis == 0 else (x0, x1, nx)
        n = np.zeros(3)
        n[axis] = sign
        side, ws = _grid(t0, t1, nt, zb, 0.0, nz)  # (along the side, z)
        p = np.zeros((len(ws), 3))
        p[:, axis], p[:, 1 - axis], p[:, 2] = at, side[:, 0], side[:, 1]
        pts, nrm, area = pts + [p], nrm + [np.tile(n, (len(ws), 1))], area + [ws]
        t, wt = _gauss(t0, t1, nt)  # the side's waterline, z = 0
        q = np.zeros((nt, 3))
        q[:, axis], q[:, 1 - axis] = at, t
        wl_pts, wl_len, wl_nrm = wl_pts + [q], wl_len + [wt], wl_nrm + [np.tile(n, (nt, 1))]
    cat = np.concatenate
    return cat(pts), cat(nrm), cat(area), (cat(wl_pts), cat(wl_len), cat(wl_nrm))


def _control_surface_drift(flow, bodies, boxes, rho):
    out = np.zeros((len(flow.dif), len(bodies), 3))
    for i, (b, box) in enumerate(zip(bodies, boxes)):
        r0 = np.asarray(b.rotation_center, dtype=float)
        p, n, a, (wp, wl_len, wn) = box
        (_, v_s), (_, v_i) = flow.scattered(p), flow.incident(p)
        (e_s, _), (e_i, _) = flow.scattered(wp), flow.incident(wp)
        f = (_flux(v_s + v_i, n, rho) - _flux(v_i, n, rho)) * a[:, None]  # incident self-flux removed
        e2 = (np.abs(e_s + e_i) ** 2 - np.abs(e_i) ** 2) * wl_len
        fw = -0.25 * rho * flow.g * e2[..., None] * wn
        out[:, i, :2] = f[..., :2].sum(1) + fw[..., :2].sum(1)
        out[:, i, 2] = np.cross(p - r0, f)[..., 2].sum(1) + np.cross(wp - r0, fw)[..., 2].sum(1)
    return out


def _pressure_drift(flow, body, bodies, xc, inertia, rho, waterline_offset):
    hull, g, w = body.mesh, flow.g, flow.omega
    masks = getattr(body, "body_masks", None) or [np.ones(hull.nb_faces, dtype=bool)]
    nf = hull.nb_faces
    vel = flow.scattered(hull.faces_centers)[1] + flow.incident(hull.faces_centers)[1]
    vel += 0.5 * flow.sigma[:nf].T[:, :, None] * hull.faces_normals  # the panel's own jump, fluid side
    out = np.zeros((xc.shape[0], len(bodies), 3))
    for i, b in enumerate(bodies):
        r0 = np.asarray(b.rotation_center, dtype=float)
        blk = slice(6 * i, 6 * i + 6)
        xi, al = xc[:, 6 * i : 6 * i + 3], xc[:, 6 * i + 3 : 6 * i + 6]
        mi = inertia[blk, blk]
        m, s_g = mi[0, 0], np.array([mi[5, 1], mi[3, 2], mi[4, 0]]) / mi[0, 0]  # m S(s_G) block
        c, n, a = (hull.faces_centers[masks[i]], hull.faces_normals[masks[i]], hull.faces_areas[masks[i]])
        nvec = np.column_stack([n[:, :2], np.cross(c - r0, n)[:, 2]]) * a[:, None]  # surge, sway, yaw
        v = vel[:, masks[i]]
        disp = xi[:, None] + np.cross(al[:, None], c - r0)
        hull_p = 0.25 * rho * np.sum(np.abs(v) ** 2, -1) + 0.5 * rho * np.real(np.sum(disp * np.conj(-1j * w * v), -1))
        wp, ln, wn = _waterline(b.mesh)
        pts = wp + waterline_offset * ln[:, None] * wn * np.array([1.0, 1.0, 0.0])
        zr = flow.scattered(pts)[0] + flow.incident(pts)[0] - (xi[:, 2:3] + al[:, 0:1] * (wp[:, 1] - r0[1]) - al[:, 1:2] * (wp[:, 0] - r0[0]))
        wvec = np.column_stack([wn[:, :2], np.cross(wp - r0, wn)[:, 2]]) * ln[:, None]
        acc = -(w**2) * xc[:, blk]
        f1 = acc @ mi[:3].T  # m xdd_G
        m1 = acc @ mi[3:].T - np.cross(np.cross(al, s_g), [0.0, 0.0, -m * g])  # pressure moment about O
        mc = lambda a, b: 0.5 * np.real(np.cross(a, np.conj(b)))  # noqa: E731  mean of a x b
        rot = np.column_stack([mc(al, f1)[:, :2], (mc(al, m1) + mc(xi, f1))[:, 2]])
        out[:, i] = hull_p @ nvec - 0.25 * rho * g * np.abs(zr) ** 2 @ wvec + rot
    return out


def _kochin(results, theta):
    """Kochin functions (n, ntheta) of results at one frequency, in one product."""
    import copy

    from capytaine.post_pro.kochin import compute_kochin

    stacked = copy.copy(results[0])  # same body, frequency and depth; all sources at once
    stacked.sources = np.stack([r.sources for r in results], 1)
    return compute_kochin(stacked, theta).T


def _far_field(rad, dif, omega, headings, xc, n_theta):
    """Far-field total drift (nh, 3) about the origin (capytaine's formula, diagonal)."""
    import xarray as xr
    from capytaine.post_pro.mean_drift_force import far_field_mean_drift_force

    theta = 2 * np.pi / n_theta * np.arange(-2, n_theta + 3)  # beyond [0, 2 pi] on both sides
    ref = dif[0]
    kh = float(ref.wavenumber) * float(ref.water_depth)
    # capytaine 3.0.0's finite-depth formula is low by tanh(kh), tanh(kh)^2 in its linear
    # and quadratic terms: H / tanh(kh) corrects both (module docstring).
    scale = 1.0 / np.tanh(kh) if np.isfinite(kh) else 1.0
    k_rad, k_dif = scale * _kochin(rad, theta), scale * _kochin(dif, theta)
    k_motion = xc @ k_rad  # (nh, ntheta): sum_j X_j H_j, passed as one "dof" of unit motion
    out = np.zeros((len(dif), 3))
    for ih, beta in enumerate(np.asarray(headings, dtype=float)):  # the diagonal only: one heading per call
        coords = dict(omega=[omega], wave_direction=[beta], radiating_dof=["motion"])
        ds = xr.Dataset(
            {
                "kochin_radiation": (("omega", "radiating_dof", "theta"), k_motion[None, ih : ih + 1]),
                "kochin_diffraction": (("omega", "wave_direction", "theta"), k_dif[None, ih : ih + 1]),
                "wavenumber": (("omega",), [float(ref.wavenumber)]),
            },
            coords=dict(coords, theta=theta, water_depth=float(ref.water_depth), rho=float(ref.rho), g=float(ref.g)),
        )
        rao = xr.DataArray(np.ones((1, 1, 1), dtype=complex), dims=("omega", "wave_direction", "radiating_dof"), coords=coords)
        ff = far_field_mean_drift_force(rao, ds)
        out[ih] = [np.real(ff[f"drift_force_{c}"].values[0, 0, 0]) for c in ("surge", "sway", "yaw")]
    return out


def per_body_mean_drift(
    results,
    bodies,
    omegas,
    headings,
    *,
    added_mass,
    radiation_damping,
    froude_krylov,
    diffraction,
    inertia,
    stiffness,
    rho: float,
    g: float,
    water_depth: float,
    method: str = "control_surface",
    clearance: float | None = None,
    waterline_offset: float = 0.01,
    n_theta: int = 360,
):
    r"""Mean wave drift on each float (near the float) and on the whole array (far field).

    Args:
        results: capytaine results solved with ``keep_details=True`` on the Multibody of
            ``bodies`` (or on the single body); problems at omega = inf are ignored.
        bodies: capytaine ``FloatingBody`` of each float, rigid DOFs about its waterplane centre.
        omegas: (nw,) [rad/s]; headings: (nh,) [rad].
        added_mass, radiation_damping: (nw, 6nb, 6nb); froude_krylov, diffraction:
            (nw, nh, 6nb) complex per unit wave amplitude, fpvjax's e^{+i omega t} convention.
        inertia, stiffness: (6nb, 6nb) about each float's waterplane centre.
        rho [kg/m^3], g [m/s^2]; water_depth [m] (each result carries the depth it was
            solved at, see :func:`fpvjax.hydro._bem.depth_for`, and that one is used).
        method: ``"control_surface"`` or ``"pressure"`` (see the module docstring).
        clearance: [m] control box to hull distance (None: automatic).
        waterline_offset: distance of the relative-elevation points off the hull, in
            waterline-edge lengths (``"pressure"``).
        n_theta: Kochin-function samples over a full turn (far field).

    Returns:
        ``drift`` (nw, nh, nb, 3) and ``drift_total`` (nw, nh, 3): mean surge, sway force
        [N/m^2] and yaw moment [N m/m^2] per unit wave amplitude squared; per float about
        its mean waterplane centre, for the array about the origin.
    """
    import capytaine as cpt

    del water_depth
    if method not in ("control_surface", "pressure"):
        raise ValueError(f"method = {method!r}: use 'control_surface' or 'pressure'.")
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    headings = np.atleast_1d(np.asarray(headings, dtype=float))
    if np.any(omegas <= 0) or not np.all(np.isfinite(omegas)):
        raise ValueError("omegas must be finite and > 0 rad/s: the free-floating surge, sway and yaw RAO is undefined at omega = 0.")
    n = 6 * len(bodies)
    if np.shape(added_mass) != (omegas.size, n, n) or np.shape(diffraction) != (omegas.size, headings.size, n):
        raise ValueError(
            f"Coefficient shapes {np.shape(added_mass)}, {np.shape(diffraction)} do not match {omegas.size} "
            f"frequencies, {headings.size} headings and {len(bodies)} floats."
        )
    body, rad, dif = _sort_results(results, [b.name for b in bodies], omegas, headings)
    exc = np.asarray(froude_krylov) + np.asarray(diffraction)
    xc = np.conj(free_floating_rao(omegas, added_mass, radiation_damping, exc, inertia, stiffness))
    solver = cpt.BEMSolver()
    drift = np.zeros((omegas.size, headings.size, len(bodies), 3))
    total = np.zeros((omegas.size, headings.size, 3))
    full_mesh = body.mesh_including_lid.merged()  # once: capytaine recomputes a merged mesh's geometry
    lam = 2 * np.pi / max(float(r.wavenumber) for r in (dif[iw][0] for iw in range(omegas.size)))
    boxes = [_box(bodies, i, clearance, lam / _PER_WAVELENGTH) for i in range(len(bodies))] if method == "control_surface" else None
    for iw, w in enumerate(omegas):
        flow = _Flow(solver, full_mesh, rad[iw], dif[iw], w, xc[iw])
        if method == "control_surface":
            drift[iw] = _control_surface_drift(flow, bodies, boxes, rho)
        else:
            drift[iw] = _pressure_drift(flow, body, bodies, xc[iw], inertia, rho, waterline_offset)
        total[iw] = _far_field(rad[iw], dif[iw], w, headings, xc[iw], n_theta)
    return drift, total
