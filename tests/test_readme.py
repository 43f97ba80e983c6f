"""The README's first screen: the answer box is the committed report's own, the two commands are CI's, links work."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
REPORT = ROOT / "reports" / "default" / "README.md"
BOX_START, BOX_END = "<!-- answer box:", "<!-- end of the answer box -->"


def readme_box(text: str) -> list[str]:
    """The bullet lines between the README's answer-box markers."""
    body = text[text.index(BOX_START):text.index(BOX_END)]
    return [line[2:] for line in body.splitlines() if line.startswith("- ")]


def report_box(text: str) -> list[str]:
    """The bullet lines under the report's '**The answer**' paragraph (compare/bench/report/crossover.py)."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("**The answer**"))
    out = []
    for line in lines[start + 1:]:
        if line.startswith("- "):
            out.append(line[2:])
        elif out:
            break
    return out


def test_the_readme_answer_box_is_the_committed_reports():
    box = readme_box(README.read_text())
    assert len(box) == 3 and box == report_box(REPORT.read_text())


def test_the_box_check_fails_when_the_two_differ():
    text = README.read_text()
    changed = text.replace(readme_box(text)[0], readme_box(text)[0].replace("fastest", "slowest"), 1)
    assert readme_box(changed) != report_box(REPORT.read_text())


def test_the_first_screen_holds_the_answer_the_picture_the_packages_and_the_two_commands():
    lines = README.read_text().splitlines()
    first = "\n".join(lines[:45])
    assert BOX_END in first and "decision_map.png" in first and "apt-get install" in first
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(), re.S)
    commands = blocks[0].strip().splitlines()
    assert len(commands) == 2 and "compare report" in commands[0] and "pytest" in commands[1]
    assert first.index("apt-get install") < first.index(commands[0])  # the packages before what needs them
    assert commands[1] in (ROOT / ".ci" / "run").read_text()
    assert len(lines) < 150


def test_no_run_log_in_the_readme():
    text = README.read_text()
    assert not re.search(r"\d\d:\d\d UTC|last stop|this stop", text)


def test_every_relative_link_and_picture_of_the_readme_and_docs_exists():
    for page in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if re.match(r"https?:|#|mailto:", target):
                continue
            path = (page.parent / target.split("#")[0]).resolve()
            assert path.exists(), (page.name, target)


@pytest.mark.gl
def test_the_readme_check_example_runs_as_written_and_passes(tmp_path, monkeypatch, gl_context):
    from compare import cli

    text = README.read_text()
    python = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    line = next(line for line in text.splitlines() if "compare check --frame" in line)
    monkeypatch.chdir(tmp_path)
    exec(compile(python, "README.md", "exec"), {})
    assert (tmp_path / "mine.npz").is_file()
    assert cli.main(shlex.split(line)[3:]) == 0  # ours, saved as a user would: a pass
    assert (tmp_path / "out" / "mine" / "check.json").is_file()
