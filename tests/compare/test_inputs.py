"""The guarded door (compare.inputs): its nesting scan against a brute-force count, and each refusal firing."""
import json
from typing import Annotated

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from compare import inputs

# JSON values with awkward strings: quotes, backslashes and brackets inside them must not count as nesting.
TEXT = st.text(alphabet=st.sampled_from(list('ab"\\[]{}\n')), max_size=8)
VALUES = st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | TEXT,
                      lambda inner: st.lists(inner, max_size=3) | st.dictionaries(TEXT, inner, max_size=3),
                      max_leaves=30)


def nesting(value) -> int:
    """The oracle: how deep ``value``'s lists and dicts nest, from the Python object (no text scanned)."""
    if isinstance(value, list):
        return 1 + max((nesting(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((nesting(v) for v in value.values()), default=0)
    return 0


@given(VALUES)
def test_the_scan_counts_nesting_as_the_object_has_it(value):
    text = json.dumps(value).encode()
    assert inputs.depth(text) == nesting(value)
    assert inputs.parse_json(text, "x") == value


@pytest.mark.parametrize("text, words", [
    ("[" * 65 + "]" * 65, "nests 65 deep, past the 64"),
    ('{"a": 1, "a": 2}', "the key 'a' appears twice"),
    ("[NaN]", "NaN is not a JSON number"),
    ("[-Infinity]", "-Infinity is not a JSON number"),
    ("[1e400]", "past a float's range"),
    ("[" + "7" * 41 + "]", "an integer of 41 digits"),
    ("[1, 2", "is not JSON"),
    (b"\xff", "is not UTF-8"),
])
def test_each_refusal_names_the_input(text, words):
    with pytest.raises(inputs.InputError, match=None) as refused:
        inputs.parse_json(text, "the body")
    assert words in str(refused.value) and str(refused.value).startswith("the body")


def test_the_nesting_bound_lets_in_what_records_hold():
    assert inputs.parse_json("[" * 64 + "]" * 64, "x") is not None
    assert inputs.parse_json("[" + "7" * 40 + "]", "x") == [int("7" * 40)]


def test_files_are_capped_and_lines_numbered(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_text('{"a": 1}\n\n{"b": 2}\n[3]\n')
    with pytest.raises(inputs.InputError, match="line 4 holds a list where an object goes"):
        inputs.read_json_lines(path, "results", "fix it")
    path.write_text("x" * 101)
    with pytest.raises(inputs.InputError, match="is 101 bytes, past the 100"):
        inputs.read_bytes(path, "results", 100, "fix it")
    assert inputs.read_bytes(path, "results", 101, "fix it") == b"x" * 101


class Shape(msgspec.Struct, forbid_unknown_fields=True):
    name: str
    sides: Annotated[list[Annotated[int, msgspec.Meta(ge=3)]], msgspec.Meta(description="a list of side counts, each >= 3")]
    scale: Annotated[float, msgspec.Meta(gt=0)] = 1.0


@pytest.mark.parametrize("value, words", [
    ({"sides": [3]}, "the shape has no 'name': fix it"),
    ({"name": "t", "sides": [3], "colour": 1}, "the shape has an unknown key 'colour' (it holds name, sides, scale)"),
    ({"name": 1, "sides": [3]}, "the shape's 'name' must be a string, got 1"),
    ({"name": "t", "sides": [3, 2]}, "the shape's 'sides' must be a list of side counts, each >= 3, got [3, 2]"),
    ({"name": "t", "sides": [3], "scale": 0}, "the shape's 'scale' must be a number > 0, got 0"),
    ({"name": "t", "sides": [3], "scale": "2"}, "the shape's 'scale' must be a number > 0, got a string"),
    ("t", "the shape must be an object, got a string"),
])
def test_typed_names_the_key_by_its_path_and_what_it_must_be(value, words):
    with pytest.raises(inputs.InputError) as refused:
        inputs.typed(value, Shape, "the shape", "fix it")
    assert words in str(refused.value) and str(refused.value).endswith(": fix it")


def test_typed_takes_a_value_of_its_type():
    assert inputs.typed({"name": "t", "sides": [3, 4], "scale": 2}, Shape, "the shape", "fix it") == Shape("t", [3, 4], 2.0)


def test_crop_keeps_one_line_on_a_screen():
    assert inputs.crop("a\nb") == "a"
    long = inputs.crop("x" * 100_000)
    assert len(long) == 300 and long.endswith("(100,000 characters)")
