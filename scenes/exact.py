"""Exact Euclidean distance to the level-n Sierpinski solid, by branch and bound (:func:`distance`): the float64
reference the estimators and renderers are judged against.
"""
from __future__ import annotations

import numpy as np

from .de import sd_tetra_exact
from .sierpinski import VERTICES, check_level

# Points walked in lockstep; their stacks take points * (3n+1) * 40 bytes.
_BATCH = 8192


def distance(points, n: int, signed: bool = False) -> np.ndarray:
    """Exact distance from points to the level-``n`` solid (0 inside, or negative with ``signed``).

    The distance to a tetrahedron is a lower bound for the distance to anything inside it, so to all of its
    descendants. Each point walks the tree depth first, nearest child first: the first leaf it reaches gives
    an upper bound, and every node whose lower bound is no better is pruned unopened. Near the surface that
    leaves a handful of nodes per level, and an inside point stops at the first leaf (distance 0). All points
    of a batch walk in lockstep, each with its own stack, so the Python loop runs per tree step, never per
    point.

    Parameters
    ----------
    points : (..., 3) array_like of float
        Query points, finite, world units.
    n : int
        Level, >= 0.
    signed : bool
        Inside the solid, return minus the distance to its surface instead of
        0. Leaves touch only at corners, so that is the distance to the
        boundary of the one leaf holding the point.

    Returns
    -------
    (...) float64 array
        ``min`` over the 4**n leaf tetrahedra of the Euclidean distance to the
        solid leaf, exact up to float64 rounding.
    """
    n = check_level(n)
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("points must be finite: drop the rows with NaN or inf")
    shape = p.shape[:-1]
    p = p.reshape(-1, 3)
    out = np.empty(len(p))
    for start in range(0, len(p), _BATCH):
        out[start:start + _BATCH] = _distance_batch(p[start:start + _BATCH], n, signed)
    return out.reshape(shape)


def _tetra_distance(points, centres, scale, signed=False):
    """Distance to the solid level-0 tetrahedron scaled by ``scale`` about ``centres`` (negative inside if ``signed``)."""
    d = scale * sd_tetra_exact((points - centres) / scale[:, None])
    return d if signed else np.maximum(d, 0.0)


def _distance_batch(p, n, signed=False):
    """One batch of points walking the tree in lockstep.

    A node is its centre and level: the level-``L`` tetrahedron with centre ``c`` is the level-0 one scaled by
    ``s = 2**-L`` about the origin and moved to ``c``, and child ``i`` (the parent halved about its corner ``c
    + s * VERTICES[i]``) has centre ``c + s/2 * VERTICES[i]``: dyadic, so exact.
    """
    count = len(p)
    root = sd_tetra_exact(p)
    if n == 0:
        return root if signed else np.maximum(root, 0.0)
    root_bound = np.maximum(root, 0.0)
    best = np.full(count, np.inf)
    inside = np.zeros(count)  # minus the distance to the surface of the leaf holding the point

    depth = 3 * n + 1  # the root, then at most 3 waiting siblings per level
    stack_centre = np.zeros((count, depth, 3))
    stack_level = np.zeros((count, depth), dtype=np.int16)
    stack_bound = np.empty((count, depth))
    stack_bound[:, 0] = root_bound
    size = np.ones(count, dtype=np.intp)
    active = np.arange(count)
    while active.size:
        top = size[active] - 1
        size[active] = top
        promising = stack_bound[active, top] < best[active]
        points, top = active[promising], top[promising]
        centre = stack_centre[points, top]
        level = stack_level[points, top]

        half = np.ldexp(1.0, -1 - level.astype(np.int64))  # the children's scale
        child_centre = centre[:, None, :] + half[:, None, None] * VERTICES  # (points, child, 3)
        bound = _tetra_distance(
            np.repeat(p[points], 4, axis=0), child_centre.reshape(-1, 3), np.repeat(half, 4)
        ).reshape(-1, 4)

        leaves = level + 1 == n
        best[points[leaves]] = np.minimum(best[points[leaves]], bound[leaves].min(axis=1))
        if signed and leaves.any():
            leaf_points = points[leaves]
            raw = _tetra_distance(np.repeat(p[leaf_points], 4, axis=0), child_centre[leaves].reshape(-1, 3),
                                  np.repeat(half[leaves], 4), signed=True).reshape(-1, 4).min(axis=1)
            inside[leaf_points] = np.minimum(inside[leaf_points], raw)

        inner = np.flatnonzero(~leaves)
        if inner.size:
            _push_children(
                stack_centre, stack_level, stack_bound, size, points[inner],
                child_centre[inner], level[inner] + 1, bound[inner], best[points[inner]],
            )
        size[best == 0.0] = 0  # inside a leaf: nothing can be nearer
        active = active[size[active] > 0]
    return np.where(best > 0.0, best, inside) if signed else best


def _push_children(stack_centre, stack_level, stack_bound, size, points, child_centre, child_level, bound, best):
    """Push the children that could still beat ``best``, nearest on top."""
    useful = bound < best[:, None]
    order = np.argsort(np.where(useful, bound, np.inf), axis=1, kind="stable")
    count = useful.sum(axis=1)
    base = size[points]
    rows = np.arange(len(points))
    for rank in range(4):
        has = rank < count
        at = base[has] + count[has] - 1 - rank
        child = order[has, rank]
        stack_centre[points[has], at] = child_centre[rows[has], child]
        stack_level[points[has], at] = child_level[has]
        stack_bound[points[has], at] = bound[rows[has], child]
    size[points] = base + count
