r"""Mean (second-order) wave drift loads on each float of an array (host side only).

Near field, per float: direct integration of the second-order pressure over the
float's mean wetted hull (Pinkster 1980, ch. 2; Faltinsen 1990, sec. 5.4).  With
:math:`\mathbf n` the hull normal pointing *out of the body into the fluid*, the
force :math:`\mathbf F = -\iint p\,\mathbf n\,dS`, overbars time averages and
:math:`\overline{\Re(A e^{-i\omega t})\Re(B e^{-i\omega t})} = \tfrac12\Re(AB^*)`:

.. math::
    \bar{\mathbf F} = \underbrace{-\tfrac12\rho g\oint_{wl}\overline{\zeta_r^2}\,\mathbf n\,dl}_{I}
    + \underbrace{\iint_{S_0}\tfrac12\rho\,\overline{|\nabla\Phi|^2}\,\mathbf n\,dS}_{II}
    + \underbrace{\rho\iint_{S_0}\overline{(\mathbf X\cdot\nabla)\Phi_t}\,\mathbf n\,dS}_{III}
    + \underbrace{\overline{\boldsymbol\alpha\times m\ddot{\mathbf x}_G}}_{IV}

(the fifth term, the second-order potential, has zero mean).  :math:`\zeta_r = \eta - X_3`
is the relative wave elevation on the float's own mean waterline, :math:`\eta` the total
first-order elevation (incident + diffracted + radiated by *every* float), :math:`X_3 =
\xi_3 + \xi_4 (y - y_0) - \xi_5 (x - x_0)`; :math:`\mathbf X = \boldsymbol\xi +
\boldsymbol\alpha\times(\mathbf x - \mathbf r_0)` the first-order displacement of a hull
point; :math:`m\ddot{\mathbf x}_G` the first-order force on the float (rows 0-2 of its
inertia matrix times its acceleration).  Sign check: a fixed vertical wall in a standing
wave gets :math:`I = \rho g a^2`, :math:`II = -\tfrac12\rho g a^2` per unit width, the
classical :math:`\tfrac12\rho g a^2`.  The hull is taken wall-sided at the waterline
(no :math:`1/\sin` flare factor), as the pontoons are.

The yaw moment is about the float's waterplane centre in its *mean (earth-fixed)* position
:math:`\mathbf r_0`: the same four terms with lever :math:`(\mathbf x - \mathbf r_0)\times
\mathbf n`, the rotation term :math:`\overline{\boldsymbol\alpha\times\mathbf M_O}`
(:math:`\mathbf M_O` the first-order pressure moment about the moving reference point:
inertia rows 3-5 times the acceleration, less the first-order gravity moment) and the
transport term :math:`\overline{\boldsymbol\xi\times m\ddot{\mathbf x}_G}`.  It assumes the
centres of mass and buoyancy lie on the vertical through the reference point (true for the
symmetric pontoons); otherwise O(alpha^2) hydrostatic moment terms are missing.  Summing
:math:`M_z + x_0 F_y - y_0 F_x` over the floats gives the moment about the array origin.

Velocities on the panel centres come from capytaine's source distributions (incident
wave analytically); the relative elevation is evaluated at the midpoints of the waterline
edges, moved ``waterline_offset`` [m] outwards (into the fluid) along the hull normal.
The potential of a source layer is continuous across the hull, so the result is
insensitive to that offset (below 0.2 % between 0 and 0.2 mm on the 3 mm mesh; see
``tests/test_drift.py``).

Far field, whole array: capytaine's Kochin-function (momentum flux, Maruo-Newman) formula
:func:`capytaine.post_pro.mean_drift_force.far_field_mean_drift_force`, of which the
diagonal ``wave_direction_k == wave_direction_l`` is the unidirectional mean drift; it
is real and, like everything here, per unit wave amplitude squared (force = value x a^2).
Its yaw moment is about the origin (0, 0).

Both use the free-floating RAO of the coupled system,
:math:`X = F_{exc} / (-\omega^2 (M + A) + i\omega B + C)` (fpvjax's e^{+i omega t}
convention), conjugated into capytaine's convention for the post-processing.
"""

from __future__ import annotations

import numpy as np

_CPT_DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")


