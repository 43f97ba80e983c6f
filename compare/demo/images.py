"""Pictures the page shows: PNG bytes, the march step heatmap, the status difference map."""
from __future__ import annotations

import io
import math

import numpy as np

from .. import maps

# Pixels the sampled reference never traced: neither agreement nor
# disagreement is known there, so they are drawn apart from every status colour.
UNTRACED_RGB = (18, 18, 22)
STEPS_COLORMAP = "inferno"


def png_bytes(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes.

    Compression level 3: the page's images are a few hundred kB at most and
    the higher levels cost more time than they save in transfer on localhost.
    """
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8)).save(buffer, format="PNG", compress_level=3)
    return buffer.getvalue()


def steps_heatmap(steps: np.ndarray, max_steps: int) -> np.ndarray:
    """March steps per pixel as an (H, W, 3) uint8 heatmap on a fixed log scale.

    Black is 0 steps (the ray missed the bounding sphere), the top of the
    colormap is ``max_steps`` (the ray ran out of steps). The scale is fixed
    by the setting, not the image's own maximum, so two views compare by eye.
    """
    import matplotlib

    steps = np.asarray(steps, dtype=np.float64)
    top = math.log1p(max(int(max_steps), 1))
    t = np.clip(np.log1p(np.clip(steps, 0, None)) / top, 0.0, 1.0)
    rgb = (matplotlib.colormaps[STEPS_COLORMAP](t)[..., :3] * 255).round().astype(np.uint8)
    rgb[steps <= 0] = 0
    return rgb


def status_difference(frame, reference, traced=None) -> np.ndarray:
    """The status difference map of ``frame`` against ``reference`` (``compare.maps.diff_maps``).

    Grey agree-hit, black agree-miss, red frame-only hit, blue
    reference-only hit, magenta unresolved; with a sampled reference
    (``traced`` given), pixels it never traced are dark.
    """
    picture = maps.diff_maps(frame, reference)["status"]
    if traced is not None:
        picture[~traced] = UNTRACED_RGB
    return picture
