"""Compilation a fit does not wait for: the simulation programs are kept by JAX's persistent cache (no host
callbacks in them), and a fit's forward program compiles on another core beside its first Jacobian."""

import logging

import equinox as eqx
import jax
import jax.numpy as jnp
import pytest

import fpvjax.calibrate._evaluations as evaluations
from fpvjax.calibrate import CalibrationProblem, synthesize
from fpvjax.calibrate._residuals import group_forward

FIT = ["damping.quadratic.surge", "ropes.straight.stiffness"]
DURATION = 1.7  # a record length no other test uses: its programs are compiled here, not found in memory


@pytest.fixture(scope="module")
def problem():
    run = synthesize("WR3", duration=DURATION, seed=11)
    return CalibrationProblem(run, FIT)


def _arguments(pb):
    u, taus = pb.split(pb.x0)
    return jnp.asarray(u), jnp.asarray(taus), pb.groups[0], pb._profile()


def test_diffrax_checks_traced_inside_fpvjax_solves_are_not_host_callbacks():
    """diffrax checks its SaveAt times at run time; under equinox's default each check is a host callback
    (``xla_ffi_python_cpu_callback``), and JAX keeps no program with one in its persistent cache."""
    import diffrax

    from fpvjax.sim._simulate import checks_as_nan

    def solve(y0, ts):
        return diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, a: -y), diffrax.Tsit5(), 0.0, 1.0, 0.1, y0,
                                   saveat=diffrax.SaveAt(ts=ts), throw=False).ys

    # Two functions and two lengths: jit keeps a trace per function and shapes (equinox's check too), and the setting
    # acts when a check is traced.
    with checks_as_nan():
        assert "callback" not in jax.jit(lambda y, t: solve(y, t)).lower(1.0, jnp.linspace(0.0, 1.0, 13)).as_text()
    outside = jax.jit(lambda y, t: solve(y, t)).lower(1.0, jnp.linspace(0.0, 1.0, 14)).as_text()
    assert "callback" in outside  # what the cache refused
    # the user's own checks still raise: the setting holds only while fpvjax traces its solves
    assert __import__("sys").modules["equinox._errors"].EQX_ON_ERROR == "raise"
    with pytest.raises(Exception, match="negative"):
        jax.jit(lambda x: eqx.error_if(x, x < 0, "negative"))(jnp.asarray(-1.0)).block_until_ready()


def test_the_calibration_forward_program_has_no_host_callback(problem):
    text = group_forward.lower(*_arguments(problem)).as_text()
    assert "diffeqsolve" in text and "callback" not in text


def test_forward_compiles_beside_the_jacobian_and_is_not_compiled_again(problem, monkeypatch, caplog):
    monkeypatch.setattr(evaluations, "usable_cores", lambda: 1)
    assert problem.compile_forward_in_background(problem.x0) is False  # one core: nothing to overlap
    monkeypatch.setattr(evaluations, "usable_cores", lambda: 2)
    assert problem.compile_forward_in_background(problem.x0) is True
    assert problem.compile_forward_in_background(problem.x0) is False  # already under way
    thread = problem._forward_program._thread
    thread.join()  # its own compilation is not counted below
    jax.config.update("jax_log_compiles", True)
    try:
        with caplog.at_level(logging.DEBUG, logger="jax"):
            _, r, _, ok = problem.profiled_forward(problem.x0)
            r_plain, _, ok_plain = problem.forward(problem.x0)
    finally:
        jax.config.update("jax_log_compiles", False)
    assert not thread.is_alive() and problem._forward_program._thread is None
    compiled = [m for m in caplog.messages if "group_forward" in m and "ompil" in m]
    assert compiled == [], compiled  # both kinds of forward ran the program compiled in the background
    assert ok and ok_plain and r.shape == r_plain.shape and bool(jnp.all(jnp.isfinite(r)))
    assert problem.compile_forward_in_background(problem.x0) is False  # compiled: not again
