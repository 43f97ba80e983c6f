"""ARCHITECTURE.md's "where a new thing goes", followed to the letter in a copy of the tree: a newcomer adds a
peer by its steps alone (one module under ``renderers/peers/`` and one ``registry.Technique`` record), the
copy's git status shows those two paths and nothing else, and everything the records feed picks the new
technique up: the method list, ``--method``, the sweep's peers group, the report's "what differs", the shared
registry and settings tests, and ``render`` + ``check`` from the command line.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NAME = "peer-walkthrough"

PEER_MODULE = '''"""peer-walkthrough: the exact float64 intersector, relabelled: a peer that exists to walk the steps."""
from __future__ import annotations

import dataclasses

from scenes import Scene

from .. import exact
from ..frame import Frame
from ..settings import Setting, validate
from . import require_scene

SETTINGS = (Setting("batch", int, 4096, "rays per batch (it changes nothing but the batching)", low=1, high=1 << 20),)


def check_settings(**settings) -> dict:
    return validate(SETTINGS, settings, "peer-walkthrough")


def render(scene: Scene, **settings) -> Frame:
    require_scene(scene)
    check_settings(**settings)
    return dataclasses.replace(exact.render(scene), method="peer-walkthrough")
'''

RECORD = '''    Technique("peer-walkthrough", "renderers.peers.walkthrough", "peer", "trace", differs=(
        "the exact float64 intersector under another name")),
'''

# What the copy runs once the two steps are done; each line fails loudly when a derived list missed the record.
PICKED_UP = f'''
from renderers import registry
from compare.bench.runs import sweep
from compare.bench.report import writer
from compare.cli import main
import contextlib, io

assert "{NAME}" in registry.PEERS and registry.PEER_OF["{NAME}"] == "trace"
assert ("{NAME}", {{}}) in sweep.peer_cases()
assert "float64 intersector" in writer.PEER_DIFFERENCES["{NAME}"]
help_text = io.StringIO()
with contextlib.redirect_stdout(help_text), contextlib.suppress(SystemExit):
    main(["render", "--help"])
assert "{NAME}," in help_text.getvalue()  # a --method choice
'''


EFFECT_UNIT = '''"""Tint: a colour multiply no technique draws yet (the walk-through's effect)."""
from __future__ import annotations

from ..unit import Effect

UNIT = Effect("tint")
'''
EFFECT_CELL = ('    "tint": ("not built", "a colour multiply in the colour pass is the usual way: one more uniform, no '
               'extra pass"),\n')
OURS_PACKAGES = ("renderers/raster/__init__.py", "renderers/trace/__init__.py", "renderers/march/__init__.py")


def _insert_after(path: Path, anchor: str, text: str) -> None:
    source = path.read_text()
    assert source.count(anchor) == 1, f"{path.name}: the step's anchor {anchor!r} is not there once"
    at = source.index(anchor) + len(anchor)
    path.write_text(source[:at] + text + source[at:])


def _tracked_copy(into: Path) -> None:
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True).stdout
    for name in filter(None, files.decode().split("\0")):
        source = ROOT / name
        if source.is_file():
            (into / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, into / name)
    git = ["git", "-C", str(into), "-c", "user.name=walkthrough", "-c", "user.email=walkthrough@localhost"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-qm", "the tree as it is"], check=True)


def _run(copy: Path, *args, timeout=300):
    env = {**os.environ, "PYTHONPATH": str(copy), "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run([sys.executable, *args], cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)


def _copy(tmp_path_factory, name: str) -> Path:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("the walk-through copies the tracked files, which needs git and a checkout")
    copy = tmp_path_factory.mktemp(name)
    _tracked_copy(copy)
    return copy


@pytest.fixture(scope="module")
def copy_with_a_new_peer(tmp_path_factory):
    copy = _copy(tmp_path_factory, "walkthrough")
    (copy / "renderers/peers/walkthrough.py").write_text(PEER_MODULE)
    registry = copy / "renderers/registry.py"
    text = registry.read_text()
    last = text.index("\n)\n# The lists every caller reads")
    registry.write_text(text[:last + 1] + RECORD + text[last + 1:])
    return copy


def test_the_steps_touch_the_two_paths_they_name(copy_with_a_new_peer):
    status = subprocess.run(["git", "-C", str(copy_with_a_new_peer), "status", "--porcelain"],
                            capture_output=True, text=True, check=True).stdout.splitlines()
    assert sorted(line[3:] for line in status) == ["renderers/peers/walkthrough.py", "renderers/registry.py"]
    steps = (ROOT / "ARCHITECTURE.md").read_text()
    assert "- **A peer**: a module in `renderers/peers/`" in steps and "one registry entry" in steps


def test_everything_the_records_feed_picks_the_new_peer_up(copy_with_a_new_peer):
    done = _run(copy_with_a_new_peer, "-c", PICKED_UP)
    assert done.returncode == 0, done.stderr[-2000:]


def test_the_shared_tests_pass_on_it_and_the_command_line_draws_and_checks_it(copy_with_a_new_peer, tmp_path):
    shared = _run(copy_with_a_new_peer, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/renderers/test_registry.py")
    assert shared.returncode == 0, shared.stdout[-3000:]
    mine = _run(copy_with_a_new_peer, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--collect-only", "-k", NAME,
                "tests/renderers/test_registry.py")
    assert mine.stdout.count(f"[{NAME}]") >= 2, mine.stdout[-1000:]  # its declaration's and its effect table's rows
    out = tmp_path / "walk"
    drawn = _run(copy_with_a_new_peer, "-m", "compare", "render", "--method", NAME, "--n", "2", "--size", "40x30",
                 "--out", str(out))
    frame = out / f"{NAME}.npz"
    assert drawn.returncode == 0 and frame.is_file(), drawn.stderr[-2000:]
    checked = _run(copy_with_a_new_peer, "-m", "compare", "check", "--frame", str(frame))
    assert checked.returncode == 0, checked.stdout[-2000:] + checked.stderr[-2000:]


@pytest.fixture(scope="module")
def copy_with_a_new_effect(tmp_path_factory):
    copy = _copy(tmp_path_factory, "walkthrough-effect")
    effects = copy / "scenes/effects.py"  # its name and parameters: the help line, the field, the flag
    _insert_after(effects, '    "repeat": "repeat:C, C copies on a square grid (1, 4, 9, ... up to 4096)",\n',
                  '    "tint": "a colour multiply (no technique draws it yet)",\n')
    _insert_after(effects, "    copies: int = 1\n", "    tint: bool = False\n")
    _insert_after(effects, 'FLAGS = {"ao": "ao", "glow": "glow", "orbit-trap": "orbit_trap"', ', "tint": "tint"')
    for package in OURS_PACKAGES:  # a row in every technique's EFFECTS
        _insert_after(copy / package, "EFFECTS = {\n", EFFECT_CELL)
    units = copy / "compare/bench/effects/units"  # one unit, listed in UNITS
    (units / "tint.py").write_text(EFFECT_UNIT)
    _insert_after(units / "__init__.py", "repeat, shadows, soft_shadows", ", tint")
    _insert_after(units / "__init__.py", "dof, repeat", ", tint")
    return copy


def test_the_effect_steps_touch_the_paths_they_name(copy_with_a_new_effect):
    status = subprocess.run(["git", "-C", str(copy_with_a_new_effect), "status", "--porcelain"],
                            capture_output=True, text=True, check=True).stdout.splitlines()
    assert sorted(line[3:] for line in status) == sorted(
        ["scenes/effects.py", *OURS_PACKAGES, "compare/bench/effects/units/__init__.py",
         "compare/bench/effects/units/tint.py"])
    steps = (ROOT / "ARCHITECTURE.md").read_text()
    for named in ("`scenes/effects.py`", "every technique's `EFFECTS`", "`compare/bench/effects/units/`",
                  "`units.UNITS`"):
        assert named in steps, named


def test_the_shared_tests_hold_the_new_effect_and_the_command_line_refuses_it(copy_with_a_new_effect, tmp_path):
    picked = _run(copy_with_a_new_effect, "-c", (
        "from scenes.effects import NAMES, parse\n"
        "from compare.bench.effects.units import BY_NAME\n"
        "assert NAMES[-1] == 'tint' and parse('tint,ao').describe() == 'light,ao,tint'\n"
        "assert parse('tint').without(['tint']) == parse('light') and 'tint' in BY_NAME\n"))
    assert picked.returncode == 0, picked.stderr[-2000:]
    shared = _run(copy_with_a_new_effect, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                  "tests/renderers/test_registry.py", "tests/scenes/test_optics.py")
    assert shared.returncode == 0, shared.stdout[-3000:]
    refused = _run(copy_with_a_new_effect, "-m", "compare", "render", "--method", "trace", "--effects", "tint",
                   "--n", "1", "--size", "16x12", "--out", str(tmp_path / "tint"))
    lines = refused.stderr.strip().splitlines()
    assert refused.returncode == 2 and len(lines) == 1, refused.stderr[-2000:]
    assert "trace cannot draw tint (not built here)" in lines[0] and "leave tint out" in lines[0], lines[0]
    assert not (tmp_path / "tint").exists()
