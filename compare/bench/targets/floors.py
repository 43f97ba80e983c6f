"""Each technique's floor on this machine, measured, so a renderer can be reported as a fraction of it: the
fragment shaders' arithmetic peak for a marcher (:func:`gl_flops`, :func:`march_floor`), numpy's matrix
multiply for numpy code (:func:`numpy_flops`), the same triangles drawn with a trivial pipeline for raster
(:func:`raster_ceiling`), Embree called natively for trace (:func:`embree_native`), and embreex's own loop on
the same rays (:func:`embree_rays`, what a Python caller of embreex gets).
"""
from __future__ import annotations

import ctypes
import functools
import os
import time
from pathlib import Path

import numpy as np

from renderers import gl

# Floating-point operations one fold costs in sdSierpinski (3 tests of a sum,
# 3 conditional swaps counted as 2 negations each, scale and shift of 3
# coordinates) and the final plane distance (4 dot products, 3 max, 2 ops):
# counted from scenes/glsl/sierpinski.glsl.
FLOPS_PER_FOLD = 3 + 6 + 6
FLOPS_PER_TETRA = 4 * 5 + 3 + 2
# The march loop's own work per step: the hit test, the step and two tests.
FLOPS_PER_STEP = 6


def _source(name: str) -> str:
    return gl.glsl(name, folders=(("compare.bench.targets", "glsl"),))


def _best(run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)  # a ceiling: the least disturbed run


