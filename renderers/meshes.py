"""The level-n mesh as the mesh renderers upload it, built once per process and level."""
from __future__ import annotations

import functools
import os
import time

import numpy as np

from scenes import sierpinski


# Why a mesh method cannot colour by orbit trap (both mesh methods' EFFECTS tables).
NO_FOLD_ORBIT = ("a mesh has no fold orbit; baking the trap colour per tetrahedron would cost a colour per vertex "
                 "(4**n) and still be flat per tetrahedron")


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


def check_fits(n: int, extra_bytes_per_triangle: int = 0) -> None:
    """Refuse, before allocating, a level whose mesh would not fit in memory."""
    need = sierpinski.build_peak_bytes(n) + extra_bytes_per_triangle * sierpinski.counts(n)["triangles"]
    have = available_bytes()
    if need > have:
        raise MeshTooLarge(
            f"the level-{n} mesh ({sierpinski.counts(n)['triangles']:,} triangles) needs about "
            f"{need / 2**30:,.0f} GiB but {have / 2**30:,.1f} GiB is available: use a smaller n "
            f"or --method march, which needs no mesh"
        )


@functools.lru_cache(maxsize=1)
def gpu_mesh(n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """float32 vertices, int32 faces (C-contiguous) and the seconds it took to build them."""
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