def free_floating_rao(omegas, added_mass, radiation_damping, excitation, inertia, stiffness):
    r"""Motion RAO :math:`X = [-\omega^2 (M + A) + i\omega B + C]^{-1} F_{exc}` (e^{+i omega t}).

    Args:
        omegas: (nw,) [rad/s], all > 0.
        added_mass, radiation_damping: (nw, n, n) [kg, N s/m ...].
        excitation: (nw, nh, n) complex per unit wave amplitude [N/m ...].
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
    """Index the results: ``rad[iw][j]`` (global dof j) and ``dif[iw][ih]``; omega = inf dropped."""
    import capytaine as cpt

    nw, nh, n = len(omegas), len(headings), 6 * len(names)
    rad = [[None] * n for _ in range(nw)]
    dif = [[None] * nh for _ in range(nw)]
    body = None
    for res in results:
        w = float(res.problem.omega)
        if not np.isfinite(w):
            continue
        iw = int(np.argmin(np.abs(omegas - w)))
        if not np.isclose(omegas[iw], w, rtol=1e-9):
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
    missing = [iw for iw in range(nw) if any(r is None for r in rad[iw] + dif[iw])]
    if missing:
        raise ValueError(f"No complete set of radiation and diffraction results for omega = {omegas[missing]} rad/s. Suggested solution: pass every result of solve_bodies(..., keep_details=True).")
    return body, rad, dif


def _waterline(mesh, tol=1e-7):
    """Waterline edges of a hull mesh: midpoints (ne, 3), lengths (ne,), outward face normals (ne, 3)."""
    verts, faces = mesh.vertices, mesh.faces
    on_wl = np.abs(verts[:, 2]) < tol
    mids, lengths, normals = [], [], []
    for f, face in enumerate(faces):
        idx = list(dict.fromkeys(int(v) for v in face if on_wl[v]))
        if len(idx) == 2:
            a, b = verts[idx[0]], verts[idx[1]]
            mids.append(0.5 * (a + b))
            lengths.append(np.linalg.norm(b - a))
            normals.append(mesh.faces_normals[f])
    if not mids:
        raise ValueError(f"Mesh {mesh.name!r} has no waterline edges at z = 0. Suggested solution: mesh the hull up to the still-water level.")
    return np.array(mids), np.array(lengths), np.array(normals)


def _gravity_moment(m, s, alpha, g):
    """First-order gravity moment about the moving reference point, (..., 3)."""
    return np.cross(np.cross(alpha, s), np.array([0.0, 0.0, -m * g]))


def _mean(a, b):
    return 0.5 * np.real(a * np.conj(b))


def _near_field_one_frequency(solver, body, bodies, rad, dif, omega, xc, inertia, rho, g, waterline_offset):
    """Near-field drift (nh, nb, 3) at one frequency; ``xc`` (nh, 6nb) RAO in capytaine's convention."""
    from capytaine.bem.airy_waves import airy_waves_free_surface_elevation, airy_waves_velocity

    nb = len(bodies)
    ref = rad[0]
    gf = dict(free_surface=0.0, water_depth=ref.water_depth, wavenumber=ref.wavenumber)
    hull = body.mesh
    full = body.mesh_including_lid
    masks = getattr(body, "body_masks", None) or [np.ones(hull.nb_faces, dtype=bool)]

    wl = [_waterline(b.mesh) for b in bodies]
    wl_pts = np.concatenate([m + waterline_offset * n * np.array([1.0, 1.0, 0.0]) for m, _, n in wl])
    wl_pts[:, 2] = 0.0
    wl_owner = np.concatenate([np.full(len(m), i) for i, (m, _, _) in enumerate(wl)])

    grad_g = np.asarray(solver.engine.build_fullK_matrix(hull, full, **gf))  # (3, nf, nf_all)
    s_wl = np.asarray(solver.engine.build_S_matrix(wl_pts, full, **gf))  # (nwl, nf_all)
    sig_rad = np.stack([r.sources for r in rad], axis=1)  # (nf_all, 6nb)
    sig_dif = np.stack([d.sources for d in dif], axis=1)  # (nf_all, nh)

    # Total first-order velocity (nh, nf, 3) and elevation (nh, nwl), capytaine convention.
    vel_rad = np.einsum("kpf,fj->jpk", grad_g, sig_rad)  # (6nb, nf, 3)
    vel = np.einsum("kpf,fh->hpk", grad_g, sig_dif) + np.einsum("hj,jpk->hpk", xc, vel_rad)
    vel += np.stack([airy_waves_velocity(hull.faces_centers, d.problem) for d in dif])
    eta_fac = 1j * omega / g  # eta = (i omega / g) phi on z = 0 for e^{-i omega t}
    eta = eta_fac * (s_wl @ sig_dif).T + eta_fac * xc @ (s_wl @ sig_rad).T
    eta += np.stack([airy_waves_free_surface_elevation(wl_pts, d.problem) for d in dif])

    out = np.zeros((len(dif), nb, 3))
    for i, b in enumerate(bodies):
        r0 = np.asarray(b.rotation_center, dtype=float)
        blk = slice(6 * i, 6 * i + 6)
        xi, al = xc[:, 6 * i : 6 * i + 3], xc[:, 6 * i + 3 : 6 * i + 6]  # (nh, 3)
        mi = inertia[blk, blk]
        m = mi[0, 0]
        s_g = np.array([mi[5, 1], mi[3, 2], mi[4, 0]]) / m  # m S(s_G) block -> s_G

        mask = masks[i]
        c, n, a = hull.faces_centers[mask], hull.faces_normals[mask], hull.faces_areas[mask]
        lever = np.cross(c - r0, n)[:, 2]  # (x - r0) x n, z component
        nvec = np.column_stack([n[:, 0], n[:, 1], lever]) * a[:, None]  # (np, 3): surge, sway, yaw
        v = vel[:, mask]  # (nh, np, 3)
        disp = xi[:, None, :] + np.cross(al[:, None, :], c - r0)  # (nh, np, 3)
        term2 = 0.5 * rho * np.sum(v.real**2 + v.imag**2, axis=-1) * 0.5  # 1/2 rho mean |grad phi|^2
        term3 = rho * np.sum(_mean(disp, -1j * omega * v), axis=-1)
        f_hull = (term2 + term3) @ nvec

        sel = wl_owner == i
        pts, ln, nw_ = wl[i][0], wl[i][1], wl[i][2]
        x3 = xi[:, 2:3] + al[:, 0:1] * (pts[:, 1] - r0[1]) - al[:, 1:2] * (pts[:, 0] - r0[0])
        zr = eta[:, sel] - x3
        wl_vec = np.column_stack([nw_[:, 0], nw_[:, 1], np.cross(pts - r0, nw_)[:, 2]]) * ln[:, None]
        f_wl = -0.5 * rho * g * (0.5 * np.abs(zr) ** 2) @ wl_vec

        acc = -(omega**2) * xc[:, blk]  # (nh, 6)
        f1 = acc @ mi[:3].T  # m xdd_G (nh, 3)
        m1 = acc @ mi[3:].T - _gravity_moment(m, s_g, al, g)  # pressure moment about O
        rot_f = 0.5 * np.real(np.cross(al, np.conj(f1)))
        rot_m = 0.5 * np.real(np.cross(al, np.conj(m1)) + np.cross(xi, np.conj(f1)))
        DEBUG.append(dict(i=i, w=omega, t2=term2@nvec, t3=term3@nvec, wl=f_wl, rf=rot_f, rm=rot_m, vel=vel, eta=eta, hull=hull, rad=rad, dif=dif, xc=xc))
        out[:, i, :2] = f_hull[:, :2] + f_wl[:, :2] + rot_f[:, :2]
        out[:, i, 2] = f_hull[:, 2] + f_wl[:, 2] + rot_m[:, 2]
    return out


