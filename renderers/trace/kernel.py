"""trace's compiled kernel (``csrc/kernel.c``): Embree's C API called directly, rays made where they are cast;
compiled at first use (:mod:`.native`) and checked before it is trusted (:func:`layout_problem`). Where the
compiler is missing, the compile fails, Embree's C API cannot make a scene or that check fails, :func:`loaded`
says why (in the frame's ``cast_route`` and once per process on stderr) and trace casts through embreex
instead.
"""
from __future__ import annotations

import ctypes
import functools
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import native
from . import capi

SOURCES = Path(__file__).parent / "csrc"  # kernel.c and embree4.h, which the bench's floor includes too

RAYHIT_BYTES, GUARD_BYTES = 96, 64
# Field offsets in RTCRayHit (csrc/embree4.h): the ray's tfar, the hit's Ng, u, v, primID, geomID, instID[0].
OFFSETS = {"tfar": 32, "Ng": 48, "u": 60, "v": 64, "primID": 68, "geomID": 72, "instID": 76}
INVALID_ID = 0xFFFFFFFF
# sk_primary returns the rays it cast, sk_directions 0; both -1 where malloc failed.
RETURNS = {"sk_primary": ctypes.c_long, "sk_directions": ctypes.c_int}
DEFAULT_TFAR = np.float32(1e37)  # embreex's tfar where no distance is given
TILE = 16  # csrc/kernel.c's SK_TILE: sk_primary casts camera rays in square tiles of this side


class Pinhole(ctypes.Structure):
    """``struct sk_pinhole``: a ``scenes.Camera`` as the kernel reads it."""

    _fields_ = [("eye", ctypes.c_double * 3), ("forward", ctypes.c_double * 3), ("right", ctypes.c_double * 3),
                ("up", ctypes.c_double * 3), ("tan_half_fov", ctypes.c_double), ("width", ctypes.c_int32),
                ("height", ctypes.c_int32)]

    @classmethod
    def of(cls, camera) -> "Pinhole":
        f, r, u = camera.basis()
        return cls(tuple(camera.eye), tuple(f), tuple(r), tuple(u), camera.tan_half_fov, camera.width, camera.height)


class Memory(ctypes.Structure):
    """``struct sk_memory``: the bytes an Embree device holds, their peak, and the monitor's calls."""

    _fields_ = [("held", ctypes.c_int64), ("peak", ctypes.c_int64), ("calls", ctypes.c_int64)]


def memory_monitor():
    """``(address of sk_memory_monitor, None)``, the kernel's RTCMemoryMonitorFunction, or ``(None, why not)``."""
    lib, problem, _ = loaded()
    if lib is None:
        return None, problem
    return ctypes.cast(lib.sk_memory_monitor, ctypes.c_void_p).value, None


class Tracer(ctypes.Structure):
    """``struct sk_tracer``: Embree's two single-ray queries and the scene they query."""

    _fields_ = [("intersect1", ctypes.c_void_p), ("occluded1", ctypes.c_void_p), ("scene", ctypes.c_void_p)]


def _pointer(array: np.ndarray):
    return ctypes.c_void_p(array.ctypes.data)


_p, _long, _i32, _f32 = ctypes.c_void_p, ctypes.c_long, ctypes.c_int, ctypes.c_float
SIGNATURES = {
    "sk_primary": [_p, _p, _p, _p, _i32, _p, _p, _p, _p, _p, _i32, _p, _p],
    "sk_directions": [_p, _p],
    "sk_cast": [_p, _long, _p, _long, _p, _f32, _i32, _p, _p],
    "sk_occluded": [_p, _long, _p, _long, _p, _f32, _i32, _p],
    "sk_shade": [_p, _long, _p, _p, _long, _p, _i32, _p],
    "sk_probe": [_p, _p, _p, _p, _long],
}
# Every function of csrc/kernel.c looked up here: the library is checked for each before this process loads it.
SYMBOLS = (*SIGNATURES, "sk_memory_monitor")


def _declare(lib) -> None:
    for name, argtypes in SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = RETURNS.get(name), argtypes


