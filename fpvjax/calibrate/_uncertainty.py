r"""Standard errors, correlations and identifiability from the Gauss-Newton Hessian at the optimum.

Near the optimum :math:`\hat x` of :math:`L(x) = \lVert r(x)\rVert^2` the Gauss-Newton
Hessian is :math:`H = J^T J`.  The residuals fall into blocks (one loss, channel and run
each); within a block the noise is taken as white with one variance, estimated from
the block's residuals at the optimum, :math:`\hat\sigma_b^2 = \sum_{i\in b} r_i^2 / n_b`.
The covariance of :math:`\hat x` is then the sandwich

.. math::
    \operatorname{Cov}(\hat x) = \frac{n}{n - p}\, H^{-1}\Bigl(\sum_i \hat\sigma_{b(i)}^2 J_i^T J_i\Bigr) H^{-1},

which reduces to the textbook :math:`\hat\sigma^2 (J^T J)^{-1}` when every block has the
same variance (Seber & Wild, *Nonlinear Regression*, 1989, ch. 2; the sandwich is
White's 1980 form per block).  Standard errors of physical values follow by the delta
method.  They assume white residuals: a model error that leaves correlated residuals
(a tank run, not a synthetic one) makes them too small.

Identifiability: with :math:`H_s = D^{-1/2} H D^{-1/2}` (:math:`D = \operatorname{diag} H`),
a parameter that changes no fitted channel (:math:`D_{jj} = 0`), a condition number of
:math:`H_s` above ``COND_LIMIT`` or a correlation above ``CORR_LIMIT`` in magnitude means
the channels do not determine the parameters; the warning names the combination
(the eigenvector of :math:`H_s` with the smallest eigenvalue).
"""

from __future__ import annotations

import numpy as np

#: Condition number of the scaled Gauss-Newton Hessian above which parameters count as not identifiable.
COND_LIMIT = 1e6
#: Correlation magnitude above which two parameters count as not separable.
CORR_LIMIT = 0.999


def covariance(jac: np.ndarray, residuals: np.ndarray, block_id: np.ndarray, names: list[str]):
    """(covariance of x (p, p), correlation (p, p), warnings [str]) from the Jacobian and residuals at the optimum."""
    active = block_id >= 0
    j, r, b = jac[active], residuals[active], block_id[active]
    n, p = j.shape
    warnings = []
    _, inverse = np.unique(b, return_inverse=True)
    var = (np.bincount(inverse, weights=r * r) / np.bincount(inverse))[inverse]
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
    meat = (j * var[:, None]).T @ j * (n / max(n - p, 1))
    cov = h_inv @ meat @ h_inv
    cov[dead, :] = np.nan
    cov[:, dead] = np.nan
    sd = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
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
