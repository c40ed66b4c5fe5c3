r"""Neighbourhood interaction: the hydrodynamics of a large lattice from a small cluster.

Full interaction costs capytaine O(panels^2) memory and O(panels^3) time, so an
array of hundreds of floats cannot be solved whole.  Here a cluster of at most
:math:`(2R+1)\times(2R+1)` floats (``R`` the reach, default 1: a 3x3 cluster) is
solved with full interaction, and every float of the big lattice takes the
coefficients of the cluster float in the same *position class*.  Along each lattice
axis a float at index :math:`r` of :math:`n` maps to cluster index

.. math::
    p(r) = \begin{cases} r & r < R \\ m - 1 - (n - 1 - r) & n - 1 - r < R \\ R & \text{else}\end{cases},
    \qquad m = \min(2R + 1, n),

so the upwave row, the downwave row, the -y and +y edges and the four corners keep
their own coefficients (orientation included: the upwave row is sheltered
differently from the downwave row), and every interior float takes the centre's.

The added mass at infinite frequency :math:`A_\infty` (the mass matrix of the time
domain) couples floats :math:`i, j` with lattice offset :math:`d = r_j - r_i` where
:math:`|d| \le R` along each axis (every offset along an axis the cluster covers,
:math:`n \le 2R + 1`), zero beyond.  It is read from the cluster with :math:`i` at
its class position, block :math:`X[p_i, p_i + d]`, and with :math:`j` at its class
position, :math:`X[p_j - d, p_j]`; where the two readings are the same cluster pair
that pair's value is used, else their mean (so reciprocity holds where the
approximation had to choose).

The memory part, :math:`B(\omega)` and :math:`A(\omega) - A_\infty`, must stay
positive (passive) for the time domain.  Cutting the coupling off at the reach does
not: in long waves :math:`B_{ij} \approx B_{ii}` for every pair, and a 0/1 window on
that rank-one matrix gives the zig-zag modes (neighbours in antiphase) negative
damping (-26 % of the largest eigenvalue for a 5x5 lattice from a 3x3 cluster; the
time-domain energy then grew 10^10-fold in 20 s).  So the memory part is a sum of
*pieces*: rectangles of at most :math:`(R+1)\times(R+1)` floats, all windows of
:math:`R+1` consecutive rows (columns) that overlap the lattice, cut to it, each
weighted :math:`1/(R+1)` per axis (one window of weight 1 along an axis the cluster
covers).  A piece takes the cluster's principal sub-matrix of the same floats
placed by class (a piece at or near an edge keeps its distance to that edge; an
interior piece sits centred, averaged over the two central placements when the
centre is between floats):

.. math:: B = \sum_P w_P\, E_P\, B^{cl}[P]\, E_P^T .

Every term is a principal sub-matrix of a full-interaction (positive
semi-definite) B, so the sum is positive semi-definite, and each piece can be
fitted as a passive state-space model of its own (:func:`fpvjax.hydro.radiation_pieces`).  The
weights add up to the triangular (Bartlett) window :math:`t(d_r)\,t(d_c)`,
:math:`t(d) = 1 - |d|/(R+1)`, on each coupling: the long-wave zig-zag mode gets zero
damping instead of negative (covariance tapering by a positive-definite window,
Furrer, Genton & Nychka 2006).  When the cluster covers the whole array the one
piece is the cluster, and the database equals the full-interaction one exactly.

Excitation (and its Froude-Krylov and diffraction parts) of float :math:`i` is the
cluster float :math:`p_i`'s, moved to the float's position by the incident wave's
phase: in fpvjax's :math:`e^{+i\omega t}` convention (:mod:`fpvjax.hydro._convention`)
the wave at :math:`(x, y)` lags the origin by :math:`k (x\cos\beta + y\sin\beta)`, so

.. math:: F_i = F^{cl}_{p_i}\, e^{-i k ((x_i - x_{p_i})\cos\beta + (y_i - y_{p_i})\sin\beta)}.

Mean drift per float, where the cluster has it, is the class float's (a mean
force does not depend on phase).
"""

from __future__ import annotations

import json
import weakref
from dataclasses import dataclass

import numpy as np

from ..array import ArrayDefinition, Float, array_to_dict
from ._bem import depth_for, wavenumber
from ._database import HydroDatabase


