"""The Levenberg-Marquardt accelerations (offset profiling, step extension, Broyden updates) on analytic problems.

No simulation: a separable sinusoid fit (amplitude, frequency and a time offset) and
Rosenbrock's valley as residual vectors, so the optimiser's logic is checked exactly
and quickly; ``tests/test_calibrate.py`` runs the same optimiser on simulated runs.
"""

import numpy as np
import pytest

from fpvjax.fit import levenberg_marquardt, projected as _projected

T = np.linspace(0.0, 6.0, 721)


class Sinusoid:
    """r(u, tau) = A sin(w (t - tau)) - y with u = (log A, log w); one 'run', its offset profiled on a grid + Newton."""

    n_runs = 1

    def __init__(self, amplitude=1.3, omega=5.2, tau=0.013, noise=0.05, seed=0):
        rng = np.random.default_rng(seed)
        self.y = amplitude * np.sin(omega * (T - tau)) + noise * rng.standard_normal(T.size)
        self.calls = {"forward": 0, "jacobian": 0}

    def residual(self, x):
        a, w, tau = np.exp(x[0]), np.exp(x[1]), x[2]
        return a * np.sin(w * (T - tau)) - self.y

    def full_jacobian(self, x):
        a, w, tau = np.exp(x[0]), np.exp(x[1]), x[2]
        s, c = np.sin(w * (T - tau)), np.cos(w * (T - tau))
        return np.stack([a * s, a * c * w * (T - tau), -a * c * w], axis=1)

    def best_tau(self, x):
        grid = np.linspace(-0.1, 0.1, 201)
        losses = [np.sum(self.residual(np.array([x[0], x[1], g])) ** 2) for g in grid]
        z = np.array([x[0], x[1], grid[int(np.argmin(losses))]])
        for _ in range(6):
            r, j = self.residual(z), self.full_jacobian(z)[:, 2]
            z[2] -= (j @ r) / (j @ j)
        return z

    # the problem interface of fpvjax.fit.levenberg_marquardt
    def values(self, x):
        return {"amplitude": float(np.exp(x[0])), "omega": float(np.exp(x[1]))}

    def forward(self, x):
        self.calls["forward"] += 1
        return self.residual(x), {}, True

    def jacobian(self, x):
        self.calls["jacobian"] += 1
        return self.residual(x), self.full_jacobian(x), {}, True

    def profiled_forward(self, x):
        z = self.best_tau(x)
        return (z, *self.forward(z))

    def profiled_jacobian(self, x):
        z = self.best_tau(x)
        return (z, *self.jacobian(z))


def test_projected_jacobian_is_the_jacobian_of_the_profiled_residual():
    # Kaufman's projection drops a term proportional to the residual: exact where the model fits, so the
    # check is noise-free, 1 % off the truth (residuals 3 % of the signal).
    problem = Sinusoid(noise=0.0)
    u = np.array([np.log(1.3 * 1.01), np.log(5.2 * 1.01)])
    z = problem.best_tau(np.append(u, 0.0))
    j = problem.full_jacobian(z)
    jp = _projected(j, 2)
    h = 1e-6
    for k in range(2):
        e = np.zeros(3)
        e[k] = h
        fd = (problem.residual(problem.best_tau(z + e)) - problem.residual(problem.best_tau(z - e))) / (2 * h)
        scale = np.max(np.abs(fd))
        assert np.max(np.abs(jp[:, k] - fd)) < 0.02 * scale, k
        if k == 1:  # the frequency column: the offset's re-fit matters, the unprojected column is far off
            assert np.max(np.abs(j[:, k] - fd)) > 0.5 * scale
    assert _projected(j, 3) is j  # without profiled entries the Jacobian is returned unchanged


