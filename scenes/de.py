"""Folding distance estimator (DE) of the Sierpinski tetrahedron: the numpy twin, in float64 as the reference, of
``scenes/glsl/sierpinski.glsl`` (the GLSL twin the marcher runs), same operations in the same order. Also
here: the same distance built as the minimum of 4**n plane bounds (:func:`distance_min_of_n`), normals, the
nearest tetrahedron and the orbit trap.
"""
from __future__ import annotations

from importlib import resources

import numpy as np

from .sierpinski import VERTICES, check_level, tetrahedra

SHAPES = ("planes", "exact")
_INV_SQRT3 = 1.0 / np.sqrt(3.0)
_PLANE_SIGNS = -VERTICES  # row k dotted with p gives sqrt(3) * (distance to plane k) + 1
_EDGES = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]


def glsl_source() -> str:
    """The GLSL twin's source; it expects ``real`` and ``real3`` to be defined."""
    return resources.files("scenes").joinpath("glsl/sierpinski.glsl").read_text()


def sd_tetra(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plane bound of the level-0 tetrahedron and the index of the maximal face."""
    planes = points @ _PLANE_SIGNS.T
    face = np.argmax(planes, axis=-1)  # first maximum, like the GLSL's strict '>'
    best = np.take_along_axis(planes, face[..., None], axis=-1)[..., 0]
    return (best - 1.0) * _INV_SQRT3, face


def _sd_segment(p, a, b):
    pa, ba = p - a, b - a
    h = np.clip(pa @ ba / (ba @ ba), 0.0, 1.0)
    return np.linalg.norm(pa - ba * h[..., None], axis=-1)


def sd_tetra_exact(points: np.ndarray) -> np.ndarray:
    """Exact signed distance to the level-0 tetrahedron."""
    d, face = sd_tetra(points)
    q = points + VERTICES[face] * (d * _INV_SQRT3)[..., None]
    outside_others = (q @ _PLANE_SIGNS.T - 1.0 > 0.0)
    outside_others[np.arange(len(face)), face] = False
    use_edges = (d > 0.0) & outside_others.any(axis=-1)
    if use_edges.any():
        p = points[use_edges]
        d = d.copy()
        d[use_edges] = np.min([_sd_segment(p, VERTICES[a], VERTICES[b]) for a, b in _EDGES], axis=0)
    return d


def _check_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    return p.reshape(-1, 3)


def fold(points, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Fold and scale points n times.

    Returns the folded points, the (n, 3, len) boolean record of which
    reflection was taken at each level, and the factor 2**-n.
    """
    n = check_level(n)
    p = _check_points(points).copy()
    flips = np.zeros((n, 3, len(p)), dtype=bool)
    for i in range(n):
        for k, (a, b) in enumerate(((0, 1), (0, 2), (1, 2))):
            flip = p[:, a] + p[:, b] < 0.0
            flips[i, k] = flip
            pa = p[flip, a].copy()
            p[flip, a] = -p[flip, b]
            p[flip, b] = -pa
        p = 2.0 * p - 1.0
    return p, flips, 0.5**n


def distance(points, n: int, shape: str = "planes") -> np.ndarray:
    """Distance estimate from points to level ``n`` (negative inside).

    1. n times: reflect across x+y=0, x+z=0, y+z=0 to the side where the sum is
       >= 0, then scale by 2 about (1, 1, 1);
    2. take the distance to the level-0 tetrahedron (``shape="planes"``: the
       largest face-plane distance, exact inside and a lower bound outside;
       ``shape="exact"``: the exact distance);
    3. divide by 2**n.

    Parameters
    ----------
    points : (..., 3) array_like
        Query points, world units.
    n : int
        Level, >= 0.
    shape : {"planes", "exact"}
        Distance to the folded level-0 tetrahedron: plane bound or exact.

    Returns
    -------
    (...) float64 array, never more than the true distance.
    """
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    shape_in = np.shape(points)[:-1]
    q, _, scale = fold(points, n)
    d = sd_tetra(q)[0] if shape == "planes" else sd_tetra_exact(q)
    return (d * scale).reshape(shape_in)


def normal(points, n: int) -> np.ndarray:
    """Outward unit normal of the tetrahedron face nearest each point.

    The face normal of the folded level-0 tetrahedron, carried back through the
    reflections that folded the point: exact, unlike finite differences, which
    blur across edges once sub-tetrahedra are smaller than their step.
    """
    shape_in = np.shape(points)[:-1]
    q, flips, _ = fold(points, n)
    m = -VERTICES[sd_tetra(q)[1]] * _INV_SQRT3
    for i in range(flips.shape[0] - 1, -1, -1):
        for k, (a, b) in reversed(list(enumerate(((0, 1), (0, 2), (1, 2))))):
            flip = flips[i, k]
            ma = m[flip, a].copy()
            m[flip, a] = -m[flip, b]
            m[flip, b] = -ma
    return m.reshape(shape_in + (3,))


# Points times tetrahedra per block of the min-of-N twin: bounds its temporaries to ~10 MB.
_MIN_OF_N_BLOCK = 1 << 18


def tetrahedron_centres(n: int) -> np.ndarray:
    """Centres of the 4**n level-n tetrahedra, (4**n, 3) float64, exact (dyadic).

    Each is the level-0 tetrahedron scaled by 2**-n about its centre, so its
    centre and n place it: the mean of its corners from
    :func:`scenes.sierpinski.tetrahedra`.
    """
    vertices, corners = tetrahedra(n)
    return vertices[corners].mean(axis=1)


def nearest_tetrahedron(points, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum over the level-n tetrahedra of each one's plane bound (min-of-N DE).

    Returns
    -------
    distance : (N,) float64
        ``min_T (max_k s_k . (p - c_T) - 2**-n) / sqrt(3)``: the plane bound of
        tetrahedron T (centre c_T, face normals s_k / sqrt(3)), smallest over T.
    tetrahedron : (N,) int64
        Index (in :func:`tetrahedron_centres`) of the first smallest bound.
    face : (N,) int64
        Its face whose plane gives that bound (first largest, like ``sd_tetra``).
    """
    n = check_level(n)
    p = _check_points(points)
    centres = tetrahedron_centres(n)
    best = np.empty(len(p))
    index = np.empty(len(p), dtype=np.int64)
    face = np.empty(len(p), dtype=np.int64)
    block = max(1, _MIN_OF_N_BLOCK // len(centres))
    for start in range(0, len(p), block):
        q = p[start:start + block, None, :] - centres[None]  # (points, tetrahedra, 3)
        planes = q @ _PLANE_SIGNS.T  # the GLSL's four sums, one per face
        per_tetra = planes.max(axis=-1)
        k = np.argmin(per_tetra, axis=1)
        rows = np.arange(len(k))
        best[start:start + block] = per_tetra[rows, k]
        index[start:start + block] = k
        face[start:start + block] = np.argmax(planes[rows, k], axis=-1)
    # The offset and 1/sqrt(3) are the same for every tetrahedron, so they come after the minimum.
    return (best - 0.5**n) * _INV_SQRT3, index, face


def distance_min_of_n(points, n: int) -> np.ndarray:
    """Distance estimate of level ``n`` as the minimum of its 4**n tetrahedra's plane bounds.

    Each level-n tetrahedron's own plane bound; ``scenes/glsl/min_of_n.glsl`` is its GLSL twin. The two
    distances are equal to float64 rounding everywhere (the folds land every point on the tetrahedron whose
    plane bound is smallest): the fold computes that minimum in n steps instead of 4**n.

    Parameters
    ----------
    points : (..., 3) array_like
        Query points, world units.
    n : int
        Level, >= 0. Costs 4**n plane bounds a point.

    Returns
    -------
    (...) float64 array: equal to ``distance(points, n)`` (the fold, plane
    bound) to rounding; never more than the true distance.
    """
    shape_in = np.shape(points)[:-1]
    return nearest_tetrahedron(points, n)[0].reshape(shape_in)


def orbit_trap(points, n: int) -> np.ndarray:
    """Orbit trap of points: the componentwise smallest ``|coordinate|`` along the fold orbit.

    The orbit is the point and its images after each of the n folds and
    scalings (``fold``'s steps, same operations in the same order), so near
    the solid every coordinate stays within the level-0 tetrahedron's
    [-1, 1] and the trap lies in [0, 1]. The GLSL twin is ``orbitTrapSierpinski``.

    Parameters
    ----------
    points : (..., 3) array_like
        Query points, world units (a repeated tile's local coordinates).
    n : int
        Level, >= 0.

    Returns
    -------
    (..., 3) float64 array, >= 0.
    """
    n = check_level(n)
    shape_in = np.shape(points)[:-1]
    p = _check_points(points).copy()
    trap = np.abs(p)
    for _ in range(n):
        for a, b in ((0, 1), (0, 2), (1, 2)):
            flip = p[:, a] + p[:, b] < 0.0
            pa = p[flip, a].copy()
            p[flip, a] = -p[flip, b]
            p[flip, b] = -pa
        p = 2.0 * p - 1.0
        trap = np.minimum(trap, np.abs(p))
    return trap.reshape(shape_in + (3,))
