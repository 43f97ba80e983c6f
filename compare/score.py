"""The one scorer (:func:`score`): the only place that turns a frame and a reference into mismatch counts,
percentages with their 95% Wilson interval, the edge allowance and depth statistics. Everything that reports
such figures calls it and picks the keys it needs: :func:`compare_frames` (and through it
:func:`compare.checks.check`), :func:`compare.crosscheck.judge`, the sweep's cases and the bench targets
(``compare.bench.runs.case``), the claims, the hard cases and the demo.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from scenes.status import HIT, UNRESOLVED

from . import metrics
from . import tolerances as tol
from .arrays import frame_fields, mask_array, same_shape, status_array
from .stats import wilson

__all__ = ["PixelSample", "Score", "score", "percent", "compare_frames", "summary_row"]


def percent(count: int, total: int) -> float:
    """``count`` as a percentage of ``total``; nan when ``total`` is 0 (nothing was judged)."""
    return 100.0 * count / total if total else float("nan")


@dataclass(frozen=True)
class PixelSample:
    """A reference known at scattered pixels only.

    Attributes
    ----------
    rows, cols : (N,) int arrays
        The pixels.
    status : (N,) uint8
        The reference's status there (0 miss, 1 hit, 2 unresolved).
    depth : (N,) float64
        Its distance along the ray there, +inf on a miss.
    """

    rows: np.ndarray
    cols: np.ndarray
    status: np.ndarray
    depth: np.ndarray

    @classmethod
    def exact(cls, scene, count: int, seed: int = 0) -> "PixelSample":
        """The exact float64 reference at ``count`` uniformly drawn pixels (at most every pixel)."""
        from renderers import exact

        cam = scene.camera
        rows, cols = exact.sample_pixels(cam, min(count, cam.width * cam.height), seed)
        found = exact.render64(scene, rows, cols)
        return cls(rows, cols, found["status"], found["t"])


class Score(NamedTuple):
    """What :func:`score` returns.

    ``figures`` is JSON-ready (through :func:`compare.io.jsonable`); ``maps``
    holds the per-pixel arrays (empty for a :class:`PixelSample`).
    """

    figures: dict
    maps: dict


def _status_figures(got, want, off_edge, edge_px) -> dict:
    """The judged pixels' status mismatch (``got`` the frame's, ``want`` the reference's), with its interval."""
    counts = metrics.status_counts(got, want)
    low, high = wilson(counts["count"], counts["pixels"])
    return {**counts, "percent": percent(counts["count"], counts["pixels"]), "wilson95_percent": [low, high],
            "frame_unresolved": int((got == UNRESOLVED).sum()),
            "off_edge": None if off_edge is None else int(off_edge.sum()),
            "edge_px": None if off_edge is None else edge_px}


def _sample_score(frame, sample: PixelSample) -> Score:
    got = status_array(frame["status"], "frame status")[sample.rows, sample.cols]
    want = np.asarray(sample.status)
    both = (got == HIT) & (want == HIT)
    depth = metrics.depth_statistics(np.asarray(frame["depth"])[sample.rows, sample.cols][both], sample.depth[both])
    figures = {"reference": "pixel sample", "pixels": int(got.size),
               "status": _status_figures(got, want, None, None), "depth": depth, "depth_interior": None}
    return Score(figures, {})


