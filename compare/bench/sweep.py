"""Benchmark sweeps: a grid of cases, each in its own process, resumable.

Every finished case is appended to ``results.jsonl`` (flushed and fsynced)
the moment it ends, so a sweep killed at any point resumes where it stopped:
finished cases are skipped by id, and a half-written last line is cut off.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

RESULTS = "results.jsonl"
MACHINE = "machine.json"
CASE_TIMEOUT_S = 900
# Mesa's on-disk shader cache would make every compile after the first look free.
# pyrender (a peer) must pick EGL before PyOpenGL initialises.
CHILD_ENV = {"MESA_SHADER_CACHE_DISABLE": "true", "PYOPENGL_PLATFORM": "egl"}

MARCH_SETTINGS = (
    [{"eps": eps} for eps in (0.001, 0.003, 0.03, 0.1, 0.3, 1.0)]
    + [{"max_steps": steps} for steps in (32, 64, 128)]
    + [{"step_factor": k} for k in (0.5, 0.8, 1.2, 1.5, 2.0)]
    + [{"precision": "float64"}, {"precision": "float64", "eps": 0.001}, {"shape": "exact"}]
)
RASTER_SETTINGS = [{"depth_format": "unorm24"}, {"supersample": 2}, {"supersample": 4}]


def case_id(spec: dict) -> str:
    """Stable id of a case: a hash of its spec."""
    return hashlib.sha1(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def grid(quick: bool = False) -> list[dict]:
    """The default grid of case specs (see the module docstring of compare.bench.report)."""
    size = [200, 200] if quick else [600, 600]
    repeats, mesh_max, march_max = (1, 6, 12) if quick else (3, 10, 24)
    specs = []

    def add(method, n, settings=None, case_size=None, group="cost"):
        specs.append({"group": group, "method": method, "n": n, "size": case_size or size,
                      "settings": settings or {}, "repeats": repeats, "warmup": 1})

    for n in range(mesh_max + 1):
        add("raster", n)
        add("trace", n)
    for n in range(march_max + 1):
        add("march", n)
    pareto_n = 4 if quick else 8
    # Each method's default runs again beside its variants: timings drift by
    # tens of percent over minutes on a shared machine, so a front is only
    # drawn from cases run next to each other.
    add("trace", pareto_n, group="pareto")
    for settings in [{}] + MARCH_SETTINGS[:: 3 if quick else 1]:
        add("march", pareto_n, settings, group="pareto")
    for settings in [{}] + RASTER_SETTINGS[:: 2 if quick else 1]:
        add("raster", pareto_n, settings, group="pareto")
    budget = {"shadows": True, "bounces": 1}
    add("trace", pareto_n, budget, group="budget")
    add("trace", pareto_n, {"shadows": True, "bounces": 6}, group="budget")
    for side in ([100, 400] if quick else [150, 300, 1200]):
        for method in ("raster", "trace", "march"):
            add(method, pareto_n, case_size=[side, side], group="resolution")
    # Each peer against ours on the same scene, rays and mesh; pyrender both as
    # a user gets it (4x multisampling) and single-sampled like ours.
    for method, settings in (("peer-trimesh", {}), ("peer-pyrender", {}), ("peer-pyrender", {"multisample": False}),
                             ("peer-numpy-march", {})):
        add(method, pareto_n, settings, group="peers")
    return specs


def machine() -> dict:
    """What ran the sweep: CPU, cores, GL renderer, library versions, date."""
    from renderers import gl

    from ..io import machine as cpu, versions

    info = {**cpu(), "versions": versions(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "python": platform.python_version(), "child_env": CHILD_ENV}
    try:
        info["gl"] = gl.renderer_info()
    except gl.GLUnavailable as error:
        info["gl"] = {"error": str(error)}
    return info


def load(out_dir: Path) -> list[dict]:
    """Finished records; cuts off a half-written trailing line left by a kill."""
    path = Path(out_dir) / RESULTS
    if not path.exists():
        return []
    data = path.read_bytes()
    keep = data[: data.rfind(b"\n") + 1]
    if len(keep) != len(data):
        with open(path, "r+b") as file:
            file.truncate(len(keep))
    records = []
    for line in keep.decode().splitlines():
        if line.strip():
            records.append(json.loads(line))
    return records


def _append(path: Path, record: dict) -> None:
    with open(path, "a") as file:
        file.write(json.dumps(record) + "\n")
        file.flush()
        os.fsync(file.fileno())


def run_one(spec: dict, timeout: float = CASE_TIMEOUT_S) -> dict:
    """Run one case in a fresh interpreter; a crash or timeout becomes a failed record."""
    child = {k: v for k, v in spec.items() if k != "group"}
    env = {**os.environ, **CHILD_ENV}
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "compare.bench.case", json.dumps(child)],
                              capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"ok": False, "error": f"timed out after {timeout:.0f} s"}
    wall = time.perf_counter() - start
    if done.returncode != 0:
        lines = (done.stderr or "").strip().splitlines() or [f"exit code {done.returncode}"]
        reason = "killed (out of memory?)" if done.returncode < 0 else lines[-1]
        return {"ok": False, "error": reason, "returncode": done.returncode, "wall_s": wall}
    return {"ok": True, "wall_s": wall, **json.loads(done.stdout.strip().splitlines()[-1])}


def sweep(out_dir, specs: list[dict], progress: bool = True, retry_failed: bool = False) -> list[dict]:
    """Run every spec not already finished in ``out_dir``; return all records."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not (out_dir / MACHINE).exists():
        (out_dir / MACHINE).write_text(json.dumps(machine(), indent=2) + "\n")
    records = load(out_dir)
    done = {r["case_id"] for r in records if r.get("ok") or not retry_failed}
    todo = [s for s in specs if case_id(s) not in done]
    path = out_dir / RESULTS
    with _Progress(len(specs), len(specs) - len(todo), enabled=progress) as bar:
        for spec in todo:
            bar.describe(f"{spec['method']} n={spec['n']} {spec['size'][0]}x{spec['size'][1]} {spec['settings'] or ''}")
            record = {"case_id": case_id(spec), "spec": spec, **run_one(spec)}
            _append(path, record)
            records.append(record)
            bar.advance(record.get("wall_s", 0.0))
    return records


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


