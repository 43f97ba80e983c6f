"""Peers: what a user would pick instead of our renderers, on the same scene. Each is a module like ours
(``SETTINGS``, ``check_settings``, ``render(scene, **settings) -> Frame``; settings shared with ours, the
marchers' ``eps`` and ``max_steps``, are ours with the peer's own range), reachable through
``renderers.render("peer-...", scene)``, with our conventions (depth = distance along the unit camera ray,
+inf on a miss; status 0/1/2) and stats from :func:`renderers.frame.cost`, so the sweep, ``check`` and the
report treat ours and theirs alike; :func:`available` says which can run here and, for the rest, why.
"""
from __future__ import annotations

import importlib
import importlib.util

import numpy as np

from scenes import Scene, shade

from ..frame import Frame, Timer
from ..kept import Renderer

PYRENDER_HINT = "pip install 'sierpinski-compare[peers]' (or: pip install pyrender)"
TRIMESH_HINT = "pip install trimesh"
# The stronger peers' packages, each also in the ``peers`` extra.
PACKAGES = {"peer-open3d": ("open3d", "open3d-cpu"), "peer-mitsuba": ("mitsuba", "mitsuba"),
            "peer-numba-march": ("numba", "numba"), "peer-vtk": ("vtkmodules", "vtk")}


def install_hint(method: str) -> str:
    """What to install for ``method``'s package."""
    return f"pip install 'sierpinski-compare[peers]' (or: pip install {PACKAGES[method][1]})"


def require_package(method: str):
    """Import ``method``'s package, or raise PeerUnavailable saying what to install."""
    module = PACKAGES[method][0]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise PeerUnavailable(f"{method} needs {PACKAGES[method][1]} ({exc}): {install_hint(method)}") from None


class PeerUnavailable(RuntimeError):
    """A peer's optional package is missing or cannot start here; the message says what to install."""


def require_scene(scene) -> Scene:
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a scenes.Scene (e.g. Scene(5, Camera(...))), got {type(scene).__name__}")
    return scene


def camera_rays(scene: Scene):
    """The eye (float64) and the (W*H, 3) unit camera directions."""
    cam = scene.camera
    return np.asarray(cam.eye, dtype=np.float64), cam.directions().reshape(-1, 3)


def to_frame(method, scene, depth, normal, status, steps=None, stats=None) -> Frame:
    """Flat per-ray arrays reshaped into a Frame of the scene's image size."""
    shape = (scene.camera.height, scene.camera.width)
    depth = np.ascontiguousarray(depth.reshape(shape), dtype=np.float32)
    normal = np.ascontiguousarray(normal.reshape(shape + (3,)), dtype=np.float32)
    status = np.ascontiguousarray(status.reshape(shape), dtype=np.uint8)
    if steps is not None:
        steps = np.ascontiguousarray(steps.reshape(shape), dtype=np.int32)
    return Frame(method=method, color=shade(normal, status), depth=depth, normal=normal,
                 status=status, steps=steps, stats=stats or {})


def available() -> dict:
    """``{method: None or reason}``: None where the peer can run, else why not and what to install."""
    out = {}
    out["peer-trimesh"] = None if importlib.util.find_spec("trimesh") else f"trimesh is not installed; {TRIMESH_HINT}"
    missing = [name for name in ("pyrender", "OpenGL", "trimesh") if importlib.util.find_spec(name) is None]
    out["peer-pyrender"] = f"{', '.join(missing)} not installed; {PYRENDER_HINT}" if missing else None
    out["peer-numpy-march"] = None  # numpy only
    out["peer-glsl-march"] = None  # GLSL on our own context: renderers.gl says when there is none
    for method, (module, _) in PACKAGES.items():
        found = importlib.util.find_spec(module) is not None
        out[method] = None if found else f"{PACKAGES[method][1]} is not installed; {install_hint(method)}"
    return out


class KeptPeer(Renderer):
    """A peer kept for one level: :meth:`build` makes what its library keeps, once; :meth:`draw` casts a camera.

    The first frame times :meth:`build` into its ``setup_parts`` (``setup_ran``
    True); later frames build nothing. Subclasses set :attr:`NAME` and
    implement :meth:`build` and :meth:`draw`, and :meth:`_release` where
    they hold something to free.

    Like ours through ``renderers.open``, a kept peer builds what its library keeps once per level and draws
    each camera with it; each states its threads in its stats.
    """

    def __init__(self, n: int, effects, settings: dict):
        if effects is not None:
            raise ValueError(f"{self.NAME} draws the bare scene only: pass effects=None, or use raster, trace or march")
        super().__init__(self.NAME, n, effects, settings)
        self.built = False

    def _render(self, scene: Scene) -> Frame:
        setup = Timer()
        if not self.built:
            self.build(scene, setup)
            self.built = True
        frame = self.draw(scene, setup)
        frame.stats["setup_ran"] = bool(setup.parts)
        return frame

    def build(self, scene: Scene, setup: Timer) -> None:
        raise NotImplementedError

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        """The frame of ``scene``'s camera; ``setup.parts`` (this frame's setup) go into its stats."""
        raise NotImplementedError


def render_once(opener, scene, settings: dict) -> Frame:
    """A kept peer's one-shot render: open for the scene's level, draw its camera, close."""
    with opener(require_scene(scene).n, scene.effects, **settings) as kept:
        return kept.render(scene.camera)
