"""Ray tracing: the level-n mesh intersected by Intel Embree (embreex).

Embree takes float32 only. It builds its BVH lazily on the first query, so a
one-ray query right after adding the mesh forces the build into ``setup``
(``bvh_build_s``) instead of the first chunk of camera rays. Queries release
the GIL, so chunks of rays run on a thread per core.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from scenes import Scene, shade
from scenes.scene import BACKGROUND, LIGHT, REFLECTIVITY, radiance
from scenes.sierpinski import face_normals

from .frame import HIT, MISS, Frame, Timer, cost
from .meshes import gpu_mesh

CHUNK_RAYS = 1 << 15
# Relative start offset of shadow and reflection rays (x max(t, 1)): ~100
# float32 ulp, far below any feature of level <= 16 (edge 2.8 * 2**-16 = 4e-5).
SECONDARY_OFFSET = 1e-5


def _rss_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def build(vertices: np.ndarray, faces: np.ndarray):
    """An Embree scene of the indexed mesh, BVH built.

    Returns ``(scene, parts, rss_bytes)``: ``parts`` holds ``embree_copy_s``
    (embreex's ``TriangleMesh`` constructor, which copies the arrays into
    Embree's buffers) and ``bvh_build_s`` (Embree's own build, which it runs
    lazily at the first query: forced here by a one-ray query); ``rss_bytes``
    is the resident memory the two added.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    rss_before = _rss_bytes()
    timer = Timer()
    with timer("embree_copy_s"):
        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene, vertices, faces)
    with timer("bvh_build_s"):
        probe = np.zeros((1, 3), dtype=np.float32)
        scene.run(probe, probe + np.float32(1.0), output=1)
    return scene, timer.parts, max(0, _rss_bytes() - rss_before)


def cast(embree_scene, origins: np.ndarray, directions: np.ndarray, threads: int | None = None,
         occluded: bool = False, max_dist: float | None = None) -> dict:
    """Closest hits (or, with ``occluded``, any hit) of float32 rays.

    Chunks run on ``threads`` threads (default: all cores). ``max_dist``
    limits each ray to that many direction lengths (Embree's tfar); by default
    rays are unlimited. Returns ``tfar`` and ``prim`` (-1 on a miss), or
    ``blocked`` (bool) for occlusion queries.
    """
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


def _offset(points: np.ndarray, normals: np.ndarray, t: np.ndarray) -> np.ndarray:
    # Secondary rays start off the surface by more than float32 can blur at
    # that distance, else they hit the face they leave (shadow acne).
    return points + normals * (SECONDARY_OFFSET * np.maximum(t, 1.0))[:, None]


def secondary(embree_scene, origins, directions, depth, normal, hit, shadows: bool, bounces: int, threads):
    """Shadow rays to the light and reflection rays up to ``bounces`` deep, on the primary hits.

    Returns linear radiance per ray and the rays cast by kind, counted the way
    the ray-budget seed counts them: one shadow ray per hit per light, one
    reflection ray per reflective hit per bounce.
    """
    counts = {"shadow": 0, "reflection": 0}
    value = np.zeros((len(hit), 3))
    weight = np.ones(len(hit))
    alive = hit.copy()
    origin = np.asarray(origins, dtype=np.float64).copy()
    direction = np.asarray(directions, dtype=np.float64).copy()
    t, n = depth.astype(np.float64), normal.astype(np.float64)
    for bounce in range(bounces + 1):
        idx = np.nonzero(alive)[0]
        points = origin[idx] + direction[idx] * t[idx, None]
        start = _offset(points, n[idx], t[idx])
        lit = np.ones(len(idx), dtype=bool)
        if shadows and len(idx):
            lit = ~cast(embree_scene, start, np.broadcast_to(LIGHT, start.shape), threads, occluded=True)["blocked"]
            counts["shadow"] += len(idx)
        keep = 1.0 - REFLECTIVITY if bounce < bounces else 1.0
        value[idx] += (weight[idx] * keep)[:, None] * radiance(n[idx], lit)
        if bounce == bounces or not len(idx):
            break
        # Mirror the ray about the normal and follow it.
        weight[idx] *= REFLECTIVITY
        mirrored = direction[idx] - 2.0 * np.einsum("ij,ij->i", direction[idx], n[idx])[:, None] * n[idx]
        hits = cast(embree_scene, start, mirrored, threads)
        counts["reflection"] += len(idx)
        found = hits["prim"] >= 0
        value[idx[~found]] += weight[idx[~found], None] * BACKGROUND / 255.0
        alive[:] = False
        alive[idx[found]] = True
        origin[idx], direction[idx] = start, mirrored
        t[idx[found]] = hits["tfar"][found] * np.linalg.norm(mirrored[found].astype(np.float32), axis=1)
        n[idx[found]] = face_normals(hits["prim"][found])
    return value, counts


