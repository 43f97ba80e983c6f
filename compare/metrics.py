"""Numbers that say whether two renders draw the same thing.

The array functions (:func:`status_mismatch`, :func:`depth_error`,
:func:`normal_error`, :func:`image_similarity`) take plain numpy arrays and
return a dict of Python scalars plus, under keys ending in ``map``, per-pixel
arrays. :func:`compare_frames` runs them all on two Frames and splits the
result into a JSON-ready summary and a dict of maps; :func:`diff_maps`,
:func:`write_maps` and :func:`plot_map` turn the maps into pictures;
:func:`format_table` and :func:`print_table` turn summaries into text.

Conventions
-----------
* The second image is the *reference*: relative errors divide by it, FLIP
  treats it as the ground truth, "test-only" / "reference-only" name the two.
* A statistic over zero pixels is ``nan`` (there is nothing to report), never 0
  (which would read as "perfect").
* ``inf`` is a real answer (PSNR of identical images). JSON has neither, so
  :func:`jsonable` writes ``inf`` as the string ``"inf"`` (``-inf`` as
  ``"-inf"``), which ``float()`` reads back, and ``nan`` as ``None`` (null).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy import ndimage
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

try:  # FLIP is optional: every caller must cope with flip_mean = None.
    import flip_evaluator as _flip
    _FLIP_MISSING = None
except ImportError as exc:  # pragma: no cover - depends on the environment
    _flip = None
    _FLIP_MISSING = f"flip_evaluator is not installed ({exc}); pip install flip-evaluator"

MISS, HIT, UNRESOLVED = 0, 1, 2  # same values as renderers.frame, without importing it

__all__ = [
    "status_mismatch",
    "wilson",
    "feature_edges",
    "depth_error",
    "normal_error",
    "image_similarity",
    "compare_frames",
    "summary_row",
    "diff_maps",
    "write_maps",
    "plot_map",
    "jsonable",
    "format_table",
    "print_table",
    "DEPTH_RANGE",
    "ANGLE_RANGE",
]

# Fixed colour ranges, so that two heatmaps from different runs are comparable
# by eye. Depths are distances from an eye about 5.6 units from the model:
# float32 resolves ~5e-7 there, and an error of 1 unit is a different object.
DEPTH_RANGE = (1e-6, 1.0)
# Degrees. 1e-4 deg is float32 noise on a unit normal; 180 is the maximum.
ANGLE_RANGE = (1e-4, 180.0)


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------

def _array(x, name: str, ndim: int, channels: int | None = None) -> np.ndarray:
    x = np.asarray(x)
    if x.ndim != ndim or (channels is not None and x.shape[-1] != channels):
        want = "(H, W)" if ndim == 2 else f"(H, W, {channels})"
        raise ValueError(f"{name} must have shape {want}, got {x.shape}")
    if x.shape[0] == 0 or x.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {x.shape}): pass an image at least 1x1")
    return x


def _same_shape(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{names} differ in shape: {a.shape} vs {b.shape}; "
                         "render both at the same camera size")


def _mask(mask, shape: tuple, name: str = "mask") -> np.ndarray:
    if mask is None:
        return np.ones(shape, dtype=bool)
    mask = np.asarray(mask)
    if mask.shape != shape:
        raise ValueError(f"{name} has shape {mask.shape}, expected {shape} (one flag per pixel)")
    if mask.dtype != bool:
        raise ValueError(f"{name} must be a boolean array, got dtype {mask.dtype}: "
                         "pass e.g. status == 1")
    return mask


def _status(x, name: str) -> np.ndarray:
    x = _array(x, name, 2)
    if not np.isin(x, (MISS, HIT, UNRESOLVED)).all():
        bad = np.unique(x[~np.isin(x, (MISS, HIT, UNRESOLVED))])[:5]
        raise ValueError(f"{name} may only hold 0 (miss), 1 (hit) or 2 (unresolved); "
                         f"found {bad.tolist()}")
    return x.astype(np.uint8)


def _stats(values: np.ndarray, prefix: str) -> dict:
    """mean / p99 / max of a 1-D sample, nan when it is empty."""
    if values.size == 0:
        nan = float("nan")
        return {f"{prefix}_mean": nan, f"{prefix}_p99": nan, f"{prefix}_max": nan}
    return {f"{prefix}_mean": float(values.mean()),
            f"{prefix}_p99": float(np.percentile(values, 99)),
            f"{prefix}_max": float(values.max())}


# --------------------------------------------------------------------------
# Metrics on arrays
# --------------------------------------------------------------------------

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
    a = _status(a, "a")
    b = _status(b, "b")
    _same_shape(a, b, "a and b")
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
    status = _status(status, "status")
    depth = _array(depth, "depth", 2)
    _same_shape(status, depth, "status and depth")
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
            n = _array(normal, "normal", 3, 3)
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
    a = _array(a_depth, "a_depth", 2)
    b = _array(b_depth, "b_depth", 2)
    _same_shape(a, b, "a_depth and b_depth")
    valid = _mask(mask, a.shape) & np.isfinite(a) & np.isfinite(b)

    # float64: float32 subtraction near depth 5 would blur errors below 1e-6.
    a64, b64 = a[valid].astype(np.float64), b[valid].astype(np.float64)
    abs_err = np.abs(a64 - b64)
    nonzero = b64 != 0
    rel_err = abs_err[nonzero] / np.abs(b64[nonzero])

    err_map = np.full(a.shape, np.nan, dtype=np.float32)
    err_map[valid] = abs_err
    return {"count": int(valid.sum()), **_stats(abs_err, "abs"), **_stats(rel_err, "rel"),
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
    a = _array(a_normal, "a_normal", 3, 3)
    b = _array(b_normal, "b_normal", 3, 3)
    _same_shape(a, b, "a_normal and b_normal")
    valid = _mask(mask, a.shape[:2])
    valid &= np.isfinite(a).all(-1) & np.isfinite(b).all(-1)
    valid &= a.any(-1) & b.any(-1)

    a64, b64 = a[valid].astype(np.float64), b[valid].astype(np.float64)
    cross = np.linalg.norm(np.cross(a64, b64), axis=-1)
    dot = np.einsum("ij,ij->i", a64, b64)
    deg = np.degrees(np.arctan2(cross, dot))

    deg_map = np.full(a.shape[:2], np.nan, dtype=np.float32)
    deg_map[valid] = deg
    return {"count": int(valid.sum()), **_stats(deg, "deg"), "map": deg_map}


def image_similarity(a_color, b_color, flip: bool = True) -> dict:
    """SSIM, PSNR and (if available) FLIP between two 8-bit images.

    Parameters
    ----------
    a_color, b_color : (H, W, 3) uint8 array
        The test and the reference image.
    flip : bool, optional
        Compute FLIP when ``flip_evaluator`` is installed (a few ms per
        megapixel; turn off in tight loops).

    Returns
    -------
    dict
        ``ssim``, ``ssim_win`` (window side used), ``psnr`` (dB; ``inf``
        for identical images), ``flip_mean`` (None when not computed),
        ``flip_note`` (why not, else None) and, when computed, ``flip_map``
        ((H, W) float32 per-pixel FLIP error in [0, 1]).

    Notes
    -----
    SSIM's default 7x7 window does not fit images under 7 pixels on a side,
    so the window shrinks to the largest odd size that fits. A 1-pixel window
    has no variance, so sample covariance is switched off there and SSIM
    reduces to its luminance term.
    """
    a = _array(a_color, "a_color", 3, 3)
    b = _array(b_color, "b_color", 3, 3)
    _same_shape(a, b, "a_color and b_color")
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

    out = {"ssim": float(ssim), "ssim_win": int(win), "psnr": float(psnr),
           "flip_mean": None, "flip_note": None}
    if not flip:
        out["flip_note"] = "not requested (flip=False)"
    elif _flip is None:
        out["flip_note"] = _FLIP_MISSING
    else:
        try:
            err, mean, _ = _flip.evaluate(b.astype(np.float32) / 255, a.astype(np.float32) / 255,
                                          "LDR", applyMagma=False)
            out["flip_mean"] = float(mean)
            out["flip_map"] = np.asarray(err, dtype=np.float32).reshape(a.shape[:2])
        except Exception as exc:  # a broken optional dependency must not sink the report
            out["flip_note"] = f"flip_evaluator failed: {type(exc).__name__}: {exc}"
    return out


# --------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------

def _fields(frame, name: str) -> dict:
    """Pull depth/status (required) and normal/color (optional) off a Frame,
    any object with those attributes, or a dict with those keys."""
    get = frame.get if isinstance(frame, dict) else (lambda k: getattr(frame, k, None))
    out = {k: get(k) for k in ("depth", "status", "normal", "color", "method")}
    missing = [k for k in ("depth", "status") if out[k] is None]
    if missing:
        raise ValueError(f"{name} has no {' or '.join(missing)}: pass a renderers.Frame, an "
                         "object with .depth and .status, or a dict with those keys")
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
    t, r = _fields(test, "test"), _fields(reference, "reference")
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


# --------------------------------------------------------------------------
# Pictures
# --------------------------------------------------------------------------

_STATUS_RGB = {
    "agree_miss": (0, 0, 0),
    "agree_hit": (128, 128, 128),
    "test_only_hit": (230, 40, 40),
    "reference_only_hit": (40, 90, 230),
    "unresolved": (230, 0, 230),
}


def _log_heat(values: np.ndarray, vrange: tuple, cmap: str) -> np.ndarray:
    """nan -> black; else log10 scaled over vrange (clipped) through cmap."""
    import matplotlib

    lo, hi = vrange
    if not 0 < lo < hi:
        raise ValueError(f"range must satisfy 0 < low < high, got {vrange}")
    finite = np.isfinite(values)
    with np.errstate(divide="ignore", invalid="ignore"):  # zeros clip to the bottom
        t = (np.log10(np.clip(values, lo, hi)) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
    rgb = (matplotlib.colormaps[cmap](np.where(finite, t, 0.0))[..., :3] * 255).round()
    rgb[~finite] = 0
    return rgb.astype(np.uint8)


def diff_maps(test, reference, depth_range: tuple = DEPTH_RANGE,
              angle_range: tuple = ANGLE_RANGE, edge_px: int = 1) -> dict:
    """Pictures of where and how much two frames differ.

    Parameters
    ----------
    test, reference : Frame, object or dict
        As for :func:`compare_frames`.
    depth_range : (float, float), optional
        Absolute depth error (scene units) spanned by the colormap, log
        scaled: errors at or below the low end (including exactly 0) get the
        bottom colour, at or above the high end the top. Default
        :data:`DEPTH_RANGE` = (1e-6, 1).
    angle_range : (float, float), optional
        Same for the normal angle in degrees. Default :data:`ANGLE_RANGE` =
        (1e-4, 180).

    Returns
    -------
    dict of (H, W, 3) uint8
        ``status``: black agree-miss, grey agree-hit, red test-only hit, blue
        reference-only hit, magenta where either is unresolved.
        ``depth`` and ``normal`` (when both have normals): viridis heatmaps,
        black where not compared (not both HIT).
    """
    t, r = _fields(test, "test"), _fields(reference, "reference")
    ts, rs = _status(t["status"], "test status"), _status(r["status"], "reference status")
    _same_shape(ts, rs, "test and reference status")

    status = np.zeros(ts.shape + (3,), dtype=np.uint8)
    # Later assignments win: unresolved is painted last because it overrides
    # any hit/miss reading of that pixel.
    for key, where in (("agree_hit", (ts == HIT) & (rs == HIT)),
                       ("test_only_hit", (ts == HIT) & (rs == MISS)),
                       ("reference_only_hit", (ts == MISS) & (rs == HIT)),
                       ("unresolved", (ts == UNRESOLVED) | (rs == UNRESOLVED))):
        status[where] = _STATUS_RGB[key]

    both_hit = (ts == HIT) & (rs == HIT)
    out = {"status": status,
           "depth": _log_heat(depth_error(t["depth"], r["depth"], both_hit)["map"],
                              depth_range, "viridis")}
    if t["normal"] is not None and r["normal"] is not None:
        out["normal"] = _log_heat(normal_error(t["normal"], r["normal"], both_hit)["map"],
                                  angle_range, "viridis")
    return out


def write_maps(maps: dict, out_dir, prefix: str = "") -> list[Path]:
    """Write each (H, W, 3) uint8 map as ``<out_dir>/<prefix>_<name>.png``.

    Returns the paths written, in the order of ``maps``. ``out_dir`` is
    created if needed.
    """
    from PIL import Image

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, rgb in maps.items():
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"map {name!r} must be an (H, W, 3) uint8 image, got "
                             f"{rgb.shape} {rgb.dtype}: pass the output of diff_maps")
        path = out_dir / (f"{prefix}_{name}.png" if prefix else f"{name}.png")
        Image.fromarray(rgb).save(path)
        paths.append(path)
    return paths


def plot_map(values, path, title: str = "", label: str = "", vrange: tuple | None = None,
             log: bool = True, cmap: str = "viridis") -> Path:
    """Save a float map (e.g. ``maps["depth_abs"]``) as a PNG with a colorbar.

    Parameters
    ----------
    values : (H, W) float array
        nan pixels are drawn in light grey ("not compared").
    path : str or Path
        Output PNG.
    title, label : str
        Figure title and colorbar label (say the unit).
    vrange : (float, float), optional
        Colour range; default is the finite data's range (for ``log``, its
        positive part, or :data:`DEPTH_RANGE` when nothing is positive).
    log : bool
        Log colour scale (errors span decades).
    """
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state

    values = _array(values, "values", 2).astype(np.float64)
    finite = values[np.isfinite(values)]
    if vrange is None:
        sample = finite[finite > 0] if log else finite
        vrange = (sample.min(), sample.max()) if sample.size else DEPTH_RANGE
        if vrange[0] == vrange[1]:
            vrange = (vrange[0] / 2, vrange[0] * 2) if log else (vrange[0] - 1, vrange[0] + 1)
    lo, hi = float(vrange[0]), float(vrange[1])
    if not lo < hi or (log and lo <= 0):
        raise ValueError(f"vrange must satisfy low < high (and 0 < low for log=True), "
                         f"got {vrange}")
    norm = LogNorm(lo, hi, clip=True) if log else Normalize(lo, hi, clip=True)

    colormap = matplotlib.colormaps[cmap].with_extremes(bad=(0.85, 0.85, 0.85))
    shown = np.where(values <= 0, lo, values) if log else values  # log of 0 has no colour; nan stays
    fig = Figure(figsize=(6, 5), dpi=100)
    ax = fig.add_subplot()
    image = ax.imshow(np.ma.masked_invalid(shown), cmap=colormap, norm=norm,
                      interpolation="nearest")
    ax.set_title(title)
    ax.set_axis_off()
    fig.colorbar(image, ax=ax, label=label)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


# --------------------------------------------------------------------------
# JSON and tables
# --------------------------------------------------------------------------

def jsonable(obj):
    """Make a summary safe for ``json.dump(..., allow_nan=False)``.

    numpy scalars become Python ones, tuples become lists, Paths strings;
    ``inf`` / ``-inf`` become the strings ``"inf"`` / ``"-inf"`` (``float()``
    reads them back) and ``nan`` becomes ``None``. Arrays raise TypeError:
    maps belong in the maps dict, not in JSON.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        raise TypeError(f"jsonable got an array of shape {obj.shape}: keep maps out of the "
                        "summary (compare_frames returns them separately)")
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        if math.isnan(obj):
            return None
        if math.isinf(obj):
            return "inf" if obj > 0 else "-inf"
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{v:.4g}"  # also "inf", "-inf", "nan"
    return str(v)