def score(frame, reference, *, edge_px: int = tol.EDGE_PX, judged=None, traced=None) -> Score:
    """Score ``frame`` against ``reference``: status mismatch and depth error.

    Three shapes of reference:

    * A whole frame, (H, W) like the frame: every pixel is judged.
    * A frame traced at some pixels only (``traced``), judged at ``judged`` of
      them: ``compare.crosscheck``'s sampled reference, its sampled centres and
      their 3x3 neighbourhoods. Outside ``traced`` the frame takes the
      reference's status, so nothing there agrees or disagrees, and the edge
      allowance of a centre sees real reference pixels around it.
    * A :class:`PixelSample`: the exact reference at scattered pixels only
      (``renderers.exact.render64`` at ``exact.sample_pixels``, as the sweep
      scores). A lone pixel has no neighbours, so there is no edge allowance and
      no interior: those figures are None.

    Parameters
    ----------
    frame : Frame, object or dict
        Anything with ``status`` and ``depth`` (``normal`` is not used).
    reference : Frame, object, dict or PixelSample
        The reference: a frame of the same (H, W), or a :class:`PixelSample`.
    edge_px : int, optional
        The edge allowance (``compare.tolerances.EDGE_PX``): a status
        mismatch is *on edge* when moving a boundary by at most this many
        pixels removes it (:func:`compare.metrics.status_mismatch`), and the
        depth interior leaves out this band around the reference's feature
        edges (:func:`compare.metrics.feature_edges`).
    judged : (H, W) bool array, optional
        The pixels the figures count (default: all). Frames only.
    traced : (H, W) bool array, optional
        Where the reference is real (default: everywhere); elsewhere the
        frame takes the reference's status. Frames only.

    Returns
    -------
    Score
        ``figures``: ``reference`` (its shape, in words), ``pixels`` (judged),
        ``status`` (``count``, ``percent``, ``wilson95_percent`` (95% Wilson
        interval of the percentage), ``a_hit_b_miss``, ``a_miss_b_hit``,
        ``unresolved`` (mismatches where either side is unresolved),
        ``frame_unresolved`` (judged pixels the frame left unresolved),
        ``off_edge`` and ``edge_px`` (None for a pixel sample), ``pixels``),
        ``depth`` (judged pixels where both hit: ``count`` and the absolute
        and relative ``median``, ``mean``, ``p99``, ``max``, relative to the
        reference) and ``depth_interior`` (the same away from the reference's
        feature edges; None for a pixel sample). ``maps``: ``status`` and
        ``status_off_edge`` (bool, every pixel), ``depth_abs`` (float32, nan
        where not compared) and ``interior`` (bool).
    """
    f = frame_fields(frame, "frame")
    if isinstance(reference, PixelSample):
        if judged is not None or traced is not None:
            raise ValueError("judged and traced apply to a reference frame; a PixelSample is judged at its own pixels")
        return _sample_score(f, reference)
    r = frame_fields(reference, "reference")
    got, want = status_array(f["status"], "frame status"), status_array(r["status"], "reference status")
    same_shape(got, want, "frame and reference")
    judged = mask_array(judged, want.shape, "judged")
    if traced is not None:
        got = np.where(mask_array(traced, want.shape, "traced"), got, want)
    mismatch = metrics.status_mismatch(got, want, edge_px)
    status = _status_figures(got[judged], want[judged], mismatch["off_edge_map"][judged], mismatch["edge_px"])
    both_hit = (got == HIT) & (want == HIT) & judged
    depth = metrics.depth_error(f["depth"], r["depth"], both_hit)
    # At silhouettes and creases a pixel centre may see either of two faces;
    # away from them any depth difference is the method's own error.
    # Edges of a reference traced at some pixels only are found between traced pixels: an untraced
    # neighbour holds no surface, so it is no edge (or no sampled pixel would ever be interior).
    interior = both_hit & ~metrics.feature_edges(want, r["depth"], r["normal"], edge_px, known=traced)
    depth_interior = metrics.depth_error(f["depth"], r["depth"], interior)
    figures = {"reference": "frame" if traced is None else "sampled frame", "pixels": status["pixels"],
               "status": status, "depth": {k: v for k, v in depth.items() if k != "map"},
               "depth_interior": {k: v for k, v in depth_interior.items() if k != "map"}}
    maps = {"status": mismatch["map"], "status_off_edge": mismatch["off_edge_map"], "depth_abs": depth["map"],
            "interior": interior}
    return Score(figures, maps)


def compare_frames(test, reference, edge_px: int = 1, flip: bool = True, traced=None) -> tuple[dict, dict]:
    """All metrics between two frames.

    Parameters
    ----------
    test, reference : Frame, object or dict
        Anything with ``depth`` and ``status`` (attributes or dict keys);
        ``normal`` and ``color`` are used when present.
    edge_px : int, optional
        Passed to :func:`score`.
    flip : bool, optional
        Passed to :func:`compare.metrics.image_similarity`.
    traced : (H, W) bool array, optional
        Where a sampled reference was traced (passed to :func:`score`).

    Returns
    -------
    summary : dict
        ``{"method", "vs", "shape", "status", "depth", "normal", "image"}``;
        ``status``, ``depth`` and ``depth_interior`` are :func:`score`'s
        figures, ``normal`` and ``normal_interior``
        :func:`compare.metrics.normal_error`'s on the same pixels (both hit,
        and away from the reference's feature edges), ``image``
        :func:`compare.metrics.image_similarity`'s, each without its maps. ``normal``
        / ``image`` are None when either side lacks normals / colours.
        Pass it through :func:`compare.io.jsonable` before ``json.dump``.
    maps : dict
        :func:`score`'s maps, ``normal_deg`` (float32, nan where not
        compared) and ``flip`` when FLIP ran.
    """
    t, r = frame_fields(test, "test"), frame_fields(reference, "reference")
    scored = score(test, reference, edge_px=edge_px, traced=traced)
    maps = dict(scored.maps)
    both_hit = (np.asarray(t["status"]) == HIT) & (np.asarray(r["status"]) == HIT)
    interior = maps["interior"]
    normal = normal_interior = image = None
    if t["normal"] is not None and r["normal"] is not None:
        normal = metrics.normal_error(t["normal"], r["normal"], both_hit)
        maps["normal_deg"] = normal.pop("map")
        normal_interior = metrics.normal_error(t["normal"], r["normal"], interior)
        normal_interior.pop("map")
    if t["color"] is not None and r["color"] is not None:
        image = metrics.image_similarity(t["color"], r["color"], flip)
        if "flip_map" in image:
            maps["flip"] = image.pop("flip_map")

    figures = scored.figures
    summary = {"method": t["method"], "vs": r["method"], "shape": list(maps["status"].shape),
               "status": figures["status"], "depth": figures["depth"], "normal": normal, "image": image,
               "depth_interior": figures["depth_interior"], "normal_interior": normal_interior}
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

