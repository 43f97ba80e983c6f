"""Faces too small to make a fragment, found on the host (:func:`faces_covering`): a face whose projection comes
within ``FACE_MARGIN_PX`` of no pixel centre makes no fragment once llvmpipe has snapped its corners, so it is left
out with the frame unchanged bit for bit (tests/renderers/test_raster_small_faces.py). Why it pays:
``renderers/RASTER_TRACE_SPEED.md``.

Every level-n tetrahedron is level 0 halved n times and moved, corner j at its centre plus ``VERTICES[j] / 2**n``,
so a tetrahedron's four corners in clip space are its centre's plus four offsets the same for every tetrahedron:
projecting the corners costs a few operations per corner, with no vertex gathered.
"""
from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from scenes.sierpinski import FACE_CORNERS, VERTICES

# A pixel centre within this distance (pixels) of a face's projection keeps the face: llvmpipe snaps each corner
# by at most 1/512 pixel per axis (sqrt(2)/512 away), and float32 projection here and there adds ~1e-4 pixel.
FACE_MARGIN_PX = 1.0 / 64
# Tetrahedra whose box holds more pixel centres than this per axis keep their faces untested (few where the test
# runs: it runs where they are under FACE_TEST_BELOW_PX wide).
MAX_TESTED_SPAN = 3
# A corner nearer the eye plane than this (clip w) keeps its tetrahedron whole: its projection is not to be trusted.
MIN_W = 1e-3


SOURCE = Path(__file__).parent / "csrc" / "small_faces.c"
# -O3 with what lets gcc vectorize the first loop (min and max of finite floats, no traps): every operation still
# rounds as numpy's does (no fused multiply-adds, no reassociation), and nothing here is NaN, infinite or a signed zero
# that a test could tell from zero.
FLAGS = ("-O3", "-fno-trapping-math", "-ffinite-math-only", "-fno-signed-zeros")


def _rows_and_offsets(n: int, view_projection: np.ndarray):
    """float32 (3, 4) rows x, y and w of the view-projection, and (3, 4) corner j's clip x, y, w less the centre's."""
    m = np.asarray(view_projection, dtype=np.float64)
    rows = m[[0, 1, 3]].astype(np.float32)
    offsets = ((m[[0, 1, 3], :3] @ VERTICES.T) * 0.5**n).astype(np.float32)
    return rows, offsets


def faces_left(centres: np.ndarray, n: int, view_projection: np.ndarray, size: tuple, facing: np.ndarray,
               per_chunk: int) -> np.ndarray:
    """(4, T) bool: :func:`faces_covering` and ``facing`` ((chunks, 4) bool, ``per_chunk`` tetrahedra a chunk), in
    one compiled pass (``csrc/small_faces.c``, bit for bit the numpy's). Raises ``renderers.native.Unavailable``
    where no C compiler is found."""
    lib = _library()
    count = centres.shape[1]
    rows, offsets = _rows_and_offsets(n, view_projection)
    x, y, z = (np.ascontiguousarray(row, dtype=np.float32) for row in centres)
    flags = np.ascontiguousarray(facing, dtype=np.uint8)
    keep = np.empty((4, count), dtype=np.uint8)

    def pointer(a):
        return a.ctypes.data_as(ctypes.c_void_p)

    lib.small_faces(ctypes.c_int64(count), pointer(x), pointer(y), pointer(z), pointer(np.ascontiguousarray(rows)),
                    pointer(np.ascontiguousarray(offsets)), pointer(_FACES), ctypes.c_int(size[0]),
                    ctypes.c_int(size[1]), ctypes.c_float(FACE_MARGIN_PX), ctypes.c_int(MAX_TESTED_SPAN),
                    ctypes.c_float(MIN_W), pointer(flags), ctypes.c_int(per_chunk.bit_length() - 1), pointer(keep))
    return keep.view(bool)


def available() -> bool:
    """Whether the compiled pass loads (a C compiler is found); without it the faces are drawn untested."""
    from .. import native

    try:
        _library()
    except (native.Unavailable, OSError):  # OSError: the source not installed with the package
        return False
    return True


@functools.lru_cache(maxsize=1)
def _library():
    from .. import native

    lib = native.library("raster_small_faces", SOURCE, include=(SOURCE.parent,), flags=FLAGS,
                         symbols=("small_faces",))
    lib.small_faces.restype = None
    return lib


