"""The generic terms fitted directly through the simulation (:mod:`fpvjax.discover._direct`): the selection rules."""

import numpy as np
import pytest


def _runs(rng, coef_of_run, n=3000, k=12, noise=0.02):
    out = []
    for coef in coef_of_run:
        J = rng.normal(size=(n, k))
        c = np.zeros(k)
        for j, v in coef.items():
            c[j] = v
        r = -(J @ c) + noise * rng.normal(size=n)  # r0 + J c_true = noise
        out.append((J, r))
    return [J for J, _ in out], [r for _, r in out]


def test_forward_selection_keeps_the_term_with_one_value_in_every_run_and_stops_at_the_noise():
    """Column 3 at 2.0 in both runs, column 7 at +1 in one run and -1 in the other (a term that fits unrelated
    structure), noise 0.02 per residual: the selection takes column 3 alone, within 1 % of 2.0, refuses column 7
    although it lowers the misfit most after it, and stops with what column 7 leaves."""
    from fpvjax.discover._direct import select_terms

    rng = np.random.default_rng(0)
    jac, res = _runs(rng, [{3: 2.0, 7: 1.0}, {3: 2.0, 7: -1.0}])
    n = sum(r.size for r in res)
    floor = 0.02**2 * n
    chosen, coef, per_run, rss = select_terms(jac, res, floor)
    assert chosen == [3], chosen
    assert coef[0] == pytest.approx(2.0, rel=1e-2)
    assert all(v[0] == pytest.approx(2.0, rel=2e-2) for v in per_run)
    assert len(rss) == 2 and rss[-1] == pytest.approx(n * 1.0, rel=0.1)  # what the run-dependent column leaves
    # without the second run's disagreement, column 7 is a term like any other
    jac, res = _runs(rng, [{3: 2.0, 7: 1.0}, {3: 2.0, 7: 1.0}])
    chosen, coef, _, rss = select_terms(jac, res, floor)
    assert sorted(chosen) == [3, 7] and rss[-1] < 1.5 * floor, (chosen, rss)


def test_no_term_is_chosen_when_the_records_are_at_the_noise_floor():
    """Residuals that are noise alone: no column lowers the misfit by 5 % of a gap that is not there."""
    from fpvjax.discover._direct import select_terms

    rng = np.random.default_rng(1)
    jac, res = _runs(rng, [{}, {}])
    chosen, coef, _, rss = select_terms(jac, res, 0.02**2 * sum(r.size for r in res))
    assert chosen == [] and coef.size == 0 and len(rss) == 1
