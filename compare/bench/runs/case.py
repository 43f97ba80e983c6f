"""One benchmark case, run in a process of its own: ``python -m compare.bench.runs.case '<json spec>'``. A case
renders one method at one level, size and setting (:func:`run_case`), prints one JSON line and exits, so its peak
memory is its own and a crash loses only this case.
"""
from __future__ import annotations

import json
import os
import resource
import sys
import time

import numpy as np

from renderers import METHODS, render
from scenes.status import HIT, UNRESOLVED

from ...io import machine_state
from ...score import PixelSample, score
from ...stats import spread

TIMINGS = ("setup_s", "render_s", "readback_s", "total_s", "call_s")
# What clear_caches keeps, and why: the process's, not the scene's (a case's first render made them).
PROCESS_HANDLES = {"renderers.gl.context": "the process's EGL context (the device, as a GPU's driver would be)",
                   "renderers.gl._libgl": "the OpenGL library's handle",
                   "renderers.trace.capi.embree_lib": "Embree's C library handle (embreex's own libembree4)"}
# Folders (os.pathsep-separated) of on-disk caches made for this case alone, emptied between repeats.
SCRATCH_CACHES = "COMPARE_CASE_SCRATCH_CACHES"
# Pixels of the exact reference per case: enough for a +-1% (95%) interval on a
# mismatch rate near 10%, and a few seconds of float64 tracing at n = 24.
ERROR_SAMPLES = 4000
# Coverage error: edge pixels (from the error sample) and the k x k exact
# sub-samples each (8 x 8: the reference coverage is exact to 1/64 per pixel).
COVERAGE_PIXELS, COVERAGE_GRID = 400, 8


def _peak_rss() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _baseline_rss(method: str, settings: dict) -> int:
    """Resident memory once ``method`` has drawn the smallest scene (level 0, 8x8): the process's floor.

    That pulls in everything the method needs before its scene does: its
    libraries (Embree's device, the GL driver), its GL context and llvmpipe's
    compiled shaders. What the case's peak holds above it is the process's
    peak above its floor: the scene, and every transient of building and
    drawing it (mesh builds, driver copies, JIT, image buffers, readbacks).
    The scene's own bytes are the frame's ``scene_memory`` (:func:`scene_memory`).
    """
    from scenes import Scene, default_camera

    render(method, Scene(0, default_camera(8, 8)), **settings)
    clear_caches()
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def scene_memory(stats: dict) -> dict:
    """The scene's bytes as the frame measured them, apart from the process's transients.

    ``scene_memory`` (by part), ``scene_memory_bytes`` (their sum), and
    ``image_memory`` / ``image_memory_bytes`` (what scales with the image, not
    the scene); each None where the method reports none (the peers).
    ``memory_source`` says where the figures come from.
    """
    parts, image = stats.get("scene_memory"), stats.get("image_memory")
    source = stats.get("memory_source") or ("the GL objects' sizes (moderngl) and host arrays' nbytes"
                                            if parts is not None else "not reported by this method")
    return {"scene_memory": parts, "scene_memory_bytes": None if parts is None else int(sum(parts.values())),
            "image_memory": image, "image_memory_bytes": None if image is None else int(sum(image.values())),
            "memory_source": source}


def clear_caches() -> list[str]:
    """Clear every cache a repeat could reuse; the names of what was cleared.

    Every ``functools`` cache of the ``renderers`` and ``scenes`` modules loaded (the level's mesh, raster's face
    groups, ...) except the process's own handles (:data:`PROCESS_HANDLES`), each method module's
    ``clear_caches()`` (numba's compiled kernel, Dr.Jit's kernels in memory), and the on-disk kernel folders the
    sweep gave this case (:data:`SCRATCH_CACHES`: Dr.Jit's). The record names them (``caches``)."""
    import shutil

    from renderers import registry

    cleared, seen = [], set()
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] not in ("renderers", "scenes") or module is None:
            continue
        for value in list(vars(module).values()):
            if not (callable(value) and hasattr(value, "cache_clear") and hasattr(value, "cache_info")):
                continue
            qualified = f"{value.__module__}.{value.__qualname__}"
            if qualified in PROCESS_HANDLES or qualified in seen:
                continue
            seen.add(qualified)
            value.cache_clear()
            cleared.append(qualified)
    cleared += registry.clear_method_caches()
    for folder in filter(None, os.environ.get(SCRATCH_CACHES, "").split(os.pathsep)):
        for entry in os.scandir(folder):
            shutil.rmtree(entry.path) if entry.is_dir() else os.remove(entry.path)
        cleared.append(f"on-disk cache {folder}")
    return sorted(cleared)