def gl_flops(size=(512, 512), iterations: int = 4096, repeats: int = 5) -> dict:
    """Fragment-shader float32 throughput, flops per second (FMA counted as 2).

    A GLSL kernel of fused multiply-adds on the same GL implementation: the ceiling of a marcher, whose floor
    is its DE evaluations times the operations each costs over this.
    """
    ctx = gl.context()
    program = ctx.program(vertex_shader=gl.glsl("fullscreen.vert"), fragment_shader=_source("fma_peak.frag"))
    program["u_iterations"].value = iterations
    target = ctx.texture(size, 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    vao = ctx.vertex_array(program, [])
    fbo.use()
    ctx.viewport = (0, 0, *size)

    def run():
        vao.render(vertices=3)
        ctx.finish()

    run()  # llvmpipe compiles at the first draw
    seconds = _best(run, repeats)
    for obj in (vao, fbo, target, program):
        obj.release()
    flops = size[0] * size[1] * iterations * 32
    return {"flops_per_s": flops / seconds, "seconds": seconds, "size": list(size), "iterations": iterations}


def numpy_flops(side: int = 1024, repeats: int = 5) -> dict:
    """numpy float32 matrix-multiply throughput, flops per second."""
    rng = np.random.default_rng(0)
    a, b = rng.random((side, side), dtype=np.float32), rng.random((side, side), dtype=np.float32)
    a @ b
    seconds = _best(lambda: a @ b, repeats)
    return {"flops_per_s": 2 * side**3 / seconds, "seconds": seconds, "side": side}


def march_floor(de_evals: int, n: int, steps: int, peak_flops: float) -> float:
    """Seconds a march of ``de_evals`` DE evaluations (``steps`` of them march steps) needs at ``peak_flops``."""
    flops = de_evals * (n * FLOPS_PER_FOLD + FLOPS_PER_TETRA) + steps * FLOPS_PER_STEP
    return flops / peak_flops


def raster_ceiling(scene, repeats: int = 5) -> dict:
    """Seconds to draw the scene's triangles with a trivial pipeline into a depth buffer; triangles per second."""
    from renderers.meshes import gpu_mesh
    from renderers.raster import clip_planes, view_projection

    ctx = gl.context()
    cam = scene.camera
    vertices, faces, _ = gpu_mesh(scene.n)
    program = ctx.program(vertex_shader=_source("trivial.vert"), fragment_shader=_source("trivial.frag"))
    near, far = clip_planes(scene)
    program["u_view_projection"].write(view_projection(scene, near, far, False).T.astype("f4").tobytes())
    vbo, ibo = ctx.buffer(vertices), ctx.buffer(faces)
    vao = ctx.vertex_array(program, [(vbo, "3f", "in_position")], index_buffer=ibo, index_element_size=4)
    color, depth = ctx.texture(cam.size, 4), ctx.depth_texture(cam.size)
    fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.viewport = (0, 0, cam.width, cam.height)

    def run():
        fbo.clear(depth=1.0)
        vao.render()
        ctx.finish()

    run()
    seconds = _best(run, repeats)
    for obj in (fbo, color, depth, vao, ibo, vbo, program):
        obj.release()
    return {"seconds": seconds, "triangles": int(len(faces)), "triangles_per_s": len(faces) / seconds}


def embree_rays(scene, repeats: int = 3) -> dict:
    """Embree's closest-hit throughput on the scene's camera rays: one chunk, one thread, no conversion."""
    from renderers.meshes import gpu_mesh
    from renderers.trace import embree

    vertices, faces, _ = gpu_mesh(scene.n)
    embree_scene = embree.build(vertices, faces)[0]
    d = scene.camera.directions().reshape(-1, 3).astype(np.float32)
    o = np.ascontiguousarray(np.broadcast_to(np.asarray(scene.camera.eye, np.float32), d.shape))
    seconds = _best(lambda: embree_scene.run(o, d), repeats)
    return {"seconds": seconds, "rays": int(len(d)), "rays_per_s_per_thread": len(d) / seconds}


FLOOR_SOURCE = Path(__file__).parent / "floor" / "embree_floor.c"


@functools.lru_cache(maxsize=1)
def passive_openmp() -> str:
    """Ask OpenMP's threads to sleep, not spin, between frames, where libgomp is not loaded yet; the policy in force.

    Spinning, libgomp's default, keeps a core busy for milliseconds after each
    floor frame, which the next frame of ours, alternating with it, would pay.
    The policy is read once, when libgomp starts.
    """
    with open("/proc/self/maps") as maps:
        loaded = "libgomp" in maps.read()
    if not loaded:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    return os.environ.get("OMP_WAIT_POLICY", "default") + (" (libgomp was already loaded)" if loaded else "")


class EmbreeFloor:
    """The floor C loop on one level's Embree scene (built as trace builds it), ready to cast frames
    (:meth:`frame`: every camera ray) or the rays trace's kernel casts (:meth:`rays_of`, :meth:`cast`).

    Raises ``renderers.native.Unavailable`` where it cannot be compiled
    (no C compiler, no OpenMP) or Embree's functions cannot be found.
    """

    def __init__(self, n: int):
        from renderers.meshes import gpu_mesh
        from renderers import native
        from renderers.trace import capi, embree, kernel

        self.omp_wait_policy = passive_openmp()
        self.lib = native.library("embree_floor", FLOOR_SOURCE, include=(kernel.SOURCES,), flags=("-fopenmp",))
        self.lib.embree_floor.restype = None
        p = ctypes.c_void_p
        self.lib.embree_floor.argtypes = [p, p, p, ctypes.c_int, p, p]
        self.lib.embree_floor_rays.restype = None
        self.lib.embree_floor_rays.argtypes = [p, p, p, ctypes.c_long, p, ctypes.c_float, ctypes.c_int, p, p]
        vertices, faces, _ = gpu_mesh(n)
        self.embree_scene = embree.build(vertices, faces)[0]
        self.tracer = kernel.tracer_of(self.embree_scene)
        self.intersect1 = capi.function_pointer("rtcIntersect1")
        self.n = n

    def frame(self, camera, threads: int) -> dict:
        """One frame of ``camera``'s rays: seconds (around the C call), distances and primitives (-1: miss)."""
        from renderers.trace import kernel

        pinhole = kernel.Pinhole.of(camera)
        tfar = np.empty(camera.width * camera.height, np.float32)
        prim = np.empty(camera.width * camera.height, np.int32)
        start = time.perf_counter()
        self.lib.embree_floor(self.intersect1, self.tracer.scene, ctypes.byref(pinhole), threads,
                              tfar.ctypes.data, prim.ctypes.data)
        return {"seconds": time.perf_counter() - start, "tfar": tfar, "prim": prim}

    def rays_of(self, camera, threads: int) -> dict:
        """The rays trace's kernel casts for ``camera``: ``origin`` (3,) and ``directions`` (N, 3) float32 (its
        bits), ``pixels`` (N,) their flat indices in the order its tiles cast them, and ``tfar``.

        Asked of the kernel itself (``Kernel.primary``'s cast mask, with trace's hull), so the set is the one
        its tile and hull early-outs leave; the directions are ``kernel.directions``, the bits it casts.
        """
        from renderers.trace import kernel
        from renderers.trace.common import HULL, NORMAL_OF_CODE

        mask = kernel.Kernel(self.embree_scene).primary(camera, threads, NORMAL_OF_CODE, HULL, cast_mask=True)
        order = kernel.tile_order(camera.height, camera.width)
        pixels = order[mask["cast_mask"].reshape(-1)[order]]
        directions = np.ascontiguousarray(kernel.directions(camera).reshape(-1, 3)[pixels])
        return {"origin": np.asarray(camera.eye, np.float32), "directions": directions, "pixels": pixels,
                "tfar": kernel.DEFAULT_TFAR}

    def cast(self, rays: dict, threads: int) -> dict:
        """The same-rays floor: ``rays`` (:meth:`rays_of`) cast, one ``rtcIntersect1`` each on OpenMP threads;
        seconds (around the C call), distances and primitives (-1: miss)."""
        count = len(rays["directions"])
        tfar, prim = np.empty(count, np.float32), np.empty(count, np.int32)
        start = time.perf_counter()
        self.lib.embree_floor_rays(self.intersect1, self.tracer.scene, rays["origin"].ctypes.data, count,
                                   rays["directions"].ctypes.data, float(rays["tfar"]), threads,
                                   tfar.ctypes.data, prim.ctypes.data)
        return {"seconds": time.perf_counter() - start, "tfar": tfar, "prim": prim}


def embree_native(scene, threads: int = 2, repeats: int = 7) -> dict:
    """The Embree floor (:class:`EmbreeFloor`) on ``scene``'s camera: median, min and max ms of ``repeats`` frames.

    ``floor/embree_floor.c``: the camera's rays made where they are cast, one ``rtcIntersect1`` each on OpenMP
    threads, distance and primitive out; trace's floor.
    """
    from ...stats import spread

    floor = EmbreeFloor(scene.n)
    floor.frame(scene.camera, threads)  # warm-up: OpenMP's threads, the caches
    frames = [floor.frame(scene.camera, threads) for _ in range(repeats)]
    ms = spread([1e3 * f["seconds"] for f in frames])
    return {"n": scene.n, "threads": threads, "repeats": repeats, "omp_wait_policy": floor.omp_wait_policy,
            "rays": int(len(frames[-1]["prim"])),
            "hits": int((frames[-1]["prim"] >= 0).sum()), **{f"{k}_ms": v for k, v in ms.items()}}