def _columns(rows: list) -> list:
    cols = []
    for row in rows:  # union of keys, in first-seen order
        cols += [k for k in row if k not in cols]
    return cols


def format_table(rows) -> str:
    """Plain-text table of dict rows: columns are the union of keys in
    first-seen order, numbers right-aligned to 4 significant digits, missing
    or None cells shown as ``-``."""
    rows = list(rows)
    if not all(isinstance(r, dict) for r in rows):
        raise ValueError("rows must be dicts like {'method': 'raster', 'vs': 'trace', ...}")
    if not rows:
        return ""
    cols = _columns(rows)
    cells = [[_cell(r.get(c)) for c in cols] for r in rows]
    numeric = [all(isinstance(r.get(c), (int, float, np.number)) or r.get(c) is None
                   for r in rows) for c in cols]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]

    def line(values):
        return "  ".join(v.rjust(w) if num else v.ljust(w)
                         for v, w, num in zip(values, widths, numeric)).rstrip()

    return "\n".join([line(cols), line(["-" * w for w in widths]), *map(line, cells)])


def print_table(rows, file=None) -> None:
    """Print :func:`format_table` rows; as a rich table when ``rich`` is
    installed and the output is a terminal, plain text otherwise (so logs
    and pipes get no escape codes)."""
    rows = list(rows)
    file = sys.stdout if file is None else file
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        Console = None
    if Console is None or not getattr(file, "isatty", lambda: False)() or not rows:
        print(format_table(rows), file=file)
        return
    cols = _columns(rows)
    table = Table()
    for c in cols:
        numeric = all(isinstance(r.get(c), (int, float, np.number)) or r.get(c) is None for r in rows)
        table.add_column(c, justify="right" if numeric else "left")
    for r in rows:
        table.add_row(*(_cell(r.get(c)) for c in cols))
    Console(file=file).print(table)


def wilson(k: int, n: int, z: float = 1.959964) -> tuple:
    """95% Wilson score interval for a proportion k/n, in percent."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return (100 * low, 100 * high)