@functools.lru_cache(maxsize=1)
def loaded():
    """``(library, None, seconds)`` once compiled, loaded and checked, else ``(None, why, seconds)``."""
    start = time.perf_counter()
    try:
        lib = native.library("trace_kernel", SOURCES / "kernel.c", include=(SOURCES,), symbols=SYMBOLS)
        _declare(lib)
        problem = layout_problem(lib)
    except native.Unavailable as error:
        lib, problem = None, str(error)
    if problem:  # once per process: the frames still come, slower, and their cast_route says the same
        print(f"warning: trace's compiled kernel is unavailable, so it casts through embreex: {problem}",
              file=sys.stderr)
    return (None if problem else lib), problem, time.perf_counter() - start


def load() -> tuple[object, str | None, float]:
    """:func:`loaded`, and the seconds this call spent loading (0.0 once the process holds it)."""
    held = loaded.cache_info().currsize
    lib, problem, seconds = loaded()
    return lib, problem, (seconds if not held else 0.0)


def _functions():
    intersect, occluded = capi.function_pointer("rtcIntersect1"), capi.function_pointer("rtcOccluded1")
    if not intersect or not occluded:
        raise native.Unavailable("embreex's libembree4 (rtcIntersect1, rtcOccluded1) cannot be loaded")
    return intersect, occluded


def tracer_of(embree_scene) -> Tracer:
    """The kernel's handle on an ``embree.Scene`` (which the caller keeps alive); Unavailable if it has none."""
    pointer = getattr(embree_scene, "pointer", None)
    if not pointer:
        raise native.Unavailable("the scene was built by embreex, whose objects give no handle on their RTCScene "
                                 "(embree.build's direct path, Embree's C API, gives one)")
    return Tracer(*_functions(), pointer)


def layout_problem(lib) -> str | None:
    """What is wrong with ``csrc/embree4.h``'s declarations against this Embree, or None.

    Every field compared holds a different value, so a field read at another's offset is caught.

    A ray cast by the kernel into a small scene made through Embree's C API (``capi.Scene``, the kind it casts
    into) must come back with the hit embreex reports for it in embreex's own scene of the same triangles
    (distance, primitive, geometry, barycentrics and normal at this module's field offsets, the bytes after
    the struct untouched), and its occlusion queries must agree with embreex's.
    """
    from embreex import rtcore, rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    # Three triangles, the ray meeting the last (primID 2, geomID 0, u != v, a normal with three different parts).
    corners = np.array([[0, 0, 0], [1, 0, 0.1], [0, 1, 0.3]], np.float32)
    vertices = np.concatenate([corners + (10, 0, 0), corners + (20, 0, 0), corners])
    faces = np.arange(9, dtype=np.int32).reshape(3, 3)
    # Ours through Embree's C API (what the kernel casts into), the answers from embreex's own scene of them.
    ours = capi.Scene.new()
    if ours is None or not ours.add_mesh(vertices, faces) or not ours.commit():
        return "Embree's C API (embreex's libembree4 through ctypes) cannot make a scene here"
    reference = rtcore_scene.EmbreeScene(rtcore.EmbreeDevice())
    TriangleMesh(reference, vertices, faces)
    origin = np.array([[0.2, 0.3, 1.0]], np.float32)
    direction = np.array([[0.01, -0.02, -1.0]], np.float32)
    expected = reference.run(origin, direction, output=1)  # commits embreex's scene too
    tracer = Tracer(*_functions(), ours.scene)
    raw = np.zeros(RAYHIT_BYTES + GUARD_BYTES, np.uint8)
    lib.sk_probe(ctypes.byref(tracer), _pointer(origin), _pointer(direction), _pointer(raw), raw.size)

    def field(name, dtype, count=1):
        return np.frombuffer(raw, dtype, count, OFFSETS[name])

    got = {"tfar": field("tfar", np.float32), "Ng": field("Ng", np.float32, 3), "u": field("u", np.float32),
           "v": field("v", np.float32), "primID": field("primID", np.int32), "geomID": field("geomID", np.int32)}
    for name, value in got.items():
        if not np.array_equal(value.reshape(-1), np.asarray(expected[name]).reshape(-1)):
            return f"Embree's RTCRayHit differs from csrc/embree4.h ({name}: {value} here, {expected[name]} by embreex)"
    if field("instID", np.uint32)[0] != INVALID_ID or np.any(raw[RAYHIT_BYTES:] != 0xA5):
        return "Embree wrote outside the RTCRayHit declared in csrc/embree4.h"
    rays = np.concatenate([origin, origin]), np.concatenate([direction, -direction])
    theirs = reference.run(*rays, query="OCCLUDED") >= 0
    blocked = np.empty(2, np.uint8)
    lib.sk_occluded(ctypes.byref(tracer), 2, _pointer(rays[0]), 3, _pointer(rays[1]), _tfar(None), 1,
                    _pointer(blocked))
    if blocked.astype(bool).tolist() != theirs.tolist() or theirs.tolist() != [True, False]:
        return f"rtcOccluded1 as declared answers {blocked.tolist()}, embreex {theirs.tolist()}"
    return None


