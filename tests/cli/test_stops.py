"""Stops: a command ended by SIGTERM, SIGINT or SIGKILL leaves no process, no scratch and no false word behind. A
sweep stopped mid-case says how many runs it kept (the file holds exactly those), kills and reaps its case and
resumes without a duplicate; a command stopped while writing its outputs removes its scratch, and the scratch
a SIGKILL left is removed by the next write into the same folder. Every wait is bounded.
"""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from compare import io
from compare.io import code_version
from compare.bench.runs import sweep

pytestmark = pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="finds processes through /proc")

REPO = Path(__file__).resolve().parents[2]
# Every process a test starts carries this variable (a sweep hands its environment to its cases), so the
# processes left behind are found whoever their parent is after the sweep ends.
TOKEN = "COMPARE_TEST_STOPS"
KEPT = re.compile(r"^error: interrupted after (\d+) of (\d+) runs; their records are kept in (.+): "
                  r"run the same command again to resume$")


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def holding(token: str, command_part: str = "") -> list[int]:
    """Live processes (zombies aside) whose environment holds ``token`` and whose command line holds ``command_part``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
            command = command_line(int(entry.name))
        except (OSError, IndexError):
            continue
        if f"{TOKEN}={token}".encode() in environ and state != "Z" and command_part in command:
            pids.append(int(entry.name))
    return pids


def command_line(pid: int) -> str:
    """``pid``'s command line, its arguments joined by spaces (OSError once the process is gone)."""
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")


def commands(pids: list[int]) -> list[str]:
    """The command lines of ``pids`` (those still there), to name what a stop left behind."""
    named = []
    for pid in pids:
        try:
            named.append(command_line(pid)[:200])
        except OSError:
            named.append(f"{pid} (gone since)")
    return named


def wait_until(ready, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not ready():
        if time.monotonic() > deadline:
            raise AssertionError(f"waited {seconds} s for {what}")
        time.sleep(0.02)


@pytest.fixture
def token():
    """A fresh token; whatever still holds it at the end is killed (by id: only processes this test started)."""
    value = uuid.uuid4().hex
    yield value
    for pid in holding(value):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def start(command, token, tmp_path, **extra):
    """``command`` with the token in its environment and its stderr in a file (a pipe nobody reads could fill)."""
    stderr = open(tmp_path / "stderr.txt", "w")
    env = {**os.environ, TOKEN: token}
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # a background job's ignored SIGINT would be inherited
        extra["preexec_fn"] = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
    with stderr:
        return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr, env=env, cwd=REPO, **extra)


def sweep_command(tmp_path, cases=4):
    """A sweep of ``cases`` tiny trace cases (about a second each, mostly the interpreter's start)."""
    specs = [{"method": "trace", "n": 1, "size": [32, 32 + k], "repeats": 1, "warmup": 0, "error": False}
             for k in range(cases)]
    (tmp_path / "specs.json").write_text(json.dumps(specs))
    return [sys.executable, "-m", "compare", "sweep", "--specs", str(tmp_path / "specs.json"),
            "--out", str(tmp_path / "sweep"), "--rounds", "1"]


