"""Effects of the lit scene held against trace's, the reference: shadow masks, penumbrae, AO, images. Every
function reads Frames (their ``maps``) and returns numbers; none renders. The tolerances are named in
``compare.tolerances``.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage.segmentation import find_boundaries

from scenes.status import HIT, UNRESOLVED

from . import tolerances as tol
from .stats import correlation


def _map(frame, name: str) -> np.ndarray:
    if name not in frame.maps:
        raise ValueError(f"{frame.method}'s frame has no {name!r} map: render it with that effect on "
                         f"(it has {sorted(frame.maps) or 'none'})")
    return np.asarray(frame.maps[name])


def same_surface(frame, reference) -> np.ndarray:
    """Pixels where both frames hit the same surface: both HIT, on the same side of ground/tetrahedron,
    depths within ``SAME_SURFACE_REL``."""
    both = (frame.status == HIT) & (reference.status == HIT)
    ground = _map(frame, "ground") == _map(reference, "ground")
    with np.errstate(invalid="ignore"):
        close = np.abs(frame.depth.astype(np.float64) - reference.depth) <= tol.SAME_SURFACE_REL * reference.depth
    return both & ground & close


def shadow_agreement(frame, reference, edge_px: float | None = None) -> dict:
    """``frame``'s shadow mask against the reference's on the pixels both see the same surface.

    A mismatch is explained when the reference's shadow boundary lies within
    ``edge_px`` pixels (default: ``SHADOW_EDGE_PX`` of the frame's method);
    the rest are unexplained. Returns counts, fractions and the ``mismatch``
    and ``unexplained`` masks.
    """
    radius = tol.SHADOW_EDGE_PX.get(frame.method, 1.5) if edge_px is None else float(edge_px)
    judged = same_surface(frame, reference)
    mine, theirs = _map(frame, "shadow").astype(bool), _map(reference, "shadow").astype(bool)
    mismatch = judged & (mine != theirs)
    boundary = find_boundaries(np.where(reference.status == HIT, theirs, False), mode="thick")
    r = int(np.ceil(radius))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    near = ndimage.binary_dilation(boundary, structure=(xx**2 + yy**2) <= radius**2)
    unexplained = mismatch & ~near
    count = max(int(judged.sum()), 1)
    return {
        "judged": int(judged.sum()), "mismatch": int(mismatch.sum()), "mismatch_fraction": float(mismatch.sum() / count),
        "explained": int((mismatch & near).sum()), "unexplained": int(unexplained.sum()),
        "unexplained_fraction": float(unexplained.sum() / count), "edge_px": radius,
        "shadowed_fraction_reference": float(theirs[judged].mean()) if judged.any() else 0.0,
        "masks": {"mismatch": mismatch, "unexplained": unexplained},
    }


def shadow_passes(agreement: dict) -> bool:
    """The shadow rule: judged pixels exist and at most ``SHADOW_UNEXPLAINED_FRACTION`` are unexplained."""
    return agreement["judged"] > 0 and agreement["unexplained_fraction"] <= tol.SHADOW_UNEXPLAINED_FRACTION


def _agreement(mine: np.ndarray, theirs: np.ndarray) -> dict:
    diff = mine - theirs
    c = correlation(mine, theirs) if len(mine) > 2 and np.ptp(mine) > 0 and np.ptp(theirs) > 0 else \
        {"pearson": float("nan"), "spearman": float("nan")}
    return {"pixels": len(mine), "mean_abs_error": float(np.mean(np.abs(diff))) if len(diff) else float("nan"),
            "rms_error": float(np.sqrt(np.mean(diff**2))) if len(diff) else float("nan"),
            "bias": float(np.mean(diff)) if len(diff) else float("nan"), **c}


def penumbra_error(frame, reference) -> dict:
    """``frame``'s light visibility (one shadow march's penumbra) against the reference's N-ray area light.

    Over the pixels both see the same surface; ``in_penumbra`` repeats the
    numbers where the reference is strictly between lit and dark.
    """
    judged = same_surface(frame, reference)
    mine = _map(frame, "visibility").astype(np.float64)[judged]
    theirs = _map(reference, "visibility").astype(np.float64)[judged]
    soft = (theirs > 0.0) & (theirs < 1.0)
    return {**_agreement(mine, theirs), "in_penumbra": _agreement(mine[soft], theirs[soft])}


def ao_error(frame, reference) -> dict:
    """``frame``'s ambient occlusion against the reference's hemisphere rays, where both see the same surface."""
    judged = same_surface(frame, reference)
    return _agreement(_map(frame, "ao").astype(np.float64)[judged], _map(reference, "ao").astype(np.float64)[judged])


def image_error(frame, reference) -> dict:
    """Colour difference (0..255 per channel) where both see the same surface, and its share above 8 levels."""
    judged = same_surface(frame, reference)
    diff = np.abs(frame.color.astype(np.int16) - reference.color.astype(np.int16)).max(axis=-1)[judged]
    return {"pixels": int(judged.sum()), "mean_abs": float(diff.mean()) if len(diff) else float("nan"),
            "p99": float(np.percentile(diff, 99)) if len(diff) else float("nan"),
            "above_8_fraction": float((diff > 8).mean()) if len(diff) else float("nan")}


def whole_image_error(frame, reference) -> dict:
    """Colour difference (0..255 per channel) over every pixel neither frame left unresolved: depth of field's
    measure, whose blur crosses silhouettes (a pixel whose pinhole ray misses may show the object)."""
    judged = (frame.status != UNRESOLVED) & (reference.status != UNRESOLVED)
    diff = np.abs(frame.color.astype(np.int16) - reference.color.astype(np.int16)).max(axis=-1)[judged]
    return {"pixels": int(judged.sum()), "mean_abs": float(diff.mean()) if len(diff) else float("nan"),
            "p99": float(np.percentile(diff, 99)) if len(diff) else float("nan"),
            "above_8_fraction": float((diff > 8).mean()) if len(diff) else float("nan")}


def image_passes(error: dict, mean_abs: float, above_8: float) -> bool:
    """An image error (``image_error`` or ``whole_image_error``) within its tolerances: judged pixels exist, the mean
    at most ``mean_abs`` of 255 and at most ``above_8`` of them off by more than 8."""
    return error["pixels"] > 0 and error["mean_abs"] <= mean_abs and error["above_8_fraction"] <= above_8
