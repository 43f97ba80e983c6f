"""peer-mitsuba: Mitsuba 3's ``scene.ray_intersect`` on the ``llvm_ad_rgb`` variant, kept for a level
(:class:`MitsubaRenderer`).
"""
from __future__ import annotations

import numpy as np

from scenes import Scene

from ..frame import HIT, MISS, Frame, Timer, cost
from ..meshes import gpu_mesh
from ..settings import Setting, validate
from . import KeptPeer, render_once, require_package, to_frame

VARIANT = "llvm_ad_rgb"
SETTINGS = (Setting("threads", int, None, "Dr.Jit's worker threads (process-wide)", low=1, high=256, none=True,
                    default_text="Dr.Jit's default: all cores", cli=False),)


def check_settings(**settings) -> dict:
    """The settings of :func:`render` and :func:`open`, validated against :data:`SETTINGS`."""
    return validate(SETTINGS, settings, "peer-mitsuba")


def _mitsuba():
    mi = require_package("peer-mitsuba")
    import drjit as dr

    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
    return mi, dr


def clear_caches() -> None:
    """Drop the kernels Dr.Jit holds in memory (its on-disk cache is the folder ``DRJIT_CACHE_DIR`` names)."""
    import sys

    if "drjit" in sys.modules:
        sys.modules["drjit"].flush_kernel_cache()


class MitsubaRenderer(KeptPeer):
    """The level's Mitsuba scene, built at the first frame; one ``ray_intersect`` per camera.

    The level's mesh becomes a ``mitsuba.Mesh`` in a scene built once (Mitsuba builds its BVH there, its own
    or Embree's); each frame hands the camera rays over as Dr.Jit arrays and evaluates one ``ray_intersect``:
    ``si.t`` (ray distance for unit directions, inf on a miss), ``si.n`` (the geometric normal, from the
    winding: outward) and ``si.is_valid()``.

    Dr.Jit traces the Python calls into kernels and compiles them with LLVM at their first evaluation: the
    cast's, and the copies that hand its arrays to numpy. The first frame therefore draws once whole in its
    setup (``jit_s``: tracing, compiling or loading the kernels from Dr.Jit's on-disk cache, and one frame's
    work) before its timed frame; every timed frame reuses the compiled kernels from memory (a warm-up of the
    cast alone would leave the numpy copies, 0.2 s, to compile in the first timed frame). Each frame's
    ``stats["jit"]`` counts the kernels it launched and how many had to be compiled (Dr.Jit's kernel history,
    kept on from the start since the JIT's flags are part of a kernel's key), so "no timed frame compiles" is
    measured, not assumed. The eye goes in as a full array, not a Python float: a float is baked into the
    kernel as a literal and new cameras would compile again (a compile on every other frame).
    """

    NAME = "peer-mitsuba"

    def build(self, scene: Scene, setup: Timer) -> None:
        with setup("import_s"):  # the library's import (once a process; ~0 after)
            mi, dr = _mitsuba()
            self.mi, self.dr = mi, dr
        if self.settings["threads"]:
            dr.set_thread_count(self.settings["threads"])
        with setup("mesh_build_s"):
            vertices, faces, _ = gpu_mesh(self.n)
        with setup("scene_build_s"):  # the mesh's buffers, then the scene (its BVH)
            mesh = mi.Mesh("sierpinski", vertex_count=len(vertices), face_count=len(faces),
                           has_vertex_normals=False, has_vertex_texcoords=False)
            params = mi.traverse(mesh)
            params["vertex_positions"] = mi.Float(vertices.ravel())
            params["faces"] = mi.UInt(faces.astype(np.uint32).ravel())
            params.update()
            self.mitsuba_scene = mi.load_dict({"type": "scene", "mesh": mesh})
            dr.eval()
        # Kernel history on for good: the JIT's flags are part of a kernel's cache key, so turning it on
        # for the timed casts only would compile their kernel again in the first frame's span.
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        with setup("jit_s"):  # trace and compile (or load) the kernels, a whole frame of this camera's rays
            self.trace(scene, Timer())
        self.triangles = len(faces)
        self.scene_bytes = int(vertices.nbytes + faces.nbytes)

    def rays(self, scene: Scene):
        cam = scene.camera
        directions = np.ascontiguousarray(cam.directions().reshape(-1, 3).T, dtype=np.float32)
        eye = np.ascontiguousarray(np.broadcast_to(np.asarray(cam.eye, np.float32)[:, None], directions.shape))
        return self.mi.Ray3f(self.mi.Point3f(eye), self.mi.Vector3f(directions))

    def cast(self, ray):
        si = self.mitsuba_scene.ray_intersect(ray, self.mi.RayFlags.All, True)
        found = si.t, si.n, si.is_valid()
        self.dr.eval(*found)
        return found

    def trace(self, scene: Scene, span: Timer) -> tuple:
        """Depth, normal and status of ``scene``'s camera rays, each part timed into ``span``."""
        with span("rays_s"):
            ray = self.rays(scene)
        with span("cast_s"):
            t, n, valid = self.cast(ray)
        with span("convert_s"):  # to numpy: Dr.Jit runs its own (compiled) copy kernels here
            hit = np.asarray(valid)
            depth = np.where(hit, np.asarray(t), np.inf)
            normal = np.where(hit[:, None], np.asarray(n).T, np.float32(0))
            status = np.where(hit, HIT, MISS)
        return depth, normal, status

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        dr = self.dr
        dr.kernel_history()  # empties the history: what follows is this frame's
        span = Timer()
        depth, normal, status = self.trace(scene, span)
        kernels = [k for k in dr.kernel_history() if "cache_hit" in k]
        jit = {"kernels": len(kernels), "compiled": sum(not k["cache_hit"] for k in kernels),
               "compile_ms": float(sum(k.get("backend_time", 0.0) for k in kernels))}
        stats = cost(setup.parts, span.parts, triangles=self.triangles, rays=len(status), scene_bytes=self.scene_bytes,
                     threads=int(dr.thread_count()), variant=VARIANT, jit=jit,
                     mitsuba_version=self.mi.__version__, drjit_version=dr.__version__,
                     normal="si.n (the geometric normal, from the winding)")
        return to_frame(self.NAME, scene, depth, normal, status, stats=stats)

    def _release(self) -> None:
        self.mitsuba_scene = None


def open(n: int, effects=None, **settings) -> MitsubaRenderer:  # noqa: A001 (renderers.open's per-method hook)
    """A kept ``peer-mitsuba`` renderer of level ``n`` (bare scene only)."""
    return MitsubaRenderer(n, effects, check_settings(**settings))


def render(scene: Scene, **settings) -> Frame:
    """Ray cast ``scene`` with Mitsuba 3 once (setup and JIT included) and return its Frame ("peer-mitsuba")."""
    return render_once(open, scene, check_settings(**settings))
