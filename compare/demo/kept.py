"""Renderers the demo keeps (``renderers.open``), one per (method, n, effects, settings), least recently used closed
first, so moving the camera over a level the demo holds draws with what that renderer built (mesh, Embree scene,
GL buffers, compiled programs) instead of building it again. Held in the render process only (they own GL objects
of its context).
"""
from __future__ import annotations

import renderers

from .cache import LRUCache

# A level-11 mesh is about 300 MB of arrays (its BVH more on top): two of those, or many small levels.
MAX_KEPT = 4
MAX_KEPT_BYTES = 768 * 2**20


class KeptRenderers:
    """``render(method, scene, settings)`` through the renderer kept for that method, level, effects and settings.

    Parameters
    ----------
    max_entries, max_bytes : int
        The bounds (:data:`MAX_KEPT`, :data:`MAX_KEPT_BYTES`): by count and by what the renderers say they hold
        (``stats["scene_bytes"]`` of their first frame: the mesh arrays; an Embree BVH comes on top). An evicted
        renderer is closed at once.
    opener : callable
        ``opener(method, n, effects, **settings)``: ``renderers.open`` unless a test passes another.
    """

    def __init__(self, max_entries: int = MAX_KEPT, max_bytes: int = MAX_KEPT_BYTES, opener=None):
        self.held = LRUCache(max_entries, max_bytes, on_evict=lambda key, kept: kept.close())
        self.opener = opener or renderers.open
        self.builds = 0  # frames whose renderer ran setup (a new level, or a method that keeps nothing yet)
        self.frames = 0

    @staticmethod
    def key(method: str, scene, settings: dict) -> tuple:
        effects = None if scene.effects is None else scene.effects.describe()
        return (method, scene.n, effects, tuple(sorted(settings.items())))

    def render(self, method: str, scene, settings: dict):
        """The Frame of ``scene`` drawn by the renderer kept under its key (opened, and kept, if none is)."""
        key = self.key(method, scene, settings)
        kept = self.held.get(key)
        if kept is None:
            kept = self.opener(method, scene.n, scene.effects, **settings)
        try:
            frame = kept.render(scene.camera)
        except BaseException:
            self.held.discard(key)  # a renderer that failed is not kept
            kept.close()
            raise
        self.held.put(key, kept, size=int(frame.stats.get("scene_bytes", 0)))
        self.frames += 1
        self.builds += bool(frame.stats.get("setup_ran", True))
        return frame

    def stats(self) -> dict:
        """``{"entries", "bytes", "max_entries", "max_bytes", "builds", "frames"}``."""
        return {**self.held.stats(), "builds": self.builds, "frames": self.frames}

    def close(self) -> None:
        """Close every renderer held."""
        self.held.clear()
