"""The reference ambient occlusion the AO claim measures steps against: Embree hemisphere rays.

A tool of the claims, not a claim: :func:`ao_map` shades every hit of a
trace frame with the fraction of ``rays_per_pixel`` cosine-weighted rays
that leave within :data:`CREASE_AO_RADIUS` unoccluded.
"""
from __future__ import annotations

import numpy as np

from scenes.status import HIT

# How far the claim's reference AO looks: a quarter of the object's size (edge 2.83, circumradius 1.73),
# so it sees local creases, not the whole solid (the lit scene's AO effect, scenes.effects.AO_RADIUS, looks 0.5).
CREASE_AO_RADIUS = 0.25


def cosine_hemisphere(normals: np.ndarray, count: int, rng) -> np.ndarray:
    """``count`` cosine-weighted unit directions about each normal: (N, count, 3) float64 (trace's own sampler)."""
    from renderers.trace_lit import cosine_hemisphere as sample

    return sample(np.asarray(normals, dtype=np.float64), count, rng)


def occluded(embree_scene, origins, directions, max_dist: float, threads: int | None = None) -> np.ndarray:
    """Any-hit queries of unit rays limited to ``max_dist``; bool per ray."""
    from renderers.trace import cast

    return cast(embree_scene, origins, directions, threads, occluded=True, max_dist=max_dist)["blocked"]


def ao_map(scene, rays_per_pixel: int = 64, radius: float | None = None, seed: int = 0, frame=None):
    """Reference ambient occlusion of ``scene`` from Embree: (H, W) fraction unoccluded, nan off the object.

    Returns ``(ao, frame)`` where ``frame`` is the trace Frame whose hits were shaded.
    """
    from renderers import trace
    from renderers.meshes import gpu_mesh
    from renderers.trace_lit import SECONDARY_OFFSET

    radius = CREASE_AO_RADIUS if radius is None else float(radius)
    frame = trace.render(scene) if frame is None else frame
    cam = scene.camera
    hit = (frame.status == HIT).ravel()
    dirs = cam.directions().reshape(-1, 3)[hit]
    t = frame.depth.ravel()[hit].astype(np.float64)
    normal = frame.normal.reshape(-1, 3)[hit].astype(np.float64)
    points = np.asarray(cam.eye) + dirs * t[:, None]
    start = points + normal * (SECONDARY_OFFSET * np.maximum(t, 1.0))[:, None]
    rng = np.random.default_rng(seed)
    vertices, faces, _ = gpu_mesh(scene.n)
    embree_scene = trace.build(vertices, faces)[0]
    ao = np.full(hit.shape, np.nan)
    values = np.empty(len(t))
    batch = max(1, (1 << 20) // rays_per_pixel)  # ~1M rays per batch
    for b in range(0, len(t), batch):
        sl = slice(b, b + batch)
        d = cosine_hemisphere(normal[sl], rays_per_pixel, rng).reshape(-1, 3)
        o = np.repeat(start[sl], rays_per_pixel, axis=0)
        blocked = occluded(embree_scene, o, d, radius).reshape(-1, rays_per_pixel)
        values[sl] = 1.0 - blocked.mean(axis=1)
    ao[hit] = values
    return ao.reshape(frame.status.shape), frame
