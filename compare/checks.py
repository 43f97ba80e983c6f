"""Hold a frame against a reference frame with the tolerances of ``compare.tolerances``.

Used by the tests and by ``python -m compare check``: one verdict, with the
numbers behind it and the maps that show where.
"""
from __future__ import annotations

import numpy as np

from . import metrics
from . import tolerances as tol

HIT = metrics.HIT


def depth_limit(frame, scene) -> dict:
    """The depth tolerance for this frame's method: relative, or in eps footprints for march."""
    if frame.method == "march":
        eps = frame.stats["settings"]["eps"]
        return {"kind": "footprints", "rel": tol.MARCH_DEPTH_FOOTPRINTS * eps * scene.camera.pixel_angle}
    if frame.method == "raster":
        return {"kind": "relative", "rel": tol.RASTER_DEPTH_REL}
    return {"kind": "relative", "rel": tol.TRACE_DEPTH_REL}


def jitter_px(frame) -> float:
    """How far off the pixel centre this method's view of an edge may be (pixels)."""
    if frame.method == "march":
        return tol.MARCH_HIT_SLACK * frame.stats["settings"]["eps"]
    return tol.EDGE_JITTER_PX.get(frame.method, tol.EDGE_JITTER_PX["trace"])


def explained_by_jitter(frame, scene, candidates: np.ndarray, depth_rel: float) -> np.ndarray:
    """Which candidate pixels the exact reference reproduces from a sub-pixel offset.

    Each candidate's ray is moved ``jitter_px(frame)`` pixels in 8 directions
    and traced exactly; the pixel is explained when one of those rays has the
    frame's status (and, on a hit, its depth within ``depth_rel``): the frame
    only resolved an edge that close to the centre the other way.
    """
    from renderers import exact

    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows) == 0:
        return explained
    cam = scene.camera
    delta = jitter_px(frame)
    angles = np.arange(8) * np.pi / 4
    got_status = frame.status[rows, cols]
    got_depth = frame.depth[rows, cols].astype(np.float64)
    ok = np.zeros(len(rows), dtype=bool)
    for angle in angles:
        d = cam.directions(rows + delta * np.sin(angle), cols + delta * np.cos(angle))
        t, _, status, _ = exact.intersect(np.broadcast_to(np.asarray(cam.eye), d.shape), d, scene.n)
        same = status == np.where(got_status == HIT, HIT, 0)
        hit = got_status == HIT
        same[hit] &= np.abs(t[hit] - got_depth[hit]) <= depth_rel * t[hit]
        ok |= same
    explained[rows, cols] = ok
    return explained


def check(frame, reference, scene, edge_px: int = tol.EDGE_PX) -> dict:
    """Compare ``frame`` with ``reference`` and judge it.

    Returns
    -------
    dict
        ``passed`` (bool), ``failures`` (one line each), ``summary`` (from
        :func:`compare.metrics.compare_frames`, plus ``explained_near_misses``
        and the depth limit used) and ``maps``.
    """
    summary, maps = metrics.compare_frames(frame, reference, edge_px=edge_px, flip=False)
    failures = []
    limit = depth_limit(frame, scene)
    summary["depth_limit"] = limit
    status = summary["status"]
    off_edge = maps["status_off_edge"]
    # Tolerance for "same surface" when a jittered ray reproduces a hit.
    same_surface = max(limit["rel"], 1e-3)
    explained = explained_by_jitter(frame, scene, off_edge, same_surface)
    unexplained = off_edge & ~explained
    maps["status_unexplained"] = unexplained
    status["explained_subpixel"] = int(explained.sum())
    status["unexplained_off_edge"] = int(unexplained.sum())
    if unexplained.sum() > tol.OFF_EDGE_MISMATCH:
        failures.append(
            f"{int(unexplained.sum())} status mismatches away from any edge (allowed {tol.OFF_EDGE_MISMATCH})"
        )
    allowed = int(tol.EDGE_MISMATCH_FRACTION * status["pixels"])
    if status["count"] > allowed:
        failures.append(f"{status['count']} status mismatches ({status['percent']:.2f}%), allowed {allowed}")

    # Face interiors: where a depth or normal is off, the same sub-pixel test
    # decides whether an edge the image cannot show was the cause.
    interior = maps["interior"]
    rel = np.full(interior.shape, np.nan)
    rel[interior] = np.abs(frame.depth[interior].astype(np.float64) - reference.depth[interior]) / reference.depth[interior]
    angle = maps.get("normal_deg", np.zeros(interior.shape))
    suspect = interior & ((rel > limit["rel"]) | (np.nan_to_num(angle) > tol.NORMAL_DEG))
    explained_interior = explained_by_jitter(frame, scene, suspect, same_surface)
    judged = interior & ~explained_interior
    maps["judged"] = judged
    depth = metrics.depth_error(frame.depth, reference.depth, judged)
    depth.pop("map")
    summary["depth_judged"] = depth | {"explained_subpixel": int(explained_interior.sum())}
    if depth["count"] and depth["rel_max"] > limit["rel"]:
        failures.append(f"depth off by {depth['rel_max']:.2e} relative on face interiors, allowed {limit['rel']:.2e}")
    if summary["normal"] is not None:
        normal = metrics.normal_error(frame.normal, reference.normal, judged)
        normal.pop("map")
        summary["normal_judged"] = normal
        if normal["count"] and normal["deg_max"] > tol.NORMAL_DEG:
            failures.append(f"normals off by {normal['deg_max']:.3g} deg on face interiors, allowed {tol.NORMAL_DEG}")
    return {"passed": not failures, "failures": failures, "summary": summary, "maps": maps}
