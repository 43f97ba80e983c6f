"""Ray tracing of the bare scene: one camera ray per pixel against the level-n mesh in Embree (:func:`draw`)."""
from __future__ import annotations

import os

import numpy as np

from scenes import Scene

from ..frame import Frame, Timer, cost
from .common import HULL, NORMAL_OF_CODE, RGB_OF_CODE, colour, surface_hits
from .embree import cast


def draw(level, scene: Scene, setup_parts: dict, *, threads: int | None, early_outs: str = "rows", **_) -> Frame:
    """The bare ``scene`` cast into ``level`` (``held.Level``) on ``threads`` threads (default: all cores).

    With the compiled kernel (``level.kernel``) the rays are made where they are cast and the kernel writes
    depth, normal, status, each pixel's face code and its colour (``cast_s``; the bare scene's colour depends on
    the face alone, ``common.RGB_OF_CODE``); camera rays that miss the level-0 hull
    (``common.HULL``) are misses without a cast (``early_outs``: found row by row, ray by ray, or not at all:
    the same frame). Without it (embreex, the fallback) the rays are made in numpy
    (``rays_s``), cast in chunks (``cast_s``), converted (``convert_s``) and coloured by ``scenes.shade``
    (``shade_s``). Either way the colour is made inside the span.
    """
    cam = scene.camera
    shape = (cam.height, cam.width)
    span = Timer()
    if level.kernel is not None:
        with span("cast_s"):
            out = level.kernel.primary(cam, threads, NORMAL_OF_CODE, None if early_outs == "none" else HULL,
                                       rows=early_outs == "rows", rgb_of_code=RGB_OF_CODE)
        depth, normal, status, color = out["depth"], out["normal"], out["status"], out["color"]
        cast_rays = out["cast"]
    else:
        with span("rays_s"):
            directions = cam.directions().reshape(-1, 3).astype(np.float32)
            origins = np.broadcast_to(np.asarray(cam.eye, dtype=np.float32), directions.shape)
        with span("cast_s"):
            found = cast(level.embree_scene, origins, directions, threads)
        with span("convert_s"):
            hits = surface_hits(found, directions)
            depth = hits["t"].astype(np.float32).reshape(shape)
            normal = hits["normal"].reshape(shape + (3,))
            status = hits["hit"].astype(np.uint8).reshape(shape)  # HIT is 1, MISS 0
        cast_rays = len(directions)
        with span("shade_s"):
            color = colour(status, threads, False, normal=normal)
    rays_by_kind = {"primary": cam.width * cam.height}
    used = threads or os.cpu_count()
    return Frame(
        method="trace",
        color=color,
        depth=depth,
        normal=normal,
        status=status,
        stats=cost(
            setup_parts,
            span.parts,
            triangles=level.triangles,
            rays=sum(rays_by_kind.values()),
            rays_by_kind=rays_by_kind,
            # The camera rays handed to Embree: the kernel answers those that miss the hull without it.
            rays_cast=int(cast_rays),
            cast_route=level.route,
            color_part="shade_s" if "shade_s" in span.parts else "cast_s",  # the kernel writes it with the hit
            # The arrays handed to Embree, counted as raster counts its upload;
            # scene_memory has them by part with what Embree holds (its memory
            # monitor's figures, memory_source says); the RSS growth across its
            # build is kept apart (allocator reuse makes it 0 at some n, MBs at others).
            scene_bytes=level.scene_bytes,
            scene_memory=level.scene_memory, memory_source=level.memory_source,
            bvh_bytes_rss=level.bvh_bytes_rss,
            threads=used,
            # Rays per second of casting, per casting thread.
            rays_per_s_per_core=float(sum(rays_by_kind.values()) / max(span.parts["cast_s"], 1e-12) / used),
        ),
    )