@dataclass(frozen=True)
class Lattice:
    """The lattice indices of an array's floats.

    Attributes:
        n_rows, n_cols: extent along x (rows) and y (columns).
        row, col: (nb,) lattice indices of each float, in the array's float order.
        pitch: (x, y) centre-to-centre spacing [m] (0 along an axis of extent 1).
        origin: (x, y) of the float at row 0, column 0 [m].
    """

    n_rows: int
    n_cols: int
    row: np.ndarray
    col: np.ndarray
    pitch: tuple[float, float]
    origin: tuple[float, float]


def _axis(values: np.ndarray, what: str, tol: float) -> tuple[np.ndarray, np.ndarray]:
    levels = np.unique(np.round(values / tol) * tol)
    # merge levels closer than tol (rounding may split one level in two)
    merged = [levels[0]]
    for v in levels[1:]:
        if v - merged[-1] > 2 * tol:
            merged.append(v)
    levels = np.array(merged)
    idx = np.argmin(np.abs(values[:, None] - levels[None, :]), axis=1)
    if np.any(np.abs(values - levels[idx]) > 2 * tol):
        raise ValueError(f"the float {what} positions do not form lattice lines. "
                         "Suggested solution: use interaction='none' or 'full' for an irregular layout.")
    if levels.size > 1:
        steps = np.diff(levels)
        if np.any(np.abs(steps - steps.mean()) > 2 * tol):
            raise ValueError(f"the float {what} spacing is not uniform ({steps.tolist()} m). "
                             "Suggested solution: use interaction='none' or 'full' for an irregular layout.")
    return idx, levels


def lattice_of(array: ArrayDefinition, *, tol: float = 1e-6) -> Lattice:
    """Row and column of every float of a regular lattice of identical floats.

    Raises:
        ValueError: the floats are not all of one type, or do not fill a regular
            rectangular lattice (each site exactly once).
    """
    if len({f.type for f in array.floats}) != 1:
        raise ValueError("neighbourhood interaction needs identical floats (one float type). "
                         "Suggested solution: use interaction='full' or 'none' for mixed float types.")
    xy = np.array([[f.x, f.y] for f in array.floats], dtype=float)
    row, xs = _axis(xy[:, 0], "x", tol)
    col, ys = _axis(xy[:, 1], "y", tol)
    n_rows, n_cols = xs.size, ys.size
    sites = set(zip(row.tolist(), col.tolist()))
    if len(sites) != array.n_floats or array.n_floats != n_rows * n_cols:
        raise ValueError(f"the {array.n_floats} floats do not fill a {n_rows} x {n_cols} lattice once each. "
                         "Suggested solution: use interaction='none' or 'full' for an irregular layout.")
    pitch = (float(xs[1] - xs[0]) if n_rows > 1 else 0.0, float(ys[1] - ys[0]) if n_cols > 1 else 0.0)
    return Lattice(n_rows, n_cols, row, col, pitch, (float(xs[0]), float(ys[0])))


def cluster_extent(n: int, reach: int) -> int:
    """Cluster size along an axis of ``n`` floats: min(2 reach + 1, n)."""
    return min(2 * reach + 1, n)


def class_index(r, n: int, reach: int):
    """Cluster index of lattice index ``r`` (array-like) along an axis of ``n`` floats (see module doc)."""
    r = np.asarray(r)
    m = cluster_extent(n, reach)
    return np.where(r < reach, r, np.where(n - 1 - r < reach, m - 1 - (n - 1 - r), reach))


def cluster_array(array: ArrayDefinition, reach: int = 1) -> ArrayDefinition:
    """The cluster whose full-interaction solve stands for ``array``: the floats in the
    first min(2R+1, n) rows and columns of the lattice, at their own positions, no ropes
    or lines (hydrodynamics only).  When it covers the array it is the array's floats."""
    if not isinstance(reach, int) or isinstance(reach, bool) or reach < 1:
        raise ValueError(f"cluster reach must be an integer >= 1, got {reach!r}.")
    lat = lattice_of(array)
    mr, mc = cluster_extent(lat.n_rows, reach), cluster_extent(lat.n_cols, reach)
    chosen = sorted((int(lat.row[i]), int(lat.col[i]), i) for i in range(array.n_floats)
                    if lat.row[i] < mr and lat.col[i] < mc)
    floats = tuple(Float(f"c{r}_{c}", array.floats[i].type, array.floats[i].x, array.floats[i].y) for r, c, i in chosen)
    return ArrayDefinition(name=f"{array.name}-cluster-{mr}x{mc}", float_types=array.float_types, floats=floats,
                           environment=array.environment, scale=array.scale)


