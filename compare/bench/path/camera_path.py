"""The camera-path benchmark (``python -m compare path``): a renderer kept along an orbit of frames, one
technique at one level a run, each in a fresh process (``python -m compare.bench.path.camera_path '<json
spec>'``), scheduled like the sweep's cases, cold and warm. :mod:`compare.bench.path.summary` pools the rounds
into intervals, sustained frames per second and the crossovers.
"""
from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from renderers.registry import KEPT_PEERS, OURS
from scenes import Camera, Scene, default_camera

from .. import rules
from ..runs import sweep as sweeps

FRAMES = (1, 10, 100)
LEVELS = tuple(range(6, 13))
LABELS = ("cold", "warm")
# Fresh processes per run, as the sweep's (compare/bench/rules.toml); --quick's are too few for a rank test to decide.
ROUNDS, QUICK_ROUNDS = rules.PROCESSES, rules.QUICK_PROCESSES
# A run stops after the frame that passes this (its setup counted): a technique rebuilding on every frame at
# n = 12 would otherwise take hours. The paths it did not reach are reported as not measured.
BUDGET_S = 120.0
RUN_TIMEOUT_S = 900
RESULTS = "results.jsonl"
QUICK = {"levels": (2, 3), "frames": 10, "size": [96, 96], "methods": OURS + ("peer-open3d",), "budget_s": 30.0}


def orbit(frames: int, width: int = 600, height: int = 600) -> list[Camera]:
    """``frames`` cameras evenly spaced on a full turn about the y axis, from the default camera's eye."""
    home = default_camera(width, height)
    x, y, z = home.eye
    radius, start = math.hypot(x, z), math.atan2(z, x)
    cameras = []
    for k in range(frames):
        angle = start + 2 * math.pi * k / frames
        eye = (radius * math.cos(angle), y, radius * math.sin(angle))
        cameras.append(Camera(eye=eye, target=home.target, fov=home.fov, width=width, height=height))
    return cameras


def grid(quick: bool = False, methods=None, levels=None, frames: int | None = None, size=None) -> list[dict]:
    """The path specs: each method at each level, the longest path's frames, both labels."""
    q = QUICK if quick else {"levels": LEVELS, "frames": max(FRAMES), "size": [600, 600],
                             "methods": OURS + KEPT_PEERS, "budget_s": BUDGET_S}
    return [{"method": m, "n": int(n), "size": list(size or q["size"]), "frames": int(frames or q["frames"]),
             "label": label, "budget_s": q["budget_s"]}
            for m in (methods or q["methods"]) for n in (levels or q["levels"]) for label in LABELS]


def run_path(spec: dict) -> dict:
    """One run (in this process): open (with the spec's ``settings``, if any), then the orbit's frames.

    ``renderers.open`` once, then ``render(camera)`` for each camera of an orbit of ``frames`` cameras about
    the y axis (the default camera's height and distance, a full turn). Per frame it records the whole call
    (``call_s``, colour included: the Frame's colour image is made inside the call), the span (``render_s``),
    the setup the frame ran and whether it ran any (``setup_ran``). A path of F frames is the run's first F
    frames: its total is ``open_s`` plus their calls. A run that passes ``budget_s`` stops after the frame
    that passed it and says so (``cut_short``); longer paths are then not measured.
    """
    import renderers

    method, n, settings = spec["method"], spec["n"], spec.get("settings", {})
    cameras = orbit(spec["frames"], *spec["size"])
    started = time.perf_counter()
    renderers.check_feasible(method, Scene(n, cameras[0]), **settings)
    feasible_s = time.perf_counter() - started
    start = time.perf_counter()
    kept = renderers.open(method, n, **settings)
    open_s = time.perf_counter() - start
    frames = {"call_s": [], "render_s": [], "setup_s": [], "setup_ran": []}
    cut_short = False
    stats = first = {}
    try:
        for k, camera in enumerate(cameras):
            stats = kept.render(camera).stats
            first = first or stats
            for key in frames:
                frames[key].append(stats[key])
            if time.perf_counter() - start > spec.get("budget_s", BUDGET_S) and k + 1 < len(cameras):
                cut_short = True
                break
    finally:
        kept.close()
    return {"open_s": open_s, "feasible_s": feasible_s, "frames_done": len(frames["call_s"]), "frames": frames,
            "cut_short": cut_short, "renderer": type(kept).__name__, "threads": stats.get("threads"),
            "first_setup_parts": first.get("setup_parts", {}),
            "env": {k: os.environ.get(k) for k in ("MESA_SHADER_CACHE_DISABLE", "MESA_SHADER_CACHE_DIR",
                                                  "DRJIT_CACHE_DIR", "LP_NUM_THREADS")}}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(json.dumps(run_path(json.loads(argv[0]))))
    return 0


