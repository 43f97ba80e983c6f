"""Sample directions and points, one copy for every technique and tool that draws them: cosine-weighted
hemisphere directions (trace's ambient-occlusion rays, the claims' reference AO, raster's SSAO kernel), points
on a sphere light's disk (trace's soft-shadow rays) and the radical inverse of low-discrepancy sets. Random
ones draw from the ``numpy.random.Generator`` they are given, in a fixed order, so a seed fixes the samples.
"""
from __future__ import annotations

import numpy as np


def cosine_directions(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """(..., 3) unit directions about +z, cosine-weighted, from uniform numbers ``u1``, ``u2`` in [0, 1).

    Malley's method: a uniform point on the unit disk (radius sqrt(u1),
    angle 2 pi u2) lifted onto the hemisphere.
    """
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1.0 - u1))], axis=-1)


def tangent_frame(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent and bitangent perpendicular to each unit axis (N, 3), from whichever of x or y is less parallel."""
    tangent = np.cross(axes, np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return tangent, np.cross(axes, tangent)


def cosine_hemisphere(normals, count: int, rng) -> np.ndarray:
    """(len(normals), count, 3) float64 unit directions, cosine-weighted about each unit normal."""
    normals = np.asarray(normals, dtype=np.float64)
    u1, u2 = rng.random((2, len(normals), count))
    local = cosine_directions(u1, u2)
    tangent, bitangent = tangent_frame(normals)
    return (local[..., :1] * tangent[:, None] + local[..., 1:2] * bitangent[:, None]
            + local[..., 2:] * normals[:, None])


def light_disk(centre: np.ndarray, radius: float, points: np.ndarray, count: int, rng) -> np.ndarray:
    """(len(points), count, 3) points spread uniformly over a sphere light's disk as each point sees it.

    The disk has the light's ``radius``, faces the point and passes through
    the light's ``centre``: what a shadow ray to a uniformly chosen part of
    the light's silhouette aims at.
    """
    axis = centre - points
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    tangent, bitangent = tangent_frame(axis)
    u1, u2 = rng.random((2, len(points), count))
    r, phi = radius * np.sqrt(u1), 2.0 * np.pi * u2
    return (centre + (r * np.cos(phi))[..., None] * tangent[:, None]
            + (r * np.sin(phi))[..., None] * bitangent[:, None])


GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


def lens_points(count: int) -> np.ndarray:
    """(count, 2) float64 points spread evenly over the unit disk: the thin lens's samples (depth of field).

    Vogel's spiral: point i at radius sqrt((i + 1/2) / count), angle i times
    the golden angle; equal area per point, no randomness (every technique
    and every pixel sees the same lens points, so raster's accumulation of
    whole views and the per-pixel lens rays of trace and march meet the same
    sample set; more points converge on the whole lens).
    """
    if isinstance(count, bool) or int(count) != count or count < 1:
        raise ValueError(f"lens samples must be a whole number >= 1, got {count!r}")
    i = np.arange(int(count), dtype=np.float64)
    r, phi = np.sqrt((i + 0.5) / count), i * GOLDEN_ANGLE
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def radical_inverse(i: np.ndarray, base: int) -> np.ndarray:
    """Van der Corput radical inverse of each whole number in ``i``, in [0, 1)."""
    i = np.asarray(i, dtype=np.int64).copy()
    value, scale = np.zeros(len(i)), 1.0 / base
    while np.any(i):
        value += (i % base) * scale
        i //= base
        scale /= base
    return value
