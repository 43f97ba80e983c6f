"""The Sierpinski tetrahedron as an explicit solid: its 4**n tetrahedra and a triangle mesh. Level 0 is the
tetrahedron with vertices ``VERTICES``; child ``i`` of a tetrahedron with vertices v0..v3 has vertices ``(v_i
+ v_j) / 2``, j = 0..3, and level n is the union of its 4**n solid tetrahedra.
"""
from __future__ import annotations

import numpy as np

VERTICES = np.array(
    [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
)
# Every tetrahedron of every level is a translated, halved copy of level 0, so
# face k of any tetrahedron has the outward normal of face k of level 0.
EDGES = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)])
# Face k is opposite corner k.
_FACE_CORNERS = np.array([(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)])


def _outward(face_corners: np.ndarray) -> np.ndarray:
    fixed = face_corners.copy()
    for k, (a, b, c) in enumerate(face_corners):
        normal = np.cross(VERTICES[b] - VERTICES[a], VERTICES[c] - VERTICES[a])
        if normal @ (VERTICES[a] - VERTICES[k]) < 0:
            fixed[k] = (a, c, b)
    return fixed


FACE_CORNERS = _outward(_FACE_CORNERS)
FACE_NORMALS = -VERTICES / np.sqrt(3.0)  # face k's outward normal points away from corner k
CIRCUMRADIUS = float(np.sqrt(3.0))  # every level lies inside the level-0 circumsphere
EDGE_LENGTH = 2.0 * np.sqrt(2.0)  # of level 0; level n has EDGE_LENGTH / 2**n
# Plane offsets of level n are multiples of 2**-n below 4 in size; up to here
# they keep a few spare bits of float64's 53, so every node stays exact.
MAX_LEVEL = 48


def counts(n: int) -> dict:
    """Exact element counts of level ``n`` without building it."""
    n = check_level(n)
    return {
        "tetrahedra": 4**n,
        "triangles": 4 * 4**n,
        "vertices": 2 * 4**n + 2,
        "edges": 6 * 4**n,
    }


def mesh_bytes(n: int) -> int:
    """Bytes of the float32 vertex + int32 index buffers of level ``n``."""
    c = counts(n)
    return c["vertices"] * 3 * 4 + c["triangles"] * 3 * 4


def build_peak_bytes(n: int) -> int:
    """Estimated peak memory of building and using level ``n``'s mesh, in bytes.

    Measured at n = 10 (4M triangles): the build peaks at ~76 bytes a
    triangle (318 MB RSS), Embree's BVH adds ~80 bytes a triangle and the GL
    copy 18; 300 a triangle leaves headroom for all of them.
    """
    return 300 * counts(n)["triangles"]


def check_level(n) -> int:
    """Validate a recursion level: a whole number from 0 to ``MAX_LEVEL``.

    Checked before any arithmetic on ``n`` (4**n of a 27-digit n never ends).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be a non-negative whole number, got {n!r}")
    if n > MAX_LEVEL:
        raise ValueError(f"n must be at most {MAX_LEVEL}: past that a leaf (2**-n) is finer than float64 "
                         f"can place it, so no renderer or reference can draw it; got n={n}")
    return int(n)


def tetrahedra(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Shared vertices and corner indices of the 4**n tetrahedra of level ``n``.

    Children of one parent share the midpoints of the parent's six edges, and tetrahedra of one level touch
    only at corners, so level n+1 has the vertices of level n plus one new vertex per parent edge: 2 * 4**n +
    2 in all. The vertices are built that way, structurally, with no search for duplicate vertices.

    Returns
    -------
    vertices : (2 * 4**n + 2, 3) float64 array
        Exact: every coordinate is a dyadic fraction k / 2**n.
    corners : (4**n, 4) int64 array
        Corner ``k`` of tetrahedron ``t`` is ``vertices[corners[t, k]]``; the
        tetrahedron is the level-0 one scaled by 2**-n, so corner k plays the
        role of ``VERTICES[k]``.
    """
    n = check_level(n)
    vertices = VERTICES.copy()
    corners = np.arange(4, dtype=np.int64)[None, :]
    for _ in range(n):
        count = len(corners)
        ends = corners[:, EDGES]  # (t, 6, 2)
        mids = len(vertices) + np.arange(6 * count, dtype=np.int64).reshape(count, 6)
        vertices = np.concatenate(
            [vertices, vertices[ends[..., 0]].reshape(-1, 3) / 2 + vertices[ends[..., 1]].reshape(-1, 3) / 2]
        )
        # child[t, i, j]: corner j of child i of tetrahedron t.
        child = np.empty((count, 4, 4), dtype=np.int64)
        idx = np.arange(4)
        child[:, idx, idx] = corners
        for e, (a, b) in enumerate(EDGES):
            child[:, a, b] = mids[:, e]
            child[:, b, a] = mids[:, e]
        corners = child.reshape(-1, 4)
    return vertices, corners