def error_against_exact(frame, scene, samples: int = ERROR_SAMPLES, seed: int = 0) -> dict:
    """Status mismatch (with a 95% Wilson interval) and depth error on a pixel sample, and the coverage error.

    The figures are :func:`compare.score.score`'s against the exact float64
    reference at ``samples`` pixels; a statistic over no pixels is None.
    """
    sample = PixelSample.exact(scene, samples, seed)
    figures = score(frame, sample).figures
    status, depth = figures["status"], figures["depth"]

    def measured(value):
        return None if np.isnan(value) else value

    return {
        "samples": figures["pixels"],
        "mismatch": status["count"],
        "mismatch_pct": status["percent"],
        "mismatch_pct_ci95": status["wilson95_percent"],
        "unresolved": status["frame_unresolved"],
        "depth_rel_median": measured(depth["rel_median"]),
        "depth_rel_p99": measured(depth["rel_p99"]),
        "depth_rel_max": measured(depth["rel_max"]),
        "both_hit": depth["count"],
        **coverage_error(frame, scene, sample.rows, sample.cols),
    }


def edge_sample(scene, rows, cols) -> tuple[np.ndarray, np.ndarray]:
    """The shared sample of edge pixels: sampled pixels where an edge crosses the pixel.

    A pixel counts as an edge pixel when the exact rays through its centre and
    its four corners do not all agree; up to COVERAGE_PIXELS of them, in
    sample order. It depends on the scene alone, so every method and setting
    of one scene is scored on the same pixels.
    """
    from renderers import exact

    cam = scene.camera
    eye = np.asarray(cam.eye)
    seen = []
    for dr, dc in ((0.0, 0.0), (-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5)):
        d = cam.directions(rows + dr, cols + dc)
        seen.append(exact.intersect(np.broadcast_to(eye, d.shape), d, scene.n)[2] == HIT)
    seen = np.stack(seen)
    edge = np.flatnonzero(seen.any(axis=0) & ~seen.all(axis=0))[:COVERAGE_PIXELS]
    return rows[edge], cols[edge]


def coverage_error(frame, scene, rows, cols) -> dict:
    """Mean |pixel coverage - exact coverage| on the shared edge pixels (:func:`edge_sample`).

    The exact coverage is the hit fraction of a COVERAGE_GRID^2 grid of exact
    rays inside the pixel; a frame's coverage is its hit mask unless it
    anti-aliases (supersampling), which is where this axis shows its worth.
    """
    from renderers import exact

    cam = scene.camera
    er, ec = edge_sample(scene, rows, cols)
    if not len(er):
        return {"coverage_mae": None, "coverage_pixels": 0}
    mine = frame.coverage if frame.coverage is not None else (frame.status == HIT).astype(np.float32)
    offsets = (np.arange(COVERAGE_GRID) + 0.5) / COVERAGE_GRID - 0.5
    dy, dx = np.meshgrid(offsets, offsets, indexing="ij")
    d = cam.directions(er[:, None] + dy.ravel(), ec[:, None] + dx.ravel()).reshape(-1, 3)
    status = exact.intersect(np.broadcast_to(np.asarray(cam.eye), d.shape), d, scene.n)[2]
    truth = (status == HIT).reshape(len(er), -1).mean(axis=1)
    err = np.abs(mine[er, ec] - truth)
    return {"coverage_mae": float(err.mean()), "coverage_pixels": int(len(er))}


def spec_scene(spec: dict):
    """The Scene of a case spec: its level, and its ``camera`` (eye, target, fov, each defaulting to the
    cross-check camera's) at its ``size``. The one place a spec's camera is built."""
    from scenes import Camera, Scene, default_camera

    width, height = spec.get("size", (600, 600))
    cam = default_camera(width, height)
    view = spec.get("camera", {})
    return Scene(spec["n"], Camera(eye=view.get("eye", cam.eye), target=view.get("target", cam.target),
                                   fov=view.get("fov", cam.fov), width=width, height=height))


