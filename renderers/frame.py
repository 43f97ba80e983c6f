"""The one thing every renderer returns."""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import numpy as np

from scenes.status import HIT, MISS, UNRESOLVED  # noqa: F401  (re-exported for renderers)


@dataclass
class Frame:
    """One rendered image and what it cost.

    Attributes
    ----------
    method : str
        A name from ``renderers.METHODS`` ("raster", "trace", "march",
        "exact", or a peer such as "peer-trimesh"), or your own.
    color : (H, W, 3) uint8
        Lambert-shaded image (``scenes.shade`` of ``normal`` and ``status``).
    depth : (H, W) float32
        Distance along the unit ray from the eye to the first surface point;
        +inf where nothing is hit.
    normal : (H, W, 3) float32
        Unit world-space outward normal of the face hit; 0 where nothing is hit.
    status : (H, W) uint8
        MISS (0), HIT (1) or UNRESOLVED (2: the marcher ran out of steps or
        precision before it could decide).
    steps : (H, W) int32 or None
        Marching steps per pixel (march only).
    coverage : (H, W) float32 or None
        Fraction of a pixel's samples that hit (supersampled raster only;
        otherwise the hit mask is the coverage).
    maps : dict
        Effect arrays of a lit scene (``Scene.effects``), each (H, W):
        ``shadow`` (bool, True where a hit point does not see the first light;
        hard shadows), ``visibility`` (float32, the fraction of the first light
        a hit point sees; soft shadows), ``ao`` (float32, 1 unoccluded),
        ``glow`` (float32, march), ``ground`` (bool, the hit is on the ground).
    stats : dict
        ``setup_s`` and ``setup_parts``, ``render_s`` (the one timed span,
        :data:`SPAN`) and ``render_parts``, ``readback_s``, ``total_s``
        (seconds), ``triangles``, ``rays``, ``de_evals``, ``scene_bytes`` and
        renderer-specific settings (see :func:`cost`).
    """

    method: str
    color: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    status: np.ndarray
    steps: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    coverage: np.ndarray | None = None
    maps: dict = field(default_factory=dict)

    def __post_init__(self):
        h, w = self.status.shape
        expect = {"color": (h, w, 3), "depth": (h, w), "normal": (h, w, 3)}
        for name, shape in expect.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")
        if self.steps is not None and self.steps.shape != (h, w):
            raise ValueError(f"steps has shape {self.steps.shape}, expected {(h, w)}")
        for name, array in self.maps.items():
            if name not in MAP_NAMES or np.shape(array) != (h, w):
                raise ValueError(f"map {name!r} has shape {np.shape(array)}: maps are {MAP_NAMES}, each {(h, w)}")

    @property
    def hit(self) -> np.ndarray:
        return self.status == HIT

    def arrays(self) -> dict:
        """The arrays written to ``<method>.npz``."""
        out = {"depth": self.depth, "normal": self.normal, "status": self.status}
        if self.steps is not None:
            out["steps"] = self.steps
        return {**out, **self.maps}


# The effect arrays a Frame may carry (see Frame.maps).
MAP_NAMES = ("shadow", "visibility", "ao", "glow", "ground")

# What ``render_s`` times, the same for every method and peer.
SPAN = ("camera parameters to host-side depth, normal and status arrays: ray generation, "
        "draw / cast / march, readback and conversion, each recorded in render_parts")


class Timer:
    """Seconds by named part: ``with timer("cast_s"): ...`` adds to ``timer.parts["cast_s"]``."""

    def __init__(self):
        self.parts = {}

    @contextlib.contextmanager
    def __call__(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.parts[name] = self.parts.get(name, 0.0) + time.perf_counter() - start


def cost(setup_parts: dict, render_parts: dict, *, triangles: int = 0, rays: int = 0,
         de_evals: int = 0, scene_bytes: int = 0, **extra) -> dict:
    """The stats every renderer reports, summed one way for all.

    ``render_s`` is the one timed span (:data:`SPAN`): the sum of
    ``render_parts`` (``rays_s``, ``draw_s`` / ``cast_s`` / ``march_s``,
    ``readback_s``, ``convert_s``, whichever the method has). ``readback_s``
    repeats that part; ``total_s`` is setup plus the span.
    """
    setup_s = float(sum(setup_parts.values()))
    render_s = float(sum(render_parts.values()))
    return {
        "setup_s": setup_s,
        "setup_parts": {k: float(v) for k, v in setup_parts.items()},
        "render_s": render_s,
        "render_parts": {k: float(v) for k, v in render_parts.items()},
        "readback_s": float(render_parts.get("readback_s", 0.0)),
        "total_s": setup_s + render_s,
        "span": SPAN,
        "triangles": int(triangles),
        "rays": int(rays),
        "de_evals": int(de_evals),
        "scene_bytes": int(scene_bytes),
        **extra,
    }