@pytest.mark.parametrize("start", [(2.5, 5.0, 0.0), (2.5, 4.8, 0.0), (2.5, 5.0, 0.08), (0.5, 5.4, -0.05)])
def test_profiled_fit_reaches_the_joint_optimum_at_less_cost(start):
    start = np.array([np.log(start[0]), np.log(start[1]), start[2]])  # frequency up to 8 % off, offset up to 80 ms
    joint = Sinusoid()
    plain = levenberg_marquardt(joint, start, max_iterations=60)
    fast = Sinusoid()
    accelerated = levenberg_marquardt(fast, start, max_iterations=60, profile=True, extend=True, broyden=True)
    assert plain.converged and accelerated.converged
    # the same optimum (both within 0.1 standard errors of it): loss, amplitude, frequency and offset
    # (each within 0.1 standard errors of it: the losses within a few hundredths of a noise variance s^2)
    s2 = plain.loss / (T.size - 3)
    se = np.sqrt(s2 * np.diag(np.linalg.inv(plain.jacobian.T @ plain.jacobian)))
    assert abs(accelerated.loss - plain.loss) <= 0.05 * s2
    assert np.all(np.abs(accelerated.x - plain.x) <= 0.2 * se), (accelerated.x - plain.x) / se
    assert np.exp(accelerated.x[1]) == pytest.approx(5.2, rel=1e-3) and accelerated.x[2] == pytest.approx(0.013, abs=1.5e-3)

    def cost(calls):  # a Jacobian of two tangents at its forward-mode price, 3 forwards
        return calls["forward"] + 3 * calls["jacobian"]

    # measured: 13-16 against 15-21 (the gain on the simulated problem, benchmarks/calibration.py, is larger)
    assert cost(fast.calls) < cost(joint.calls), (fast.calls, joint.calls)
    assert fast.calls["jacobian"] < joint.calls["jacobian"]
    # the optimum carries the exact Jacobian (standard errors), not a Broyden update
    assert np.allclose(accelerated.jacobian, fast.full_jacobian(accelerated.x))


class Rosenbrock:
    """r = (10 (x2 - x1^2), 1 - x1): a curved valley; counts the evaluations."""

    n_runs = 0

    def __init__(self):
        self.calls = {"forward": 0, "jacobian": 0}

    def values(self, x):
        return {"x1": float(x[0]), "x2": float(x[1])}

    def forward(self, x):
        self.calls["forward"] += 1
        return np.array([10 * (x[1] - x[0] ** 2), 1 - x[0]]), {}, True

    def jacobian(self, x):
        self.calls["jacobian"] += 1
        return self.forward(x)[0], np.array([[-20 * x[0], 10.0], [-1.0, 0.0]]), {}, True


def test_broyden_updates_and_extension_keep_levenberg_marquardt_convergent_in_a_curved_valley():
    out = levenberg_marquardt(Rosenbrock(), np.array([-1.2, 1.0]), max_iterations=200, extend=True, broyden=True,
                              max_step=10.0)
    assert out.converged and np.allclose(out.x, [1.0, 1.0], atol=1e-6) and out.loss < 1e-12
    plain = levenberg_marquardt(Rosenbrock(), np.array([-1.2, 1.0]), max_iterations=200, max_step=10.0)
    assert np.allclose(plain.x, [1.0, 1.0], atol=1e-6)
    assert out.counts["forward"] > 0  # forward-only (chord) trials were taken


class Valley:
    """A long record (n = 200 000) of a model linear in two nearly collinear parameters: r = A x - y.

    The columns are 0.99995 correlated, so the scaled Gauss-Newton Hessian has a condition number near
    4e4 and the damped steps creep along the valley; the optimum is the linear least-squares solution.
    """

    n_runs = 0

    def __init__(self, seed=3):
        rng = np.random.default_rng(seed)
        t = np.linspace(0.0, 1.0, 200_000)
        a = np.sin(7.0 * t)
        self.A = np.stack([a, a + 0.01 * np.cos(3.0 * t)], axis=1)
        self.y = self.A @ np.array([1.0, 2.0]) + 0.05 * rng.standard_normal(t.size)
        self.calls = {"forward": 0, "jacobian": 0}

    def values(self, x):
        return {"x1": float(x[0]), "x2": float(x[1])}

    def forward(self, x):
        self.calls["forward"] += 1
        return self.A @ x - self.y, {}, True

    def jacobian(self, x):
        self.calls["jacobian"] += 1
        return self.A @ x - self.y, self.A, {}, True


def test_long_record_valley_is_fitted_to_a_tenth_of_a_standard_error():
    # A relative-decrease rule (ftol 1e-6) stops this fit early: one standard error is worth 1/n = 5e-6 of the
    # loss.  The scale-free rule stops where the Gauss-Newton step is below 0.1 standard errors.
    problem = Valley()
    exact = np.linalg.lstsq(problem.A, problem.y, rcond=None)[0]
    r = problem.A @ exact - problem.y
    cov = (r @ r) / (r.size - 2) * np.linalg.inv(problem.A.T @ problem.A)
    se = np.sqrt(np.diag(cov))
    out = levenberg_marquardt(problem, np.array([3.0, 0.5]), max_iterations=100, max_step=10.0)
    assert out.converged and out.criterion == "standard-errors", out.reason
    assert out.step_se <= 0.1 and out.relative_offset <= 0.1
    assert np.all(np.abs(out.x - exact) <= 0.1 * se), ((out.x - exact) / se)
    assert out.loss <= (r @ r) * (1 + 1e-12)


