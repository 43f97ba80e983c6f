"""Ray tracing: the level-n mesh intersected by Intel Embree (embreex).

Embree takes float32 only. It builds its BVH lazily on the first query, so a
one-ray query right after adding the mesh forces the build into ``setup``
(``bvh_build_s``) instead of the first chunk of camera rays. Queries release
the GIL, so chunks of rays run on a thread per core.
"""
from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from scenes import Scene, shade
from scenes.sierpinski import FACE_NORMALS

from .frame import Frame, Timer, cost
from .meshes import NO_FOLD_ORBIT, check_fits, gpu_mesh

CHUNK_RAYS = 1 << 15
# Face code -> float32 normal: row 0 no hit, row k + 1 face k (FACE_NORMALS[k] cast).
NORMAL_OF_CODE = np.concatenate([np.zeros((1, 3)), FACE_NORMALS]).astype(np.float32)


def _rss_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


# Embree 4's C API, from the library embreex itself loads: used to hand the
# arrays to Embree with one memcpy each instead of embreex's TriangleMesh,
# which copies them element by element through Python (~1-2 us a triangle).
_RTC_GEOMETRY_TYPE_TRIANGLE, _RTC_BUFFER_TYPE_INDEX, _RTC_BUFFER_TYPE_VERTEX = 0, 0, 1
_RTC_FORMAT_UINT3, _RTC_FORMAT_FLOAT3 = 0x5003, 0x9003
# Offsets of the C fields in embreex's EmbreeScene / EmbreeDevice objects
# (rtcore_scene.pxd: scene_i, is_committed, device; rtcore.pxd: device), each
# checked before use: the scene's device field must be the device object we
# passed, and Embree must agree that the scene belongs to that device.
_SCENE_PTR_OFFSET, _SCENE_DEVICE_OFFSET, _DEVICE_PTR_OFFSET = 16, 32, 16


@functools.lru_cache(maxsize=1)
def _embree_lib():
    """ctypes handle on embreex's own libembree4, or None if it cannot be found."""
    import ctypes
    import glob

    import embreex

    libs = sorted(glob.glob(os.path.join(os.path.dirname(embreex.__file__), os.pardir, "embreex.libs", "libembree4*")))
    try:
        lib = ctypes.CDLL(libs[0]) if libs else ctypes.CDLL("libembree4.so.4")
    except OSError:
        return None
    p = ctypes.c_void_p
    signatures = {
        "rtcGetSceneDevice": (p, [p]),
        "rtcNewGeometry": (p, [p, ctypes.c_int]),
        "rtcSetNewGeometryBuffer": (p, [p, ctypes.c_int, ctypes.c_uint, ctypes.c_int, ctypes.c_size_t, ctypes.c_size_t]),
        "rtcCommitGeometry": (None, [p]),
        "rtcAttachGeometry": (ctypes.c_uint, [p, p]),
        "rtcReleaseGeometry": (None, [p]),
        "rtcGetDeviceError": (ctypes.c_int, [p]),
    }
    for name, (restype, argtypes) in signatures.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    return lib


def _c_handles(scene, device):
    """(RTCScene, RTCDevice) of embreex objects, or None if the layout is not the one expected."""
    import ctypes

    lib = _embree_lib()
    if lib is None or ctypes.c_void_p.from_address(id(scene) + _SCENE_DEVICE_OFFSET).value != id(device):
        return None
    scene_ptr = ctypes.c_void_p.from_address(id(scene) + _SCENE_PTR_OFFSET).value
    device_ptr = ctypes.c_void_p.from_address(id(device) + _DEVICE_PTR_OFFSET).value
    if not scene_ptr or not device_ptr or lib.rtcGetSceneDevice(scene_ptr) != device_ptr:
        return None
    return scene_ptr, device_ptr


