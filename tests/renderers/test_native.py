"""trace's compiled kernel against a hostile environment: a CC that is no compiler or hangs, a damaged cache.
Each ends in a frame: the compiled one, or embreex's with one warning line on stderr and a cast_route saying
why. Every compiler and cache here lives in the test's temp folder; a library that could crash the process
that loads it is only ever loaded by a child process.
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import renderers
from renderers import native
from renderers.trace import kernel
from scenes import Scene, default_camera

SIZE = (32, 24)
# A child that renders trace at n = 2 both ways and says which route it took and whether the frames agree.
CHILD = """
import json, numpy as np, renderers
from scenes import Scene, default_camera
scene = Scene(2, default_camera(32, 24))
frame, embreex = renderers.render("trace", scene), renderers.render("trace", scene, cast="embreex")
same = all(np.array_equal(getattr(frame, k), getattr(embreex, k)) for k in ("color", "depth", "normal", "status"))
print(json.dumps({"route": frame.stats["cast_route"], "same": same}))
"""


def forget():
    """Drop what this process holds of the kernel, so the next render looks for it again."""
    native._library.cache_clear()
    native._compiler_identity.cache_clear()
    kernel.loaded.cache_clear()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cache folder of the test's own, and a process that has loaded no kernel (before and after)."""
    folder = tmp_path / "cache"
    monkeypatch.setenv(native.CACHE_ENV, str(folder))
    monkeypatch.delenv("CC", raising=False)
    forget()
    yield folder
    forget()


def script(folder: Path, name: str, body: str) -> Path:
    path = folder / name
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)
    return path


def the_same(a, b):
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("color", "depth", "normal", "status"))


def falls_back(capsys, *words):
    """Render, and hold it to the embreex frame, one warning line naming ``words`` and a route saying the same."""
    scene = Scene(2, default_camera(*SIZE))
    frame = renderers.render("trace", scene)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: trace's compiled kernel is unavailable"), err
    assert all(word in err[0] for word in words), err[0]
    assert frame.stats["cast_route"].startswith("embreex (fallback: ") and err[0].endswith(
        frame.stats["cast_route"][len("embreex (fallback: "):-1])
    assert the_same(frame, renderers.render("trace", scene, cast="embreex"))
    return err[0]


@pytest.mark.parametrize("kind", ["false", "true", "nothing-on-path", "no-symbols", "not-a-program"])
def test_a_cc_that_is_no_compiler_falls_back_to_embreex_saying_so(cache, tmp_path, monkeypatch, capsys, kind):
    compilers = {
        "false": "/bin/false",  # fails --version
        "true": "/bin/true",  # answers nothing, writes nothing
        "nothing-on-path": "no-such-compiler-here",
        # Answers --version, then writes a library without the kernel's functions.
        "no-symbols": script(tmp_path, "cc", 'if [ "$1" = --version ]; then echo "cc 1.0"; exit 0; fi\n'
                             'for a; do [ "$prev" = -o ] && out=$a; prev=$a; done\n'
                             'echo "int other(void) { return 1; }" | gcc -shared -fPIC -x c - -o "$out"\n'),
        "not-a-program": tmp_path / "garbage",
    }
    (tmp_path / "garbage").write_bytes(b"\x7fELF garbage")
    (tmp_path / "garbage").chmod(0o755)
    monkeypatch.setenv("CC", str(compilers[kind]))
    line = falls_back(capsys, "CC")
    assert kind != "no-symbols" or "lacks sk_primary" in line
    assert not list(cache.glob("*.so")) and not list(cache.glob("*.part"))  # nothing it made is kept


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its parent to reap it does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


@pytest.mark.parametrize("stage", ["--version", "compile"])
def test_a_cc_that_hangs_is_given_up_on_within_its_time_and_killed(cache, tmp_path, monkeypatch, capsys, stage):
    pids = tmp_path / "pids"
    answer = "" if stage == "--version" else 'if [ "$1" = --version ]; then echo "cc 1.0"; exit 0; fi\n'
    monkeypatch.setenv("CC", str(script(tmp_path, "cc", answer + f"sleep 300 & echo $! > {pids}\nwait\n")))
    monkeypatch.setattr(native, "PROBE_TIMEOUT_S", 0.5)
    monkeypatch.setattr(native, "COMPILE_TIMEOUT_S", 0.5)
    start = time.monotonic()
    falls_back(capsys, "CC", "0.5 s", "did not answer within" if stage == "--version" else "took over")
    assert time.monotonic() - start < 10
    deadline = time.monotonic() + 5
    while alive(int(pids.read_text())) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(int(pids.read_text()))  # the script's own child went with it


def render_in_child(cache: Path, **env) -> tuple[dict, list[str]]:
    done = subprocess.run([sys.executable, "-c", CHILD], check=False, capture_output=True, text=True, timeout=300,
                          env={**os.environ, native.CACHE_ENV: str(cache), **env})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr.strip().splitlines()


def cut_short(library: Path) -> None:
    """The library as a full disk leaves it: its first half."""
    library.write_bytes(library.read_bytes()[: library.stat().st_size // 2])


def test_a_truncated_cached_library_is_found_removed_and_compiled_again(cache):
    first, err = render_in_child(cache)
    assert first == {"route": "compiled", "same": True} and err == []
    [library] = cache.glob("*.so")
    whole = library.read_bytes()
    assert (cache / (library.name + native.RECORD_SUFFIX)).read_text().strip() == native._sha256(library)
    cut_short(library)
    again, err = render_in_child(cache)  # loading the cut file here would be a bus error
    assert again == {"route": "compiled", "same": True}
    assert len(err) == 1 and err[0].startswith(f"warning: the cached {library.name} is damaged") and "SIGBUS" in err[0]
    assert library.read_bytes() == whole
    assert render_in_child(cache) == ({"route": "compiled", "same": True}, [])


def test_a_cached_library_without_its_record_is_checked_once_and_recorded(cache):
    render_in_child(cache)
    [library] = cache.glob("*.so")
    record = cache / (library.name + native.RECORD_SUFFIX)
    record.unlink()
    assert render_in_child(cache) == ({"route": "compiled", "same": True}, [])
    assert record.read_text().strip() == native._sha256(library)


def test_a_truncated_library_that_cannot_be_compiled_again_falls_back(cache, tmp_path):
    render_in_child(cache)
    [library] = cache.glob("*.so")
    cut_short(library)
    # A CC answering --version as the compiler that made the library (so the same cache entry), failing to compile.
    identity = native._compiler_identity(native.compiler())
    fake = script(tmp_path, "cc", f'if [ "$1" = --version ]; then echo {json.dumps(identity)}; exit 0; fi\nexit 1\n')
    result, err = render_in_child(cache, CC=str(fake))
    assert result["route"].startswith("embreex (fallback: cc failed on kernel.c") and result["same"]
    assert len(err) == 2 and "is damaged" in err[0] and err[1].startswith("warning: trace's compiled kernel is")
    assert not list(cache.glob("*.so"))


def test_a_library_is_loaded_in_a_child_before_this_process_loads_it(cache, tmp_path):
    good = tmp_path / "good.c"
    good.write_text("int answer(void) { return 42; }\n")
    assert native.library("good", good, include=(), symbols=("answer",)).answer() == 42
    assert native._load_problem(next(cache.glob("good-*.so")), ("answer", "missing")) == "lacks missing"
    cut = tmp_path / "cut.so"
    cut.write_bytes(next(cache.glob("good-*.so")).read_bytes()[:2000])
    assert native._load_problem(cut, ()) is not None
