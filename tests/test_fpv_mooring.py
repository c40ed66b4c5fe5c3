"""Anchored catenary lines with seabed contact against MoorPy's catenary, and the mooring element's loads."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from moorpy.Catenary import catenary

from fpvjax.array import lattice_array
from fpvjax.model import anchored_mooring, solve_anchored_catenary

CASES = [  # (X, Z, L, EA, w): resting on the seabed (stiff, elastic, chain-like), and fully suspended
    (420.0, 100.0, 500.0, 5e8, 1000.0),
    (450.0, 100.0, 500.0, 5e8, 1000.0),
    (380.0, 150.0, 500.0, 1e8, 800.0),
    (175.0, 30.0, 200.0, 1e7, 50.0),
    (430.0, 100.0, 500.0, 2e6, 1000.0),
    (300.0, 250.0, 410.0, 3e8, 1500.0),
]


@pytest.mark.parametrize("x, z, length, ea, w", CASES)
def test_anchored_catenary_matches_moorpy(x, z, length, ea, w):
    fah, fav, fbh, fbv, _ = catenary(x, z, length, ea, w, CB=0, depth=z)
    h, vf = solve_anchored_catenary(x, z, length, ea, w)
    assert float(h) == pytest.approx(abs(fbh), rel=5e-3)
    assert float(vf) == pytest.approx(abs(fbv), rel=5e-3)
    on_seabed = float(vf) < w * length
    assert on_seabed == (fav == 0.0)  # MoorPy's anchor carries no vertical load exactly when line rests on the bottom
    # the anchor's horizontal load equals the fairlead's (frictionless seabed)
    assert abs(fah) == pytest.approx(abs(fbh), rel=1e-12)


def test_anchored_catenary_gradient_is_the_implicit_one():
    x, z, length, ea, w = CASES[0]
    g = jax.grad(lambda s: solve_anchored_catenary(s, z, length, ea, w)[0])(x)
    step = 1e-3
    fd = (float(solve_anchored_catenary(x + step, z, length, ea, w)[0])
          - float(solve_anchored_catenary(x - step, z, length, ea, w)[0])) / (2 * step)
    assert float(g) == pytest.approx(fd, rel=1e-6)
    assert float(g) > 0  # moving the fairlead away raises the horizontal tension


def test_mooring_element_pulls_towards_the_anchor(db):
    arr = lattice_array(2, 3, mooring=False)
    from fpvjax.model import assemble

    fx, fy, fz = arr.hole_global_position("body1.sw")
    anchor = (fx - 12.0 * 0.6, fy - 12.0 * 0.8, -2.245)
    el = anchored_mooring(arr, [{"name": "anchor1", "fairlead": "body1.sw", "anchor": anchor, "length": 14.0,
                                 "ea": 1e4, "weight": 0.05}])
    model = assemble(arr, db, forces=(el,))
    loads = np.asarray(el(0.0, jnp.zeros((6, 6)), jnp.zeros((6, 6)), None, model)[0])
    h, vf = solve_anchored_catenary(12.0, fz + 2.245, 14.0, 1e4, 0.05)
    np.testing.assert_allclose(loads[0, :3], [-0.6 * float(h), -0.8 * float(h), -float(vf)], rtol=1e-9)
    assert np.abs(loads[1:]).max() == 0.0
    tension = float(el.outputs(0.0, jnp.zeros((6, 6)), jnp.zeros((6, 6)), None, model)["anchor1_tension"])
    assert tension == pytest.approx(float(np.hypot(h, vf)), rel=1e-12)
    with pytest.raises(ValueError, match="weight must be a positive number"):
        anchored_mooring(arr, [{"name": "a", "fairlead": "body1.sw", "anchor": anchor, "length": 14.0, "ea": 1e4,
                                "weight": -1.0}])


def test_anchor_lines_are_array_data(tmp_path):
    from fpvjax.array import AnchorLine, ArrayDefinitionError, load_array, save_array
    from fpvjax.cases import hinged_array
    from fpvjax.model import force_elements

    arr = hinged_array(2, 2)
    assert len(arr.anchor_lines) == 4
    save_array(arr, tmp_path / "h.toml")
    assert load_array(tmp_path / "h.toml") == arr
    assert [e.name for e in force_elements(arr)] == ["ropes", "anchors", "hinges", "fenders"]
    bad = AnchorLine("a1", "body1.sw", (0.0, 0.0, -40.0), 30.0, 1e8, 1e3)
    with pytest.raises(ArrayDefinitionError, match=r"anchor_lines\[a1\]\.anchor z = -40.0 m lies below the seabed"):
        arr.replace(anchor_lines=(bad,))