def _threads(threads: int | None) -> int:
    return int(threads or os.cpu_count() or 1)


class Kernel:
    """The compiled kernel on one ``embree.Scene``, which it keeps alive; Unavailable where it cannot run."""

    def __init__(self, embree_scene):
        lib, problem, _ = loaded()
        if lib is None:
            raise native.Unavailable(problem)
        self.lib, self.embree_scene = lib, embree_scene
        self.tracer = tracer_of(embree_scene)

    def primary(self, camera, threads: int | None, normal_of_code: np.ndarray, hull: np.ndarray | None = None,
                cast_mask: bool = False, rows: bool = True, rgb_of_code: np.ndarray | None = None) -> dict:
        """A camera ray per pixel: ``depth``, ``normal``, ``status`` and ``code`` (0 miss, face k + 1), (H, W) each,
        and ``cast``, the number of rays handed to Embree.

        ``normal_of_code`` (5, 3): the normal written for each code. ``hull``
        (4, 4), optional: planes (n, h) of a convex hull every triangle lies
        inside (n . x <= h), already widened past float32 rounding; a ray that
        misses it is a miss without being cast. ``cast_mask``: also
        ``cast_mask`` (H, W) bool, which pixels' rays were handed to Embree
        (the bench's same-rays floor casts those; a frame asks for none). ``rows``: with a hull, each row casts
        the columns of the hull's image (widened) without a test per ray; else each ray is tested against the
        hull's sphere and planes. ``rgb_of_code`` (5, 3) uint8, optional: each code's colour, written with the
        hit into ``color`` (H, W, 3).
        """
        shape = (camera.height, camera.width)
        out = {"depth": np.empty(shape, np.float32), "normal": np.empty(shape + (3,), np.float32),
               "status": np.empty(shape, np.uint8), "code": np.empty(shape, np.uint8)}
        mask = np.empty(shape, np.uint8) if cast_mask else None
        if rgb_of_code is not None:
            rgb_of_code = np.ascontiguousarray(rgb_of_code, dtype=np.uint8).reshape(5, 3)
            out["color"] = np.empty(shape + (3,), np.uint8)
        table = np.ascontiguousarray(normal_of_code, dtype=np.float32).reshape(5, 3)
        planes = None if hull is None else np.ascontiguousarray(hull, dtype=np.float64).reshape(17)
        cast = self.lib.sk_primary(ctypes.byref(self.tracer), ctypes.byref(Pinhole.of(camera)), _pointer(table),
                                   None if planes is None else _pointer(planes), _threads(threads),
                                   *(_pointer(out[k]) for k in ("depth", "normal", "status", "code")),
                                   None if mask is None else _pointer(mask), int(rows),
                                   None if rgb_of_code is None else _pointer(rgb_of_code),
                                   None if rgb_of_code is None else _pointer(out["color"]))
        if cast < 0:
            raise MemoryError(f"no memory for {camera.width} columns of ray terms")
        if mask is not None:
            out["cast_mask"] = mask.view(bool)
        return {**out, "cast": int(cast)}

    def cast(self, origins: np.ndarray, directions: np.ndarray, threads: int | None, tfar=None) -> dict:
        """Closest hits of float32 rays: ``tfar`` and ``prim`` (-1 on a miss), as embreex's ``run(output=1)``.

        ``tfar``: how far (in direction lengths) each ray looks; None, embreex's 1e37.
        """
        origins, stride, directions = _rays(origins, directions)
        count = len(directions)
        out = {"tfar": np.empty(count, np.float32), "prim": np.empty(count, np.int32)}
        self.lib.sk_cast(ctypes.byref(self.tracer), count, _pointer(origins), stride, _pointer(directions),
                         _tfar(tfar), _threads(threads), _pointer(out["tfar"]), _pointer(out["prim"]))
        return out

    def occluded(self, origins: np.ndarray, directions: np.ndarray, threads: int | None, tfar=None):
        """Any-hit queries of float32 rays within ``tfar`` direction lengths: bool per ray."""
        origins, stride, directions = _rays(origins, directions)
        blocked = np.empty(len(directions), np.uint8)
        self.lib.sk_occluded(ctypes.byref(self.tracer), len(directions), _pointer(origins), stride,
                             _pointer(directions), _tfar(tfar), _threads(threads), _pointer(blocked))
        return blocked.view(bool)