def _pair_index(lat: Lattice, reach: int):
    """For every within-reach pair (i, j): the cluster floats of both readings.

    Returns (i, j, a_i, a_j, b_i, b_j) index arrays: reading from i is the cluster pair
    (a_i, a_j), reading from j is (b_i, b_j) (cluster float numbers, row-major in the cluster).
    """
    mc = cluster_extent(lat.n_cols, reach)
    pr = class_index(lat.row, lat.n_rows, reach)
    pc = class_index(lat.col, lat.n_cols, reach)
    dr = lat.row[None, :] - lat.row[:, None]
    dc = lat.col[None, :] - lat.col[:, None]
    # along an axis the cluster covers (n <= 2R + 1) every offset sits in the cluster
    keep_r = (np.abs(dr) <= reach) | (lat.n_rows <= 2 * reach + 1)
    keep_c = (np.abs(dc) <= reach) | (lat.n_cols <= 2 * reach + 1)
    i, j = np.nonzero(keep_r & keep_c)
    dr, dc = dr[i, j], dc[i, j]
    a_i, a_j = pr[i] * mc + pc[i], (pr[i] + dr) * mc + (pc[i] + dc)
    b_i, b_j = (pr[j] - dr) * mc + (pc[j] - dc), pr[j] * mc + pc[j]
    return i, j, a_i, a_j, b_i, b_j


@dataclass(frozen=True)
class Piece:
    """One piece of the memory part (see module doc).

    Attributes:
        members: array float indices, row-major within the piece.
        weight: w_P.
        placements: cluster float indices standing for ``members``, one tuple per
            placement (the piece's coefficients are their mean).
    """

    members: tuple[int, ...]
    weight: float
    placements: tuple[tuple[int, ...], ...]


def _windows(n: int, reach: int) -> list[tuple[int, int, float]]:
    """(first, last, weight) of the windows along an axis of n floats."""
    if n <= 2 * reach + 1:
        return [(0, n - 1, 1.0)]
    return [(max(s, 0), min(s + reach, n - 1), 1.0 / (reach + 1)) for s in range(-reach, n)]


def _placements(first: int, last: int, n: int, reach: int) -> list[int]:
    """Cluster indices where a window [first, last] of an axis of n floats starts."""
    m, size = cluster_extent(n, reach), last - first + 1
    if n <= 2 * reach + 1:
        return [first]
    if first < reach:
        return [first]
    if n - 1 - last < reach:
        return [m - n + first]
    lo = (m - size) // 2
    return sorted({lo, m - size - lo})


def neighbourhood_pieces(array: ArrayDefinition, reach: int = 1) -> list[Piece]:
    """The pieces of ``array``'s memory part (geometry only; see module doc)."""
    lat = lattice_of(array)
    mc = cluster_extent(lat.n_cols, reach)
    site = {(int(r), int(c)): i for i, (r, c) in enumerate(zip(lat.row, lat.col))}
    pieces = []
    for r0, r1, wr in _windows(lat.n_rows, reach):
        for c0, c1, wc in _windows(lat.n_cols, reach):
            cells = [(r, c) for r in range(r0, r1 + 1) for c in range(c0, c1 + 1)]
            places = tuple(
                tuple((pr + r - r0) * mc + (pc + c - c0) for r, c in cells)
                for pr in _placements(r0, r1, lat.n_rows, reach) for pc in _placements(c0, c1, lat.n_cols, reach)
            )
            pieces.append(Piece(tuple(site[rc] for rc in cells), wr * wc, places))
    return pieces


def piece_matrix(cluster_matrix: np.ndarray, piece: Piece) -> np.ndarray:
    """w_P times the mean over placements of the cluster's principal sub-matrix, (..., 6 s, 6 s)."""
    out = 0.0
    for place in piece.placements:
        dof = (6 * np.asarray(place)[:, None] + np.arange(6)[None, :]).reshape(-1)
        out = out + cluster_matrix[..., dof[:, None], dof[None, :]]
    return piece.weight * out / len(piece.placements)


