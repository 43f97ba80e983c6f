"""Exact float64 reference: rays against the Sierpinski tetrahedron's own hierarchy (:func:`intersect`), the
frames every technique is judged against.
"""
from __future__ import annotations

import numpy as np

from scenes.scene import shade
from scenes.sierpinski import FACE_NORMALS, VERTICES, check_level

from .frame import HIT, MISS, UNRESOLVED, Frame, Timer, cost
from .settings import validate

_PLANES = -VERTICES  # row k: integer outward normal of face k
_ROOT_OFFSETS = np.ones(4)
# Rays traced in lockstep: big enough to amortise numpy's per-call cost, small
# enough that a batch's stacks (rays * (3n+1) * 34 bytes) stay in the tens of MB.
_BATCH = 8192
# How far |direction| may stray from 1: camera rays are normalised to ~1e-16.
_UNIT_TOLERANCE = 1e-9
# _FROM_PARENT[i, k]: child i's face k is its parent's face k (all but k == i).
_FROM_PARENT = ~np.eye(4, dtype=bool)


def intersect(origins, directions, n: int):
    """First surface hit of rays with the level-``n`` Sierpinski solid.

    Every tetrahedron of every level is ``{p : a_k . p <= Q_k, k = 0..3}`` with the integer normals ``a_k =
    -VERTICES[k]`` (face k's outward normal times sqrt(3)) and four offsets ``Q``. Child ``i`` is its parent
    cut by one new plane parallel to face i, ``a_i . p <= Q_i - 2 * 2**-level``; its other three faces lie on
    the parent's. So a node is just ``(Q, level)``:

    * its offsets are exact dyadic fractions, so descending never rounds;
    * a plane shared by parent and child gives the ray the same ``t``, bit for
      bit, and the new plane only tightens, so a child's interval never pokes out
      of its parent's, even in floating point.

    Children of a parent are interior-disjoint, so their intervals along a ray are disjoint too: visiting them
    in order of entry and stopping at the first leaf hit finds the nearest hit.

    Parameters
    ----------
    origins : (N, 3) array_like of float
        Ray origins, finite, world units.
    directions : (N, 3) array_like of float
        Unit ray directions, finite.
    n : int
        Level, 0 <= n <= ``scenes.sierpinski.MAX_LEVEL``.

    Returns
    -------
    t : (N,) float64
        Distance along the ray to the first surface point with t > 0; +inf on
        a miss. An origin inside a solid leaf gives the point where the ray
        leaves it.
    normal : (N, 3) float64
        Outward unit normal of the face hit; 0 on a miss.
    status : (N,) uint8
        ``HIT`` (1) or ``MISS`` (0).
    face : (N,) int8
        Index k (0..3) of the face hit, whose normal is ``FACE_NORMALS[k]``;
        -1 on a miss.

    Notes
    -----
    The solid is closed: a ray that only touches it (at a corner shared by two
    tetrahedra, or running along a face) hits it.
    """
    t, face, _ = _intersect(origins, directions, n)
    return t, _normals(face), (face >= 0).astype(np.uint8), face


def _intersect(origins, directions, n):
    """:func:`intersect`'s work, plus the number of inner nodes expanded."""
    n = check_level(n)
    origins = _check_rays(origins, "origins")
    directions = _check_rays(directions, "directions")
    if origins.shape != directions.shape:
        raise ValueError(
            f"origins {origins.shape} and directions {directions.shape} must have the same (N, 3) shape"
        )
    norm = np.linalg.norm(directions, axis=1)
    if np.any(np.abs(norm - 1.0) > _UNIT_TOLERANCE):
        raise ValueError(
            "directions must be unit vectors: pass d / np.linalg.norm(d, axis=1, keepdims=True)"
        )
    t = np.full(len(origins), np.inf)
    face = np.full(len(origins), -1, dtype=np.int8)
    expanded = 0
    for start in range(0, len(origins), _BATCH):
        part = slice(start, start + _BATCH)
        # The ray enters every plane test only through these two products.
        t[part], face[part], count = _trace_batch(origins[part] @ _PLANES.T, directions[part] @ _PLANES.T, n)
        expanded += count
    return t, face, expanded


