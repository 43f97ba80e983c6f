"""The reference ambient occlusion the AO claim measures steps against: Embree hemisphere rays. A tool of the
claims, not a claim: :func:`ao_map` shades every hit of a trace frame with the fraction of ``rays_per_pixel``
cosine-weighted rays that leave within :data:`CREASE_AO_RADIUS` unoccluded, cast through trace's one Embree
layer (``renderers.trace.embree``) with its one sampler (``renderers.samplers``).
"""
from __future__ import annotations

import numpy as np

from scenes.status import HIT

# How far the claim's reference AO looks: a quarter of the object's size (edge 2.83, circumradius 1.73),
# so it sees local creases, not the whole solid (the lit scene's AO effect, scenes.effects.AO_RADIUS, looks 0.5).
CREASE_AO_RADIUS = 0.25
# Hemisphere rays are cast in batches of about this many; the sampler draws per
# batch, so this size is part of what fixes the figures for a seed.
AO_BATCH_RAYS = 1 << 20


def ao_map(scene, rays_per_pixel: int = 64, radius: float | None = None, seed: int = 0, frame=None):
    """Reference ambient occlusion of ``scene`` from Embree: (H, W) fraction unoccluded, nan off the object.

    Returns ``(ao, frame)`` where ``frame`` is the trace Frame whose hits were shaded.
    """
    from renderers import trace
    from renderers.meshes import gpu_mesh
    from renderers.samplers import cosine_hemisphere
    from renderers.trace import embree

    radius = CREASE_AO_RADIUS if radius is None else float(radius)
    frame = trace.render(scene) if frame is None else frame
    cam = scene.camera
    hit = (frame.status == HIT).ravel()
    dirs = cam.directions().reshape(-1, 3)[hit]
    t = frame.depth.ravel()[hit].astype(np.float64)
    normal = frame.normal.reshape(-1, 3)[hit].astype(np.float64)
    points = np.asarray(cam.eye) + dirs * t[:, None]
    start = embree.lift(points, normal, t)
    rng = np.random.default_rng(seed)
    vertices, faces, _ = gpu_mesh(scene.n)
    embree_scene = embree.build(vertices, faces)[0]
    ao = np.full(hit.shape, np.nan)
    ao[hit] = embree.unblocked_fraction(
        embree_scene, start, rays_per_pixel,
        lambda batch, _: cosine_hemisphere(normal[batch], rays_per_pixel, rng).reshape(-1, 3), radius, AO_BATCH_RAYS)
    return ao.reshape(frame.status.shape), frame