def add_mesh_direct(scene, device, vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Add the indexed mesh to an uncommitted embreex scene through Embree's C API; False if that is not possible.

    Embree allocates its own (padded) vertex and index buffers
    (``rtcSetNewGeometryBuffer``) and each array is copied in with one
    memcpy: what Embree itself needs. The geometry is the one embreex's
    ``TriangleMesh`` makes (a static triangle mesh), so hits are identical.
    """
    import ctypes

    handles = _c_handles(scene, device)
    if handles is None:
        return False
    lib = _embree_lib()
    scene_ptr, device_ptr = handles
    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.uint32) if faces.dtype != np.int32 else np.ascontiguousarray(faces)
    geometry = lib.rtcNewGeometry(device_ptr, _RTC_GEOMETRY_TYPE_TRIANGLE)
    if not geometry:
        return False
    try:
        vbuf = lib.rtcSetNewGeometryBuffer(geometry, _RTC_BUFFER_TYPE_VERTEX, 0, _RTC_FORMAT_FLOAT3, 12, len(vertices))
        ibuf = lib.rtcSetNewGeometryBuffer(geometry, _RTC_BUFFER_TYPE_INDEX, 0, _RTC_FORMAT_UINT3, 12, len(faces))
        if not vbuf or not ibuf:
            return False
        ctypes.memmove(vbuf, vertices.ctypes.data, vertices.nbytes)
        ctypes.memmove(ibuf, faces.ctypes.data, faces.nbytes)
        lib.rtcCommitGeometry(geometry)
        lib.rtcAttachGeometry(scene_ptr, geometry)
    finally:
        lib.rtcReleaseGeometry(geometry)  # the scene holds its own reference
    return lib.rtcGetDeviceError(device_ptr) == 0


# "direct": Embree's C API (one memcpy per array); "embreex": TriangleMesh.
COPY_PATHS = ("direct", "embreex")


def build(vertices: np.ndarray, faces: np.ndarray, copy_path: str = "direct"):
    """An Embree scene of the indexed mesh, BVH built.

    Returns ``(scene, parts, rss_bytes)``: ``parts`` holds ``embree_copy_s``
    (handing the arrays to Embree: by default, ``copy_path="direct"``, one
    memcpy each into buffers Embree allocates, through its C API; with
    ``"embreex"``, or where the direct path is unavailable, embreex's
    ``TriangleMesh`` constructor, which copies element by element through Python) and ``bvh_build_s`` (Embree's own build, which it runs
    lazily at the first query: forced here by a one-ray query); ``rss_bytes``
    is the resident memory the two added.
    """
    from embreex import rtcore, rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    if copy_path not in COPY_PATHS:
        raise ValueError(f"copy_path must be one of {COPY_PATHS}, got {copy_path!r}")
    rss_before = _rss_bytes()
    timer = Timer()
    with timer("embree_copy_s"):
        device = rtcore.EmbreeDevice()
        scene = rtcore_scene.EmbreeScene(device)
        if copy_path != "direct" or not add_mesh_direct(scene, device, vertices, faces):
            scene = rtcore_scene.EmbreeScene(device)  # a fresh one, whatever the direct path left
            TriangleMesh(scene, vertices, faces)
    with timer("bvh_build_s"):
        probe = np.zeros((1, 3), dtype=np.float32)
        scene.run(probe, probe + np.float32(1.0), output=1)
    return scene, timer.parts, max(0, _rss_bytes() - rss_before)


def cast(embree_scene, origins: np.ndarray, directions: np.ndarray, threads: int | None = None,
         occluded: bool = False, max_dist: float | None = None) -> dict:
    """Closest hits (or, with ``occluded``, any hit) of float32 rays.

    Chunks run on ``threads`` threads (default: all cores). ``max_dist``
    limits each ray to that many direction lengths (Embree's tfar); by default
    rays are unlimited. Returns ``tfar`` and ``prim`` (-1 on a miss), or
    ``blocked`` (bool) for occlusion queries.
    """
    origins = np.ascontiguousarray(origins, dtype=np.float32)
    directions = np.ascontiguousarray(directions, dtype=np.float32)
    count = len(origins)
    tfar = np.empty(count, dtype=np.float32)
    prim = np.empty(count, dtype=np.int32)

    def run(start):
        stop = min(start + CHUNK_RAYS, count)
        limit = {} if max_dist is None else {"dists": np.full(stop - start, max_dist, dtype=np.float32)}
        if occluded:
            prim[start:stop] = embree_scene.run(origins[start:stop], directions[start:stop], query="OCCLUDED", **limit)
            return
        result = embree_scene.run(origins[start:stop], directions[start:stop], output=1, **limit)
        tfar[start:stop] = result["tfar"]
        prim[start:stop] = result["primID"]

    with ThreadPoolExecutor(max_workers=threads or os.cpu_count()) as pool:
        list(pool.map(run, range(0, count, CHUNK_RAYS)))
    if occluded:
        return {"blocked": prim >= 0}
    return {"tfar": tfar, "prim": prim}


# How trace draws each effect (see renderers.registry.EFFECT_KINDS). Trace is
# the reference every other technique's effect is measured against.
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading of the primary hit: no extra rays"),
    "lights": ("extra rays", "one more shadow ray per hit per light (with shadows)"),
    "shadows": ("extra rays", "one occlusion ray per hit per light, to the light"),
    "soft-shadows": ("extra rays", "shadow_rays occlusion rays per hit to points on the sphere light (the reference)"),
    "ao": ("extra rays", "ao_rays cosine-weighted hemisphere rays per hit, AO_RADIUS long (the reference)"),
    "glow": ("not possible", "Embree answers hit or miss, not how close a missing ray came; an equivalent needs "
                             "the distance to the nearest of 4**n triangles along every ray"),
    "orbit-trap": ("not possible", NO_FOLD_ORBIT),
    "reflections": ("extra rays", "one mirror ray per tetrahedron hit per bounce"),
    "repeat": ("mesh copies", "embreex has no instancing: the mesh is copied once per tile"),
}



MAX_EFFECT_RAYS = 4096  # per hit: AO or soft-shadow rays


def check_settings(threads: int | None = None, ao_rays: int = 64, shadow_rays: int = 64) -> dict:
    """The settings of :func:`render`, validated, with a message that says what to pass."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                                or not 1 <= threads <= 256):
        raise ValueError(f"threads must be a whole number from 1 to 256 (default: all cores), got {threads!r}")
    for name, value in (("ao_rays", ao_rays), ("shadow_rays", shadow_rays)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_EFFECT_RAYS:
            raise ValueError(f"{name} must be a whole number of rays per hit from 1 to {MAX_EFFECT_RAYS}, got {value!r}")
    return {"threads": None if threads is None else int(threads), "ao_rays": int(ao_rays),
            "shadow_rays": int(shadow_rays)}


# Per-hit sample rays (soft shadows, AO) a frame may ask for: 2**31 is about five
# minutes of casting on two cores (~7 M rays a second); past it a frame is a hang.
MAX_SAMPLE_RAYS = 1 << 31


def check_scene(scene: Scene, ao_rays: int = 64, shadow_rays: int = 64, **_) -> None:
    """Refuse, before any work, a lit scene trace cannot draw here: a grid of copies whose copied mesh
    would not fit in memory (trace copies the mesh per tile), or more per-hit sample rays than a frame
    should take (every pixel counted as a hit)."""
    effects = getattr(scene, "effects", None)
    if effects is None:
        return
    if effects.copies > 1:
        check_fits(scene.n, copies=effects.copies)
    per_hit = (ao_rays if effects.ao else 0) + (shadow_rays if effects.shadows == "soft" else 0)
    pixels = scene.camera.width * scene.camera.height
    if pixels * per_hit > MAX_SAMPLE_RAYS:
        raise ValueError(f"{pixels:,} pixels x {per_hit:,} sample rays a hit (AO, soft shadows) could cast "
                         f"{pixels * per_hit:,} rays, over {MAX_SAMPLE_RAYS:,} (minutes a frame): lower "
                         f"--ao-rays / --shadow-rays or the image size")


def render(scene: Scene, threads: int | None = None, ao_rays: int = 64, shadow_rays: int = 64) -> Frame:
    """Ray trace ``scene`` and return its Frame.

    Parameters
    ----------
    scene : Scene
    threads : int, optional
        Threads casting chunks of rays (default: all cores).
    ao_rays, shadow_rays : int
        Lit scenes (``scene.effects``) only: hemisphere rays per hit for
        ambient occlusion, and rays per hit to the sphere light for soft
        shadows (see ``renderers.trace_lit``).

    Shadows, reflections and the other effects belong to the lit scene
    (``scene.effects``, drawn by ``renderers.trace_lit``).
    """
    check_settings(threads=threads, ao_rays=ao_rays, shadow_rays=shadow_rays)
    if scene.effects is not None:
        from . import trace_lit

        check_scene(scene, ao_rays=ao_rays, shadow_rays=shadow_rays)  # before anything is allocated
        return trace_lit.render(scene, threads=threads, ao_rays=ao_rays, shadow_rays=shadow_rays)
    cam = scene.camera
    vertices, faces, mesh_build_s = gpu_mesh(scene.n)
    embree_scene, build_parts, bvh_bytes = build(vertices, faces)

    span = Timer()
    with span("rays_s"):
        directions = cam.directions().reshape(-1, 3).astype(np.float32)
        origins = np.broadcast_to(np.asarray(cam.eye, dtype=np.float32), directions.shape)
    with span("cast_s"):
        hits = cast(embree_scene, origins, directions, threads)
    with span("convert_s"):
        prim = hits["prim"]
        hit = prim >= 0
        # tfar is in units of the float32 direction, whose length is not exactly 1.
        length = np.sqrt(np.einsum("ij,ij->i", directions, directions, dtype=np.float64))
        depth = (hits["tfar"] * length).astype(np.float32)
        depth[~hit] = np.inf
        # Face 4t + k has normal FACE_NORMALS[k]: one gather from a 5-row table (row 0: no hit).
        normal = np.take(NORMAL_OF_CODE, np.where(hit, (prim & 3) + 1, 0), axis=0)
        status = hit.astype(np.uint8)  # HIT is 1, MISS 0
    rays_by_kind = {"primary": int(len(directions))}
    with span("convert_s"):
        shape = (cam.height, cam.width)
        depth, normal, status = depth.reshape(shape), normal.reshape(shape + (3,)), status.reshape(shape)

    return Frame(
        method="trace",
        color=shade(normal, status),
        depth=depth,
        normal=normal,
        status=status,
        stats=cost(
            {"mesh_build_s": mesh_build_s, **build_parts},
            span.parts,
            triangles=len(faces),
            rays=sum(rays_by_kind.values()),
            rays_by_kind=rays_by_kind,
            # The arrays handed to Embree, counted as raster counts its upload.
            # Embree reports no size of its own; the RSS growth across its build
            # is kept apart (allocator reuse makes it 0 at some n, MBs at others).
            scene_bytes=vertices.nbytes + faces.nbytes,
            bvh_bytes_rss=int(bvh_bytes),
            threads=threads or os.cpu_count(),
            # Rays cast per second of casting, per casting thread.
            rays_per_s_per_core=float(sum(rays_by_kind.values()) / max(span.parts["cast_s"], 1e-12)
                                      / (threads or os.cpu_count())),
        ),
    )