def label_env(label: str, cache_dir: Path, scratch: Path) -> dict:
    """The child's environment for ``label``: every cache off or fresh (cold), or this benchmark's primed ones (warm)."""
    env = {**os.environ, **sweeps.CHILD_ENV}
    if label == "cold":
        env["DRJIT_CACHE_DIR"] = str(scratch / "drjit")
        return env
    for name in ("mesa", "drjit"):  # Mesa makes only the last folder of its path: without these it caches nothing
        (cache_dir / name).mkdir(parents=True, exist_ok=True)
    env.update({"MESA_SHADER_CACHE_DISABLE": "false", "MESA_SHADER_CACHE_DIR": str(cache_dir / "mesa"),
                "DRJIT_CACHE_DIR": str(cache_dir / "drjit")})
    return env


def run_one(spec: dict, cache_dir: Path, timeout: float = RUN_TIMEOUT_S) -> dict:
    """One run in a fresh interpreter under its label's caches; a crash or timeout becomes a failed record."""
    with tempfile.TemporaryDirectory(prefix="path-") as scratch:
        env = label_env(spec["label"], Path(cache_dir), Path(scratch))
        return sweeps.run_child("compare.bench.path.camera_path", spec, env, timeout)


def run(out_dir, specs: list[dict], rounds: int = ROUNDS, progress=None, mixed: bool = False) -> list[dict]:
    """Every (spec, round) not yet finished in ``out_dir`` (warm ones after a priming run); every record of this code.

    A case's record key is the sweep's (:func:`compare.bench.runs.sweep.case_id`:
    the spec and the code's version), so a change of code runs it again; with ``mixed``, a finished run of any
    version counts (keyed by its spec alone, the newest run of each spec and round kept).

    Runs are scheduled like the sweep's cases (every run once per round, each round in its own shuffled order;
    resumable, one JSON line each in ``results.jsonl``) under two labels:

    * ``cold``: Mesa's shader cache off (``MESA_SHADER_CACHE_DISABLE=true``, as the
      sweep) and Dr.Jit's kernel cache in a fresh empty folder: every compile is paid;
    * ``warm``: Mesa's shader cache on and Dr.Jit's kept, both in folders of this
      benchmark that a one-frame priming run of the same case filled first.

    numba's kernel has no disk cache here (its compile is paid in every process, cold and warm alike); Open3D
    and VTK keep nothing on disk.
    """
    from ...io import code_identity, code_version

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cache_dir = out_dir / "caches"
    now = code_identity()

    def key(spec):  # the resume key of a spec: its case id under this code, or with mixed the spec alone
        return sweeps.spec_id(spec) if mixed else sweeps.case_id(spec, now)

    def held(record):  # the same key, read off a record (a priming record's spec is its one-frame prime)
        return sweeps.spec_id(record["spec"]) if mixed else record["case_id"]

    records = [r for r in sweeps.load(out_dir) if mixed or code_version(r.get("code")) == code_version(now)]
    primed = {held(r) for r in records if r.get("priming")}
    newest = {(held(r), r.get("round", 0)): r for r in records if not r.get("priming")}
    records = list(newest.values())
    scheduled = sweeps.schedule(specs, rounds)
    todo = [(spec, r) for spec, r in scheduled if (key(spec), r) not in newest]
    plan = {(key(spec), r) for spec, r in scheduled}

    def finished(record):  # a run's key for the stop's count (a priming run counts for none)
        return None if record.get("priming") else (held(record), record.get("round", 0))

    try:
        for k, (spec, r) in enumerate(todo, 1):
            prime = {**spec, "frames": 1}
            prime_key = sweeps.spec_id(prime) if mixed else key(spec)
            if spec["label"] == "warm" and prime_key not in primed:
                result = run_one(prime, cache_dir)
                record = {"case_id": sweeps.case_id(spec, now), "priming": True, "spec": prime, "code": now, **result}
                sweeps.append_record(out_dir / RESULTS, record)
                primed.add(prime_key)
            if progress:
                progress(f"[{k}/{len(todo)}] round {r + 1}/{rounds}: {spec['method']} n={spec['n']} {spec['label']} ...")
            record = sweeps.observed(lambda: {"case_id": sweeps.case_id(spec, now), "round": r, "spec": spec,
                                              "code": code_identity(), "rules": rules.identity(),
                                              **run_one(spec, cache_dir)})
            sweeps.append_record(out_dir / RESULTS, record)
            records.append(record)
    except KeyboardInterrupt:
        raise sweeps.interrupted(out_dir / RESULTS, plan, finished, set(newest)) from None
    return [r for r in records if not r.get("priming")]


if __name__ == "__main__":
    sys.exit(main())
