"""The memory part of a database as a sum of square pieces, for per-piece radiation fits.

A database without cross-float terms gives one piece per float; a neighbourhood
database (:mod:`fpvjax.hydro._neighbourhood`) gives the pieces of its cluster,
which is loaded through the database cache when this process did not expand it.
"""

from __future__ import annotations

import json

import numpy as np

from ..array import ArrayDefinition, array_from_dict
from ._build import HydroSettings, load_database
from ._database import HydroDatabase
from ._neighbourhood import expanded_from, neighbourhood_pieces, piece_matrix


def _cross_float_terms(matrix, nb: int) -> bool:
    x = np.asarray(matrix).reshape((-1, nb, 6, nb, 6)).copy()
    x[:, np.arange(nb), :, np.arange(nb), :] = 0.0
    return bool(np.any(x != 0.0))


def radiation_pieces(array: ArrayDefinition, db: HydroDatabase, cluster: HydroDatabase | None = None) -> list:
    r"""The memory part of ``db`` as a sum of square pieces (see module doc), for per-piece radiation fits.

    A database without cross-float terms (``interaction = "none"``) gives one piece per
    float; a ``"neighbourhood"`` database gives its pieces, read from its cluster's
    database (``cluster``, else the one it was expanded from in this process, else the
    cache by the cluster's array and settings stored in ``db.attrs``).

    Returns:
        list of ``(members, damping, added_mass_minus_inf)``: float indices (s,), and
        :math:`w_P B_P`, :math:`w_P (A_P - A_{\infty,P})` of shape (nw, 6 s, 6 s), with
        :math:`\sum_P E_P (\cdot)_P E_P^T` equal to the database's B and A - A_inf.
    Raises:
        ValueError: a database with cross-float terms that is not a neighbourhood database.
    """
    nb = array.n_floats
    if not any(_cross_float_terms(x, nb) for x in (db.added_mass, db.radiation_damping, db.added_mass_inf)):
        out = []
        for i in range(nb):
            dof = np.arange(6 * i, 6 * i + 6)
            own = (slice(None), dof[:, None], dof[None, :])
            out.append(((i,), db.radiation_damping[own], db.added_mass[own] - db.added_mass_inf[own[1:]][None]))
        return out
    if str(db.attrs.get("interaction")) != "neighbourhood" or str(db.attrs.get("cluster_memory")) != "pieces":
        raise ValueError(
            "per-float radiation needs a database whose floats couple only to their neighbours: "
            "interaction='none' or 'neighbourhood' (this one couples every float). "
            "Suggested solution: build it with HydroSettings(interaction='neighbourhood') or 'none', "
            "or assemble with radiation='dense'."
        )
    reach = int(db.attrs["cluster_reach"])
    if cluster is None:
        cluster = expanded_from(db)
    if cluster is None:
        settings = json.loads(str(db.attrs["cluster_settings"]))
        settings = {k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()}
        cluster = load_database(array_from_dict(json.loads(str(db.attrs["cluster_array"]))), HydroSettings(**settings),
                                progress=False)
    memory = cluster.added_mass - cluster.added_mass_inf[None]
    return [(p.members, piece_matrix(cluster.radiation_damping, p), piece_matrix(memory, p))
            for p in neighbourhood_pieces(array, reach)]
