"""The one Embree layer: build a scene from arrays, cast rays, ask for occlusion; trace, the lit trace, the
claims' reference AO and the hard cases all cast through here. Embree takes float32 only. :func:`build` makes
the scene through Embree's C API (:mod:`.capi`) where it can, so that trace's compiled kernel (:mod:`.kernel`)
can cast into it (Embree's C API from C threads, the same answers).
"""
from __future__ import annotations

import os
import threading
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


# "direct": Embree's C API (our own scene, one memmove per array, the kernel can cast into it);
# "embreex": embreex's EmbreeScene and TriangleMesh, which copies element by element through Python
# (~1-2 us a triangle) and gives no handle for the kernel.
COPY_PATHS = ("direct", "embreex")


class Scene:
    """An Embree scene of one indexed mesh, BVH built (:func:`build`); it lives as long as this object.

    ``pointer`` is its RTCScene where Embree's C API made it (``capi.Scene``),
    which the compiled kernel casts into; None where embreex made it.
    :meth:`run` is embreex's ``EmbreeScene.run``, the loop a Python caller
    of embreex gets: on embreex's scene where it made the scene, else on an
    embreex twin made at the first call (:meth:`embreex_scene`).
    """

    def __init__(self, own=None, embreex=None):
        self.own, self._embreex = own, embreex
        self._twin_lock = threading.Lock()

    @property
    def pointer(self) -> int | None:
        return None if self.own is None else self.own.scene

    def embreex_scene(self):
        """embreex's ``EmbreeScene`` of this mesh, committed: where the scene is ours, a twin made from Embree's
        own copy of the arrays at the first call (the same geometry and flags, so the same hits; its copy is
        embreex's, element by element)."""
        with self._twin_lock:
            if self._embreex is None:
                twin = _embreex_mesh(*self.own.arrays())
                _embreex_commit(twin)
                self._embreex = twin
            return self._embreex

    def run(self, *args, **kwargs):
        """embreex's ``EmbreeScene.run(origins, directions, dists=None, query="INTERSECT", output=None)``.

        The route without a kernel: its queries release the GIL, so chunks of rays run on a thread per core.
        """
        return self.embreex_scene().run(*args, **kwargs)

    def close(self) -> None:
        """Release Embree's objects now (else they go with this object)."""
        self._embreex = None
        if self.own is not None:
            self.own.close()


def _embreex_mesh(vertices: np.ndarray, faces: np.ndarray):
    """embreex's (robust) scene of the mesh through ``TriangleMesh``, uncommitted."""
    from embreex import rtcore, rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene(rtcore.EmbreeDevice())
    TriangleMesh(scene, vertices, faces)
    return scene


def _embreex_commit(scene) -> None:
    """Build an embreex scene's BVH now: embreex commits at the first query, so one ray is cast."""
    probe = np.zeros((1, 3), dtype=np.float32)
    scene.run(probe, probe + np.float32(1.0), output=1)


def build(vertices: np.ndarray, faces: np.ndarray, copy_path: str = "direct", monitor: int | None = None):
    """An Embree scene of the indexed mesh, BVH built: a :class:`Scene`.

    Returns ``(scene, parts, memory)``: ``parts`` holds ``embree_copy_s``
    (the device, the scene and handing the arrays to Embree: by default,
    ``copy_path="direct"``, our own scene through Embree's C API
    (``capi.Scene``), one memmove per array into buffers Embree allocates;
    with ``"embreex"``, or where Embree's library cannot be had through
    ctypes, embreex's scene and its ``TriangleMesh`` constructor, which copies
    element by element through Python) and ``bvh_build_s`` (Embree's own
    build: ``rtcCommitScene``, which embreex runs at the first query, forced
    there by a one-ray query). ``memory`` holds ``rss_bytes``, the resident
    memory the two added, and, given ``monitor`` (the address of an
    RTCMemoryMonitorFunction counting into a ``kernel.Memory``:
    ``kernel.memory_monitor``) on the direct path, what Embree itself told the
    monitor on this scene's device: ``geometry_bytes`` (what it held once the
    mesh was handed over: its vertex and index buffers), ``bvh_bytes`` (what
    the build added and kept), ``build_peak_bytes`` (the most it held during
    the build, temporaries included) and ``monitor_calls``. The monitor is
    attached once the device exists and detached before this returns.
    """
    if copy_path not in COPY_PATHS:
        raise ValueError(f"copy_path must be one of {COPY_PATHS}, got {copy_path!r}")
    rss_before = _rss_bytes()
    timer = Timer()
    own, watch = None, _Watch(None, None)
    if copy_path == "direct":
        with timer("embree_copy_s"):
            own = capi.Scene.new()
            watch = _Watch(own, monitor)
            if own is not None and not own.add_mesh(vertices, faces):
                watch.finish(None)
                own.close()
                own, watch = None, _Watch(None, None)
    if own is not None:
        geometry = watch.held()
        with timer("bvh_build_s"):
            built = own.commit()
        if not built:
            raise MemoryError("Embree could not build the BVH (rtcCommitScene reported an error)")
        scene = Scene(own=own)
    else:
        geometry = None
        with timer("embree_copy_s"):
            embreex = _embreex_mesh(vertices, faces)
        with timer("bvh_build_s"):
            _embreex_commit(embreex)
        scene = Scene(embreex=embreex)
    memory = {"rss_bytes": max(0, _rss_bytes() - rss_before), **watch.finish(geometry)}
    return scene, timer.parts, memory


class _Watch:
    """Embree's memory monitor on our scene's device while it is built (see :func:`build`); does nothing without
    one (or without our scene)."""

    def __init__(self, own, monitor: int | None):
        from .kernel import Memory

        self.own, self.counter = (own, Memory()) if own is not None and monitor else (None, None)
        if self.own is not None:
            self.own.watch(monitor, self.counter)

    def held(self) -> int | None:
        return None if self.counter is None else int(self.counter.held)

    def finish(self, geometry: int | None) -> dict:
        """The figures, the monitor detached (so the counter may go): empty where none was attached or where
        ``geometry`` (the bytes held once the mesh was in) is None."""
        if self.counter is None:
            return {}
        self.own.watch(None, None)
        self.own, held = None, int(self.counter.held)
        if geometry is None:
            return {}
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