def _tfar(tfar):
    """A ray's tfar as Embree gets it from embreex: float32 (1e37 for None)."""
    return float(DEFAULT_TFAR if tfar is None else np.float32(tfar))


def _rays(origins, directions):
    """float32 C arrays of the rays; one origin for all (stride 0) where every row is the same broadcast one."""
    directions = np.ascontiguousarray(directions, dtype=np.float32).reshape(-1, 3)
    origins = np.asarray(origins)
    if origins.ndim == 2 and origins.strides[0] == 0:
        return np.ascontiguousarray(origins[:1], dtype=np.float32), 0, directions
    origins = np.ascontiguousarray(origins, dtype=np.float32).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins {origins.shape} and directions {directions.shape} must both be (N, 3)")
    return origins, 3, directions


def tile_order(height: int, width: int) -> np.ndarray:
    """Flat pixel indices in the order ``sk_primary`` visits them: :data:`TILE`-square tiles along rows of tiles,
    each tile row by row (tiles at the right and bottom edges cut short)."""
    index = np.arange(height * width).reshape(height, width)
    return np.concatenate([index[i:i + TILE, j:j + TILE].reshape(-1)
                           for i in range(0, height, TILE) for j in range(0, width, TILE)])


def directions(camera) -> np.ndarray:
    """The float32 camera rays the kernel casts, (H, W, 3) (for the test that holds them to numpy's)."""
    lib, problem, _ = loaded()
    if lib is None:
        raise native.Unavailable(problem)
    out = np.empty((camera.height, camera.width, 3), np.float32)
    if lib.sk_directions(ctypes.byref(Pinhole.of(camera)), _pointer(out)):
        raise MemoryError(f"no memory for {camera.width} columns of ray terms")
    return out


def shade(rows: np.ndarray, row_of: np.ndarray | None, status: np.ndarray, fixed: np.ndarray,
          threads: int | None) -> np.ndarray:
    """The colour on the kernel's threads: ``scenes.shade``'s rule on linear radiance ``rows``.

    Pixel p's radiance is ``rows[row_of[p]]`` (``row_of`` None: ``rows[p]``);
    ``fixed`` is the miss colour then the unresolved colour (6 bytes). With
    ``row_of`` (at most 256 rows) each row is quantised once.
    Returns (H, W, 3) uint8 in ``status``'s shape.
    """
    lib, problem, _ = loaded()
    if lib is None:
        raise native.Unavailable(problem)
    rows = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, 3)
    status = np.ascontiguousarray(status, dtype=np.uint8)
    index = None if row_of is None else np.ascontiguousarray(row_of, dtype=np.uint8)
    if (index is None and len(rows) != status.size) or (index is not None and index.size != status.size):
        raise ValueError(f"{len(rows)} radiance rows for {status.size} pixels: give a row per pixel or row_of")
    if index is not None and len(rows) > 256:
        raise ValueError(f"row_of indexes at most 256 radiance rows, got {len(rows)}")
    if index is not None and index.size and int(index.max()) >= len(rows):
        raise ValueError(f"row_of names row {int(index.max())} of {len(rows)} radiance rows")
    rgb = np.empty(status.shape + (3,), np.uint8)
    fixed = np.ascontiguousarray(fixed, dtype=np.uint8)
    lib.sk_shade(_pointer(rows), len(rows), None if index is None else _pointer(index), _pointer(status), status.size,
                 _pointer(fixed), _threads(threads), _pointer(rgb))
    return rgb
