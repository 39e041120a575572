"""core/toml_writer: what it writes reads back (tomllib) as the same values."""

import math
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cspace_geodesic.core.toml_writer import toml_dumps


def test_a_robot_shaped_table_round_trips():
    table = {
        "name": "panda \"mbm\" \\ é\t\x01",
        "goal": "goal",
        "joints": ["a", "b"],
        "count": 3,
        "flag": False,
        "nested_list": [[1.0, 2.5e-300], [], [-0.0]],
        "fixed": {"panda_finger_joint1": 0.065},
        "limits": {"a": [-2.9671, 2.9671], "joint with space": [0.1, 0.2]},
        "empty": {},
        "configurations": {"start": [0.1 + 0.2, 1e16, -1e-7]},
        "scene": {"obstacles": [
            {"name": "box", "size": [0.7, 0.7, 0.04], "sub": {"x": 1}},
            {"name": "mesh", "file": "out-mesh-0123.stl", "scale": [1.0, 1.0, 1.0]},
        ]},
    }
    text = toml_dumps(table, header="line one\nline two")
    assert text.startswith("# line one\n# line two\n")
    assert tomllib.loads(text) == table
    assert "[scene]" not in text and "[[scene.obstacles]]" in text and "[empty]" in text


def test_floats_read_back_bit_for_bit_and_inf_nan():
    values = [0.1, 1 / 3, 5e-324, 1.7976931348623157e308, -2.0, 12345678.901234567]
    back = tomllib.loads(toml_dumps({"v": values, "i": math.inf, "n": math.nan}))
    assert back["v"] == values and back["i"] == math.inf and math.isnan(back["n"])


@pytest.mark.parametrize("bad", [{"x": None}, {"x": {1, 2}}, {1: 2}, {"x": [{"a": 1}, 2]},
                                 {"x": [[{"a": 1}]]}])
def test_unwritable_values_are_type_errors(bad):
    with pytest.raises(TypeError):
        toml_dumps(bad)


scalars = st.one_of(st.text(), st.integers(-2**63, 2**63 - 1), st.booleans(),
                    st.floats(allow_nan=False))
keys = st.text(min_size=1, max_size=8)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3), max_leaves=6)
tables = st.recursive(
    st.dictionaries(keys, values, max_size=4),
    lambda inner: st.dictionaries(keys, st.one_of(values, inner, st.lists(inner, min_size=1,
                                                                          max_size=2)),
                                  max_size=4),
    max_leaves=8)


@settings(max_examples=200, deadline=None)
@given(tables)
def test_any_table_round_trips(table):
    assert tomllib.loads(toml_dumps(table)) == table