# Up to this level every coordinate k / 2**n (|k| <= 2**n) and every midpoint
# sum is exact in float32, so float32 arithmetic gives the float64 build's bits.
FLOAT32_EXACT_LEVEL = 22
# Parent tetrahedra per chunk of the low-memory build (its temporaries are ~1 KB each).
_BUILD_CHUNK = 1 << 14


def gpu_arrays(n: int) -> tuple[np.ndarray, np.ndarray]:
    """float32 vertices and int32 faces of level ``n``, equal to the float64 build cast, in less memory.

    The same structure as :func:`tetrahedra` then :func:`faces` (the same
    vertices and faces, in the same order), written straight into the
    returned arrays: midpoints in float32 (exact up to
    ``FLOAT32_EXACT_LEVEL``, where halving and adding dyadic fractions rounds
    nothing), corner indices in int32, and the last level's children turned
    into faces chunk by chunk without its (4**n, 4) corner array. Peak memory
    is the returned arrays plus the level n-1 corners (a sixth of the face
    array) and a chunk's temporaries.
    """
    n = check_level(n)
    if n > FLOAT32_EXACT_LEVEL:
        raise ValueError(f"the float32 build is exact up to level {FLOAT32_EXACT_LEVEL}, got n={n}")
    c = counts(n)
    vertices = np.empty((c["vertices"], 3), dtype=np.float32)
    out_faces = np.empty((c["triangles"], 3), dtype=np.int32)
    vertices[:4] = VERTICES
    corners = np.arange(4, dtype=np.int32)[None, :]
    if n == 0:
        out_faces[:] = faces(corners)
        return vertices, out_faces
    used = 4
    idx = np.arange(4)
    half = np.float32(0.5)
    for level in range(n):
        count = len(corners)
        last = level == n - 1
        children = None if last else np.empty((4 * count, 4), dtype=np.int32)
        for start in range(0, count, _BUILD_CHUNK):
            parents = corners[start:start + _BUILD_CHUNK]
            m = len(parents)
            ends = parents[:, EDGES]  # (m, 6, 2)
            first = used + 6 * start
            block = vertices[first:first + 6 * m]
            np.multiply(vertices[ends[..., 0].reshape(-1)], half, out=block)
            block += vertices[ends[..., 1].reshape(-1)] * half
            mids = (first + np.arange(6 * m, dtype=np.int32)).reshape(m, 6)
            child = np.empty((m, 4, 4), dtype=np.int32)
            child[:, idx, idx] = parents
            for e, (a, b) in enumerate(EDGES):
                child[:, a, b] = mids[:, e]
                child[:, b, a] = mids[:, e]
            if last:
                out_faces[16 * start:16 * (start + m)] = faces(child.reshape(-1, 4))
            else:
                children[4 * start:4 * (start + m)] = child.reshape(-1, 4)
        used += 6 * count
        corners = children
    return vertices, out_faces


def faces(corners: np.ndarray) -> np.ndarray:
    """Outward-wound triangles of the tetrahedra, 4 per tetrahedron, in order.

    Face ``4 * t + k`` is face k of tetrahedron t, so its normal is
    ``FACE_NORMALS[k]``.
    """
    return corners[:, FACE_CORNERS].reshape(-1, 3)


def face_normals(face_ids) -> np.ndarray:
    """Outward unit normals (float64) of faces given by index into :func:`faces`."""
    return FACE_NORMALS[np.asarray(face_ids) % 4]


def mesh(n: int):
    """Level ``n`` as a watertight-per-tetrahedron ``trimesh.Trimesh``.

    Vertices are shared (2 * 4**n + 2 of them), faces outward-wound
    (4 * 4**n). Export with ``mesh(n).export("level.ply")`` or ``.glb``.
    """
    import trimesh

    vertices, corners = tetrahedra(n)
    return trimesh.Trimesh(vertices=vertices, faces=faces(corners), process=False, validate=False)