def _sum_pieces(cluster_matrix: np.ndarray, pieces: list[Piece], nb: int) -> np.ndarray:
    out = np.zeros(cluster_matrix.shape[:-2] + (6 * nb, 6 * nb), dtype=cluster_matrix.dtype)
    for piece in pieces:
        dof = (6 * np.asarray(piece.members)[:, None] + np.arange(6)[None, :]).reshape(-1)
        out[..., dof[:, None], dof[None, :]] += piece_matrix(cluster_matrix, piece)
    return out


def _expand_matrix(cl: np.ndarray, nb: int, pairs) -> np.ndarray:
    """(..., 6 m, 6 m) cluster matrix -> (..., 6 nb, 6 nb) array matrix by the pair rule."""
    i, j, a_i, a_j, b_i, b_j = pairs
    lead = cl.shape[:-2]
    m = cl.shape[-1] // 6
    blocks = cl.reshape(lead + (m, 6, m, 6))
    blocks = np.moveaxis(blocks, (-4, -2), (0, 1))  # (m, m, ..., 6, 6)
    read_i, read_j = blocks[a_i, a_j], blocks[b_i, b_j]
    same = ((a_i == b_i) & (a_j == b_j)).reshape((-1,) + (1,) * (read_i.ndim - 1))
    value = np.where(same, read_i, 0.5 * (read_i + read_j))  # (npair, ..., 6, 6)
    out = np.zeros((nb, nb) + lead + (6, 6), dtype=cl.dtype)
    out[i, j] = value
    out = np.moveaxis(out, (0, 1), (-4, -2))  # (..., nb, 6, nb, 6)
    return out.reshape(lead + (6 * nb, 6 * nb))


MEMORY_RULES = ("pieces", "cutoff")