@pytest.mark.gl  # the sweep asks for GL before it runs (its cases draw with trace)
@pytest.mark.parametrize("stop, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_a_stopped_sweep_says_what_it_kept_leaves_no_process_and_resumes(tmp_path, token, stop, code):
    command = sweep_command(tmp_path)
    results = tmp_path / "sweep" / sweep.RESULTS
    child = start(command, token, tmp_path)
    try:
        def mid_sweep():  # a record kept and the next case's process running (or the sweep over: said below)
            return child.poll() is not None or bool(lines(results) and holding(token, "compare.bench.runs.case"))

        wait_until(mid_sweep, 60, "a first record and a running case")
        assert child.poll() is None, "the sweep ended before the stop: give it more cases"
        sent = time.monotonic()
        child.send_signal(stop)
        returncode = child.wait(timeout=30)
        took = time.monotonic() - sent
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=30)
    stderr = (tmp_path / "stderr.txt").read_text()
    last = stderr.strip().splitlines()[-1]
    assert returncode == code, stderr
    assert "Traceback" not in stderr, stderr
    kept = KEPT.match(last)
    assert kept, last
    assert int(kept[1]) == len(lines(results)) >= 1 and int(kept[2]) == 4 and kept[3] == str(results)
    left = holding(token)
    assert left == [], f"a process of the sweep outlived it: {commands(left)}"
    assert took < 10, f"{took:.1f} s from the stop to the exit"

    done = subprocess.run(command, capture_output=True, text=True, timeout=120, cwd=REPO, env={**os.environ, TOKEN: token})
    assert done.returncode == 0, done.stderr
    records = lines(results)
    assert len({r["case_id"] for r in records}) == len(records)  # no run twice
    # Under the code the resume ran (a commit in between changes every case id, and the resume runs all again),
    # every spec once.
    resumed = code_version(records[-1]["code"])
    assert (sorted(sweep.spec_id(r["spec"]) for r in records if code_version(r["code"]) == resumed)
            == sorted(sweep.spec_id(s) for s in sweep.read_specs(tmp_path / "specs.json")))


# A case that starts a process the way the trace kernel's compiler calls do (renderers.native: a process group of
# its own), says where that process's id is, and waits for it.
COMPILING_CASE = """
import json, sys
from renderers import native

native._run(["sh", "-c", 'echo $$ > "$0.part" && mv "$0.part" "$0" && exec sleep 300',
             json.loads(sys.argv[1])["pidfile"]], 300)
"""


def case_module(tmp_path, token) -> dict:
    """The environment that runs ``python -m compiling_case`` (written to ``tmp_path``) with the token."""
    (tmp_path / "compiling_case.py").write_text(COMPILING_CASE)
    path = os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))
    return {**os.environ, TOKEN: token, "PYTHONPATH": path}


@pytest.fixture
def ctrl_c_raises():
    """SIGINT raises KeyboardInterrupt in this process for the test (a background job may have it ignored)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_stopped_case_ends_with_what_its_compiler_call_started(tmp_path, token, ctrl_c_raises):
    pidfile = tmp_path / "grandchild.pid"

    def ctrl_c_once_started():
        deadline = time.monotonic() + 60
        while not pidfile.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=ctrl_c_once_started, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        sweep.run_child("compiling_case", {"pidfile": str(pidfile)}, case_module(tmp_path, token), timeout=120)
    assert pidfile.exists(), "the case's own child never started"
    left = holding(token)
    assert left == [], f"a process of the stopped case outlived the stop: {commands(left)}"


def test_a_stop_that_lands_while_a_case_starts_ends_the_case(tmp_path, token, ctrl_c_raises, monkeypatch):
    started = []

    def popen_then_ctrl_c(*args, **kwargs):  # the stop lands the moment the case's process exists
        started.append(real_popen(*args, **kwargs))
        signal.raise_signal(signal.SIGINT)
        return started[-1]

    real_popen = subprocess.Popen
    monkeypatch.setattr(sweep.subprocess, "Popen", popen_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_child("compiling_case", {"pidfile": str(tmp_path / "grandchild.pid")},
                        case_module(tmp_path, token), timeout=120)
    assert started and started[0].returncode is not None, "the case was left running"
    left = holding(token)
    assert left == [], f"a process of the case outlived the stop: {commands(left)}"


def scratch_of(parent: Path, name: str) -> list[Path]:
    return sorted(p for p in parent.iterdir() if p.name.startswith(f".{name}.") and io.SCRATCH_MARK in p.name)


# A writer that writes half a file and then waits, so the stop lands while the scratch holds something.
BLOCKING_WRITE = """
import sys, time
from pathlib import Path
from compare.io import write_outputs

def block(path):
    path.write_text("half")
    time.sleep(60)

