"""The one Embree layer (embreex): build a scene from arrays, cast rays, ask for occlusion.

trace, the lit trace, the claims' reference AO and the hard cases all cast
through here. Embree takes float32 only. It builds its BVH lazily on the
first query, so a one-ray query right after adding the mesh forces the build
into ``setup`` (``bvh_build_s``) instead of the first chunk of camera rays.
Queries release the GIL, so chunks of rays run on a thread per core; where
trace's compiled kernel (:mod:`.kernel`) is on the scene, it casts instead
(Embree's C API from C threads, the same answers).
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..frame import Timer
from . import capi

CHUNK_RAYS = 1 << 15
# Relative start offset of secondary rays (x max(t, 1)): ~100 float32 ulp, far
# below any feature of level <= 16 (edge 2.8 * 2**-16 = 4e-5).
SECONDARY_OFFSET = 1e-5


def _rss_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


# Embree's C API (capi): the mesh handed to Embree with one memcpy per array
# instead of embreex's TriangleMesh, which copies element by element through
# Python (~1-2 us a triangle).
_c_handles = capi.c_handles


def add_mesh_direct(scene, device, vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Add the indexed mesh to an uncommitted embreex scene through Embree's C API; False if that is not possible.

    Embree allocates its own (padded) vertex and index buffers
    (``rtcSetNewGeometryBuffer``) and each array is copied in with one
    memcpy: what Embree itself needs. The geometry is the one embreex's
    ``TriangleMesh`` makes (a static triangle mesh), so hits are identical.
    """
    import ctypes

    handles = _c_handles(scene, device)
    if handles is None:
        return False
    lib = capi.embree_lib()
    scene_ptr, device_ptr = handles
    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.uint32) if faces.dtype != np.int32 else np.ascontiguousarray(faces)
    geometry = lib.rtcNewGeometry(device_ptr, capi.RTC_GEOMETRY_TYPE_TRIANGLE)
    if not geometry:
        return False
    try:
        vbuf = lib.rtcSetNewGeometryBuffer(geometry, capi.RTC_BUFFER_TYPE_VERTEX, 0, capi.RTC_FORMAT_FLOAT3, 12, len(vertices))
        ibuf = lib.rtcSetNewGeometryBuffer(geometry, capi.RTC_BUFFER_TYPE_INDEX, 0, capi.RTC_FORMAT_UINT3, 12, len(faces))
        if not vbuf or not ibuf:
            return False
        ctypes.memmove(vbuf, vertices.ctypes.data, vertices.nbytes)
        ctypes.memmove(ibuf, faces.ctypes.data, faces.nbytes)
        lib.rtcCommitGeometry(geometry)
        lib.rtcAttachGeometry(scene_ptr, geometry)
    finally:
        lib.rtcReleaseGeometry(geometry)  # the scene holds its own reference
    return lib.rtcGetDeviceError(device_ptr) == 0


# "direct": Embree's C API (one memcpy per array); "embreex": TriangleMesh.
COPY_PATHS = ("direct", "embreex")


def build(vertices: np.ndarray, faces: np.ndarray, copy_path: str = "direct", monitor: int | None = None):
    """An Embree scene of the indexed mesh, BVH built.

    Returns ``(scene, parts, memory)``: ``parts`` holds ``embree_copy_s``
    (handing the arrays to Embree: by default, ``copy_path="direct"``, one
    memcpy each into buffers Embree allocates, through its C API; with
    ``"embreex"``, or where the direct path is unavailable, embreex's
    ``TriangleMesh`` constructor, which copies element by element through Python) and ``bvh_build_s`` (Embree's own build, which it runs
    lazily at the first query: forced here by a one-ray query). ``memory``
    holds ``rss_bytes``, the resident memory the two added, and, given
    ``monitor`` (the address of an RTCMemoryMonitorFunction counting into a
    ``kernel.Memory``: ``kernel.memory_monitor``), what Embree itself told
    the monitor on this scene's device: ``geometry_bytes`` (what it held once
    the mesh was handed over: its vertex and index buffers), ``bvh_bytes``
    (what the build added and kept), ``build_peak_bytes`` (the most it held
    during the build, temporaries included) and ``monitor_calls``. The monitor
    is attached once the device exists and detached before this returns.
    """
    from embreex import rtcore, rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    if copy_path not in COPY_PATHS:
        raise ValueError(f"copy_path must be one of {COPY_PATHS}, got {copy_path!r}")
    rss_before = _rss_bytes()
    timer = Timer()
    with timer("embree_copy_s"):
        device = rtcore.EmbreeDevice()
        scene = rtcore_scene.EmbreeScene(device)
        watch = _Watch(scene, device, monitor)
        if copy_path != "direct" or not add_mesh_direct(scene, device, vertices, faces):
            scene = rtcore_scene.EmbreeScene(device)  # a fresh one, whatever the direct path left
            TriangleMesh(scene, vertices, faces)
    geometry = watch.held()
    with timer("bvh_build_s"):
        probe = np.zeros((1, 3), dtype=np.float32)
        scene.run(probe, probe + np.float32(1.0), output=1)
    memory = {"rss_bytes": max(0, _rss_bytes() - rss_before), **watch.finish(geometry)}
    return scene, timer.parts, memory


