"""A trace renderer you keep (:class:`TraceRenderer`): the level's Embree scene built once, at its first frame,
then cast by every camera.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..frame import Timer
from ..kept import Renderer
from ..meshes import gpu_mesh
from .. import native
from . import bare, embree, kernel, lit
from .common import check_scene


@dataclass
class Level:
    """What a trace renderer builds once for its level and effects.

    ``kernel`` is the compiled kernel on ``embree_scene`` (an ``embree.Scene``),
    or None where it cannot run (``route`` then says why, and embreex casts
    instead, on a scene embreex built).
    ``first_ground`` is the first face of the ground (the lit scene), else None.
    ``scene_memory``: the bytes the scene holds by part (see :func:`scene_memory`),
    ``memory_source`` where the Embree figures come from.
    """

    embree_scene: object
    kernel: kernel.Kernel | None
    route: str
    triangles: int
    scene_bytes: int
    bvh_bytes_rss: int
    first_ground: int | None
    setup_parts: dict
    n: int = 0
    scene_memory: dict | None = None
    memory_source: str = ""


def build_level(n: int, effects, cast: str) -> Level:
    """The Embree scene of level ``n`` (with ``effects``' tiles and ground), BVH built, and its kernel.

    ``setup_parts``: ``mesh_build_s`` (0.0 where this process already held the
    level's arrays, ``meshes.gpu_mesh``), ``tile_copy_s`` (lit), Embree's
    ``embree_copy_s`` and ``bvh_build_s``, and ``kernel_load_s`` (compiling or
    loading and checking the kernel; 0.0 once the process holds it). The
    kernel is loaded first: where it casts, the scene is built through
    Embree's C API (``embree.build``'s direct path), its memory monitor
    counting what Embree allocates; where embreex casts (asked for, or no
    kernel), embreex builds the scene it casts into, uncounted.
    """
    setup = Timer()
    vertices, faces, setup.parts["mesh_build_s"] = gpu_mesh(n)
    first_ground = None
    if effects is not None:
        with setup("tile_copy_s"):
            vertices, faces, first_ground = lit.lit_mesh(vertices, faces, effects.copies)
    _, problem, setup.parts["kernel_load_s"] = kernel.load()
    if cast != "embreex" and problem is None:
        (monitor, why_not), copy_path = kernel.memory_monitor(), "direct"
    else:  # embreex casts, so embreex builds: our own scene would need a twin (embree.Scene.run)
        monitor, copy_path = None, "embreex"
        why_not = problem or "embreex built the scene it casts into (cast=embreex): it gives no handle on its device"
    embree_scene, build_parts, memory = embree.build(vertices, faces, copy_path=copy_path, monitor=monitor)
    setup.parts.update(build_parts)
    caster, route = _kernel_on(embree_scene, cast)
    parts, source = scene_memory(vertices, faces, memory, why_not)
    return Level(embree_scene, caster, route, len(faces), vertices.nbytes + faces.nbytes, int(memory["rss_bytes"]),
                 first_ground, setup.parts, n, parts, source)


def scene_memory(vertices, faces, memory: dict, why_not: str | None) -> tuple[dict, str]:
    """The bytes a trace scene holds by part, and where its Embree figures come from.

    The host arrays handed to Embree (numpy's ``nbytes``), then what Embree
    told the kernel's memory monitor on the scene's device (``embree.build``):
    its geometry buffers and its BVH. Where no monitor could be attached, the
    resident memory the build added stands for both, named as such.
    """
    parts = {"vertex array (host, handed to Embree)": int(vertices.nbytes),
             "index array (host, handed to Embree)": int(faces.nbytes)}
    if "bvh_bytes" in memory:
        parts.update({"Embree geometry buffers": memory["geometry_bytes"], "Embree BVH": memory["bvh_bytes"]})
        return parts, ("Embree's memory monitor (csrc/kernel.c sk_memory_monitor, attached with "
                       "rtcSetDeviceMemoryMonitorFunction to the device made for the scene through Embree's C API)")
    parts["Embree geometry and BVH (resident memory the build added)"] = int(memory["rss_bytes"])
    why_not = why_not or "no scene of our own through Embree's C API here"
    return parts, f"resident memory the build added: no memory monitor ({why_not})"


def _kernel_on(embree_scene, cast: str):
    """(kernel or None, the route in words); the kernel is already loaded (or refused) by :func:`build_level`."""
    if cast == "embreex":
        return None, "embreex (asked for)"
    _, problem, _ = kernel.loaded()
    if problem is None:
        try:
            return kernel.Kernel(embree_scene), "compiled"
        except native.Unavailable as error:
            problem = str(error)
    return None, f"embreex (fallback: {problem})"


class TraceRenderer(Renderer):
    """trace kept for one level and set of effects (``renderers.open("trace", n, effects)``).

    At the first :meth:`~renderers.kept.Renderer.render` it builds what :class:`Level` holds: the level's mesh
    (the lit scene: copied onto its tiles, plus the ground) in one Embree scene with its BVH, and the compiled
    kernel on it. That frame reports the build in ``setup_parts`` (``setup_ran`` True); every later frame
    casts into what is held (``setup_ran`` False, ``setup_s`` 0). ``close()`` drops the Embree scene (released
    with its last reference).
    """

    def __init__(self, n: int, effects, settings: dict):
        super().__init__("trace", n, effects, settings)
        self.level: Level | None = None

    def _render(self, scene):
        check_scene(scene, **self.settings)  # before anything is built
        setup_parts = {}
        if self.level is None:
            self.level = build_level(self.n, self.effects, self.settings["cast"])
            setup_parts = self.level.setup_parts
        draw = bare.draw if self.effects is None else lit.draw
        frame = draw(self.level, scene, setup_parts, **self.settings)
        frame.stats["setup_ran"] = bool(setup_parts)
        return frame

    def _release(self) -> None:
        self.level = None
