"""Numbers that say whether two renders draw the same thing.

The array functions (:func:`status_mismatch`, :func:`depth_error`,
:func:`normal_error`, :func:`image_similarity`) take plain numpy arrays and
return a dict of Python scalars plus, under keys ending in ``map``, per-pixel
arrays. :func:`compare_frames` runs them all on two Frames and splits the
result into a JSON-ready summary and a dict of maps. Pictures of the maps are
in :mod:`compare.maps`, JSON and tables in :mod:`compare.io`.

Conventions
-----------
* The second image is the *reference*: relative errors divide by it, FLIP
  treats it as the ground truth, "test-only" / "reference-only" name the two.
* A statistic over zero pixels is ``nan`` (there is nothing to report), never 0
  (which would read as "perfect").
* ``inf`` is a real answer (PSNR of identical images); :func:`compare.io.jsonable`
  writes it for JSON.
"""
from __future__ import annotations

import flip_evaluator
import numpy as np
from scipy import ndimage
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from scenes.status import HIT, MISS, UNRESOLVED

from .arrays import frame_fields, image_array, mask_array, same_shape, status_array, summary_stats

__all__ = ["status_mismatch", "feature_edges", "depth_error", "normal_error", "image_similarity",
           "compare_frames", "summary_row"]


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
        ``count``, ``percent`` (of all pixels), ``a_hit_b_miss``,
        ``a_miss_b_hit``, ``unresolved`` (mismatches where either is
        unresolved), ``off_edge``, ``edge_px``, ``pixels``, and the boolean
        maps ``map`` (status differs) and ``off_edge_map``.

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

    count = int(diff.sum())
    return {
        "count": count,
        "percent": 100.0 * count / diff.size,
        "a_hit_b_miss": int(((a == HIT) & (b == MISS)).sum()),
        "a_miss_b_hit": int(((a == MISS) & (b == HIT)).sum()),
        "unresolved": int((diff & ((a == UNRESOLVED) | (b == UNRESOLVED))).sum()),
        "off_edge": int(off_edge.sum()),
        "edge_px": edge_px,
        "pixels": int(diff.size),
        "map": diff,
        "off_edge_map": off_edge,
    }


def feature_edges(status, depth, normal=None, edge_px: int = 1, depth_jump: float = 0.05) -> np.ndarray:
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

    Returns
    -------
    (H, W) bool array.
    """
    status = status_array(status, "status")
    depth = image_array(depth, "depth", 2)
    same_shape(status, depth, "status and depth")
    if int(edge_px) != edge_px or edge_px < 0:
        raise ValueError(f"edge_px must be a non-negative integer, got {edge_px!r}")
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
        edge[a] |= jump
        edge[b] |= jump
    if edge_px > 0:
        edge = ndimage.binary_dilation(edge, structure=np.ones((2 * int(edge_px) + 1,) * 2, dtype=bool))
    return edge


def depth_error(a_depth, b_depth, mask=None) -> dict:
    """Absolute and relative depth error where both depths are finite.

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
        ``count`` (pixels compared), ``abs_mean``, ``abs_p99``, ``abs_max``,
        ``rel_mean``, ``rel_p99``, ``rel_max`` (``|a - b| / |b|``; pixels with
        ``b == 0`` are left out of the relative figures) and ``map``: float32
        absolute error, nan where not compared. Statistics are nan when
        ``count == 0``.
    """
    a = image_array(a_depth, "a_depth", 2)
    b = image_array(b_depth, "b_depth", 2)
    same_shape(a, b, "a_depth and b_depth")
    valid = mask_array(mask, a.shape) & np.isfinite(a) & np.isfinite(b)

    # float64: float32 subtraction near depth 5 would blur errors below 1e-6.
    a64, b64 = a[valid].astype(np.float64), b[valid].astype(np.float64)
    abs_err = np.abs(a64 - b64)
    nonzero = b64 != 0
    rel_err = abs_err[nonzero] / np.abs(b64[nonzero])

    err_map = np.full(a.shape, np.nan, dtype=np.float32)
    err_map[valid] = abs_err
    return {"count": int(valid.sum()), **summary_stats(abs_err, "abs"), **summary_stats(rel_err, "rel"),
            "map": err_map}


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



def compare_frames(test, reference, edge_px: int = 1, flip: bool = True) -> tuple[dict, dict]:
    """All metrics between two frames.

    Parameters
    ----------
    test, reference : Frame, object or dict
        Anything with ``depth`` and ``status`` (attributes or dict keys);
        ``normal`` and ``color`` are used when present.
    edge_px : int, optional
        Passed to :func:`status_mismatch`.
    flip : bool, optional
        Passed to :func:`image_similarity`.

    Returns
    -------
    summary : dict
        ``{"method", "vs", "shape", "status", "depth", "normal", "image"}``;
        each section is the matching function's dict without its maps.
        Depth and normal are compared where both statuses are HIT, and again
        (``depth_interior``, ``normal_interior``) on those pixels away from
        the reference's :func:`feature_edges`. ``normal``
        / ``image`` are None when either side lacks normals / colours.
        Pass it through :func:`jsonable` before ``json.dump``.
    maps : dict
        ``status`` and ``status_off_edge`` (bool), ``depth_abs`` and
        ``normal_deg`` (float32, nan where not compared) and ``flip`` when
        FLIP ran.
    """
    t, r = frame_fields(test, "test"), frame_fields(reference, "reference")
    maps = {}

    def split(result: dict, names: dict) -> dict:
        for key, map_name in names.items():
            if key in result:
                maps[map_name] = result.pop(key)
        return result

    status = split(status_mismatch(t["status"], r["status"], edge_px),
                   {"map": "status", "off_edge_map": "status_off_edge"})
    both_hit = (np.asarray(t["status"]) == HIT) & (np.asarray(r["status"]) == HIT)
    depth = split(depth_error(t["depth"], r["depth"], both_hit), {"map": "depth_abs"})
    interior = both_hit & ~feature_edges(r["status"], r["depth"], r["normal"], edge_px)
    maps["interior"] = interior
    depth_interior = depth_error(t["depth"], r["depth"], interior)
    depth_interior.pop("map")
    normal = normal_interior = image = None
    if t["normal"] is not None and r["normal"] is not None:
        normal = split(normal_error(t["normal"], r["normal"], both_hit), {"map": "normal_deg"})
        normal_interior = normal_error(t["normal"], r["normal"], interior)
        normal_interior.pop("map")
    if t["color"] is not None and r["color"] is not None:
        image = split(image_similarity(t["color"], r["color"], flip), {"flip_map": "flip"})

    summary = {"method": t["method"], "vs": r["method"], "shape": list(maps["status"].shape),
               "status": status, "depth": depth, "normal": normal, "image": image,
               "depth_interior": depth_interior, "normal_interior": normal_interior}
    return summary, maps


def summary_row(summary: dict, method=None, vs=None) -> dict:
    """Flatten a :func:`compare_frames` summary into one :func:`format_table` row."""
    normal = summary.get("normal") or {}
    image = summary.get("image") or {}
    status, depth = summary["status"], summary["depth"]
    return {
        "method": method if method is not None else summary.get("method"),
        "vs": vs if vs is not None else summary.get("vs"),
        "mismatch_px": status["count"],
        "mismatch_%": status["percent"],
        "off_edge_px": status["off_edge"],
        "depth_abs_max": depth["abs_max"],
        "depth_rel_p99": depth["rel_p99"],
        "normal_deg_max": normal.get("deg_max"),
        "ssim": image.get("ssim"),
        "psnr": image.get("psnr"),
        "flip": image.get("flip_mean"),
    }

