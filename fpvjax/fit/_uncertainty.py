r"""Standard errors, correlations and identifiability from the Gauss-Newton Hessian at the optimum.

Near the optimum :math:`\hat x` of :math:`L(x) = \lVert r(x)\rVert^2` the Gauss-Newton
Hessian is :math:`H = J^T J` and :math:`\hat x - x_{true} \approx -H^{-1} \sum_i s_i` with
the score terms :math:`s_i = J_i^T r_i`.  The covariance is the sandwich

.. math::
    \operatorname{Cov}(\hat x) = \frac{n}{n - p}\, H^{-1} S H^{-1},\qquad
    S = \sum_b \Bigl(\Gamma_{b,0} + \sum_{l=1}^{L_b} \bigl(1 - \tfrac{l}{L_b + 1}\bigr)(\Gamma_{b,l} + \Gamma_{b,l}^T)\Bigr),
    \qquad \Gamma_{b,l} = \sum_{i} s_{b,i}\, s_{b,i+l}^T,

summed over the residual blocks :math:`b` (one loss, channel and run each): Newey and
West's (1987) estimator, which stays right when the residuals of a channel are
correlated in time - a model error does that in tank data, and so does load-cell
quantisation coarser than the noise (it biased a fitted rope stiffness by 3 white-noise
standard errors in the shipped set).  Time-loss blocks use the lag window
:math:`L_b = \max(\lceil 4 (n_b/100)^{2/9}\rceil,\ \lceil 1.1447 (\alpha_b n_b)^{1/3}\rceil)`:
Newey & West (1994)'s fixed rule (about 5 samples for a few hundred), or Andrews (1991)'s
AR(1) plug-in for the Bartlett kernel, :math:`\alpha = 4\rho^2 / ((1-\rho)^2 (1+\rho)^2)`
with :math:`\rho` the block's lag-one residual autocorrelation, when the residuals are
correlated longer than that (quantised tensions, a slow model error); spectral and
statistics blocks use :math:`L_b = 0`.

What the data support: each time block's effective sample size
:math:`n_b (1-\rho_b)/(1+\rho_b)` is reported (``diagnostics``); fewer effective samples
than ``MIN_EFFECTIVE_PER_PARAMETER`` per fitted parameter, in total, is warned about (a
record too short to identify the parameters), and so is a block whose residuals stay
correlated beyond ``STRONG_CORRELATION`` at lag one (its errors are few independent
samples; the standard errors lean on the lag window).  For white residuals :math:`S \to \sum_i \sigma^2 J_i^T J_i` and the
covariance is the textbook :math:`\hat\sigma^2 (J^T J)^{-1}` (Seber & Wild, *Nonlinear
Regression*, 1989, ch. 2).  Standard errors of physical values follow by the delta
method; correlations are those of this covariance.

Identifiability: with :math:`H_s = D^{-1/2} H D^{-1/2}` (:math:`D = \operatorname{diag} H`),
a parameter that changes no fitted channel (:math:`D_{jj} = 0`), a condition number of
:math:`H_s` above ``COND_LIMIT`` or a correlation above ``CORR_LIMIT`` in magnitude means
the channels do not determine the parameters; the warning names the combination
(the eigenvector of :math:`H_s` with the smallest eigenvalue).  A direction the data do not
determine at all (an eigenvalue of :math:`H_s` below ``1e-14`` of the largest, e.g. two
parameters with the same signature) gets no finite standard error: the parameters in it are
reported with an infinite one and their correlation, not as tight values.
"""

from __future__ import annotations

import numpy as np

#: Condition number of the scaled Gauss-Newton Hessian above which parameters count as not identifiable.
COND_LIMIT = 1e6
#: Correlation magnitude above which two parameters count as not separable.
CORR_LIMIT = 0.999
#: Fewer effective samples than this per fitted parameter (over all time blocks) is warned about.
MIN_EFFECTIVE_PER_PARAMETER = 10
#: Lag-one residual autocorrelation above which a block's errors count as strongly correlated.
STRONG_CORRELATION = 0.9


def lag_window(n: int, rho: float = 0.0) -> int:
    """Lag truncation for a block of ``n`` time-ordered residuals with lag-one autocorrelation ``rho`` (module doc)."""
    if n <= 1:
        return 0
    fixed = int(np.ceil(4.0 * (n / 100.0) ** (2.0 / 9.0)))
    rho = min(max(float(rho), 0.0), 0.99)
    alpha = 4.0 * rho**2 / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
    return min(max(fixed, int(np.ceil(1.1447 * (alpha * n) ** (1.0 / 3.0)))), n - 1)


def lag_one_correlation(r: np.ndarray) -> float:
    """The lag-one autocorrelation of a residual series (mean removed; 0 for fewer than 3 samples)."""
    if r.size < 3:
        return 0.0
    d = r - r.mean()
    den = float(d @ d)
    return float(d[1:] @ d[:-1]) / den if den > 0 else 0.0


