"""The array as data: TOML round trip, lattice builder, and every validation rule."""

import dataclasses
import math

import pytest

from fpvjax.array import (
    ArrayDefinitionError,
    array_from_dict,
    array_to_dict,
    default_array,
    lattice_array,
    load_array,
    save_array,
)


def test_default_array_is_the_reference_3x2(array):
    assert array.n_floats == 6
    assert array.float_names == tuple(f"body{i}" for i in range(1, 7))
    # upwave row x < 0, numbered from -y to +y
    assert [f.x < 0 for f in array.floats] == [True] * 3 + [False] * 3
    assert [f.y for f in array.floats[:3]] == sorted(f.y for f in array.floats[:3])
    # extents from the spec: 173.3 mm along x, 178.3 mm along y
    t = array.float_types[0]
    xs = [f.x for f in array.floats]
    ys = [f.y for f in array.floats]
    assert max(xs) - min(xs) + t.length == pytest.approx(0.1733, abs=1e-6)
    assert max(ys) - min(ys) + t.width == pytest.approx(0.1783, abs=1e-6)
    # 14 straight ropes at the facing-hole distance (gap + 2 x 7.5 mm / sqrt 2), 4 diagonal in two X
    kinds = [r.kind for r in array.ropes]
    assert kinds.count("straight") == 14 and kinds.count("diagonal") == 4
    straight = [array.rope_static_length(r) for r in array.ropes if r.kind == "straight"]
    assert straight == pytest.approx([0.0167 + 2 * 0.0075 / math.sqrt(2)] * 14, abs=1e-9)
    assert all(array.rope_static_length(r) - array.rope_unstretched_length(r) == pytest.approx(1e-5) for r in array.ropes)
    assert {array.rope_stiffness(r) for r in array.ropes} == {183.0, 130.0}
    # four lines at 4 deg rise, 0.245 N pretension, 0.95 N/m springs
    assert len(array.mooring_lines) == 4
    for m in array.mooring_lines:
        fx, fy, fz = array.hole_global_position(m.fairlead)
        dz = m.pulley[2] - fz
        horiz = math.hypot(m.pulley[0] - fx, m.pulley[1] - fy)
        assert math.degrees(math.atan2(dz, horiz)) == pytest.approx(4.0)
        assert (m.pretension, m.spring_stiffness) == (0.245, 0.95)


def test_toml_round_trip_and_builder_agree(tmp_path, array):
    path = tmp_path / "a.toml"
    save_array(array, path)
    again = load_array(path)
    assert array_to_dict(again) == array_to_dict(array)
    built = lattice_array(2, 3, name="upm-3x2")
    assert array_to_dict(built) == array_to_dict(array)


def test_lattice_builder_scales_to_other_sizes():
    a = lattice_array(4, 5)
    assert a.n_floats == 20
    # straight: 2 per neighbour pair; diagonal: 2 per interior junction
    pairs = 3 * 5 + 4 * 4
    assert sum(r.kind == "straight" for r in a.ropes) == 2 * pairs
    assert sum(r.kind == "diagonal" for r in a.ropes) == 2 * 3 * 4


def _data():
    return array_to_dict(default_array())


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["float_types"]["pontoon"].update(length=-0.07), r"float_types\.pontoon\.length must be positive"),
        (lambda d: d["float_types"]["pontoon"].update(width=0.0), r"float_types\.pontoon\.width must be positive"),
        (lambda d: d["float_types"]["pontoon"].update(draft=0.02), r"draft = 0\.02 m is not less than its height"),
        (lambda d: d["float_types"]["pontoon"].update(mass=0.015), r"displaced mass .* differs from mass = 0\.015 kg by 9\.99 %"),
        (lambda d: d["floats"][1].update(y=-0.05), r"floats body1 .* and body2 .* overlap in plan"),
        (lambda d: d["ropes"][0].update(a="body1.zz"), r"float 'body1' has no hole 'zz'. Suggested solution: use one of"),
        (lambda d: d["ropes"][0].update(b="body9.sw"), r"names float 'body9', which does not exist"),
        (lambda d: d["float_types"]["pontoon"].update(colour="red"), r"unknown key\(s\) \['colour'\]"),
        (lambda d: d.update(wind=3), r"array file: unknown key\(s\) \['wind'\]"),
        (lambda d: d["ropes"][0].update(ea=10.0), r"give exactly one of stiffness"),
        (lambda d: d["mooring_lines"][0].update(model="catenary"), r"model = 'catenary' is unknown"),
        (lambda d: d["environment"].update(water_depth=-2.0), r"environment\.water_depth must be positive"),
    ],
)
def test_validation_rules_name_the_field_and_the_fix(mutate, message):
    data = _data()
    mutate(data)
    with pytest.raises(ArrayDefinitionError, match=message):
        array_from_dict(data)


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(ArrayDefinitionError, match="does not exist"):
        load_array(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed")
    with pytest.raises(ArrayDefinitionError, match="is not valid TOML"):
        load_array(bad)


def test_replace_revalidates(array):
    with pytest.raises(ArrayDefinitionError, match="no floats"):
        dataclasses.replace(array, floats=(), ropes=(), mooring_lines=())
