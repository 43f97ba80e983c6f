"""Benchmark sweeps: a grid of cases, each in its own process, resumable. Every finished case is appended to
``results.jsonl`` (flushed and fsynced) the moment it ends, so a sweep killed at any point resumes where it
stopped: finished cases are skipped by id, and a half-written last line is cut off.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

from renderers.registry import OURS, PEERS, technique

from ... import inputs
from ...io import (code_identity, code_version, machine_state, steal_share, stops_held, under_load,
                   write_text_whole)
from .. import rules
from .records import CaseSpec, RunRecord

RESULTS = "results.jsonl"  # each line a records.RunRecord
# Each case runs this many times, each in its own process, in shuffled rounds (the quick sweep:
# QUICK_ROUNDS, too few for a corrected comparison to decide anything): compare/bench/rules.toml.
ROUNDS, QUICK_ROUNDS = rules.PROCESSES, rules.QUICK_PROCESSES
MACHINE = "machine.json"
# A spec file's cases: each runs ROUNDS fresh processes of a second or more, so 2,000 cases is a day here.
MAX_SPECS = 2000
CASE_TIMEOUT_S = 900
# Mesa's on-disk shader cache would make every compile after the first look free.
# pyrender (a peer) must pick EGL before PyOpenGL initialises.
# llvmpipe's threads are set, not left to Mesa's guess, and recorded (a caller's own LP_NUM_THREADS wins).
CHILD_ENV = {"MESA_SHADER_CACHE_DISABLE": "true", "PYOPENGL_PLATFORM": "egl",
             "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS") or str(os.cpu_count() or 1)}
# The grids: the main command's default (sized to finish in about 15 minutes on 2 cores), the full grid of
# the committed report (`--grid full`), and the quick one (tests, a first look).
GRIDS = ("default", "full", "quick")

MARCH_SETTINGS = (
    [{"eps": eps} for eps in (0.001, 0.003, 0.03, 0.1, 0.3, 1.0)]
    + [{"max_steps": steps} for steps in (32, 64, 128)]
    + [{"step_factor": k} for k in (0.5, 0.8, 1.2, 1.5, 2.0)]
    + [{"precision": "float64"}, {"precision": "float64", "eps": 0.001}, {"shape": "exact"}]
)
RASTER_SETTINGS = [{"depth_format": "unorm24"}, {"supersample": 2}, {"supersample": 4}]
# The `matched` group: march at these levels, each with its eps tuned to rules.toml's error budget before the sweep
# (compare/bench/runs/error_budget.py), for the march-cost claim (its lowest and highest level).
MATCHED_LEVELS = {"default": (0, 12), "full": (0, 4, 8, 12), "quick": (0, 4)}


def spec_id(spec: dict) -> str:
    """Stable id of a spec, whatever code runs it: a hash of the spec."""
    return hashlib.sha1(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def case_id(spec: dict, code: dict | None = None) -> str:
    """Stable id of a case as one version of the code runs it: a hash of its spec and
    :func:`compare.io.code_version` of ``code`` (default: the code here now).

    So a sweep resumed after the code changed runs every case again instead of mixing the results of two
    versions; :func:`sweep`'s ``mixed=True`` reuses finished runs of any version (each record's ``code``,
    :func:`compare.io.code_identity`, still says which)."""
    version = code_version(code_identity() if code is None else code)
    return hashlib.sha1(json.dumps({"spec": spec, "code": version}, sort_keys=True).encode()).hexdigest()[:16]


def grid(quick: bool = False, kind: str | None = None) -> list[dict]:
    """A grid of case specs: ``kind`` one of :data:`GRIDS` (``quick=True`` is ``"quick"``; default ``"default"``).

    Groups: ``cost`` (levels of each method at the default size),
    ``pareto`` (settings of each method at one level), ``matched`` (march at a few levels, each at the eps of one error
    budget: :mod:`compare.bench.runs.error_budget`), ``resolution`` (the levels around the crossovers at other image
    sizes) and ``peers`` (theirs, and ours configured like them). The full grid measures every level
    and setting; the default grid (:func:`default_grid`) a subset of them.
    """
    kind = "quick" if quick else (kind or "default")
    if kind not in GRIDS:
        raise ValueError(f"unknown grid {kind!r}: use one of {', '.join(GRIDS)}")
    if kind == "default":
        return default_grid()
    if kind == "quick":
        return quick_grid()
    quick = False
    size = [200, 200] if quick else [600, 600]
    repeats, mesh_max, march_max = (rules.REPEATS, 6, 12) if quick else (rules.REPEATS, 10, 24)
    specs = []

    def add(method, n, settings=None, case_size=None, group="cost", **extra):
        specs.append({"group": group, "method": method, "n": n, "size": case_size or size,
                      "settings": settings or {}, "repeats": repeats, "warmup": rules.WARMUP, **extra})

    for n in range(mesh_max + 1):
        add("raster", n)
        add("trace", n)
    # Every level while the marcher still resolves the set at this size, then every fourth.
    for n in [*range(13), *range(16, march_max + 1, 4)] if not quick else range(march_max + 1):
        add("march", n)
    pareto_n = 4 if quick else 8
    for settings in MARCH_SETTINGS[:: 3 if quick else 1]:
        add("march", pareto_n, settings, group="pareto")
    for settings in RASTER_SETTINGS[:: 2 if quick else 1]:
        add("raster", pareto_n, settings, group="pareto")
    for method in OURS:  # the defaults, beside their variants
        add(method, pareto_n, group="pareto")
    sides = ([100, 100], [400, 400]) if quick else ([150, 150], [1200, 1200], [1920, 1080])
    levels = range(3, 7) if quick else range(6, 11)
    for side in sides:
        for n in levels:
            for method in OURS:
                add(method, n, case_size=list(side), group="resolution")
    for n in MATCHED_LEVELS[kind]:
        add("march", n, group="matched", match=True)
    for method, settings in peer_cases():
        add(method, pareto_n, settings, group="peers")
    return specs


def peer_cases() -> list[tuple[str, dict]]:
    """Each peer against ours on the same scene, rays and mesh, as its record says: a multisampling peer both as a
    user gets it and single-sampled like ours, and ours at the settings a peer asks beside it."""
    cases = []
    for method in PEERS:
        record = technique(method)
        cases.append((method, {}))
        if record.multisample:
            cases.append((method, {record.multisample: False}))
        if record.ours_beside:
            cases.append((record.peer_of, dict(record.ours_beside)))
    return cases


# What the default grid measures, and (DEFAULT_LEAVES_OUT) what it leaves to `--grid full`: a subset of the full grid,
# sized so that the main command (this sweep in ROUNDS rounds, the crossover grid of compare/bench/path/crossover.py, the
# effects benchmark, the report) takes about 15 minutes on 2 cores. The crossover grid measures every technique
# through the levels where the leads change, cold and warm; this sweep keeps the one-shot cases the claims, the
# peers and the memory table read. March's cases cost the most: each of its renders a process compiles its shader.
# n = 8 and 10: the mesh's cost per level measured between its last two levels (the march-cost claim's yardstick).
DEFAULT_LEVELS, DEFAULT_PARETO_N = (0, 8, 10), 8
DEFAULT_MARCH_SETTINGS = ({"shape": "exact"},)
# pyrender single-sampled, as ours draws (its default 4x MSAA is the full grid's row of its own).
DEFAULT_PEERS = (("peer-trimesh", {}), ("peer-pyrender", {"multisample": False}))
DEFAULT_LEAVES_OUT = ("the one-shot cost group's levels but n = 0, 8 and 10 (the crossover grid measures n = 0-10 and "
                      "march to 20, kept renderers cold and warm), march past 12 at the default eps (the full grid "
                      "goes to 24), every march setting but shape=exact, raster's settings, the other image sizes "
                      "(the crossover grid draws 1200x1200 at n = 6-10), and every peer but trimesh and pyrender "
                      "single-sampled")


def default_grid() -> list[dict]:
    """The main command's grid: few cases, each in :data:`ROUNDS` fresh processes (see DEFAULT_LEAVES_OUT)."""
    specs = []

    def add(method, n, settings=None, size=(600, 600), group="cost", **extra):
        specs.append({"group": group, "method": method, "n": n, "size": list(size), "settings": settings or {},
                      "repeats": rules.REPEATS, "warmup": rules.WARMUP, **extra})

    for n in DEFAULT_LEVELS:
        for method in OURS:
            add(method, n)
    for n in MATCHED_LEVELS["default"]:
        add("march", n, group="matched", match=True)
    for settings in DEFAULT_MARCH_SETTINGS:
        add("march", DEFAULT_PARETO_N, settings, group="pareto")
    for method, settings in DEFAULT_PEERS:
        add(method, DEFAULT_PARETO_N, settings, group="peers")
    return specs