write_outputs(sys.argv[1], {"a.txt": lambda p: p.write_text("a"), "b.txt": block})
"""

# The same writer as a command's, run through the command line's main (SIGTERM handled there).
BLOCKING_COMMAND = """
import sys, time
import compare.cli as cli
from compare.io import write_outputs

def block(path):
    path.write_text("half")
    time.sleep(60)

cli.render.cmd_render = lambda args: write_outputs(args.out, {"a.txt": lambda p: p.write_text("a"), "b.txt": block})
sys.exit(cli.main(["render", "--out", sys.argv[1]]))
"""


def stop_while_writing(tmp_path, token, script, stop):
    """Run ``script`` writing ``tmp_path/reports/report``, send ``stop`` once its writer blocks; its exit code."""
    parent = tmp_path / "reports"
    child = start([sys.executable, "-c", script, str(parent / "report")], token, tmp_path)
    try:
        def blocked():  # the half file is in the scratch (or the script is over: said below)
            return child.poll() is not None or parent.exists() and any((s / "b.txt").exists()
                                                                        for s in scratch_of(parent, "report"))

        wait_until(blocked, 60, "the writer to block")
        assert child.poll() is None, (tmp_path / "stderr.txt").read_text()
        child.send_signal(stop)
        return child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=30)


def test_a_command_stopped_by_sigterm_while_writing_leaves_no_scratch(tmp_path, token):
    assert stop_while_writing(tmp_path, token, BLOCKING_COMMAND, signal.SIGTERM) == 143
    stderr = (tmp_path / "stderr.txt").read_text().strip().splitlines()
    assert stderr == ["error: interrupted; nothing was written"]
    assert list((tmp_path / "reports").iterdir()) == []  # neither scratch nor a half-made report


def test_the_scratch_a_sigkill_left_is_removed_by_the_next_write(tmp_path, token):
    assert stop_while_writing(tmp_path, token, BLOCKING_WRITE, signal.SIGKILL) == -signal.SIGKILL
    parent = tmp_path / "reports"
    stale = scratch_of(parent, "report")
    assert len(stale) == 1 and (stale[0] / "b.txt").exists()
    # What is not a dead process's scratch of this host stays: a live one's, another host's, a stranger's.
    live = parent / f".other.abcd1234{io._scratch_mark(os.getpid())}"
    elsewhere = parent / f".other.abcd1234{io.SCRATCH_MARK}00000000-{stale[0].name.rsplit('-', 1)[1]}"
    stranger = parent / ".report.abcd1234"
    for folder in (live, elsewhere, stranger):
        folder.mkdir()

    io.write_outputs(parent / "report", {"c.txt": lambda p: p.write_text("c")})
    assert not stale[0].exists()
    assert live.exists() and elsewhere.exists() and stranger.exists()
    assert sorted(p.name for p in (parent / "report").iterdir()) == ["c.txt"]


def test_a_stop_during_the_moves_waits_until_every_file_is_in(tmp_path, monkeypatch):
    replace = os.replace

    def replace_then_stop(source, target):  # Ctrl-C lands right after the first move
        replace(source, target)
        if Path(target).name == "a.txt":
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, and is held

    monkeypatch.setattr(os, "replace", replace_then_stop)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C's own, even where it is ignored here
    try:
        with pytest.raises(KeyboardInterrupt):
            io.write_outputs(tmp_path / "out", {name: lambda p: p.write_text("x") for name in ("a.txt", "b.txt", "c.txt")})
    finally:
        signal.signal(signal.SIGINT, before)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.txt", "b.txt", "c.txt"]


def test_a_file_written_whole_replaces_the_old_or_leaves_it(tmp_path, monkeypatch):
    path = tmp_path / "machine.json"
    path.write_text("old\n")
    io.write_text_whole(path, "new\n")
    assert path.read_text() == "new\n" and [p.name for p in tmp_path.iterdir()] == ["machine.json"]

    def full_disk(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError):
        io.write_text_whole(path, "newer\n")
    assert path.read_text() == "new\n" and [p.name for p in tmp_path.iterdir()] == ["machine.json"]