def run_case(spec: dict) -> dict:
    """Run the case ``spec`` and return its record.

    A warm-up, then ``repeats`` timed one-shot renders (``renderers.render``), each after
    :func:`clear_caches`, then its error against the exact float64 reference on a pixel sample. A spec with
    ``"warm": true`` clears nothing and says so (``warm``). Each repeat records the whole call as a user times it
    (``call_s``: the ``renderers.render`` call, open to close, colour included) beside the span."""
    method = spec["method"]
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    scene = spec_scene(spec)
    settings = dict(spec.get("settings", {}))

    warm = bool(spec.get("warm", False))

    def draw():
        frame = render(method, scene, **settings)  # its call_s: the whole one-shot call
        return frame, dict(frame.stats)

    def between():
        return [] if warm else clear_caches()

    baseline = _baseline_rss(method, settings)  # clears the caches its render made
    cleared = []
    for _ in range(spec.get("warmup", 1)):
        draw()
        cleared = between()
    runs, frame = [], None
    for _ in range(spec.get("repeats", 3)):
        frame, stats = draw()
        runs.append(stats)
        between()
    stats = frame.stats
    record = {
        "timing": {key: spread([r[key] for r in runs]) for key in TIMINGS},
        "samples": {key: [r[key] for r in runs] for key in TIMINGS},
        "setup_parts": {key: spread([r["setup_parts"][key] for r in runs]) for key in stats["setup_parts"]},
        "render_parts": {key: spread([r["render_parts"][key] for r in runs]) for key in stats["render_parts"]},
        "span": stats["span"],
        "call": "call_s: the whole renderers.render call as a user times it (open to close, colour included)",
        "warm": warm,
        "caches": {"cleared_between_repeats": cleared, "kept": PROCESS_HANDLES} if not warm else
                  {"cleared_between_repeats": [], "kept": "every cache: the spec asked for a warm case"},
        "repeats": len(runs),
        "peak_rss_bytes": _peak_rss(),
        # The scene's own bytes, as the frame measured them (GL object sizes, Embree's memory monitor) ...
        **scene_memory(stats),
        # ... apart from the process's: peak resident memory while rendering above its floor
        # (before the error against exact adds its own), the scene and every transient included.
        "baseline_rss_bytes": baseline,
        "process_peak_above_floor_bytes": max(0, _peak_rss() - baseline),
        "triangles": stats["triangles"],
        "rays": stats["rays"],
        "rays_by_kind": stats.get("rays_by_kind", {"primary": stats["rays"]}),
        "de_evals": stats["de_evals"],
        "scene_bytes": stats["scene_bytes"],
        "hits": int((frame.status == HIT).sum()),
        "unresolved": int((frame.status == UNRESOLVED).sum()),
    }
    if frame.steps is not None:
        hit_steps = frame.steps[frame.status == HIT]
        record["steps"] = {
            "mean_per_hit": float(hit_steps.mean()) if hit_steps.size else None,
            "mean_per_ray": float(frame.steps.mean()),
            "histogram": np.bincount(frame.steps.ravel()).tolist(),
        }
    if spec.get("error", True):
        t0 = time.perf_counter()
        record["error"] = error_against_exact(frame, scene, spec.get("error_samples", ERROR_SAMPLES))
        record["error"]["reference_s"] = time.perf_counter() - t0
    from renderers import registry

    if method in registry.GL_METHODS:
        from renderers import gl

        record["gl"] = gl.renderer_info()
    pools = machine_state()
    # Every pool's size: the method's own threads (trace's C kernel / Embree, a peer's), llvmpipe's
    # (LP_NUM_THREADS, which the sweep sets), OpenMP's and the BLAS libraries' (env; threadpoolctl's view if installed).
    record["threads"] = {"method": stats.get("threads"), "python": stats.get("threads"),
                         "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"), "cores": os.cpu_count(),
                         "env": pools["thread_env"], "pools": pools["thread_pools"]}
    return record


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    spec = json.loads(argv[0])
    record = run_case(spec)
    print(json.dumps(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