def expand_cluster(array: ArrayDefinition, cluster: HydroDatabase, reach: int = 1, *, memory: str = "pieces") -> HydroDatabase:
    """The neighbourhood-interaction database of ``array`` from the full-interaction
    database ``cluster`` of :func:`cluster_array` ``(array, reach)`` (see module doc).

    ``memory = "cutoff"`` builds B and A(omega) by the pair rule of A_inf instead of
    the pieces: the plain cut-off, kept for comparison only (B indefinite, not for the
    time domain).

    The cluster may sit anywhere (its excitation is moved by phase), but must be a
    lattice of the same float and pitch as ``array``.

    Inertia and hydrostatic stiffness are the cluster's class float's (all floats are
    identical).  ``attrs`` are the cluster's, with ``interaction = "neighbourhood"``,
    the reach and the cluster's cache key added; the caller sets the rest.
    """
    if memory not in MEMORY_RULES:
        raise ValueError(f"memory = {memory!r} is unknown. Suggested solution: use one of {MEMORY_RULES}.")
    lat = lattice_of(array)
    mr, mc = cluster_extent(lat.n_rows, reach), cluster_extent(lat.n_cols, reach)
    if cluster.n_bodies != mr * mc:
        raise ValueError(f"the cluster database has {cluster.n_bodies} floats, the {lat.n_rows} x {lat.n_cols} array "
                         f"at reach {reach} needs a {mr} x {mc} cluster. Suggested solution: build it from "
                         "cluster_array(array, reach).")
    cl_lat = lattice_of(_positions_only(array, cluster.body_positions))
    if (cl_lat.n_rows, cl_lat.n_cols) != (mr, mc) or not np.allclose(
            [cl_lat.pitch[k] for k in range(2) if (mr, mc)[k] > 1], [lat.pitch[k] for k in range(2) if (mr, mc)[k] > 1],
            rtol=0.0, atol=1e-6):
        raise ValueError(f"the cluster database is a {cl_lat.n_rows} x {cl_lat.n_cols} lattice of pitch {cl_lat.pitch} m, "
                         f"the array needs {mr} x {mc} at pitch {lat.pitch} m. "
                         "Suggested solution: build it from cluster_array(array, reach).")
    nb = array.n_floats
    pairs = _pair_index(lat, reach)
    pr = class_index(lat.row, lat.n_rows, reach)
    pc = class_index(lat.col, lat.n_cols, reach)
    cls = pr * mc + pc  # (nb,) cluster float of each float's own class
    dof = (6 * cls[:, None] + np.arange(6)[None, :]).reshape(-1)  # (6 nb,) cluster DOF of each array DOF

    xy = np.array([[f.x, f.y] for f in array.floats], dtype=float)
    shift = xy - cluster.body_positions[cls]  # (nb, 2)
    beta = cluster.heading
    # the wavenumber of the Green function each frequency was solved with (deep water where h > lambda/2),
    # so that a cluster that covers the array is reproduced to round-off
    k = np.array([float(wavenumber(w, depth_for(w, cluster.water_depth, cluster.g), cluster.g)) for w in cluster.omega])
    along = shift[:, 0][None, :] * np.cos(beta)[:, None] + shift[:, 1][None, :] * np.sin(beta)[:, None]  # (nh, nb)
    phase = np.exp(-1j * k[:, None, None] * along[None])  # (nw, nh, nb)
    phase = np.repeat(phase, 6, axis=2)

    def excite(x):
        return x[:, :, dof] * phase

    drift = drift_total = None
    if cluster.mean_drift is not None:
        drift = cluster.mean_drift[:, :, cls, :]
        drift_total = drift.sum(axis=2)
    attrs = dict(cluster.attrs)
    attrs.update(interaction="neighbourhood", cluster_reach=int(reach), cluster_key=str(cluster.attrs.get("cache_key", "")),
                 cluster_array=json.dumps(array_to_dict(cluster_array(array, reach))),
                 cluster_settings=str(cluster.attrs.get("settings", "")))
    a_inf = _expand_matrix(cluster.added_mass_inf, nb, pairs)
    if memory == "pieces":
        pieces = neighbourhood_pieces(array, reach)
        added_mass = a_inf[None] + _sum_pieces(cluster.added_mass - cluster.added_mass_inf[None], pieces, nb)
        damping = _sum_pieces(cluster.radiation_damping, pieces, nb)
    else:
        added_mass = _expand_matrix(cluster.added_mass, nb, pairs)
        damping = _expand_matrix(cluster.radiation_damping, nb, pairs)
    attrs.update(cluster_memory=memory)
    db = HydroDatabase(
        omega=cluster.omega,
        heading=cluster.heading,
        body_names=array.float_names,
        body_positions=xy,
        added_mass=added_mass,
        radiation_damping=damping,
        added_mass_inf=a_inf,
        excitation=excite(cluster.excitation),
        froude_krylov=excite(cluster.froude_krylov),
        diffraction=excite(cluster.diffraction),
        hydrostatic_stiffness=_expand_matrix(cluster.hydrostatic_stiffness, nb, pairs),
        inertia=_expand_matrix(cluster.inertia, nb, pairs),
        wavenumber=cluster.wavenumber,
        water_depth=cluster.water_depth,
        rho=cluster.rho,
        g=cluster.g,
        mean_drift=drift,
        mean_drift_total=drift_total,
        attrs=attrs,
    )
    if memory == "pieces":
        _CLUSTERS[db] = cluster
    return db


#: expanded database -> its cluster's database, for :func:`expanded_from` in this process
_CLUSTERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def expanded_from(db: HydroDatabase) -> HydroDatabase | None:
    """The cluster database ``db`` was expanded from in this process (None if not known here)."""
    return _CLUSTERS.get(db)


def _positions_only(array: ArrayDefinition, positions) -> ArrayDefinition:
    """``array``'s float type at the given (x, y) positions (to read a cluster's lattice)."""
    t = array.floats[0].type
    floats = tuple(Float(f"p{i}", t, float(x), float(y)) for i, (x, y) in enumerate(np.asarray(positions)))
    return ArrayDefinition(name="positions", float_types=array.float_types, floats=floats, environment=array.environment)


def position_classes(array: ArrayDefinition, reach: int = 1) -> dict[str, list[int]]:
    """Float indices by position class: ``"corner"``, ``"edge"`` and ``"interior"`` (by
    lattice site; with reach > 1 the floats next to an edge count as interior here)."""
    lat = lattice_of(array)
    edge_r = (lat.row == 0) | (lat.row == lat.n_rows - 1)
    edge_c = (lat.col == 0) | (lat.col == lat.n_cols - 1)
    out = {"corner": np.nonzero(edge_r & edge_c)[0], "edge": np.nonzero(edge_r ^ edge_c)[0],
           "interior": np.nonzero(~edge_r & ~edge_c)[0]}
    return {k: v.tolist() for k, v in out.items()}