class _Watch:
    """Embree's memory monitor on one device while a scene is built (see :func:`build`); does nothing without one."""

    def __init__(self, scene, device, monitor: int | None):
        import ctypes

        from .kernel import Memory

        self.counter, self.device = None, None
        handles = _c_handles(scene, device) if monitor else None
        if handles is not None:
            self.counter, self.device = Memory(), handles[1]
            capi.embree_lib().rtcSetDeviceMemoryMonitorFunction(self.device, monitor, ctypes.byref(self.counter))

    def held(self) -> int | None:
        return None if self.counter is None else int(self.counter.held)

    def finish(self, geometry: int | None) -> dict:
        """The figures, the monitor detached (so the counter may go): empty where none was attached."""
        if self.counter is None:
            return {}
        capi.embree_lib().rtcSetDeviceMemoryMonitorFunction(self.device, None, None)
        held = int(self.counter.held)
        return {"geometry_bytes": geometry, "bvh_bytes": held - geometry, "build_peak_bytes": int(self.counter.peak),
                "monitor_calls": int(self.counter.calls)}


def cast(embree_scene, origins: np.ndarray, directions: np.ndarray, threads: int | None = None,
         occluded: bool = False, max_dist: float | None = None, kernel=None) -> dict:
    """Closest hits (or, with ``occluded``, any hit) of float32 rays.

    ``threads`` threads (default: all cores) share the rays. ``max_dist``
    limits each ray to that many direction lengths (Embree's tfar); by default
    rays are unlimited. Returns ``tfar`` and ``prim`` (-1 on a miss), or
    ``blocked`` (bool) for occlusion queries. ``kernel``: the compiled kernel
    on this scene (``kernel.Kernel``), which casts the same rays with the same
    answers as embreex's loop (chunks of rays on a Python thread pool), used
    without it.
    """
    if kernel is not None:
        if occluded:
            return {"blocked": kernel.occluded(origins, directions, threads, max_dist)}
        return kernel.cast(origins, directions, threads, max_dist)
    origins = np.ascontiguousarray(origins, dtype=np.float32)
    directions = np.ascontiguousarray(directions, dtype=np.float32)
    count = len(origins)
    tfar = np.empty(count, dtype=np.float32)
    prim = np.empty(count, dtype=np.int32)

    def run(start):
        stop = min(start + CHUNK_RAYS, count)
        limit = {} if max_dist is None else {"dists": np.full(stop - start, max_dist, dtype=np.float32)}
        if occluded:
            prim[start:stop] = embree_scene.run(origins[start:stop], directions[start:stop], query="OCCLUDED", **limit)
            return
        result = embree_scene.run(origins[start:stop], directions[start:stop], output=1, **limit)
        tfar[start:stop] = result["tfar"]
        prim[start:stop] = result["primID"]

    with ThreadPoolExecutor(max_workers=threads or os.cpu_count()) as pool:
        list(pool.map(run, range(0, count, CHUNK_RAYS)))
    if occluded:
        return {"blocked": prim >= 0}
    return {"tfar": tfar, "prim": prim}


def lift(points: np.ndarray, normals: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Where secondary rays from surface points at distance ``t`` start: pushed off along the normal.

    They leave the surface by more than float32 blurs at that distance,
    else they hit the face they leave (shadow acne).
    """
    return points + normals * (SECONDARY_OFFSET * np.maximum(t, 1.0))[:, None]


def occluded(embree_scene, origins, directions, max_dist: float, threads: int | None = None,
             kernel=None) -> np.ndarray:
    """Any-hit queries limited to ``max_dist`` direction lengths: bool per ray (``kernel``: see :func:`cast`)."""
    return cast(embree_scene, origins, directions, threads, occluded=True, max_dist=max_dist, kernel=kernel)["blocked"]


def unblocked_fraction(embree_scene, points: np.ndarray, count: int, directions_of, max_dist: float,
                       batch_rays: int, threads: int | None = None, kernel=None) -> np.ndarray:
    """Fraction of ``count`` rays from each point that nothing blocks within ``max_dist`` direction lengths.

    ``directions_of(batch, origins)`` gives the ``(m * count, 3)`` directions
    of the points in slice ``batch`` (``origins``: those points, each repeated
    ``count`` times). Points go in batches of at most ``batch_rays`` rays (at
    least one point), which bounds the arrays in flight; a sampler drawing
    its random numbers per batch draws them in batch order, so the batch
    size is part of what a seed reproduces. ``kernel``: see :func:`cast`.
    """
    out = np.empty(len(points))
    step = max(1, batch_rays // count)
    for first in range(0, len(points), step):
        batch = slice(first, first + step)
        origins = np.repeat(points[batch], count, axis=0)
        blocked = occluded(embree_scene, origins, directions_of(batch, origins), max_dist, threads, kernel)
        out[batch] = 1.0 - blocked.reshape(-1, count).mean(axis=1)
    return out