def score_covariance(jac: np.ndarray, residuals: np.ndarray, block_id: np.ndarray, lagged: np.ndarray | None = None,
                     blocks: list | None = None):
    """The middle term S of the sandwich (see the module doc); rows of a block are in time order.

    ``blocks``: a list that receives per time block {block, n, rho, lag, effective_n}.
    """
    p = jac.shape[1]
    meat = np.zeros((p, p))
    order = np.argsort(block_id, kind="stable")
    ids, starts = np.unique(block_id[order], return_index=True)
    bounds = list(starts) + [order.size]
    for k, b in enumerate(ids):
        if b < 0:
            continue
        rows = order[bounds[k]: bounds[k + 1]]
        s = jac[rows] * residuals[rows, None]
        meat += s.T @ s
        if lagged is not None and lagged[rows[0]]:
            rho = lag_one_correlation(residuals[rows])
            n_lag = lag_window(rows.size, rho)
            for lag in range(1, n_lag + 1):
                g = s[lag:].T @ s[:-lag]
                meat += (1.0 - lag / (n_lag + 1.0)) * (g + g.T)
            if blocks is not None:
                rc = min(max(rho, 0.0), 0.999)
                blocks.append({"block": int(b), "n": int(rows.size), "rho": rho, "lag": int(n_lag),
                               "effective_n": float(rows.size * (1.0 - rc) / (1.0 + rc))})
    return meat


def covariance(jac: np.ndarray, residuals: np.ndarray, block_id: np.ndarray, names: list[str], lagged: np.ndarray | None = None,
               diagnostics: dict | None = None):
    """(covariance of x (p, p), correlation (p, p), warnings [str], condition number) at the optimum.

    ``block_id``: per residual row its block (-1: masked); ``lagged``: per row, whether its
    block is a time series (Newey-West lags) - default none.  ``diagnostics``: a dict that
    receives ``blocks`` (per time block n, rho, lag, effective_n), ``effective_n`` (their sum)
    and ``undetermined`` (names without a finite standard error).
    """
    active = block_id >= 0
    j, r, b = jac[active], residuals[active], block_id[active]
    n, p = j.shape
    warnings = []
    h = j.T @ j
    d = np.sqrt(np.diag(h))
    dead = d <= 1e-300
    for k in np.flatnonzero(dead):
        warnings.append(f"{names[k]} does not change any fitted channel: it is not identifiable from these data. "
                        "Suggested solution: fit channels it acts on, or fix it.")
    ds = np.where(dead, 1.0, d)
    hs = h / np.outer(ds, ds)
    eig, vec = np.linalg.eigh(hs)
    cond = float(eig[-1] / max(eig[0], 1e-300)) if p else 1.0
    hs_inv = np.linalg.pinv(hs, rcond=1e-14, hermitian=True)
    h_inv = hs_inv / np.outer(ds, ds)
    blocks: list = []
    meat = score_covariance(j, r, b, None if lagged is None else lagged[active], blocks) * (n / max(n - p, 1))
    cov = h_inv @ meat @ h_inv
    cov[dead, :] = np.nan
    cov[:, dead] = np.nan
    sd = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    # Directions pinv dropped (the data do not determine them): no finite standard error along them.
    null = vec[:, eig < 1e-14 * max(eig[-1], 1e-300)] if p else np.zeros((0, 0))
    undetermined = [k for k in range(p) if not dead[k] and null.size and np.max(np.abs(null[k])) > 0.1]
    for k in undetermined:
        cov[k, k] = np.inf
    if undetermined:
        warnings.append(f"{', '.join(names[k] for k in undetermined)}: not determined by the fitted channels (their "
                        "combination has no signature of its own); standard errors reported as infinite. Suggested "
                        "solution: fix all but one of them, or add channels or runs that separate them.")
    effective = sum(x["effective_n"] for x in blocks)
    if blocks and effective < MIN_EFFECTIVE_PER_PARAMETER * p:
        warnings.append(f"the record is too short for {p} fitted parameters: about {effective:.0f} effective (independent) "
                        f"samples, fewer than {MIN_EFFECTIVE_PER_PARAMETER} per parameter, so the standard errors are not "
                        "supported. Suggested solution: fit a longer record or more runs, or fewer parameters.")
    strong = [x for x in blocks if x["rho"] > STRONG_CORRELATION]
    if strong:
        worst = max(strong, key=lambda x: x["rho"])
        warnings.append(f"{len(strong)} of {len(blocks)} channel records have residuals correlated in time beyond "
                        f"{STRONG_CORRELATION} at lag one (worst {worst['rho']:.3f}, about {worst['effective_n']:.0f} "
                        "effective samples): a model error or coarse quantisation dominates there, and their share of "
                        "the standard errors rests on the lag window. Suggested solution: check those channels' residuals.")
    if diagnostics is not None:
        diagnostics.update(blocks=blocks, effective_n=float(effective), undetermined=[names[k] for k in undetermined])
    if cond > COND_LIMIT and not dead.all():
        weak = vec[:, 0]
        combo = " + ".join(f"{w:+.2f} {names[k]}" for k, w in enumerate(weak) if abs(w) > 0.3)
        warnings.append(f"the Gauss-Newton Hessian is near-singular (condition number {cond:.3g} > {COND_LIMIT:g}): the "
                        f"combination {combo} is not determined by the fitted channels. Suggested solution: fix some of these "
                        "parameters, or add channels or runs that separate them.")
    for a in range(p):
        for c in range(a + 1, p):
            if np.isfinite(corr[a, c]) and abs(corr[a, c]) > CORR_LIMIT:
                warnings.append(f"{names[a]} and {names[c]} are correlated {corr[a, c]:+.4f}: the data hardly separate them. "
                                "Suggested solution: fix one of them, or add channels or runs that separate them.")
    return cov, corr, warnings, cond
