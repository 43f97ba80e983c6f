"""The one thing every renderer returns."""
from __future__ import annotations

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
    stats : dict
        ``setup_s``, ``render_s``, ``readback_s``, ``total_s`` (seconds),
        ``setup_parts`` (seconds by part), ``triangles``, ``rays``,
        ``de_evals``, ``scene_bytes`` and renderer-specific settings.
    """

    method: str
    color: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    status: np.ndarray
    steps: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    coverage: np.ndarray | None = None

    def __post_init__(self):
        h, w = self.status.shape
        expect = {"color": (h, w, 3), "depth": (h, w), "normal": (h, w, 3)}
        for name, shape in expect.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")
        if self.steps is not None and self.steps.shape != (h, w):
            raise ValueError(f"steps has shape {self.steps.shape}, expected {(h, w)}")

    @property
    def hit(self) -> np.ndarray:
        return self.status == HIT

    def arrays(self) -> dict:
        """The arrays written to ``<method>.npz``."""
        out = {"depth": self.depth, "normal": self.normal, "status": self.status}
        if self.steps is not None:
            out["steps"] = self.steps
        return out


def cost(setup_parts: dict, render_s: float, readback_s: float, *, triangles: int = 0, rays: int = 0,
         de_evals: int = 0, scene_bytes: int = 0, **extra) -> dict:
    """The stats every renderer reports, with setup and total summed one way for all."""
    setup_s = float(sum(setup_parts.values()))
    return {
        "setup_s": setup_s,
        "setup_parts": dict(setup_parts),
        "render_s": float(render_s),
        "readback_s": float(readback_s),
        "total_s": setup_s + render_s + readback_s,
        "triangles": int(triangles),
        "rays": int(rays),
        "de_evals": int(de_evals),
        "scene_bytes": int(scene_bytes),
        **extra,
    }