def quick_grid() -> list[dict]:
    """`--quick`'s grid, a first look in about two minutes: every group, a case or three each, at 200x200 (100x100 for
    the resolution group), in :data:`QUICK_ROUNDS` processes (too few for any corrected comparison to decide)."""
    specs = []

    def add(method, n, settings=None, size=(200, 200), group="cost", **extra):
        specs.append({"group": group, "method": method, "n": n, "size": list(size), "settings": settings or {},
                      "repeats": rules.REPEATS, "warmup": rules.WARMUP, **extra})

    for n in (0, 4):
        for method in OURS:
            add(method, n)
    add("march", 4, {"shape": "exact"}, group="pareto")
    for method in OURS:
        add(method, 4, size=(100, 100), group="resolution")
    for n in MATCHED_LEVELS["quick"]:
        add("march", n, group="matched", match=True)
    for method, settings in DEFAULT_PEERS:
        add(method, 4, settings, group="peers")
    return specs


def observed(run) -> dict:
    """``run()``'s record with the machine's state around it: ``machine_state`` holds the load averages
    before and after, the share of time stolen by a hypervisor in between, the frequencies and
    governor, the thread pools' sizes, and ``under_load`` (load average above
    ``rules.LOAD_PER_CORE`` x cores before or after: the case shared its cores)."""
    before = machine_state()
    record = run()
    after = machine_state()
    state = {"before": before, "after": after, "steal_share": steal_share(before, after),
             "under_load": under_load(before, after, rules.LOAD_PER_CORE), "child_env": CHILD_ENV}
    return {**record, "machine_state": state}


