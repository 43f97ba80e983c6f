"""Numbers that say whether two renders draw the same thing. The array functions (:func:`status_mismatch`,
:func:`depth_error`, :func:`normal_error`, :func:`image_similarity`) take plain numpy arrays and return a dict
of Python scalars plus, under keys ending in ``map``, per-pixel arrays. Frames against a reference are scored
by :mod:`compare.score`, which builds on them; pictures of the maps are in :mod:`compare.maps`, JSON and
tables in :mod:`compare.io`.
"""
from __future__ import annotations

import flip_evaluator
import numpy as np
from scipy import ndimage
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from scenes.status import HIT, MISS, UNRESOLVED

from .arrays import image_array, mask_array, same_shape, status_array, summary_stats

# Conventions of every function here: the second image is the *reference* (relative errors divide by it,
# FLIP treats it as the ground truth, "test-only" / "reference-only" name the two); a statistic over zero
# pixels is nan (there is nothing to report), never 0 (which would read as "perfect"); inf is a real answer
# (PSNR of identical images), which compare.io.jsonable writes for JSON.

__all__ = ["status_counts", "status_mismatch", "feature_edges", "depth_statistics", "depth_error", "normal_error",
           "image_similarity"]


def status_counts(a, b) -> dict:
    """How the statuses of ``a`` and ``b`` (the reference) differ, pixel for pixel, in counts.

    Parameters
    ----------
    a, b : array of {0, 1, 2}, same shape
        Statuses; any shape (an image, or the pixels of a sample).

    Returns
    -------
    dict
        ``count`` (pixels whose status differs), ``a_hit_b_miss``,
        ``a_miss_b_hit``, ``unresolved`` (mismatches where either is
        unresolved) and ``pixels``.
    """
    diff = a != b
    return {
        "count": int(diff.sum()),
        "a_hit_b_miss": int(((a == HIT) & (b == MISS)).sum()),
        "a_miss_b_hit": int(((a == MISS) & (b == HIT)).sum()),
        "unresolved": int((diff & ((a == UNRESOLVED) | (b == UNRESOLVED))).sum()),
        "pixels": int(diff.size),
    }


def status_mismatch(a, b, edge_px: int = 1) -> dict:
    """Count pixels whose hit/miss/unresolved status differs.

    Parameters
    ----------
    a, b : (H, W) array of {0, 1, 2}
        Status images (0 miss, 1 hit, 2 unresolved); ``b`` is the reference.
        Booleans work too (True = hit).
    edge_px : int, optional
        How far (in pixels, chessboard distance) a silhouette may move before
        a mismatch counts as *off edge*. 0 makes every mismatch off edge.

    Returns
    -------
    dict
        :func:`status_counts`, ``off_edge``, ``edge_px`` and the boolean
        maps ``map`` (status differs) and ``off_edge_map``. Percentages and
        their interval are :func:`compare.score.score`'s.

    Notes
    -----
    A mismatch at pixel p is *on edge* when each image shows the other's
    status at p somewhere within ``edge_px`` of p: moving a boundary by at
    most ``edge_px`` pixels would remove it. Every such pixel lies within
    ``edge_px`` of a status boundary in both images. The rule is stricter
    than "near any boundary" on purpose: an isolated one-pixel speck is its
    own boundary, so the looser rule would forgive exactly the specks and
    thin missing features we want to catch. A whole-image shift by
    ``edge_px`` pixels leaves ``off_edge == 0``. An unresolved pixel facing a
    resolved one is on edge when the resolved image has both a hit and a
    miss within ``edge_px`` (a silhouette passes there); unresolved pixels
    on open faces or empty background are off edge. ``unresolved`` counts
    them all regardless.
    """
    a = status_array(a, "a")
    b = status_array(b, "b")
    same_shape(a, b, "a and b")
    if int(edge_px) != edge_px or edge_px < 0:
        raise ValueError(f"edge_px must be a non-negative integer, got {edge_px!r}")
    edge_px = int(edge_px)

    diff = a != b
    on_edge = np.zeros_like(diff)
    if edge_px > 0 and diff.any():
        footprint = np.ones((2 * edge_px + 1,) * 2, dtype=bool)
        near_a = {v: ndimage.binary_dilation(a == v, structure=footprint) for v in (MISS, HIT)}
        near_b = {v: ndimage.binary_dilation(b == v, structure=footprint) for v in (MISS, HIT)}
        a_has_b = np.zeros_like(diff)  # a shows b's status nearby
        b_has_a = np.zeros_like(diff)
        for v in (MISS, HIT):
            a_has_b |= near_a[v] & (b == v)
            b_has_a |= near_b[v] & (a == v)
        on_edge = diff & a_has_b & b_has_a
        # "Undecided" is excusable only where the other image's silhouette
        # passes by, i.e. it has both a hit and a miss nearby.
        on_edge |= (a == UNRESOLVED) & diff & near_b[HIT] & near_b[MISS]
        on_edge |= (b == UNRESOLVED) & diff & near_a[HIT] & near_a[MISS]
    off_edge = diff & ~on_edge
    return {**status_counts(a, b), "off_edge": int(off_edge.sum()), "edge_px": edge_px,
            "map": diff, "off_edge_map": off_edge}