def _trace_batch(ao, ad, n):
    """Trace one batch given ``a_k . origin`` and ``a_k . direction`` (rays, 4).

    All rays of a batch descend in lockstep, each with its own stack of pending nodes, so the Python loop runs
    per tree step, never per ray.
    """
    rays = len(ao)
    t = np.full(rays, np.inf)
    face = np.full(rays, -1, dtype=np.int8)
    enter, exit_ = _slab_bounds(_ROOT_OFFSETS - ao, ad)
    t_enter, t_exit = enter.max(axis=1), exit_.min(axis=1)
    hit = _hits(t_enter, t_exit)
    if n == 0:
        t[hit], face[hit] = _surface(enter[hit], exit_[hit], t_enter[hit], t_exit[hit])
        return t, face, 0

    depth = 3 * n + 1  # the root, then at most 3 waiting siblings per level
    stack_offsets = np.empty((rays, depth, 4))
    stack_level = np.empty((rays, depth), dtype=np.int16)
    stack_offsets[:, 0] = _ROOT_OFFSETS
    stack_level[:, 0] = 0
    size = hit.astype(np.intp)
    active = np.flatnonzero(size)
    expanded = 0
    while active.size:
        top = size[active] - 1
        size[active] = top
        offsets = stack_offsets[active, top]
        level = stack_level[active, top]
        expanded += active.size
        # Child i's new face sits 2 * 2**-level inside the parent's face i.
        cut = np.ldexp(1.0, 1 - level.astype(np.int64))[:, None]
        num = offsets - ao[active]
        dirs = ad[active]
        own_enter, own_exit = _slab_bounds(num, dirs)
        new_enter, new_exit = _slab_bounds(num - cut, dirs)
        enter = np.where(_FROM_PARENT, own_enter[:, None, :], new_enter[:, None, :])  # [ray, child, plane]
        exit_ = np.where(_FROM_PARENT, own_exit[:, None, :], new_exit[:, None, :])
        t_enter, t_exit = enter.max(axis=2), exit_.min(axis=2)
        hit = _hits(t_enter, t_exit)

        leaves = (level + 1 == n) & hit.any(axis=1)
        if leaves.any():
            rows = np.flatnonzero(leaves)
            hit_t = np.where(t_enter[rows] > 0.0, t_enter[rows], t_exit[rows])
            hit_t[~hit[rows]] = np.inf
            child = hit_t.argmin(axis=1)
            ray_t, ray_face = _surface(
                enter[rows, child], exit_[rows, child], t_enter[rows, child], t_exit[rows, child]
            )
            t[active[rows]], face[active[rows]] = ray_t, ray_face
            size[active[rows]] = 0  # the first leaf hit is the nearest: done

        inner = np.flatnonzero((level + 1 < n) & hit.any(axis=1))
        if inner.size:
            _push_children(
                stack_offsets, stack_level, size, active[inner], offsets[inner], level[inner],
                cut[inner], t_enter[inner], hit[inner],
            )
        active = active[size[active] > 0]
    return t, face, expanded


def _push_children(stack_offsets, stack_level, size, rays, offsets, level, cut, t_enter, hit):
    """Push each ray's hit children so that the nearest one is popped next."""
    order = np.argsort(np.where(hit, t_enter, np.inf), axis=1, kind="stable")
    count = hit.sum(axis=1)
    base = size[rays]
    child_offsets = offsets[:, None, :] - cut[:, :, None] * np.eye(4)  # exact: Q - 2s or Q - 0
    for rank in range(4):
        has = rank < count
        at = base[has] + count[has] - 1 - rank
        stack_offsets[rays[has], at] = child_offsets[has, order[has, rank]]
        stack_level[rays[has], at] = level[has] + 1
    size[rays] = base + count


def _slab_bounds(num, ad):
    """Entry and exit ``t`` of each half-space ``a_k . (o + t d) <= Q_k``.

    ``num = Q_k - a_k . o`` and ``ad = a_k . d``. A ray parallel to a plane
    is either never limited by it (-inf, +inf) or never inside it (+inf, -inf):
    the sign of ``num`` decides, so no 0/0 can make a NaN.
    """
    t = np.divide(num, ad, out=np.zeros_like(num), where=ad != 0.0)
    enter = np.where(ad < 0.0, t, -np.inf)
    exit_ = np.where(ad > 0.0, t, np.inf)
    outside = (ad == 0.0) & (num < 0.0)
    enter[outside] = np.inf
    exit_[outside] = -np.inf
    return enter, exit_


def _hits(t_enter, t_exit):
    # Closed solid: a ray that only touches it (t_enter == t_exit) hits it.
    return (t_enter <= t_exit) & (t_exit > 0.0)


def _surface(enter, exit_, t_enter, t_exit):
    """Hit distance and face of leaves the rays are known to hit."""
    ahead = t_enter > 0.0  # else the origin is inside: the hit is where the ray leaves
    t = np.where(ahead, t_enter, t_exit)
    face = np.where(ahead, enter.argmax(axis=-1), exit_.argmin(axis=-1)).astype(np.int8)
    return t, face


def _normals(face):
    normal = np.zeros((len(face), 3))
    hit = face >= 0
    normal[hit] = FACE_NORMALS[face[hit]]
    return normal