def default_dir(quick: bool) -> Path:
    return Path("out/sweep-quick" if quick else "out/sweep")


def selected(quick: bool, groups=None) -> list[dict]:
    specs = grid(quick)
    if groups:
        known = {s["group"] for s in specs}
        unknown = set(groups) - known
        if unknown:
            raise ValueError(f"unknown group {sorted(unknown)}: use {sorted(known)}")
        specs = [s for s in specs if s["group"] in groups]
    return specs


# Every key a case spec may hold, with its default ("method" and "n" have none).
SPEC_DEFAULTS = {"group": "custom", "size": [600, 600], "settings": {}, "repeats": 3, "warmup": 1,
                 "camera": {}, "error": True, "error_samples": None}
SPEC_EXAMPLE = ('[{"method": "march", "n": 12, "size": [600, 600], "settings": {"eps": 0.003}, '
                '"camera": {"eye": [3, 2.2, 3.8]}, "repeats": 3}]')


def _whole(value, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be a whole number from {low} to {high}, got {value!r}")
    return value


def check_spec(spec: dict, where: str = "spec") -> dict:
    """One case spec with its defaults filled in, every field validated; ValueError naming the fix."""
    from renderers import METHODS, check_settings
    from scenes import Camera, Scene, default_camera

    if not isinstance(spec, dict):
        raise ValueError(f"{where} must be an object like {SPEC_EXAMPLE[1:-1]}")
    unknown = sorted(set(spec) - set(SPEC_DEFAULTS) - {"method", "n"})
    if unknown:
        raise ValueError(f"{where} has unknown keys {unknown}: a spec holds method, n, "
                         f"{', '.join(SPEC_DEFAULTS)} (renderer settings such as eps go under \"settings\")")
    missing = [k for k in ("method", "n") if k not in spec]
    if missing:
        raise ValueError(f"{where} needs {' and '.join(missing)}, e.g. {SPEC_EXAMPLE[1:-1]}")
    out = {**SPEC_DEFAULTS, **spec}
    if out["error_samples"] is None:
        del out["error_samples"]
    if out["method"] not in METHODS:
        raise ValueError(f"{where}: unknown method {out['method']!r}: use one of {', '.join(METHODS)}")
    size = out["size"]
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in size)
            and min(size) >= 1 and size[0] * size[1] <= 8192 * 8192):
        raise ValueError(f"{where}: size must be [width, height] in pixels like [600, 600], got {size!r}")
    _whole(out["repeats"], f"{where}: repeats", 1, 1000)
    _whole(out["warmup"], f"{where}: warmup", 0, 100)
    if "error_samples" in out:
        _whole(out["error_samples"], f"{where}: error_samples", 1, 10_000_000)
    if not isinstance(out["error"], bool):
        raise ValueError(f"{where}: error must be true or false, got {out['error']!r}")
    for key in ("settings", "camera"):
        if not isinstance(out[key], dict):
            raise ValueError(f"{where}: {key} must be an object, got {out[key]!r}")
    bad_view = sorted(set(out["camera"]) - {"eye", "target", "fov"})
    if bad_view:
        raise ValueError(f"{where}: camera has unknown keys {bad_view}: use eye, target, fov")
    cam = default_camera(*size)
    try:
        Scene(out["n"], Camera(eye=out["camera"].get("eye", cam.eye), target=out["camera"].get("target", cam.target),
                               fov=out["camera"].get("fov", cam.fov), width=size[0], height=size[1]))
        check_settings(out["method"], **out["settings"])
    except (ValueError, TypeError) as error:
        raise ValueError(f"{where}: {error}") from None
    return out


def read_specs(path: Path) -> list[dict]:
    """Case specs from a JSON file (a list like SPEC_EXAMPLE), each checked by :func:`check_spec`."""
    try:
        specs = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read specs from {path}: {error}") from None
    if not isinstance(specs, list) or not specs:
        raise ValueError(f"{path} must hold a non-empty JSON list of case specs like {SPEC_EXAMPLE}")
    return [check_spec(s, f"{path} case {k}") for k, s in enumerate(specs)]
