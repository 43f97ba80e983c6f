"""A renderer you keep (:class:`Renderer`): a level's setup is paid once, then each frame pays for its own work
only; every frame's stats say what that call cost. A method that keeps nothing yet is served by
:class:`OneShot`.
"""
from __future__ import annotations

import time

from scenes import Camera, Scene


class Renderer:
    """One method, one level, one set of effects, kept between frames.

    Subclasses implement :meth:`_render` (draw one camera with what is held,
    building it first if it is not) and, where they hold anything, :meth:`_release`.

    Like Open3D's ``RaycastingScene`` or pyrender's ``OffscreenRenderer``, it holds what it built for
    one level and one set of effects (a mesh, an Embree scene, GL buffers and compiled programs) and draws any
    camera with it::

        with renderers.open("trace", n=10) as kept:
            for camera in path:
                frame = kept.render(camera)

    Every frame's stats say what that call cost: ``setup_ran`` (whether the call built anything), ``setup_s``
    and ``setup_parts`` (what it built, 0 when the level was held), ``render_s`` (the one timed span,
    ``renderers.frame.SPAN``) and ``call_s``, the whole call as a user times it, which the span sits inside.

    Parameters
    ----------
    method : str
        The registry's name of the method.
    n : int
        The level.
    effects : scenes.effects.Effects, optional
        The lit scene's effects; None for the bare scene.
    settings : dict
        The method's checked settings (``registry.check_settings``).
    """

    def __init__(self, method: str, n: int, effects, settings: dict):
        self.method, self.n, self.effects, self.settings = method, n, effects, dict(settings)
        self.closed = False

    def scene(self, camera: Camera) -> Scene:
        """The scene this renderer draws from ``camera``."""
        if not isinstance(camera, Camera):
            raise ValueError(f"camera must be a scenes.Camera, got {type(camera).__name__}")
        return Scene(self.n, camera, self.effects)

    def render(self, camera: Camera):
        """Draw ``camera`` and return its Frame; ``stats["call_s"]`` is this whole call."""
        if self.closed:
            raise ValueError(f"this {self.method} renderer is closed: open another with renderers.open")
        start = time.perf_counter()
        frame = self._render(self.scene(camera))
        frame.stats["call_s"] = time.perf_counter() - start
        frame.stats.setdefault("setup_ran", bool(frame.stats.get("setup_parts")))
        return frame

    def _render(self, scene: Scene):
        raise NotImplementedError

    def _release(self) -> None:
        """Free what the renderer holds (nothing, by default)."""

    def close(self) -> None:
        """Free what this renderer built; it draws nothing after this."""
        if not self.closed:
            self.closed = True
            self._release()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class OneShot(Renderer):
    """A method with nothing kept: each frame is its module's one-shot ``render``, setup included.

    It builds everything on every frame and says so (``setup_ran`` True each time), so the camera path
    measures it alike.
    """

    def __init__(self, method: str, n: int, effects, settings: dict, module):
        super().__init__(method, n, effects, settings)
        self.module = module

    def _render(self, scene: Scene):
        frame = self.module.render(scene, **self.settings)
        frame.stats["setup_ran"] = True
        return frame
