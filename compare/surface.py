"""Which faces of the level-n solid lie near a point (:func:`faces_near`): exact float64, by the tetrahedron
hierarchy. A march reports, at its hit point, the normal of the face its DE found nearest; that face lies
within the march's hit slack of the point, so a march normal is explained when a face with that normal lies
that close.
"""
from __future__ import annotations

import numpy as np

from scenes.de import sd_tetra_exact
from scenes.sierpinski import FACE_CORNERS, VERTICES, check_level

from .coverage import segment_distance


def triangle_distance(p, a, b, c):
    """Euclidean distance from points ``p`` to triangles ``abc`` (..., 3), float64."""
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    height = np.einsum("...i,...i->...", p - a, normal)
    foot = p - height[..., None] * normal
    inside = np.ones(height.shape, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("...i,...i->...", np.cross(v - u, foot - u), normal) >= 0
    edges = np.minimum(np.minimum(segment_distance(p, a, b), segment_distance(p, b, c)), segment_distance(p, c, a))
    return np.where(inside, np.abs(height), edges)


def faces_near(points, n: int, radius) -> np.ndarray:
    """(P, 4) bool: whether some leaf's face k (normal ``FACE_NORMALS[k]``) lies within ``radius`` of each point.

    Every leaf tetrahedron is found by descending from level 0 (a child lies inside its parent, so a parent
    farther than the radius has no child nearer).
    """
    n = check_level(n)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(points),))
    owner = np.arange(len(points))
    centre = np.zeros((len(points), 3))
    for level in range(n + 1):
        scale = np.ldexp(1.0, -level)
        near = scale * sd_tetra_exact((points[owner] - centre) / scale) <= radius[owner]
        owner, centre = owner[near], centre[near]
        if level == n:
            break
        # Child i: the parent halved about its corner i, centre + scale / 2 * VERTICES[i].
        owner = np.repeat(owner, 4)
        centre = (centre[:, None, :] + scale / 2 * VERTICES).reshape(-1, 3)
    found = np.zeros((len(points), 4), dtype=bool)
    corners = centre[:, None, :] + np.ldexp(VERTICES, -n)[None]  # (M, 4, 3)
    for k, (a, b, c) in enumerate(FACE_CORNERS):
        close = triangle_distance(points[owner], corners[:, a], corners[:, b], corners[:, c]) <= radius[owner]
        found[owner[close], k] = True
    return found