def feature_edges(status, depth, normal=None, edge_px: int = 1, depth_jump: float = 0.05, known=None) -> np.ndarray:
    """Pixels within ``edge_px`` of a silhouette, crease or occlusion edge.

    There two techniques may legitimately see different faces (a centre ray
    that grazes an edge can go either way), so depth and normal errors are
    also reported away from them.

    Parameters
    ----------
    status : (H, W) array of {0, 1, 2}
    depth : (H, W) float array
    normal : (H, W, 3) float array, optional
    edge_px : int
        Width of the band, in pixels (chessboard distance).
    depth_jump : float
        Relative depth change between 4-neighbours that counts as an occlusion edge.
    known : (H, W) bool array, optional
        Where the images hold real values (a reference traced at some pixels
        only); a neighbour pair with an unknown pixel is no edge. Default: all.

    Returns
    -------
    (H, W) bool array.
    """
    status = status_array(status, "status")
    depth = image_array(depth, "depth", 2)
    same_shape(status, depth, "status and depth")
    if int(edge_px) != edge_px or edge_px < 0:
        raise ValueError(f"edge_px must be a non-negative integer, got {edge_px!r}")
    known = mask_array(known, status.shape, "known")
    edge = np.zeros(status.shape, dtype=bool)
    finite = np.where(np.isfinite(depth), depth, 0.0)
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        a, b = tuple(a), tuple(b)
        jump = status[a] != status[b]
        scale = np.maximum(np.abs(finite[a]), np.abs(finite[b]))
        with np.errstate(invalid="ignore"):
            jump |= np.abs(finite[a] - finite[b]) > depth_jump * scale
        if normal is not None:
            n = image_array(normal, "normal", 3, 3)
            jump |= np.any(np.abs(n[a] - n[b]) > 1e-3, axis=-1)
        jump &= known[a] & known[b]
        edge[a] |= jump
        edge[b] |= jump
    if edge_px > 0:
        edge = ndimage.binary_dilation(edge, structure=np.ones((2 * int(edge_px) + 1,) * 2, dtype=bool))
    return edge


def depth_statistics(test, reference) -> dict:
    """Absolute and relative depth error of paired depths, where both are finite.

    Parameters
    ----------
    test, reference : (N,) float arrays
        Depths of the same pixels; ``reference``'s divide the relative error.

    Returns
    -------
    dict
        ``count`` (pairs compared) and ``abs_`` / ``rel_`` ``median``,
        ``mean``, ``p99``, ``max`` (``|a - b|`` and ``|a - b| / |b|``; pairs
        with ``b == 0`` are left out of the relative figures); nan when
        nothing was compared.
    """
    # float64: float32 subtraction near depth 5 would blur errors below 1e-6.
    a64, b64 = np.asarray(test, dtype=np.float64), np.asarray(reference, dtype=np.float64)
    valid = np.isfinite(a64) & np.isfinite(b64)
    abs_err = np.abs(a64[valid] - b64[valid])
    nonzero = b64[valid] != 0
    rel_err = abs_err[nonzero] / np.abs(b64[valid][nonzero])
    return {"count": int(valid.sum()), **summary_stats(abs_err, "abs"), **summary_stats(rel_err, "rel")}