def machine() -> dict:
    """What ran the sweep: CPU, cores, the code (at the sweep's start; each run records its own), GL
    renderer, library versions, date."""
    from renderers import gl

    from ...io import machine as cpu
    from ...io import versions

    info = {**cpu(), "versions": versions(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "python": platform.python_version(), "child_env": CHILD_ENV, "state": machine_state(),
            "rules": rules.identity()}
    try:
        info["gl"] = gl.renderer_info()
    except gl.GLUnavailable as error:
        info["gl"] = {"error": str(error)}
    return info


def load(out_dir: Path) -> list[dict]:
    """Finished records, read through the guarded door (:mod:`compare.inputs`); cuts off a half-written
    trailing line left by a kill. A line that is not a record this toolkit writes is refused with its number."""
    path = Path(out_dir) / RESULTS
    if not os.path.lexists(path):
        return []
    fix = f"delete {path} (or that line) and run again, or pass another --out"
    data = inputs.read_bytes(path, "results", inputs.MAX_JSONL_BYTES, fix)
    keep = data[: data.rfind(b"\n") + 1]
    if len(keep) != len(data):
        with open(path, "r+b") as file:
            file.truncate(len(keep))
    records = []
    for number, record in inputs.parse_json_lines(keep, f"results {path}", fix):
        inputs.typed(record, RunRecord, f"results {path} line {number}", fix)
        records.append(record)
    return records


def append_record(path: Path, record: dict) -> None:
    """Append one record as a JSON line to ``path``, flushed and fsynced (a kill loses at most the line it cut)."""
    with open(path, "a") as file:
        file.write(json.dumps(record) + "\n")
        file.flush()
        os.fsync(file.fileno())


def run_one(spec: dict, timeout: float = CASE_TIMEOUT_S, module: str = "compare.bench.runs.case") -> dict:
    """Run one case in a fresh interpreter (``python -m module``: a case, or another child that prints one JSON
    line, such as :mod:`compare.bench.effects.costs`); a crash or timeout becomes a failed record.

    Dr.Jit's on-disk kernel cache goes to a fresh folder of the case's own
    (which the case empties between repeats: ``case.SCRATCH_CACHES``), so no
    case starts from kernels another compiled.
    """
    import tempfile

    from .case import SCRATCH_CACHES

    child = {k: v for k, v in spec.items() if k != "group"}
    with tempfile.TemporaryDirectory(prefix="case-") as scratch:
        drjit = Path(scratch) / "drjit"
        drjit.mkdir()
        env = {**os.environ, **CHILD_ENV, "DRJIT_CACHE_DIR": str(drjit), SCRATCH_CACHES: str(drjit)}
        return run_child(module, child, env, timeout)


def run_child(module: str, spec: dict, env: dict, timeout: float) -> dict:
    """``python -m module '<spec as JSON>'`` in a fresh interpreter: its last stdout line (a JSON record) with
    ``ok`` and ``wall_s``, or a failed record (a crash, a kill, a timeout) saying why.

    The child leads a session of its own, so a timeout or an interrupt here (Ctrl-C, or the command line's
    SIGTERM and SIGHUP) kills it with whatever it started (a compiler, VTK's server, pyrender's renderer) and
    reaps it before this returns or raises: a stopped sweep leaves no process behind. A stop that lands while
    the child is being started is held until it has started, so it is killed too."""
    start = time.perf_counter()
    child = None
    try:
        with stops_held():
            child = subprocess.Popen([sys.executable, "-m", module, json.dumps(spec)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
        stdout, stderr = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_session(child)
        return {"ok": False, "error": f"timed out after {timeout:.0f} s"}
    except BaseException:
        if child is not None:
            _kill_session(child)
        raise
    wall = time.perf_counter() - start
    if child.returncode != 0:
        lines = (stderr or "").strip().splitlines() or [f"exit code {child.returncode}"]
        reason = "killed (out of memory?)" if child.returncode < 0 else lines[-1]
        return {"ok": False, "error": reason, "returncode": child.returncode, "wall_s": wall}
    return {"ok": True, "wall_s": wall, **json.loads(stdout.strip().splitlines()[-1])}


# How long a stop waits for the killed session's other members (a compiler, a library's load check) to be gone:
# SIGKILL lands at once, but a process tearing down a large address space on a loaded machine takes a while.
SESSION_EXIT_S = 5.0


def _kill_session(child: subprocess.Popen) -> None:
    """SIGKILL ``child``'s session (it leads one: :func:`run_child`), reap the child, close its pipes, and kill
    the session's other members until none is alive, for up to :data:`SESSION_EXIT_S`. The session, not the
    process group: what the child starts in groups of its own (:mod:`renderers.native`'s compiler calls, killed
    by group on their own timeouts) stays in it. SIGKILL, not SIGTERM first: the children hold nothing a kill can
    spoil (the sweep writes the records). Stops are held meanwhile, so a second Ctrl-C cannot cut the killing
    short."""
    with stops_held():
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except ProcessLookupError:  # the group is gone already
            pass
        child.wait()
        for pipe in (child.stdout, child.stderr):
            pipe.close()
        deadline = time.monotonic() + SESSION_EXIT_S
        while (members := _session_members(child.pid)) and time.monotonic() < deadline:
            for pid in members:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.01)


def _session_members(session: int) -> list[int]:
    """The live processes of ``session`` (a zombie, awaiting its reaper, is not live); none without /proc."""
    proc = Path("/proc")
    members = []
    for entry in proc.iterdir() if proc.is_dir() else ():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == session and fields[0] != "Z":  # after the name: state, ppid, pgrp, session
            members.append(int(entry.name))
    return members


def schedule(specs: list[dict], rounds: int, seed: int = 0) -> list[tuple[dict, int]]:
    """``(spec, round)`` pairs: every spec once per round, each round in its own shuffled order.

    Every round holds every case, so the baselines a case is compared with ran
    in the same stretch of time; shuffling spreads slow drifts of a shared
    machine over all cases instead of onto the ones that happen to run late.
    """
    order = []
    for r in range(rounds):
        shuffled = list(specs)
        random.Random(seed + r).shuffle(shuffled)
        order += [(spec, r) for spec in shuffled]
    return order


def sweep(out_dir, specs: list[dict], progress: bool = True, retry_failed: bool = False,
          rounds: int = ROUNDS, mixed: bool = False, executor=None) -> list[dict]:
    """Run every (spec, round) not already finished in ``out_dir``; return every run's record.

    Each case runs ``rounds`` times, each time in a fresh process; only the
    first round measures the error against the exact reference (the frames of
    later rounds are the same). :func:`aggregate` pools the rounds. A run
    counts as finished when it ran under the code here now; with ``mixed``,
    under any code (and every record in ``out_dir`` is returned, not only
    those of this code). ``executor`` runs the cases (:func:`run_here`, the
    default, on this machine; :class:`compare.bench.runs.distributed.DaskExecutor`
    on a Dask cluster); the records land here either way, each once. A spec with ``"match": true`` has its eps
    tuned first (:func:`compare.bench.runs.error_budget.resolve`).
    """
    out_dir = Path(out_dir)
    held = load(out_dir)  # a results file that is not one is refused before anything is written beside it
    out_dir.mkdir(parents=True, exist_ok=True)
    if not (out_dir / MACHINE).exists():
        write_text_whole(out_dir / MACHINE, json.dumps(machine(), indent=2) + "\n")
    # error_budget renders (it tunes eps), so it is imported only when a sweep runs
    from . import error_budget

    try:
        specs = error_budget.resolve(specs, out_dir, progress=print if progress else None, mixed=mixed)
        now = code_identity()
        records = [r for r in held if mixed or code_version(r.get("code")) == code_version(now)]
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted before any run: {out_dir} keeps {MACHINE} (and any eps tuned for matched "
                          f"cases); run the same command again to go on") from None

    def key(spec, r):  # the resume key: the case id (spec and code), or with mixed the spec alone
        return (spec_id(spec) if mixed else case_id(spec, now), r)

    def finished(r):  # the same key, read off a record
        return (spec_id(r["spec"]) if mixed else r["case_id"], r.get("round", 0))

    done = {finished(r) for r in records if r.get("ok") or not retry_failed}
    plan = schedule(specs, rounds)
    todo = [(spec, r) for spec, r in plan if key(spec, r) not in done]
    path = out_dir / RESULTS
    try:
        with _Progress(len(plan), len(plan) - len(todo), enabled=progress) as bar:
            def announce(spec, r):
                bar.describe(f"round {r + 1}/{rounds}: {spec['method']} n={spec['n']} "
                             f"{spec['size'][0]}x{spec['size'][1]} {spec['settings'] or ''}")

            for record in (executor or run_here)(todo, announce):
                if finished(record) in done:  # an executor that ran a case twice (a lost worker's rerun) writes it once
                    continue
                done.add(finished(record))
                append_record(path, record)
                records.append(record)
                bar.advance(record.get("wall_s", 0.0))
    except KeyboardInterrupt:  # the case it ran is killed and reaped already (run_child)
        raise interrupted(path, {key(spec, r) for spec, r in plan}, finished, done) from None
    return records


class Interrupted(KeyboardInterrupt):
    """A stop after part of the work was kept: its message, one line, says what was kept and how to go on (the
    command line prints it in place of its "nothing was written")."""


def interrupted(path: Path, planned: set, finished, done: set) -> Interrupted:
    """What a sweep stopped mid-plan kept: how many of the ``planned`` runs' keys (``finished(record)``) ``path``
    holds, read back from the file (``done``, the keys seen here, where it cannot be read)."""
    try:
        kept = {finished(r) for r in load(path.parent)} & planned
    except (OSError, ValueError):
        kept = done & planned
    if not kept:
        return Interrupted(f"interrupted before any of {len(planned)} runs finished: {path} holds none of them; "
                           f"run the same command again to start them")
    return Interrupted(f"interrupted after {len(kept)} of {len(planned)} runs; their records are kept in {path}: "
                       f"run the same command again to resume")


def run_record(spec: dict, r: int) -> dict:
    """Round ``r`` of case ``spec``, in a fresh process (:func:`run_one`), as the sweep records it; only round 0
    measures the error."""
    run = spec if r == 0 else {**spec, "error": False}
    code = code_identity()  # now, not at the start: a change mid-sweep shows in the records it made
    return {"case_id": case_id(spec, code), "round": r, "spec": spec, "code": code, "rules": rules.identity(),
            **observed(lambda: run_one(run))}


def run_here(todo: list[tuple[dict, int]], announce) -> Iterator[dict]:
    """The local executor: each ``(spec, round)`` of ``todo`` in turn on this machine, ``announce(spec, round)``
    before it starts. An executor (this, or :class:`compare.bench.runs.distributed.DaskExecutor`) yields one record per
    run, in any order."""
    for spec, r in todo:
        announce(spec, r)
        yield run_record(spec, r)


def aggregate(records: list[dict], seed: int = 0) -> list[dict]:
    """One record per spec, its rounds pooled (across code versions only where the records are mixed:
    ``codes`` lists the versions pooled).

    ``timing[key]`` becomes the median, min and max over every repeat of every
    round, with ``center``: the geometric mean of the rounds' (processes')
    medians, ``ci95``: its t interval at ``rules.LEVEL`` (None below two
    processes), ``between_cv`` / ``within_cv``: the spread between processes
    and within them (:func:`compare.stats.center_interval`) and
    ``process_medians``, what the report's tests compare. ``under_load``
    counts the rounds run under load. The error and counts come from round 0.
    A case whose every round failed stays a failed record.
    """
    from ...stats import center_interval, process_medians, spread

    by_case = {}
    for r in records:
        by_case.setdefault(spec_id(r["spec"]), []).append(r)
    out = []
    for runs in by_case.values():
        good = sorted((r for r in runs if r.get("ok")), key=lambda r: r.get("round", 0))
        if not good:
            out.append(runs[-1])
            continue
        pooled = dict(good[0])
        measured = next((r for r in good if "error" in r), None)  # round 0 measures it, unless it failed
        if measured is not None:
            pooled["error"] = measured["error"]
        pooled["rounds"] = len(good)
        pooled["under_load"] = sum(bool((r.get("machine_state") or {}).get("under_load")) for r in good)
        pooled["codes"] = sorted({code_version(r.get("code")) for r in good})
        pooled["timing"] = {}
        for key in good[0]["timing"]:
            groups = [r.get("samples", {}).get(key) or [r["timing"][key]["median"]] for r in good]
            found = center_interval(groups, rules.LEVEL)
            pooled["timing"][key] = {**spread([v for g in groups for v in g]), "center": found["center"],
                                     "ci95": found["ci"] if len(good) >= 2 else None,
                                     "between_cv": found["between_cv"], "within_cv": found["within_cv"],
                                     "processes": found["processes"],
                                     "process_medians": process_medians(groups).tolist()}
        pooled["samples"] = {key: [v for r in good for v in r.get("samples", {}).get(key, [])]
                             for key in good[0].get("samples", {})}
        out.append(pooled)
    return out


class _Progress:
    """A rich progress bar (cases done, time left) on a terminal, else one line per case."""

    def __init__(self, total: int, done: int, enabled: bool = True):
        self.total, self.done, self.enabled = total, done, enabled
        self.started = time.perf_counter()
        self.fresh = 0
        self.bar = None

    def __enter__(self):
        if self.enabled and sys.stderr.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeRemainingColumn(), transient=False)
            self.bar.start()
            self.task = self.bar.add_task("sweep", total=self.total, completed=self.done)
        return self

    def describe(self, text: str) -> None:
        self.current = text
        if self.bar is not None:
            self.bar.update(self.task, description=text[:60])

    def advance(self, wall_s: float) -> None:
        self.done += 1
        self.fresh += 1
        if self.bar is not None:
            self.bar.update(self.task, advance=1)
        elif self.enabled:
            elapsed = time.perf_counter() - self.started
            left = elapsed / self.fresh * (self.total - self.done)
            print(f"[{self.done}/{self.total}] {self.current}: {wall_s:.1f} s, about {left:.0f} s left",
                  file=sys.stderr, flush=True)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False


def default_dir(quick: bool, kind: str | None = None) -> Path:
    kind = "quick" if quick else (kind or "default")
    return Path({"quick": "out/sweep-quick", "default": "out/sweep", "full": "out/sweep-full"}[kind])


def selected(quick: bool, groups=None, kind: str | None = None) -> list[dict]:
    specs = grid(quick, kind)
    if groups:
        known = {s["group"] for s in specs}
        unknown = set(groups) - known
        if unknown:
            raise ValueError(f"unknown group {sorted(unknown)}: use {sorted(known)}")
        specs = [s for s in specs if s["group"] in groups]
    return specs


SPEC_EXAMPLE = ('[{"method": "march", "n": 12, "size": [600, 600], "settings": {"eps": 0.003}, '
                '"camera": {"eye": [3, 2.2, 3.8]}, "repeats": 3}]')
SPEC_FIX = f"a case spec is like {SPEC_EXAMPLE[1:-1]}"


def check_spec(spec, where: str = "spec") -> dict:
    """One case spec with its defaults filled in: its shape checked by :class:`records.CaseSpec`, then what the
    renderers judge (the method, its settings, whether the scene fits); ValueError naming the fix."""
    from renderers import METHODS, check_feasible
    from renderers.gl import GLUnavailable
    from renderers.meshes import MeshTooLarge

    from .case import spec_scene

    out = inputs.typed(spec, CaseSpec, where, SPEC_FIX).filled()
    if out["method"] not in METHODS:
        raise ValueError(f"{where}: unknown method {out['method']!r}: use one of {', '.join(METHODS)}")
    tuned = technique(out["method"]).budget_setting
    if out.get("match") and (tuned is None or tuned in out["settings"] or not out["error"]):
        tunable = {m: technique(m).budget_setting for m in METHODS if technique(m).budget_setting}
        budget = ", ".join(f"{m}'s {s}" for m, s in tunable.items())
        raise ValueError(f"{where}: match tunes {budget} to the error budget: use method {' or '.join(tunable)}, "
                         f"no {' or '.join(tunable.values())} in settings, and error true")
    try:
        scene = spec_scene(out)
        check_feasible(out["method"], scene, **out["settings"])  # the door `render` refuses at
    except GLUnavailable:
        pass  # the sweep command asks for GL itself, once, with its own message
    except (ValueError, TypeError, MeshTooLarge) as error:
        raise ValueError(f"{where}: {error}") from None
    return out


def read_specs(path: Path) -> list[dict]:
    """Case specs from a JSON file (a list like SPEC_EXAMPLE) read through the guarded door, each checked by
    :func:`check_spec`, at most :data:`MAX_SPECS`."""
    fix = 'pass a JSON list of case specs like [{"method": "march", "n": 4, "size": [200, 200]}]'
    specs = inputs.read_json(path, "--specs", fix, kind=list)
    if not specs:
        raise inputs.InputError(f"--specs {path} holds an empty list: {fix}")
    if len(specs) > MAX_SPECS:
        raise inputs.InputError(f"--specs {path} holds {len(specs):,} cases, past the {MAX_SPECS:,} one sweep runs "
                                "(each is a fresh process per round, a second or more each): split the file")
    return [check_spec(s, f"--specs {path} case {k}") for k, s in enumerate(specs)]