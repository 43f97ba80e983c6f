"""The bare scene's faces that cannot make a fragment, left out on the host before the draw (:class:`Culler`):
the draw makes the same fragments in the same order, so the frame is the full draw's bit for bit
(tests/renderers/test_raster_culling.py). Why it pays and what it gains: ``renderers/RASTER_TRACE_SPEED.md``.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene
from scenes.sierpinski import EDGE_LENGTH, FACE_NORMALS, tetrahedra

from . import small_faces

# Chunks of the facing test: the level-6 subtrees (4,096), or the level's tetrahedra below it.
CHUNK_LEVEL = 6
# Screen boxes are widened by this (pixels): llvmpipe snaps vertices to 1/256
# pixel (half of that either way), and float32 rounding of the box adds ~1e-4.
BOX_MARGIN_PX = 1.0 / 64
# A face's snapped area differs from its area by at most perimeter / 256
# (each vertex moves at most sqrt(2) / 512 pixel), doubled for rounding.
SNAP_AREA_PER_PERIMETER = 2.0 / 256
# Fewer tetrahedra than this fraction covering a pixel centre: copying the faces left pays; more: they are
# drawn as runs of the mesh's own index buffer (measured at n = 8: the copy cost what it saved).
COPY_BELOW = 0.8
# Tetrahedra narrower than this (pixels, their circumsphere at the far plane): each face is tested against the pixel
# centres (.small_faces), and the faces left copied.
FACE_TEST_BELOW_PX = 1.0


def safe_distance(n: int, near: float, far: float, focal_px: float) -> float:
    """How far behind a level-``n`` face's plane the eye must be for vertex snapping never to turn the face to it.

    A face of area A at plane distance h from the eye, with its corners at
    depths up to ``far``, projects to a screen area of at least
    A h f^2 / far^3 (f the focal length in pixels); its perimeter on screen
    is at most 3 e f / near (e its edge). Snapping changes the area by less
    than SNAP_AREA_PER_PERIMETER times the perimeter, so the sign of the
    area, which GL culls by, stays that of h beyond the returned distance.
    """
    edge = EDGE_LENGTH / 2**n
    area = np.sqrt(3.0) / 4.0 * edge**2
    perimeter_px = 3.0 * edge * focal_px / near
    return float(SNAP_AREA_PER_PERIMETER * perimeter_px * far**3 / (area * focal_px**2))


class Culler:
    """What the tests need of one level, kept with it: the tetrahedra's centres and the chunks' face offsets.

    Three tests leave out faces that cannot change a pixel:

    * coverage, per tetrahedron: its circumsphere's projection bounds its four
      faces' screen boxes; a tetrahedron whose box (widened past llvmpipe's
      1/256-pixel vertex snapping) holds no pixel centre makes no fragment
      (small-primitive culling);
    * facing, per chunk of tetrahedra (a level-``CHUNK_LEVEL`` subtree, a
      contiguous run of the mesh) and face direction: where the eye lies behind
      every face plane of that direction in the chunk by more than
      :func:`safe_distance`, each of those faces is turned away from the eye by
      more than vertex snapping can turn it back, so GL's own back-face culling
      drops each of them (only where the frame culls at all);
    * small faces, per face, where the tetrahedra are under ``FACE_TEST_BELOW_PX``
      wide (and a C compiler is found): a face within ``FACE_MARGIN_PX`` of no
      pixel centre makes no fragment (:mod:`.small_faces`); it replaces the
      coverage test there.

    Parameters
    ----------
    n : int
        The level.
    vertices, grouped : arrays
        The mesh's float32 vertices and its faces grouped by direction, (4, 4**n, 3) int32
        (``common.face_groups``), row t of group k the face k of tetrahedron t.
    """

    def __init__(self, n: int, vertices: np.ndarray, grouped: np.ndarray):
        self.n, self.grouped = n, grouped
        count = grouped.shape[1]
        # Each corner of a tetrahedron is in three of its four faces: the centre is the mean of the twelve.
        total = np.zeros((count, 3))
        for k in range(4):
            for corner in range(3):
                total += vertices[grouped[k, :, corner]]
        self.centres = np.ascontiguousarray((total / 12.0).T, dtype=np.float32)  # (3, T): a row per axis
        # The circumsphere, a hair wider for the float32 centres.
        self.radius = np.float32(np.sqrt(3.0) * 0.5**n * (1.0 + 1e-4) + 1e-6)
        self.chunk_level = min(n, CHUNK_LEVEL)
        chunk_vertices, chunk_corners = tetrahedra(self.chunk_level)
        # (chunks, 4): the smallest offset n_k . x over each chunk's hull, which holds every face plane of its faces k.
        self.lowest_offset = (chunk_vertices[chunk_corners] @ FACE_NORMALS.T).min(axis=1)
        self.per_chunk = 4 ** (n - self.chunk_level)

    def host_bytes(self) -> int:
        """The bytes of the host arrays it keeps (the grouped faces, the centres, the chunks' offsets)."""
        return int(self.grouped.nbytes + self.centres.nbytes + self.lowest_offset.nbytes)

    def covering(self, scene: Scene, view_projection: np.ndarray) -> np.ndarray:
        """(T,) bool: the tetrahedra whose screen box holds a pixel centre (or that come too near the eye to tell)."""
        cam = scene.camera
        width, height = cam.size
        m = view_projection.astype(np.float32)
        x, y, z = self.centres
        cx = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3]
        cy = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3]
        w = m[3, 0] * x + m[3, 1] * y + m[3, 2] * z + m[3, 3]
        r = self.radius
        near_eye = w - r <= 0  # the bound needs the sphere wholly in front of the eye
        w = np.where(near_eye, np.float32(1.0), w)
        inverse = np.float32(1.0) / w
        # The sphere's projection stays within r (w + |c|) / (w (w - r)) of its centre's, per axis, in
        # image-plane units (sx, sy: the projection's scales), times the pixels per unit.
        spread = r * inverse / (w - r)
        sx, sy = np.float32(1.0 / (cam.tan_half_fov * width / height)), np.float32(1.0 / cam.tan_half_fov)
        half_w, half_h = np.float32(width / 2), np.float32(height / 2)
        reach_x = half_w * spread * (sx * w + np.abs(cx)) + np.float32(BOX_MARGIN_PX)
        reach_y = half_h * spread * (sy * w + np.abs(cy)) + np.float32(BOX_MARGIN_PX)
        xw = (cx * inverse + np.float32(1.0)) * half_w
        yw = (cy * inverse + np.float32(1.0)) * half_h
        # A pixel centre i + 0.5 in [xw - reach_x, xw + reach_x], on screen.
        columns = np.minimum(np.floor(xw + reach_x - 0.5), width - 1) >= np.maximum(np.ceil(xw - reach_x - 0.5), 0)
        rows = np.minimum(np.floor(yw + reach_y - 0.5), height - 1) >= np.maximum(np.ceil(yw - reach_y - 0.5), 0)
        return (columns & rows) | near_eye

    def facing(self, scene: Scene, near: float, far: float) -> np.ndarray:
        """(chunks, 4) bool: False where every face of that direction in the chunk is safely turned away."""
        cam = scene.camera
        focal_px = cam.height / (2.0 * cam.tan_half_fov)
        eye_offset = FACE_NORMALS @ np.asarray(cam.eye)
        return ~(eye_offset[None, :] < self.lowest_offset - safe_distance(self.n, near, far, focal_px))

    def plan(self, scene: Scene, view_projection: np.ndarray, near: float, far: float, culled: bool,
             small: bool = True):
        """What to draw: ``("runs", keep)``, ``keep`` (chunks, 4) bool, the chunks of each group drawn as runs of the
        mesh's index buffer, or ``("copy", keep)``, ``keep`` (4, T) bool, the faces of each group left, copied in
        the mesh's order into an index buffer of their own (:meth:`select` turns either into draws).

        ``culled``: the frame culls back faces (``common.cull_safe``); the
        facing test applies only then. ``small``: the small-face test may run.

        Where the coverage test leaves most tetrahedra (faces of a pixel or more: n <= 9 at 600x600) the faces
        are drawn from the mesh's own index buffer, the chunks the facing test keeps as runs of it; else the
        faces left are copied (``cull_s`` on the clock either way).
        """
        facing = self.facing(scene, near, far) if culled else np.ones((4 ** self.chunk_level, 4), dtype=bool)
        cam = scene.camera
        focal_px = cam.height / (2.0 * cam.tan_half_fov)
        if small and 2.0 * float(self.radius) * focal_px / far < FACE_TEST_BELOW_PX and small_faces.available():
            return "copy", self.small_faces_left(scene, view_projection, facing)
        if 2.0 * float(self.radius) * focal_px / far >= 1.0:
            # Every tetrahedron's box is a pixel wide at least, so it holds a pixel centre where it is on
            # screen: coverage could drop only what lies off screen, not worth the test.
            return "runs", facing
        covering = self.covering(scene, view_projection)
        if np.count_nonzero(covering) >= COPY_BELOW * len(covering):
            return "runs", facing
        return "copy", np.stack([covering & np.repeat(facing[:, k], self.per_chunk) for k in range(4)])

    def small_faces_left(self, scene: Scene, view_projection: np.ndarray, facing: np.ndarray) -> np.ndarray:
        """(4, T) bool: the faces the facing test keeps that come within reach of a pixel centre
        (:func:`.small_faces.faces_left`)."""
        return small_faces.faces_left(self.centres, self.n, view_projection, scene.camera.size, facing,
                                      self.per_chunk)

    def whole(self):
        """The plan that draws every face (no host culling)."""
        return "runs", np.ones((4 ** self.chunk_level, 4), dtype=bool)

    def select(self, plan, subtrees: np.ndarray, k: int):
        """Group ``k``'s part of ``plan`` in the subtrees ``subtrees`` marks ((4**L,) bool, the level's subtrees of
        some level L): ``("runs", [(first face, faces), ...])`` of the mesh's group, or ``("copy", rows)``."""
        kind, keep = plan
        if kind == "runs":
            # Both masks at the finer of the two levels, its units a run of faces each.
            units = max(len(keep), len(subtrees))
            chunks = np.repeat(keep[:, k], units // len(keep)) & np.repeat(subtrees, units // len(subtrees))
            return "runs", _runs(chunks, self.grouped.shape[1] // units)
        if subtrees.all():  # one wave of everything: no copy of the whole group on the way
            return "copy", np.take(self.grouped[k], np.flatnonzero(keep[k]), axis=0)
        ids = np.flatnonzero(subtrees)
        per = keep.shape[1] // len(subtrees)
        left = keep[k].reshape(len(subtrees), per)[ids]
        return "copy", self.grouped[k].reshape(len(subtrees), per, 3)[ids][left]


def _runs(keep: np.ndarray, per_chunk: int) -> list:
    """(first, count) of each run of kept chunks, in faces of one group."""
    edges = np.flatnonzero(np.diff(np.concatenate([[False], keep, [False]]).astype(np.int8)))
    return [(int(a) * per_chunk, int(b - a) * per_chunk) for a, b in zip(edges[::2], edges[1::2])]
