"""Each setting's range and default is written once, in its renderer's declaration, and quoted the same
everywhere: the command line's ``--help`` and refusals, the demo's 400 messages and the renderer's own
``check_settings`` all say :meth:`Setting.describe` of the one ``Setting``, and that text holds the
declaration's numbers.
"""
import re

import pytest

from compare.cli import main
from compare.demo import params
from renderers import OURS
from renderers.registry import check_settings, declaration
from renderers.settings import Setting

CLI_SETTINGS = [(method, s) for method in OURS for s in declaration(method) if s.cli]
NUMERIC = [(method, s) for method, s in CLI_SETTINGS if s.kind in (int, float) and not s.choices]
NUMBER = re.compile(r"-?\d[\d,]*(?:\.\d+)?(?:e[+-]?\d+)?")


def _flat(text: str) -> str:
    return " ".join(text.split())


def _numbers(text: str) -> set:
    return {float(match.replace(",", "")) for match in NUMBER.findall(text)}


def _outside(setting: Setting) -> str:
    """A value its declaration refuses, as typed."""
    if setting.high is not None:
        bad = setting.high if setting.high_open else (setting.high + 1 if setting.kind is int else setting.high * 2)
    else:
        bad = setting.low if setting.low_open else setting.low - 1
    return str(int(bad)) if setting.kind is int else repr(float(bad))


def _quotes(text: str, setting: Setting) -> bool:
    """Whether ``text`` says the setting's range and default as its declaration does, numbers included."""
    said = setting.describe()
    expected = {float(v) for v in (setting.low, setting.high, setting.default) if isinstance(v, (int, float))}
    if setting.low == 0 and setting.low_open and "positive" in said:
        expected.discard(0.0)  # "a positive number": the bound said in words
    return said in _flat(text) and expected <= _numbers(said)


@pytest.fixture(scope="module")
def render_help():
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        main(["render", "--help"])
    return out.getvalue()


def test_the_checker_catches_a_number_typed_again():
    max_steps = next(s for _, s in NUMERIC if s.name == "max_steps")
    assert _quotes(f"DE evaluations per ray: {max_steps.describe()}", max_steps)
    assert not _quotes("DE evaluations per ray: a whole number from 1 to 1,000,000 (default 512)", max_steps)
    assert not _quotes(max_steps.describe().replace("512", "256"), max_steps)


@pytest.mark.parametrize("method, setting", CLI_SETTINGS, ids=[f"{m}-{s.name}" for m, s in CLI_SETTINGS])
def test_help_quotes_the_declaration(render_help, method, setting):
    assert setting.flag in render_help
    assert _quotes(render_help, setting), (setting.describe(), render_help)


@pytest.mark.parametrize("method, setting", NUMERIC, ids=[f"{m}-{s.name}" for m, s in NUMERIC])
def test_refusals_quote_the_declaration(tmp_path, capsys, method, setting):
    bad = _outside(setting)
    with pytest.raises(ValueError) as refused:
        check_settings(method, **{setting.name: setting.kind(float(bad))})
    assert _quotes(str(refused.value), setting), str(refused.value)

    code = main(["render", "--method", method, setting.flag, bad, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and setting.flag in err[0]
    assert _quotes(err[0], setting), err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", params.MARCH_PARAMETERS)
def test_the_demo_refuses_with_the_declarations_words(name):
    setting = next(s for s in declaration("march") if s.name == name)
    bad = "half" if setting.choices else _outside(setting)
    with pytest.raises(params.BadParameter) as refused:
        params.parse_request(f"method=march&{name}={bad}")
    assert refused.value.parameter == name
    assert _quotes(str(refused.value), setting), str(refused.value)
    # Missing, it takes the declaration's default.
    assert dict(params.parse_request("method=march").march)[name] == setting.default


def test_the_demo_step_cap_is_its_own_and_below_the_declaration():
    max_steps = next(s for s in declaration("march") if s.name == "max_steps")
    assert params.MAX_STEPS < max_steps.high
    with pytest.raises(params.BadParameter, match=f"at most {params.MAX_STEPS:,} on the demo server"):
        params.parse_request(f"method=march&max_steps={params.MAX_STEPS + 1}")
