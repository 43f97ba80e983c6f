"""renderers.settings: a declaration checks what it declares, refuses the rest, and says so in its own words."""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from renderers.settings import Setting, defaults, find, validate

STEPS = Setting("max_steps", int, 512, "steps", low=1, high=10_000_000)
EPS = Setting("eps", float, 0.01, "threshold", low=0.0, low_open=True, high=1e3)
RELAX = Setting("relax", float, 1.2, "relaxation", low=1.0, high=2.0, high_open=True)
NEAR = Setting("near", float, None, "near", low=0.0, low_open=True, high=1e30, high_open=True, none=True,
               default_text="hugs what is drawn")
SHAPE = Setting("shape", str, "planes", "shape", choices=("planes", "exact"))
PACKET = Setting("packet", int, 4, "packet", choices=(1, 2, 4))
FLAG = Setting("multisample", bool, True, "msaa")


@pytest.mark.parametrize("setting, words", [
    (STEPS, "a whole number from 1 to 10,000,000 (default 512)"),
    (EPS, "a positive number up to 1000 (default 0.01)"),
    (RELAX, "a number from 1 to below 2 (default 1.2)"),
    (NEAR, "a positive number below 1e+30 (default: hugs what is drawn)"),
    (SHAPE, "one of planes, exact (default planes)"),
    (PACKET, "one of 1, 2, 4 (default 4)"),
    (FLAG, "True or False (default True)"),
    (Setting("fixed_step", float, 0.0, "step", low=0.0), "a number >= 0 (default 0)"),
    (Setting("rays", int, 64, "rays", low=1), "a whole number >= 1 (default 64)"),
])
def test_describe_says_the_range_and_the_default(setting, words):
    assert setting.describe() == words
    with pytest.raises(ValueError) as refused:
        setting.check("nonsense")
    assert str(refused.value) == f"{setting.name} must be {words}, got 'nonsense'"


@pytest.mark.parametrize("setting, good, bad", [
    (STEPS, [1, 512, np.int64(7), 10_000_000], [0, 10_000_001, 2.5, 512.0, True, None, "512"]),
    (EPS, [1e-9, 0.01, 1000, np.float32(0.5)], [0, -1, 1000.5, float("nan"), float("inf"), True, None]),
    (RELAX, [1, 1.0, 1.999], [0.999, 2, 2.0, None]),
    (NEAR, [None, 1e-30, 5.0], [0, -1.0, 1e30, float("inf")]),
    (SHAPE, ["planes", "exact"], ["plane", 1, None]),
    (PACKET, [1, 2, 4], [3, 4.5, True]),
    (FLAG, [True, False], [1, 0, "True", None]),
])
def test_check_keeps_what_fits_and_refuses_the_rest(setting, good, bad):
    for value in good:
        checked = setting.check(value)
        assert checked == (setting.default if value is None else value)
        assert checked is None or type(checked) is setting.kind  # numpy numbers come back as Python ones
    for value in bad:
        with pytest.raises(ValueError, match=f"^{setting.name} must be"):
            setting.check(value)


def test_a_refusal_can_name_the_flag():
    with pytest.raises(ValueError, match=r"^--max-steps must be a whole number from 1 to 10,000,000 \(default 512\), "
                                         r"got 0$"):
        STEPS.check(0, "--max-steps")
    assert STEPS.flag == "--max-steps"


@pytest.mark.parametrize("setting, text, value", [(STEPS, "700", 700), (STEPS, " +9 ", 9), (EPS, "1e-3", 1e-3),
                                                  (SHAPE, "exact", "exact"), (FLAG, "false", False)])
def test_parse_reads_typed_text(setting, text, value):
    assert setting.parse(text) == value


@pytest.mark.parametrize("setting, text", [(STEPS, "1e3"), (STEPS, "1.5"), (STEPS, "1234567890123"), (STEPS, "0"),
                                           (EPS, "nan"), (EPS, "abc"), (EPS, "2000"), (SHAPE, "sphere"),
                                           (FLAG, "yes")])
def test_parse_refuses_with_the_same_words(setting, text):
    with pytest.raises(ValueError, match=f"^--x must be {setting._span()}"):
        setting.parse(text, "--x")


def test_validate_fills_defaults_and_names_an_unknown_setting():
    declaration = (STEPS, EPS, NEAR)
    assert validate(declaration, {}, "march") == {"max_steps": 512, "eps": 0.01, "near": None}
    assert validate(declaration, {"eps": 0.5, "near": None}, "march")["eps"] == 0.5
    with pytest.raises(ValueError, match="^march has no such setting 'steps': use max_steps, eps, near$"):
        validate(declaration, {"steps": 3}, "march")
    with pytest.raises(ValueError, match="^exact has no such setting 'x': use none$"):
        validate((), {"x": 1}, "exact")
    assert defaults(declaration) == {"max_steps": 512, "eps": 0.01, "near": None}
    assert find(declaration, "eps") is EPS
    with pytest.raises(KeyError, match="max_steps, eps, near"):
        find(declaration, "relax")


@given(low=st.floats(-1e6, 1e6), span=st.floats(1e-3, 1e6), t=st.floats(0, 1), low_open=st.booleans(),
       high_open=st.booleans())
def test_bounds_hold_exactly(low, span, t, low_open, high_open):
    high = low + span
    setting = Setting("x", float, low + span / 2, "x", low=low, high=high, low_open=low_open, high_open=high_open)
    inside = low + t * span
    fits = (inside > low if low_open else inside >= low) and (inside < high if high_open else inside <= high)
    if fits:
        assert setting.check(inside) == inside
    else:
        with pytest.raises(ValueError):
            setting.check(inside)
    for outside in (low - span, high + span):
        with pytest.raises(ValueError):
            setting.check(outside)


@given(value=st.integers(-10**13, 10**13))
def test_whole_numbers_fit_exactly_their_range(value):
    if 1 <= value <= 10_000_000:
        assert STEPS.check(value) == value and STEPS.parse(str(value)) == value
    else:
        with pytest.raises(ValueError):
            STEPS.check(value)
        with pytest.raises(ValueError):
            STEPS.parse(str(value))