def corners_on_screen(centres: np.ndarray, n: int, view_projection: np.ndarray, size: tuple):
    """(4, T) window x, y of the tetrahedra's corners (float32) and (T,) bool of those too near the eye to tell."""
    width, height = size
    m, offsets = _rows_and_offsets(n, view_projection)
    x, y, z = centres
    rows = [m[i, 0] * x + m[i, 1] * y + m[i, 2] * z + m[i, 3] for i in range(3)]
    half_w, half_h = np.float32(width / 2), np.float32(height / 2)
    sx, sy = np.empty((4, len(x)), np.float32), np.empty((4, len(x)), np.float32)
    near = np.zeros(len(x), dtype=bool)
    for j in range(4):
        w = rows[2] + offsets[2, j]
        near |= w <= np.float32(MIN_W)
        inverse = np.float32(1.0) / np.where(w <= np.float32(MIN_W), np.float32(1.0), w)
        sx[j] = ((rows[0] + offsets[0, j]) * inverse + np.float32(1.0)) * half_w
        sy[j] = ((rows[1] + offsets[1, j]) * inverse + np.float32(1.0)) * half_h
    return sx, sy, near


def faces_covering(centres: np.ndarray, n: int, view_projection: np.ndarray, size: tuple) -> np.ndarray:
    """(4, T) bool: the faces (face k of each tetrahedron whose centre is a column of ``centres``, (3, T) float32)
    that come within ``FACE_MARGIN_PX`` of a pixel centre on screen, or are too near the eye or too large to test.

    A face is left out only where every pixel centre in its tetrahedron's box lies outside the face's own box, or
    farther than the margin outside one of its edges' lines, each widened by the margin: that centre is then farther
    than the margin from the face, so outside the face as llvmpipe snaps it, and the face makes no fragment (one
    sample a pixel, at its centre). The numpy reference of :func:`faces_left`.
    """
    width, height = size
    e = np.float32(FACE_MARGIN_PX)
    sx, sy, near = corners_on_screen(centres, n, view_projection, size)
    first_x = np.maximum(np.ceil(sx.min(axis=0) - e - np.float32(0.5)), 0)
    first_y = np.maximum(np.ceil(sy.min(axis=0) - e - np.float32(0.5)), 0)
    span_x = np.minimum(np.floor(sx.max(axis=0) + e - np.float32(0.5)), np.float32(width - 1)) - first_x + 1
    span_y = np.minimum(np.floor(sy.max(axis=0) + e - np.float32(0.5)), np.float32(height - 1)) - first_y + 1
    untested = near | (span_x > MAX_TESTED_SPAN) | (span_y > MAX_TESTED_SPAN)
    out = np.repeat(untested[None], 4, axis=0)
    tested = np.flatnonzero((span_x > 0) & (span_y > 0) & ~untested)
    x, y = sx[:, tested], sy[:, tested]
    for k, (a, b, c) in enumerate(FACE_CORNERS):
        area = (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])
        side = np.where(area > 0, np.float32(1.0), np.float32(-1.0))
        edges = []
        for i, j in ((a, b), (b, c), (c, a)):
            ex, ey = x[j] - x[i], y[j] - y[i]
            edges.append((x[i], y[i], ex, ey, e * np.sqrt(ex * ex + ey * ey)))
        hit = area == 0  # degenerate: kept
        lo_x = np.minimum(np.minimum(x[a], x[b]), x[c]) - e
        hi_x = np.maximum(np.maximum(x[a], x[b]), x[c]) + e
        lo_y = np.minimum(np.minimum(y[a], y[b]), y[c]) - e
        hi_y = np.maximum(np.maximum(y[a], y[b]), y[c]) + e
        for dx in range(MAX_TESTED_SPAN):
            for dy in range(MAX_TESTED_SPAN):
                px = first_x[tested] + np.float32(dx + 0.5)
                py = first_y[tested] + np.float32(dy + 0.5)
                inside = (np.float32(dx) < span_x[tested]) & (np.float32(dy) < span_y[tested])
                inside &= (px >= lo_x) & (px <= hi_x) & (py >= lo_y) & (py <= hi_y)  # the face's own box first
                for ox, oy, ex, ey, slack in edges:
                    inside &= side * (ex * (py - oy) - ey * (px - ox)) >= -slack
                hit |= inside
        out[k, tested] = hit
    return out


_FACES = np.ascontiguousarray(FACE_CORNERS, dtype=np.int32)
