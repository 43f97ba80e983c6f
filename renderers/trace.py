"""Ray tracing: the level-n mesh intersected by Intel Embree (embreex).

Embree takes float32 only. It builds its BVH lazily on the first query, so a
one-ray query right after adding the mesh forces the build into ``setup``
(``bvh_build_s``) instead of the first chunk of camera rays. Queries release
the GIL, so chunks of rays run on a thread per core.
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from scenes import Scene, shade
from scenes.sierpinski import face_normals

from .frame import HIT, MISS, Frame, cost
from .meshes import gpu_mesh

CHUNK_RAYS = 1 << 15


def _rss_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def build(vertices: np.ndarray, faces: np.ndarray):
    """An Embree scene of the indexed mesh, BVH built; returns (scene, seconds, rss bytes added)."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    rss_before = _rss_bytes()
    start = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices, faces)
    probe = np.zeros((1, 3), dtype=np.float32)
    scene.run(probe, probe + np.float32(1.0), output=1)
    return scene, time.perf_counter() - start, max(0, _rss_bytes() - rss_before)


def cast(embree_scene, origins: np.ndarray, directions: np.ndarray, threads: int | None = None) -> dict:
    """Closest hits of float32 rays, in chunks on ``threads`` threads (default: all cores)."""
    origins = np.ascontiguousarray(origins, dtype=np.float32)
    directions = np.ascontiguousarray(directions, dtype=np.float32)
    count = len(origins)
    tfar = np.empty(count, dtype=np.float32)
    prim = np.empty(count, dtype=np.int32)

    def run(start):
        stop = min(start + CHUNK_RAYS, count)
        result = embree_scene.run(origins[start:stop], directions[start:stop], output=1)
        tfar[start:stop] = result["tfar"]
        prim[start:stop] = result["primID"]

    with ThreadPoolExecutor(max_workers=threads or os.cpu_count()) as pool:
        list(pool.map(run, range(0, count, CHUNK_RAYS)))
    return {"tfar": tfar, "prim": prim}


def render(scene: Scene, threads: int | None = None) -> Frame:
    """Ray trace ``scene`` (one primary ray per pixel centre) and return its Frame."""
    cam = scene.camera
    vertices, faces, mesh_build_s = gpu_mesh(scene.n)
    embree_scene, bvh_build_s, bvh_bytes = build(vertices, faces)

    directions64 = cam.directions().reshape(-1, 3)
    directions = directions64.astype(np.float32)
    origins = np.broadcast_to(np.asarray(cam.eye, dtype=np.float32), directions.shape)
    t0 = time.perf_counter()
    hits = cast(embree_scene, origins, directions, threads)
    render_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    hit = hits["prim"] >= 0
    # tfar is in units of the float32 direction, whose length is not exactly 1.
    length = np.linalg.norm(directions.astype(np.float64), axis=1)
    depth = np.where(hit, hits["tfar"] * length, np.inf).astype(np.float32)
    normal = np.zeros((len(hit), 3), dtype=np.float32)
    normal[hit] = face_normals(hits["prim"][hit])
    status = np.where(hit, HIT, MISS).astype(np.uint8)
    shape = (cam.height, cam.width)
    depth, normal, status = depth.reshape(shape), normal.reshape(shape + (3,)), status.reshape(shape)
    readback_s = time.perf_counter() - t0

    return Frame(
        method="trace",
        color=shade(normal, status),
        depth=depth,
        normal=normal,
        status=status,
        stats=cost(
            {"mesh_build_s": mesh_build_s, "bvh_build_s": bvh_build_s},
            render_s,
            readback_s,
            triangles=len(faces),
            rays=len(directions),
            scene_bytes=vertices.nbytes + faces.nbytes + bvh_bytes,
            mesh_bytes=int(vertices.nbytes + faces.nbytes),
            bvh_bytes_rss=int(bvh_bytes),
            threads=threads or os.cpu_count(),
        ),
    )