def _far_field_one_frequency(rad, dif, omega, headings, xc, n_theta):
    """Far-field total drift (nh, 3) about the origin at one frequency (capytaine's formula)."""
    import xarray as xr
    from capytaine.post_pro.kochin import compute_kochin
    from capytaine.post_pro.mean_drift_force import far_field_mean_drift_force

    dtheta = 2 * np.pi / n_theta
    theta = dtheta * np.arange(-2, n_theta + 3)  # strictly beyond [0, 2 pi] on both sides
    dofs = [r.problem.radiating_dof for r in rad]
    k_rad = np.stack([compute_kochin(r, theta) for r in rad])
    k_dif = np.stack([compute_kochin(d, theta) for d in dif])
    ref = rad[0]
    coords = dict(omega=[omega], wave_direction=np.asarray(headings, dtype=float), theta=theta, radiating_dof=dofs)
    ds = xr.Dataset(
        {
            "kochin_radiation": (("omega", "radiating_dof", "theta"), k_rad[None]),
            "kochin_diffraction": (("omega", "wave_direction", "theta"), k_dif[None]),
            "wavenumber": (("omega",), [float(ref.wavenumber)]),
        },
        coords=dict(coords, water_depth=float(ref.water_depth), rho=float(ref.rho), g=float(ref.g)),
    )
    rao = xr.DataArray(xc[None], dims=("omega", "wave_direction", "radiating_dof"),
                       coords=dict(omega=[omega], wave_direction=coords["wave_direction"], radiating_dof=dofs))
    ff = far_field_mean_drift_force(rao, ds)
    diag = lambda v: np.real(np.diagonal(ff[v].values[0]))  # noqa: E731
    return np.stack([diag("drift_force_surge"), diag("drift_force_sway"), diag("drift_force_yaw")], axis=-1)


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
    waterline_offset: float = float(__import__("os").environ.get("WLO", "1e-5")),
    n_theta: int = 360,
):
    r"""Mean wave drift on each float (near field) and on the array (far field).

    Args:
        results: capytaine results solved with ``keep_details=True`` on the Multibody of
            ``bodies`` (or on the single body); problems at omega = inf are ignored.
        bodies: the capytaine ``FloatingBody`` of each float (rigid DOFs about its
            waterplane centre), in database order.
        omegas: (nw,) [rad/s]; headings: (nh,) [rad].
        added_mass, radiation_damping: (nw, 6nb, 6nb); froude_krylov, diffraction:
            (nw, nh, 6nb) complex per unit wave amplitude, fpvjax's e^{+i omega t} convention.
        inertia, stiffness: (6nb, 6nb) about each float's waterplane centre.
        rho [kg/m^3], g [m/s^2]; water_depth [m] (informational: each result carries the
            depth it was solved at, see :func:`fpvjax.hydro._bem.depth_for`).
        waterline_offset: [m] distance into the fluid of the relative-elevation points.
        n_theta: Kochin-function samples over a full turn (far field).

    Returns:
        ``drift`` (nw, nh, nb, 3) and ``drift_total`` (nw, nh, 3): mean surge, sway force
        [N/m^2] and yaw moment [N m/m^2] per unit wave amplitude squared, per float about
        its mean waterplane centre and for the array about the origin.
    """
    import capytaine as cpt

    del water_depth  # the depth of each frequency is taken from its results
    omegas = np.asarray(omegas, dtype=float)
    headings = np.atleast_1d(np.asarray(headings, dtype=float))
    if np.any(omegas <= 0) or not np.all(np.isfinite(omegas)):
        raise ValueError("omegas must be finite and > 0 rad/s: the free-floating surge/sway/yaw RAO is undefined at omega = 0.")
    names = [b.name for b in bodies]
    n = 6 * len(bodies)
    if np.shape(added_mass) != (omegas.size, n, n) or np.shape(diffraction) != (omegas.size, headings.size, n):
        raise ValueError(f"Coefficient shapes {np.shape(added_mass)}, {np.shape(diffraction)} do not match {omegas.size} frequencies, {headings.size} headings and {len(bodies)} floats.")
    body, rad, dif = _sort_results(results, names, omegas, headings)
    rao = free_floating_rao(omegas, added_mass, radiation_damping, np.asarray(froude_krylov) + np.asarray(diffraction), inertia, stiffness)
    xc = np.conj(rao)  # capytaine's e^{-i omega t} convention
    solver = cpt.BEMSolver()
    drift = np.zeros((omegas.size, headings.size, len(bodies), 3))
    total = np.zeros((omegas.size, headings.size, 3))
    for iw, w in enumerate(omegas):
        drift[iw] = _near_field_one_frequency(solver, body, bodies, rad[iw], dif[iw], w, xc[iw], inertia, rho, g, waterline_offset)
        total[iw] = _far_field_one_frequency(rad[iw], dif[iw], w, headings, xc[iw], n_theta)
    return drift, total
DEBUG=[]
