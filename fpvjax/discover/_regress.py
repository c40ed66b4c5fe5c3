r"""Naming a learned force: a sign-constrained sparse regression onto the library and onto generic terms.

The learned force :math:`F` (samples of every float and DOF along the trained model's
trajectories) is regressed onto columns :math:`X`: every library candidate's force at its
typical size (coefficient :math:`c` = value / typical size, held inside the candidate's
physical range, so a negative water uptake or a negative drag coefficient cannot be
used), and generic terms per DOF :math:`j` with physical units:

==================  ==============================  ======================
term                column                          coefficient unit
==================  ==============================  ======================
``constant``        1                               N (N m) per float
``x``               :math:`q_j - q_{j,0}`           N/m (N m/rad)
``v``               :math:`\dot q_j`                N/(m/s)
``v|v|``            :math:`\dot q_j|\dot q_j|`      N/(m/s)^2
``x^3``             :math:`(q_j - q_{j,0})^3`       N/m^3
``tanh(v/v0)``      :math:`\tanh(\dot q_j/v_0)`     N
``u_x u_z``         wave particle velocities        N/(m/s)^2
==================  ==============================  ======================

Sequentially thresholded least squares (STLSQ, Brunton et al. 2016) with bounds
(:func:`scipy.optimize.lsq_linear` on normalised columns): terms whose contribution is
below ``threshold`` of the target's norm are dropped and the rest refitted.  The library
*explains* the learned force only if its coefficients are admissible (inside their
ranges, none at a bound) and it alone reaches :math:`R^2 \ge` ``R2_NAMED``; otherwise the
strongest generic terms are named in words and units.

One value for every run.  A physical term has one coefficient in every training run; a term
that only fits structure of one record (a steady moment standing in for a wave-dependent
load, say) does not.  :func:`per_run_consistency` refits the terms the joint regression kept
on each training run alone and marks a term *consistent* when every run's coefficient has the
joint one's sign and lies within ``RUN_SPREAD`` of it.  Only consistent terms name the
learned force; the others are reported as run-dependent, with their per-run values.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import lsq_linear

#: The library explains the learned force when its R^2 reaches this.
R2_NAMED = 0.8
#: A term is consistent when each training run's own coefficient lies within this fraction of the joint one.
RUN_SPREAD = 0.3
DOF_WORDS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
_KIND_WORDS = {
    "constant": ("a steady {dof} {load} of {value} per float", ("N", "N m")),
    "x": ("a {dof} stiffness of {value}", ("N/m", "N m/rad")),
    "v": ("a linear {dof} damping of {value}", ("N/(m/s)", "N m/(rad/s)")),
    "v|v|": ("a quadratic {dof} damping of {value}", ("N/(m/s)^2", "N m/(rad/s)^2")),
    "x^3": ("a cubic {dof} stiffness of {value}", ("N/m^3", "N m/rad^3")),
    "tanh(v/v0)": ("a Coulomb-like {dof} friction of {value}", ("N", "N m")),
    "u_x u_z": ("a sum-frequency wave {load} in {dof} of {value}", ("N/(m/s)^2", "N m/(m/s)^2")),
}


def bounded_stlsq(X, y, lower, upper, threshold: float = 0.05, iterations: int = 8):
    """Coefficients (k,) of ``y ~ X c`` with ``lower <= c <= upper`` and small terms zeroed (module doc)."""
    norms = np.linalg.norm(X, axis=0)
    live = norms > 0
    coef = np.zeros(X.shape[1])
    ynorm = max(float(np.linalg.norm(y)), 1e-300)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    for _ in range(iterations):
        if not live.any():
            break
        n = norms[live]
        sol = lsq_linear(X[:, live] / n, y, bounds=(lower[live] * n, upper[live] * n), method="bvls")
        coef[:] = 0.0
        coef[live] = sol.x / n
        small = np.abs(coef) * norms < threshold * ynorm
        if not (small & live).any():
            break
        live &= ~small
    return coef


def stlsq(X, y, threshold: float = 0.05, iterations: int = 8):
    """Unconstrained STLSQ (module doc)."""
    k = X.shape[1]
    return bounded_stlsq(X, y, -np.inf * np.ones(k), np.inf * np.ones(k), threshold, iterations)


def r2(X, coef, y) -> float:
    return 1.0 - float(np.sum((y - X @ coef) ** 2)) / max(float(np.sum((y - y.mean()) ** 2)), 1e-300)


def _si(value: float, unit: str) -> str:
    a = abs(value)
    for factor, prefix in ((1.0, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n")):
        if a >= factor or factor == 1e-9:
            return f"{value / factor:.3g} {prefix}{unit}" if unit.startswith("N") else f"{value:.3g} {unit}"
    return f"{value:.3g} {unit}"


def describe_term(kind: str, dof: int, value: float) -> str:
    """The generic term in words and units: ``a steady surge force of 1.5 mN per float``."""
    text, units = _KIND_WORDS[kind]
    rot = dof >= 3
    return text.format(dof=DOF_WORDS[dof], load="moment" if rot else "force", value=_si(value, units[rot]))


def name_force(y, library: dict, generic: dict, dof_of_row, dof_scale=(1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5), *,
               threshold: float = 0.05) -> dict:
    """Name a learned force ``y`` (n,) whose row ``i`` is in DOF ``dof_of_row[i]``.

    Rows are divided by their DOF's typical size ``dof_scale`` (1 mN, 10 uN m), so forces and moments weigh alike.
    The library is regressed jointly (an effect acts in several DOFs); the generic terms DOF by DOF, each DOF's
    terms thresholded against that DOF's own norm, a DOF holding less than ``threshold`` of the largest one's
    (scaled) norm left unnamed.

    Args:
        library: {label: (column (n,), (lower, upper) coefficient range)} - candidates at their typical size.
        generic: {(kind, dof): column (n,)} (zero outside the DOF's rows).
    Returns:
        ``{"library_r2", "full_r2", "named" (label or None), "library_terms": {label: coefficient},
        "generic_terms": [{"kind", "dof", "value", "share", "words"}], "summary_terms": str}``.
    """
    dof_of_row = np.asarray(dof_of_row)
    w = 1.0 / np.asarray(dof_scale, dtype=float)[dof_of_row]
    yw = y * w
    lib_labels = list(library)
    out = {"library_terms": {}, "generic_terms": [], "named": None, "library_r2": 0.0}
    if lib_labels:
        Xl = np.stack([library[k][0] for k in lib_labels], axis=1) * w[:, None]
        lo = [library[k][1][0] for k in lib_labels]
        hi = [library[k][1][1] for k in lib_labels]
        cl = bounded_stlsq(Xl, yw, lo, hi, threshold)
        out["library_r2"] = r2(Xl, cl, yw)
        at_bound = [k for k, c, a, b in zip(lib_labels, cl, lo, hi)
                    if c != 0 and (abs(c - a) <= 1e-9 * max(1.0, abs(a)) or abs(c - b) <= 1e-9 * max(1.0, abs(b)))]
        out["library_terms"] = {k: float(c) for k, c in zip(lib_labels, cl) if c != 0}
        share = {k: float(np.sum((Xl[:, i] * cl[i]) ** 2)) for i, k in enumerate(lib_labels) if cl[i] != 0}
        if out["library_r2"] >= R2_NAMED and share and not at_bound:
            top = max(share, key=share.get)
            if share[top] >= 0.7 * sum(share.values()):
                out["named"] = top
    total = max(float(np.sum(yw**2)), 1e-300)
    norms = {j: float(np.linalg.norm(yw[dof_of_row == j])) for j in range(6)}
    top_norm = max(norms.values()) if norms else 0.0
    fitted = np.zeros_like(yw)
    terms = []
    for j in range(6):
        rows = dof_of_row == j
        keys = [k for k in generic if k[1] == j]
        if not keys or not rows.any():
            continue
        X = np.stack([generic[k][rows] for k in keys], axis=1) * w[rows, None]
        if norms[j] < threshold * top_norm:
            continue
        c = stlsq(X, yw[rows], threshold)
        fitted[rows] = X @ c
        for i, (kind, _) in enumerate(keys):
            if c[i] != 0:
                terms.append({"kind": kind, "dof": DOF_WORDS[j], "value": float(c[i]),
                              "share": float(np.sum((X[:, i] * c[i]) ** 2)) / total, "words": describe_term(kind, j, c[i])})
    out["full_r2"] = 1.0 - float(np.sum((yw - fitted) ** 2)) / max(float(np.sum((yw - yw.mean()) ** 2)), 1e-300)
    out["generic_terms"] = sorted(terms, key=lambda t: -t["share"])
    out["named_terms"] = [t for t in out["generic_terms"] if t["share"] >= 0.02][:3]
    strong = [t["words"] for t in out["named_terms"]]
    out["summary_terms"] = ", with ".join(strong) if strong else "no term above 2 % of the learned force"
    if not math.isfinite(out["library_r2"]):
        out["library_r2"] = 0.0
    return out


def _refit(X, y):
    return np.linalg.lstsq(X, y, rcond=None)[0] if X.shape[1] else np.zeros(0)


def per_run_consistency(named: dict, runs, dof_scale=(1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5), *,
                        spread: float = RUN_SPREAD) -> dict:
    """Mark each term of ``named`` (the output of :func:`name_force`) consistent or run-dependent (module doc).

    Args:
        runs: per training run ``(y, library {label: (column, range)}, generic {(kind, dof): column}, dof_of_row)``,
            the same columns :func:`name_force` was given, one run's rows each.
    Returns ``named`` with ``per_run`` (list of coefficients) and ``consistent`` on every generic term, a
    ``library_consistent`` flag, ``named`` kept only when the library's terms are consistent, and
    ``summary_terms`` naming the consistent terms (the run-dependent ones after them, marked so).
    """
    out = dict(named)
    if len(runs) < 2:
        out["generic_terms"] = [{**t, "per_run": [t["value"]], "consistent": True} for t in named["generic_terms"]]
        out["library_consistent"] = True
        return out
    scale = np.asarray(dof_scale, dtype=float)

    def agree(joint, values):
        return all(np.sign(v) == np.sign(joint) and abs(v - joint) <= spread * abs(joint) for v in values)

    lib = [k for k, c in named["library_terms"].items() if c != 0]
    lib_runs = []
    for y, library, _, dof in runs:
        w = 1.0 / scale[np.asarray(dof)]
        X = np.stack([library[k][0] for k in lib], axis=1) * w[:, None] if lib else np.zeros((len(y), 0))
        lib_runs.append(_refit(X, y * w))
    out["library_consistent"] = all(agree(named["library_terms"][k], [c[i] for c in lib_runs]) for i, k in enumerate(lib))
    if out["named"] and not out["library_consistent"]:
        out["named"] = None
    terms = []
    for t in named["generic_terms"]:
        j = DOF_WORDS.index(t["dof"])
        keys = [(u["kind"], j) for u in named["generic_terms"] if u["dof"] == t["dof"]]
        values = []
        for y, _, generic, dof in runs:
            rows = np.asarray(dof) == j
            w = 1.0 / scale[j]
            c = _refit(np.stack([generic[k][rows] for k in keys], axis=1) * w, y[rows] * w)
            values.append(float(c[keys.index((t["kind"], j))]))
        terms.append({**t, "per_run": values, "consistent": agree(t["value"], values)})
    out["generic_terms"] = terms
    strong = [t for t in terms if t["share"] >= 0.02]
    out["named_terms"] = [t for t in strong if t["consistent"]][:3]
    good = [t["words"] for t in out["named_terms"]]
    bad = [t for t in strong if not t["consistent"]][:2]
    text = ", with ".join(good) if good else "no term that holds in every training run"
    if bad:
        def per_run(t):
            unit = _KIND_WORDS[t["kind"]][1][DOF_WORDS.index(t["dof"]) >= 3]
            return " / ".join(_si(v, unit) for v in t["per_run"])

        text += "; run-dependent, so not named: " + "; ".join(
            f"{t['words'].rsplit(' of ', 1)[0]} ({per_run(t)} in the training runs)" for t in bad)
    if not strong:
        text = named["summary_terms"]
    out["summary_terms"] = text
    return out
