"""``assemble`` builds the whole model (floats, ropes, mooring) with one mooring default used everywhere."""

import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax.model import (DEFAULT_MOORING, MOORING_MODELS, assemble, dof_spring, force_elements, quasi_static_mooring,
                          ropes_from_array)
from fpvjax.sim import case_model, static_residual


def _same_leaves(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_assemble_includes_the_arrays_ropes_and_mooring(db, array):
    model = assemble(array, db)
    explicit = assemble(array, db, forces=(ropes_from_array(array), quasi_static_mooring(array)))
    assert [e.name for e in model.forces] == ["ropes", "mooring"]
    _same_leaves(model, explicit)  # the default is exactly the array's ropes + quasi-static lines
    _same_leaves(case_model(array, None, db=db)[0], model)  # case_model without a case adds nothing more
    assert assemble(array, db, forces=()).forces == ()
    _same_leaves(model.without_forces("mooring"), assemble(array, db, forces=(ropes_from_array(array),)))
    with pytest.raises(KeyError, match="no force element 'rope'"):
        model.without_forces("rope")
    # (mooring="lumped" reaching the lines: test_statics_modal's slow lumped-mass statics test)


def test_extra_forces_add_their_force_exactly(db, array):
    base = assemble(array, db)
    k = np.array([3.0, 5.0, 0.0, 0.0, 0.0, 0.7])  # N/m, N m/rad
    sprung = assemble(array, db, extra_forces=(dof_spring(array.n_floats, stiffness=k),))
    assert [e.name for e in sprung.forces] == ["ropes", "mooring", "spring"]
    q = np.random.default_rng(0).normal(scale=1e-3, size=(array.n_floats, 6))  # m, rad
    added = static_residual(jnp.asarray(q.reshape(-1)), sprung) - static_residual(jnp.asarray(q.reshape(-1)), base)
    np.testing.assert_allclose(added, -(k * q).reshape(-1), rtol=1e-9, atol=1e-12)  # F = -K q of the spring alone


def test_unknown_mooring_model_is_refused_with_the_choices(array):
    with pytest.raises(ValueError, match=r"mooring = 'elastic' is unknown\. Suggested solution: use one of"):
        force_elements(array, mooring="elastic")
    with pytest.raises(ValueError, match=r"mooring = 'lumpy' is unknown"):  # even where no default lines are built
        assemble(array, None, forces=(), mooring="lumpy")


def _mooring_defaults():
    from fpvjax.calibrate import synthesize
    from fpvjax.calibrate._problem import CalibrationProblem
    from fpvjax.discover._library import truth_model
    from fpvjax.sim import run_case
    from fpvjax.sweep import sensitivity, sweep

    for f in (assemble, force_elements, case_model, run_case, synthesize, CalibrationProblem.__init__, truth_model,
              sweep, sensitivity):
        yield f.__qualname__, inspect.signature(f).parameters["mooring"].default


def test_every_entry_point_has_the_one_mooring_default():
    from fpvjax.cli._main import build_parser

    assert DEFAULT_MOORING in MOORING_MODELS
    defaults = dict(_mooring_defaults())
    parser = build_parser()
    for name, sub in parser._subparsers._group_actions[0].choices.items():
        for action in sub._actions:
            if "--mooring" in action.option_strings:
                defaults[f"fpvjax {name} --mooring"] = action.default
                assert tuple(action.choices) == MOORING_MODELS
    assert len(defaults) >= 13  # the library functions above and the CLI's model-building commands
    assert {k: v for k, v in defaults.items() if v != DEFAULT_MOORING} == {}