def depth_error(a_depth, b_depth, mask=None) -> dict:
    """:func:`depth_statistics` of two depth images, and the map of the absolute error.

    Parameters
    ----------
    a_depth, b_depth : (H, W) float array
        Distances along the ray; +inf (or nan) where nothing was hit.
        ``b_depth`` is the reference.
    mask : (H, W) bool array, optional
        Compare only these pixels (e.g. where both statuses are HIT).

    Returns
    -------
    dict
        :func:`depth_statistics` of the masked pixels, and ``map``: float32
        absolute error, nan where not compared.
    """
    a = image_array(a_depth, "a_depth", 2)
    b = image_array(b_depth, "b_depth", 2)
    same_shape(a, b, "a_depth and b_depth")
    valid = mask_array(mask, a.shape) & np.isfinite(a) & np.isfinite(b)
    err_map = np.full(a.shape, np.nan, dtype=np.float32)
    err_map[valid] = np.abs(a[valid].astype(np.float64) - b[valid].astype(np.float64))
    return {**depth_statistics(a[valid], b[valid]), "map": err_map}


def normal_error(a_normal, b_normal, mask=None) -> dict:
    """Angle between normals, in degrees.

    Parameters
    ----------
    a_normal, b_normal : (H, W, 3) float array
        Normals; need not be unit length. Pixels where either is zero or not
        finite (misses) are left out.
    mask : (H, W) bool array, optional
        Compare only these pixels.

    Returns
    -------
    dict
        ``count``, ``deg_mean``, ``deg_p99``, ``deg_max`` and ``map``
        (float32 degrees, nan where not compared).

    Notes
    -----
    ``atan2(|a x b|, a . b)`` rather than ``acos(a . b)``: acos is flat near
    0 and 180 degrees, so float rounding in the dot product would turn a
    1e-4 degree error into 0 or 0.1 degrees.
    """
    a = image_array(a_normal, "a_normal", 3, 3)
    b = image_array(b_normal, "b_normal", 3, 3)
    same_shape(a, b, "a_normal and b_normal")
    valid = mask_array(mask, a.shape[:2])
    valid &= np.isfinite(a).all(-1) & np.isfinite(b).all(-1)
    valid &= a.any(-1) & b.any(-1)

    a64, b64 = a[valid].astype(np.float64), b[valid].astype(np.float64)
    cross = np.linalg.norm(np.cross(a64, b64), axis=-1)
    dot = np.einsum("ij,ij->i", a64, b64)
    deg = np.degrees(np.arctan2(cross, dot))

    deg_map = np.full(a.shape[:2], np.nan, dtype=np.float32)
    deg_map[valid] = deg
    return {"count": int(valid.sum()), **summary_stats(deg, "deg"), "map": deg_map}


def image_similarity(a_color, b_color, flip: bool = True) -> dict:
    """SSIM, PSNR and FLIP between two 8-bit images.

    Parameters
    ----------
    a_color, b_color : (H, W, 3) uint8 array
        The test and the reference image.
    flip : bool, optional
        Compute FLIP (``flip_evaluator``, a dependency; a few ms per
        megapixel; turn off in tight loops).

    Returns
    -------
    dict
        ``ssim``, ``ssim_win`` (window side used), ``psnr`` (dB; ``inf``
        for identical images), ``flip_mean`` (None when not requested) and,
        when requested, ``flip_map``
        ((H, W) float32 per-pixel FLIP error in [0, 1]).

    Notes
    -----
    SSIM's default 7x7 window does not fit images under 7 pixels on a side,
    so the window shrinks to the largest odd size that fits. A 1-pixel window
    has no variance, so sample covariance is switched off there and SSIM
    reduces to its luminance term.
    """
    a = image_array(a_color, "a_color", 3, 3)
    b = image_array(b_color, "b_color", 3, 3)
    same_shape(a, b, "a_color and b_color")
    for name, x in (("a_color", a), ("b_color", b)):
        if x.dtype != np.uint8:
            raise ValueError(f"{name} must be uint8 in 0..255, got {x.dtype}: for floats in "
                             "[0, 1] pass (x * 255).round().astype(np.uint8)")

    win = min(7, *a.shape[:2])
    win -= 1 - win % 2  # the window must be odd
    ssim = structural_similarity(a, b, data_range=255, channel_axis=-1, win_size=win,
                                 use_sample_covariance=win > 1)
    with np.errstate(divide="ignore"):  # identical images: mse 0 -> inf, as documented
        psnr = peak_signal_noise_ratio(b, a, data_range=255)

    out = {"ssim": float(ssim), "ssim_win": int(win), "psnr": float(psnr), "flip_mean": None}
    if flip:
        err, mean, _ = flip_evaluator.evaluate(b.astype(np.float32) / 255, a.astype(np.float32) / 255,
                                               "LDR", applyMagma=False)
        out["flip_mean"] = float(mean)
        out["flip_map"] = np.asarray(err, dtype=np.float32).reshape(a.shape[:2])
    return out
