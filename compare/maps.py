"""Pictures of where and how much two frames differ: status, depth and normal maps, PNGs, plots."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import ndimage

from scenes.status import HIT, MISS, UNRESOLVED

from .arrays import frame_fields, image_array, same_shape, status_array
from .metrics import depth_error, normal_error

# Fixed colour ranges, so that two heatmaps from different runs are comparable
# by eye. Depths are distances from an eye about 5.6 units from the model:
# float32 resolves ~5e-7 there, and an error of 1 unit is a different object.
DEPTH_RANGE = (1e-6, 1.0)
# Degrees. 1e-4 deg is float32 noise on a unit normal; 180 is the maximum.
ANGLE_RANGE = (1e-4, 180.0)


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
        As for :func:`compare.score.compare_frames`.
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
    t, r = frame_fields(test, "test"), frame_fields(reference, "reference")
    ts, rs = status_array(t["status"], "test status"), status_array(r["status"], "reference status")
    same_shape(ts, rs, "test and reference status")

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

    values = image_array(values, "values", 2).astype(np.float64)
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




def unexplained_map(test, reference, unexplained, traced=None) -> np.ndarray:
    """The status picture dimmed, with the pixels in ``unexplained`` marked bright yellow (3x3 blobs).

    ``traced`` (bool, optional) blacks out pixels the reference never traced.
    """
    base = diff_maps(test, reference)["status"] // 3
    if traced is not None:
        base[~traced] = 0
    blob = ndimage.binary_dilation(unexplained, structure=np.ones((3, 3), dtype=bool))
    base[blob] = (255, 230, 0)
    base[unexplained] = (255, 255, 255)
    return base


def marked_differences(status_rgb: np.ndarray, differ: np.ndarray, radius: int = 3) -> np.ndarray:
    """The status picture with every differing pixel ringed, so a handful of them can be found by eye.

    ``status_rgb`` is :func:`diff_maps`' ``status`` picture, ``differ`` the (H, W)
    bool map of pixels to mark. Each is ringed in yellow, ``radius`` pixels out.
    """
    image = np.asarray(status_rgb).copy()
    if differ.any():
        disk = np.add.outer(np.arange(-radius, radius + 1) ** 2, np.arange(-radius, radius + 1) ** 2) <= radius**2
        ring = ndimage.binary_dilation(differ, structure=disk) & ~ndimage.binary_dilation(differ, iterations=1)
        image[ring] = (255, 220, 0)
    return image


def densest_window(differ: np.ndarray, side: int) -> tuple[int, int]:
    """Top-left corner of the ``side`` x ``side`` window holding the most differing pixels (for a zoom inset)."""
    h, w = differ.shape
    side = min(side, h, w)
    counts = ndimage.uniform_filter(differ.astype(np.float64), size=side, mode="constant")
    r, c = np.unravel_index(np.argmax(counts), counts.shape)
    return int(np.clip(r - side // 2, 0, h - side)), int(np.clip(c - side // 2, 0, w - side))
