"""peer-open3d: Open3D's ``RaycastingScene`` (open3d-cpu; Embree inside), kept for a level
(:class:`Open3DRenderer`): what a Python user picks to ray cast a mesh.
"""
from __future__ import annotations

import os

import numpy as np

from scenes import Scene

from ..frame import HIT, MISS, Frame, Timer, cost
from ..meshes import gpu_mesh
from ..settings import Setting, validate
from . import KeptPeer, render_once, require_package, to_frame

SETTINGS = (Setting("threads", int, None, "threads cast_rays uses", low=1, high=256, none=True,
                    default_text="all cores", cli=False),)


def check_settings(**settings) -> dict:
    """The settings of :func:`render` and :func:`open`, validated against :data:`SETTINGS`."""
    return validate(SETTINGS, settings, "peer-open3d")


class Open3DRenderer(KeptPeer):
    """The level's ``RaycastingScene``, built at the first frame and cast for every camera.

    The level's triangles are added once (``add_triangles``) and the scene builds its BVH at the first cast,
    so a kept renderer pays both in its first frame's setup and each later frame only casts. ``cast_rays``
    takes (N, 6) float32 rays (origin, direction) and returns ``t_hit`` (the distance in units of the
    direction's length: ours are unit, so it is the ray distance), ``primitive_ids`` and ``primitive_normals``
    (the hit triangle's normal from its winding: the mesh is outward-wound, so these are our outward normals).
    """

    NAME = "peer-open3d"

    def build(self, scene: Scene, setup: Timer) -> None:
        with setup("import_s"):  # the library's import (once a process; ~0 after)
            o3d = require_package(self.NAME)
            self.o3d = o3d
        with setup("mesh_build_s"):
            vertices, faces, _ = gpu_mesh(self.n)
        with setup("add_triangles_s"):
            self.casting = o3d.t.geometry.RaycastingScene()
            self.casting.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(faces.astype(np.uint32)))
        with setup("bvh_build_s"):  # the scene commits (builds its BVH) at the first cast: one ray forces it
            self.casting.cast_rays(o3d.core.Tensor(np.array([[0, 0, 9, 0, 0, -1]], dtype=np.float32)))
        self.triangles = len(faces)
        self.scene_bytes = int(vertices.nbytes + faces.nbytes)

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        cam = scene.camera
        threads = self.settings["threads"] or os.cpu_count()
        span = Timer()
        with span("rays_s"):
            directions = cam.directions().reshape(-1, 3)
            rays = np.empty((len(directions), 6), dtype=np.float32)
            rays[:, :3] = cam.eye
            rays[:, 3:] = directions
        with span("cast_s"):
            found = self.casting.cast_rays(self.o3d.core.Tensor(rays), nthreads=threads)
        with span("convert_s"):
            t = found["t_hit"].numpy()
            hit = np.isfinite(t)
            normal = np.where(hit[:, None], found["primitive_normals"].numpy(), np.float32(0))
            status = np.where(hit, HIT, MISS)
        stats = cost(setup.parts, span.parts, triangles=self.triangles, rays=len(rays), scene_bytes=self.scene_bytes,
                     threads=threads, open3d_version=self.o3d.__version__,
                     normal="primitive_normals (the hit triangle's winding normal, float32)")
        return to_frame(self.NAME, scene, t, normal, status, stats=stats)


def open(n: int, effects=None, **settings) -> Open3DRenderer:  # noqa: A001 (renderers.open's per-method hook)
    """A kept ``peer-open3d`` renderer of level ``n`` (bare scene only)."""
    return Open3DRenderer(n, effects, check_settings(**settings))


def render(scene: Scene, **settings) -> Frame:
    """Ray cast ``scene`` with Open3D once (setup included) and return its Frame ("peer-open3d")."""
    return render_once(open, scene, check_settings(**settings))
