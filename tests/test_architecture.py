"""The rooms and their one-way arrows, read off the source: every import, function-level ones included. Layers,
lowest first: ``scenes`` (what is drawn) <- ``renderers`` (how) <- the ``compare`` library (reads Frames) <-
``compare.bench`` and ``compare.demo`` (which never import each other) <- ``compare.cli`` (imported by nothing
but ``compare/__main__.py``). A module may import its own layer and those below, and no chain of imports may
come back to where it started.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("scenes", "renderers", "compare")


def layer(module: str) -> str:
    """The room a dotted module name lives in."""
    parts = module.split(".")
    if parts[0] == "compare" and len(parts) > 1 and parts[1] in ("bench", "demo", "cli"):
        return f"compare.{parts[1]}"
    if parts[0] == "compare" and parts[1:] == ["__main__"]:
        return "compare.cli"
    return parts[0] if parts[0] != "compare" else "compare.library"


# Which rooms each room may import (its own always).
ALLOWED = {
    "scenes": {"scenes"},
    "renderers": {"renderers", "scenes"},
    "compare.library": {"compare.library", "renderers", "scenes"},
    "compare.bench": {"compare.bench", "compare.library", "renderers", "scenes"},
    "compare.demo": {"compare.demo", "compare.library", "renderers", "scenes"},
    "compare.cli": {"compare.cli", "compare.bench", "compare.demo", "compare.library", "renderers", "scenes"},
}


def modules() -> dict[str, Path]:
    """``{dotted name: path}`` of every module of the three packages."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports anywhere in its source (module level or inside functions)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            # "from a import b" imports the module a.b where there is one, else names of a.
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # "import a.b.c" of a name inside a module
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found)
    return {name: imports_of(name, path, known) for name, path in found.items()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each a circle of imports."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def upward_arrows(edges: dict[str, set[str]]) -> list[str]:
    return sorted(f"{a} -> {b}" for a, targets in edges.items() for b in targets
                  if layer(b) not in ALLOWED[layer(a)])


def test_no_import_circle_anywhere():
    assert cycles(graph()) == []


def test_every_arrow_points_down():
    assert upward_arrows(graph()) == []


def test_nothing_but_main_imports_the_cli():
    importers = sorted(a for a, targets in graph().items() for b in targets
                       if layer(b) == "compare.cli" and layer(a) != "compare.cli")
    assert importers == []


@pytest.mark.parametrize("edges, expect", [
    ({"renderers.a": {"renderers.b"}, "renderers.b": {"renderers.a"}}, [["renderers.a", "renderers.b"]]),
    ({"renderers.a": {"renderers.b"}, "renderers.b": {"renderers.c"}, "renderers.c": {"renderers.a"}},
     [["renderers.a", "renderers.b", "renderers.c"]]),
    ({"renderers.a": {"renderers.b"}, "renderers.b": set()}, []),
])
def test_the_circle_finder_finds_circles(edges, expect):
    assert cycles(edges) == expect


def test_the_arrow_rule_catches_upward_and_sideways_arrows():
    edges = {"scenes.de": {"renderers.gl"}, "renderers.march": {"compare.checks"},
             "compare.bench.report.writer": {"compare.demo.animation"}, "compare.checks": {"compare.cli.args"},
             "compare.bench.runs.sweep": {"compare.io", "renderers.frame", "scenes.camera"}}
    assert upward_arrows(edges) == ["compare.bench.report.writer -> compare.demo.animation",
                                    "compare.checks -> compare.cli.args",
                                    "renderers.march -> compare.checks", "scenes.de -> renderers.gl"]


def test_function_level_imports_are_seen(tmp_path):
    source = tmp_path / "mod.py"
    source.write_text("def f():\n    from . import other\n    import scenes.de\n")
    found = imports_of("renderers.mod", source, {"renderers.mod", "renderers.other", "scenes.de", "scenes"})
    assert found == {"renderers.other", "scenes.de"}


def test_each_verdict_word_and_the_fov_bound_are_defined_once():
    """A verdict word is spelt only in ``compare.stats.Verdict``; the field of view's bound only in
    ``scenes.camera.MAX_FOV`` (the parsers read it there)."""
    import re

    from compare.stats import Verdict

    words = "|".join(re.escape(v.value) for v in Verdict)
    spelt = re.compile(rf'=\s*"({words})"')
    bound = re.compile(r"\b179\.9\b|[(\[ ,]180(\.0)?[)\], ]")
    seen_words, seen_bounds = [], []
    for path in sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py")):
        code = "\n".join(line.split("#")[0] for line in path.read_text().splitlines())
        seen_words += [(path.name, m.group(1)) for m in spelt.finditer(code)]
        seen_bounds += [path.name for m in bound.finditer(code) if "fov" in code[max(m.start() - 200, 0):m.end()]]
    assert seen_words == [("stats.py", v.value) for v in Verdict]
    assert set(seen_bounds) <= {"camera.py"}, seen_bounds
