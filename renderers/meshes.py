"""The level-n mesh as the mesh renderers upload it: :func:`build_gpu_mesh` each call, :func:`gpu_mesh` cached."""
from __future__ import annotations

import functools
import os
import threading
import time

import numpy as np

from scenes import sierpinski


class MeshTooLarge(MemoryError):
    """The level's mesh would not fit in this machine's memory."""


def available_bytes() -> int:
    """Memory the OS says is available now (MemAvailable), else physical memory."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


# Bytes a triangle of a tiled copy costs the mesh methods that copy it (trace:
# embreex has no instancing): its share of the tiled vertex and index arrays
# (about 18 bytes) twice (the tiling and the concatenation with the ground),
# Embree's own buffers (18) and its BVH (~80, measured at n = 10).
TILED_BYTES_PER_TRIANGLE = 150


NO_MESH_METHOD = "--method march, which needs no mesh"


def check_fits(n: int, extra_bytes_per_triangle: int = 0, copies: int = 1, instead: str | None = NO_MESH_METHOD,
               what: str | None = None) -> None:
    """Refuse, before allocating, a level whose mesh (copied onto ``copies`` tiles) would not fit in memory.

    The refusal suggests a smaller n, then ``instead`` where there is another way
    (None where the caller has none: ``mesh`` writes the mesh itself); ``what``
    names the work (default: the level-n mesh).
    """
    triangles = sierpinski.counts(n)["triangles"]
    need = sierpinski.build_peak_bytes(n) + extra_bytes_per_triangle * triangles
    if copies > 1:
        need += TILED_BYTES_PER_TRIANGLE * copies * triangles
    have = available_bytes()
    if need > have:
        what = what or (f"the level-{n} mesh ({triangles:,} triangles)" if copies == 1 else
                        f"{copies:,} copies of the level-{n} mesh ({copies * triangles:,} triangles)")
        raise MeshTooLarge(
            f"{what} needs about {need / 2**30:,.0f} GiB but {have / 2**30:,.1f} GiB is available: use a smaller n"
            f"{' or fewer copies' if copies > 1 else ''}{f', or {instead}' if instead else ''}"
        )


_BUILD_LOCK = threading.Lock()


def gpu_mesh(n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`build_gpu_mesh`'s arrays, the last level held for the process, and the seconds this call spent building.

    A call served from the held level builds nothing and says so: 0.0 seconds,
    so no frame reports a build it did not do, or a build twice
    (``gpu_mesh.cache_clear()`` drops the level).
    """
    with _BUILD_LOCK:
        built_before = _cached_arrays.cache_info().misses
        start = time.perf_counter()
        vertices, faces = _cached_arrays(n)
        seconds = time.perf_counter() - start
        built = _cached_arrays.cache_info().misses > built_before
    return vertices, faces, seconds if built else 0.0


@functools.lru_cache(maxsize=1)
def _cached_arrays(n: int) -> tuple[np.ndarray, np.ndarray]:
    return build_gpu_mesh(n)[:2]


gpu_mesh.cache_clear = _cached_arrays.cache_clear  # what callers clear between a case's repeats


def build_gpu_mesh(n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """float32 vertices, int32 faces (C-contiguous) and the seconds it took to build them, built on every call
    (a renderer that keeps the level keeps what it made of them)."""
    check_fits(n)
    start = time.perf_counter()
    if n <= sierpinski.FLOAT32_EXACT_LEVEL:
        # Straight into the float32/int32 arrays: equal to the float64 build cast
        # (tests/test_raster_trace_speed.py), at ~1.1x their size at peak instead of ~4x.
        vertices, faces = sierpinski.gpu_arrays(n)
    else:
        vertices, corners = sierpinski.tetrahedra(n)
        faces = sierpinski.faces(corners)
        del corners
    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    return vertices, faces, time.perf_counter() - start