MAX_BOUNCES = 6


def check_settings(threads: int | None = None, shadows: bool = False, bounces: int = 0) -> dict:
    """The settings of :func:`render`, validated, with a message that says what to pass."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                                or not 1 <= threads <= 256):
        raise ValueError(f"threads must be a whole number from 1 to 256 (default: all cores), got {threads!r}")
    if not isinstance(shadows, bool):
        raise ValueError(f"shadows must be True or False, got {shadows!r}")
    if isinstance(bounces, bool) or not isinstance(bounces, (int, np.integer)) or not 0 <= bounces <= MAX_BOUNCES:
        raise ValueError(f"bounces must be a whole number from 0 to {MAX_BOUNCES}, got {bounces!r}")
    return {"threads": None if threads is None else int(threads), "shadows": shadows, "bounces": int(bounces)}


def render(scene: Scene, threads: int | None = None, shadows: bool = False, bounces: int = 0) -> Frame:
    """Ray trace ``scene`` and return its Frame.

    Parameters
    ----------
    scene : Scene
    threads : int, optional
        Threads casting chunks of rays (default: all cores).
    shadows : bool
        Cast a shadow ray from every hit to the light (the seed's second ray kind).
    bounces : int
        Reflection depth: every surface mirrors ``REFLECTIVITY`` of what its
        reflection ray sees, up to this many bounces (the seed's third kind).

    Depth, normal and status always describe the primary hit; shadows and
    reflections change only the colour and ``stats["rays_by_kind"]``.
    """
    check_settings(threads=threads, shadows=shadows, bounces=bounces)
    cam = scene.camera
    vertices, faces, mesh_build_s = gpu_mesh(scene.n)
    embree_scene, build_parts, bvh_bytes = build(vertices, faces)

    span = Timer()
    with span("rays_s"):
        directions64 = cam.directions().reshape(-1, 3)
        directions = directions64.astype(np.float32)
        origins = np.broadcast_to(np.asarray(cam.eye, dtype=np.float32), directions.shape)
    with span("cast_s"):
        hits = cast(embree_scene, origins, directions, threads)
    with span("convert_s"):
        hit = hits["prim"] >= 0
        # tfar is in units of the float32 direction, whose length is not exactly 1.
        length = np.linalg.norm(directions.astype(np.float64), axis=1)
        depth = np.where(hit, hits["tfar"] * length, np.inf).astype(np.float32)
        normal = np.zeros((len(hit), 3), dtype=np.float32)
        normal[hit] = face_normals(hits["prim"][hit])
        status = np.where(hit, HIT, MISS).astype(np.uint8)
    rays_by_kind = {"primary": int(len(directions)), "shadow": 0, "reflection": 0}
    value = None
    if shadows or bounces:
        with span("secondary_s"):
            value, counts = secondary(embree_scene, origins, directions64, depth, normal, hit, shadows, int(bounces), threads)
            rays_by_kind.update(counts)
    with span("convert_s"):
        shape = (cam.height, cam.width)
        depth, normal, status = depth.reshape(shape), normal.reshape(shape + (3,)), status.reshape(shape)
        value = None if value is None else value.reshape(shape + (3,))

    return Frame(
        method="trace",
        color=shade(normal, status, value=value),
        depth=depth,
        normal=normal,
        status=status,
        stats=cost(
            {"mesh_build_s": mesh_build_s, **build_parts},
            span.parts,
            triangles=len(faces),
            rays=sum(rays_by_kind.values()),
            rays_by_kind=rays_by_kind,
            # The arrays handed to Embree, counted as raster counts its upload.
            # Embree reports no size of its own; the RSS growth across its build
            # is kept apart (allocator reuse makes it 0 at some n, MBs at others).
            scene_bytes=vertices.nbytes + faces.nbytes,
            bvh_bytes_rss=int(bvh_bytes),
            threads=threads or os.cpu_count(),
        ),
    )