def test_a_stall_is_detected_and_remedied():
    # With the damping held large the steps creep (each well under half the Gauss-Newton step); the stall
    # remedy (a search along the Gauss-Newton step) finishes the fit in fewer iterations than creeping would.
    problem = Valley()
    out = levenberg_marquardt(problem, np.array([3.0, 0.5]), max_iterations=100, max_step=10.0, stall_steps=2)
    creep = levenberg_marquardt(Valley(), np.array([3.0, 0.5]), max_iterations=100, max_step=10.0, stall_steps=10_000)
    assert out.converged and out.stalls >= 1
    assert out.iterations < creep.iterations, (out.iterations, creep.iterations)


def test_a_non_finite_start_is_refused():
    class Broken(Valley):
        def jacobian(self, x):
            r, j, p, ok = super().jacobian(x)
            return r * np.nan, j, p, ok

    with pytest.raises(Exception, match="not finite.*Suggested solution"):
        levenberg_marquardt(Broken(), np.array([3.0, 0.5]))


def test_a_first_stage_stops_on_its_updated_jacobian_and_the_next_fit_finishes_on_the_exact_one():
    """Calibration's staged fit (a rounding stage continues the first): ``exact=False`` judges convergence on the
    current Jacobian, exact or Broyden-updated, at a looser tolerance, and ends without refreshing it; the
    continuation ends on the exact Jacobian at the one-stage fit's optimum (within 0.1 of its standard errors)."""
    start = np.array([np.log(1.0), np.log(5.0), 0.0])
    options = dict(max_iterations=60, profile=True, extend=True, broyden=True)
    one = Sinusoid()
    whole = levenberg_marquardt(one, start, **options)
    two = Sinusoid()
    first = levenberg_marquardt(two, start, exact=False, step_tolerance=3.0, **options)
    after_first = dict(two.calls)
    assert first.converged and 0.1 < first.step_se <= 3.0 and first.jacobian is None  # stopped on an updated Jacobian
    second = levenberg_marquardt(two, first.x, **options)
    assert second.converged and second.criterion == "standard-errors" and second.step_se <= 0.1
    assert np.allclose(second.jacobian, two.full_jacobian(second.x))  # the end is exact again
    s2 = whole.loss / (T.size - 3)
    se = np.sqrt(s2 * np.diag(np.linalg.inv(whole.jacobian.T @ whole.jacobian)))
    assert np.all(np.abs(second.x - whole.x) <= 0.1 * se), (second.x - whole.x) / se
    # the first stage saved the iterations and the exact Jacobian that the tight criterion needs; a rounding stage
    # changes the residual, so the continuation computes its own at the start anyway
    assert after_first["jacobian"] < one.calls["jacobian"], (after_first, one.calls)


def test_a_continuation_started_on_the_first_stages_jacobian_saves_jacobians_and_ends_on_the_exact_one():
    """``jacobian0``: the first stage's last (updated) Jacobian starts the continuation as an updated one, so its
    start is a forward and its first trial a chord step; it still ends on the exact Jacobian, at the optimum of the
    cold continuation (within 0.1 of its standard errors), with fewer Jacobians.  A Jacobian of another shape is
    not used (the start computes the exact one)."""
    start = np.array([np.log(1.0), np.log(5.0), 0.0])
    options = dict(max_iterations=60, profile=True, extend=True, broyden=True)
    first = levenberg_marquardt(Sinusoid(), start, exact=False, step_tolerance=3.0, **options)
    assert first.approximate_jacobian is not None and first.approximate_jacobian.shape == (T.size, 2)
    cold_problem, warm_problem = Sinusoid(), Sinusoid()
    cold = levenberg_marquardt(cold_problem, first.x, **options)
    warm = levenberg_marquardt(warm_problem, first.x, jacobian0=first.approximate_jacobian, **options)
    assert warm.history[0]["forward"] == 1 and warm.history[0]["jacobian"] == 0  # the start is a forward
    assert warm.converged and warm.criterion == "standard-errors" and warm.step_se <= 0.1
    assert np.allclose(warm.jacobian, warm_problem.full_jacobian(warm.x))  # the end is exact
    s2 = cold.loss / (T.size - 3)
    se = np.sqrt(s2 * np.diag(np.linalg.inv(cold.jacobian.T @ cold.jacobian)))
    assert np.all(np.abs(warm.x - cold.x) <= 0.1 * se), (warm.x - cold.x) / se
    assert warm_problem.calls["jacobian"] < cold_problem.calls["jacobian"], (warm_problem.calls, cold_problem.calls)
    wrong = Sinusoid()
    other = levenberg_marquardt(wrong, first.x, jacobian0=np.ones((5, 2)), **options)
    assert other.history[0]["jacobian"] == 1 and np.allclose(other.x, cold.x)