def _check_rays(value, name) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {array.shape}: reshape with .reshape(-1, 3)")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite: drop the rows with NaN or inf")
    return array


def sample_pixels(camera, count: int, seed: int = 0):
    """A uniform random sample of pixels, without replacement.

    Parameters
    ----------
    camera : scenes.Camera
        Gives the image size.
    count : int
        Pixels to draw, 0 <= count <= width * height.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same pixels.

    Returns
    -------
    rows, cols : (count,) int64 arrays
        Pixel coordinates in row-major order.
    """
    total = camera.width * camera.height
    if isinstance(count, bool) or int(count) != count or not 0 <= count <= total:
        raise ValueError(f"count must be an integer in [0, {total}] (width * height), got {count!r}")
    flat = np.sort(np.random.default_rng(seed).choice(total, size=int(count), replace=False))
    return flat // camera.width, flat % camera.width


def render64(scene, rows, cols) -> dict:
    """Exact float64 hits of chosen pixels.

    Parameters
    ----------
    scene : scenes.Scene
        Level and camera.
    rows, cols : array_like of int
        Pixel coordinates, same shape S, e.g. from :func:`sample_pixels`.

    Returns
    -------
    dict
        ``t`` S float64 (+inf on a miss), ``normal`` S + (3,) float64,
        ``status`` S uint8 and ``face`` S int8, as :func:`intersect` gives them.
    """
    rows, cols = _check_pixels(scene.camera, rows, cols)
    directions = scene.camera.directions(rows, cols).reshape(-1, 3)
    origins = np.broadcast_to(np.asarray(scene.camera.eye), directions.shape)
    t, normal, status, face = intersect(origins, directions, scene.n)
    shape = rows.shape
    return {"t": t.reshape(shape), "normal": normal.reshape(shape + (3,)),
            "status": status.reshape(shape), "face": face.reshape(shape)}


# The exact reference has no settings: it is exact.
SETTINGS = ()


def check_settings(**settings) -> dict:
    """No settings: anything passed is refused, naming that there are none."""
    return validate(SETTINGS, settings, "exact")


def render(scene, rows=None, cols=None) -> Frame:
    """Render ``scene`` with the exact intersector.

    Parameters
    ----------
    scene : scenes.Scene
        Level and camera.
    rows, cols : array_like of int, optional
        Trace only these pixels; the others come back ``UNRESOLVED`` with NaN
        depth (not traced, so neither hit nor miss). By default every pixel.

    Returns
    -------
    Frame
        Method "exact"; depth and normal rounded to float32 (use
        :func:`render64` for float64). ``stats["nodes_visited"]`` counts inner
        tetrahedra expanded, summed over rays.
    """
    span = Timer()
    camera = scene.camera
    if rows is None and cols is None:
        cols, rows = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
        sampled = False
    else:
        sampled = True
    rows, cols = _check_pixels(camera, rows, cols)
    rows, cols = rows.reshape(-1), cols.reshape(-1)
    with span("rays_s"):
        directions = camera.directions(rows, cols)
        origins = np.broadcast_to(np.asarray(camera.eye), directions.shape)
    with span("cast_s"):
        t, face, expanded = _intersect(origins, directions, scene.n)

    shape = (camera.height, camera.width)
    depth = np.full(shape, np.nan if sampled else np.inf, dtype=np.float32)
    normal = np.zeros(shape + (3,), dtype=np.float32)
    status = np.full(shape, UNRESOLVED if sampled else MISS, dtype=np.uint8)
    depth[rows, cols] = t
    normal[rows, cols] = _normals(face)
    status[rows, cols] = np.where(face >= 0, HIT, MISS)
    color = shade(normal, status)
    stats = cost({}, span.parts, rays=len(t),
                 nodes_visited=int(expanded), n=scene.n, sampled=sampled)
    return Frame(method="exact", color=color, depth=depth, normal=normal, status=status, stats=stats)


def _check_pixels(camera, rows, cols):
    if rows is None or cols is None:
        raise ValueError("pass both rows and cols, or neither")
    rows, cols = np.asarray(rows), np.asarray(cols)
    if rows.shape != cols.shape:
        raise ValueError(f"rows {rows.shape} and cols {cols.shape} must have the same shape")
    for name, value, limit in (("rows", rows, camera.height), ("cols", cols, camera.width)):
        if value.size and (not np.issubdtype(value.dtype, np.integer) or value.min() < 0 or value.max() >= limit):
            raise ValueError(f"{name} must be integers in [0, {limit}), e.g. from sample_pixels(camera, count)")
    return rows.astype(np.int64), cols.astype(np.int64)
