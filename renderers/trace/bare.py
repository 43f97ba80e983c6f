"""Ray tracing of the bare scene: one camera ray per pixel against the level-n mesh in Embree."""
from __future__ import annotations

import os

import numpy as np

from scenes import Scene, shade

from ..frame import Frame, Timer, cost
from ..meshes import gpu_mesh
from .common import surface_hits
from .embree import build, cast


def render(scene: Scene, *, threads: int | None) -> Frame:
    """Ray trace the bare ``scene`` on ``threads`` threads (default: all cores) and return its Frame."""
    cam = scene.camera
    vertices, faces, mesh_build_s = gpu_mesh(scene.n)
    embree_scene, build_parts, bvh_bytes = build(vertices, faces)

    span = Timer()
    with span("rays_s"):
        directions = cam.directions().reshape(-1, 3).astype(np.float32)
        origins = np.broadcast_to(np.asarray(cam.eye, dtype=np.float32), directions.shape)
    with span("cast_s"):
        found = cast(embree_scene, origins, directions, threads)
    with span("convert_s"):
        hits = surface_hits(found, directions)
        shape = (cam.height, cam.width)
        depth = hits["t"].astype(np.float32).reshape(shape)
        normal = hits["normal"].reshape(shape + (3,))
        status = hits["hit"].astype(np.uint8).reshape(shape)  # HIT is 1, MISS 0
    rays_by_kind = {"primary": int(len(directions))}

    return Frame(
        method="trace",
        color=shade(normal, status),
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
            # Rays cast per second of casting, per casting thread.
            rays_per_s_per_core=float(sum(rays_by_kind.values()) / max(span.parts["cast_s"], 1e-12)
                                      / (threads or os.cpu_count())),
        ),
    )
