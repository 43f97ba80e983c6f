"""Hold a frame against a reference frame with the tolerances of ``compare.tolerances``.

Used by the tests and by ``python -m compare check``: one verdict, with the
numbers behind it and the maps that show where.
"""
from __future__ import annotations

import numpy as np

from scenes.status import HIT

from . import metrics
from . import tolerances as tol


def depth_limit(frame, scene) -> dict:
    """The depth tolerance for this frame's method: relative, or in eps footprints for march."""
    if frame.method == "march":
        return {"kind": "footprints", "rel": tol.MARCH_DEPTH_FOOTPRINTS * tol.MARCH_EPS_PX * scene.camera.pixel_angle}
    if frame.method == "raster":
        return {"kind": "relative", "rel": tol.RASTER_DEPTH_REL}
    return {"kind": "relative", "rel": tol.TRACE_DEPTH_REL}


def jitter_px(frame) -> float:
    """How far off the pixel centre this method's view of an edge may be (pixels)."""
    if frame.method == "march":
        return tol.MARCH_HIT_SLACK * tol.MARCH_EPS_PX
    return tol.EDGE_JITTER_PX.get(frame.method, tol.EDGE_JITTER_PX["trace"])


def explained_by_jitter(frame, scene, candidates: np.ndarray, depth_rel: float) -> np.ndarray:
    """Which candidate pixels an edge closer than the method resolves explains.

    With ``delta = jitter_px(frame)`` pixels, a candidate is explained when

    * the exact reference at the pixel centre sees what the frame saw (then
      the *other* frame missed the edge), or
    * the frame hit, no exact surface lies in front of its hit point, and that
      point is within ``delta`` pixel footprints of the true surface; for the
      mesh methods divided by the cosine between ray and face, because a
      sub-pixel shift in screen space slides a grazing face a long way, or
    * the frame saw nothing (miss or unresolved) and one of 16 exact rays
      ``delta`` pixels off the centre misses too: an edge passes that close.
    """
    from renderers import exact
    from scenes import exact as exact_distance

    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows) == 0:
        return explained
    cam, n = scene.camera, scene.n
    delta = jitter_px(frame)
    eye = np.asarray(cam.eye)
    got_status = frame.status[rows, cols]
    got_depth = frame.depth[rows, cols].astype(np.float64)
    # A "hit" without a finite depth is explained by nothing.
    hit = (got_status == HIT) & np.isfinite(got_depth)
    d = cam.directions(rows, cols)
    t, _, status, _ = exact.intersect(np.broadcast_to(eye, d.shape), d, n)
    ok = np.where(got_status == HIT, hit & (status == HIT), status == got_status)
    ok[hit] &= np.abs(t[hit] - got_depth[hit]) <= depth_rel * t[hit]

    if hit.any():
        t_hit = got_depth[hit]
        slack = delta * cam.pixel_angle * t_hit
        if frame.method != "march":
            cos = np.abs(np.einsum("ij,ij->i", d[hit], frame.normal[rows[hit], cols[hit]].astype(np.float64)))
            slack = slack / np.maximum(cos, tol.GRAZING_COS_FLOOR)
        near_surface = exact_distance.distance(eye + t_hit[:, None] * d[hit], n) <= slack
        nothing_in_front = t[hit] >= t_hit * (1.0 - depth_rel)
        ok[hit] |= near_surface & nothing_in_front

    blank = (got_status != HIT) & ~ok
    if blank.any():
        for angle in np.arange(16) * np.pi / 8:
            dj = cam.directions(rows[blank] + delta * np.sin(angle), cols[blank] + delta * np.cos(angle))
            missed = exact.intersect(np.broadcast_to(eye, dj.shape), dj, n)[2] != HIT
            ok[np.flatnonzero(blank)[missed]] = True
    explained[rows, cols] = ok
    return explained


def frame_from_arrays(arrays, method: str = "yours", content: bool = False):
    """Your renderer's arrays as a Frame, validated: ValueError naming what is wrong.

    ``arrays`` maps ``depth`` ((H, W) float, distance along the unit ray, +inf
    on a miss) and ``status`` ((H, W) integer, 0 miss, 1 hit, 2 unresolved)
    and optionally ``normal`` ((H, W, 3) float) and ``color`` ((H, W, 3) uint8).
    Keys, shapes and dtypes are always checked. With ``content``, so are the
    values: a status outside 0..2, or a hit whose depth is NaN, infinite or
    negative, is refused too (``check`` instead fails such frames by name).
    """
    from renderers.frame import Frame
    from scenes import shade

    missing = [k for k in ("depth", "status") if k not in arrays]
    if missing:
        raise ValueError(f"no {' or '.join(repr(k) for k in missing)} array: save depth (H, W) and status (H, W), "
                         "e.g. np.savez('mine.npz', depth=depth, status=status, normal=normal)")
    depth, status = np.asarray(arrays["depth"]), np.asarray(arrays["status"])
    if status.ndim != 2 or status.size == 0:
        raise ValueError(f"status must be a non-empty (H, W) array, got shape {status.shape}")
    if depth.shape != status.shape:
        raise ValueError(f"depth has shape {depth.shape} but status {status.shape}: both must be (H, W)")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth must be floating point (float32 or float64), got {depth.dtype}")
    if not (np.issubdtype(status.dtype, np.integer) or status.dtype == bool):
        raise ValueError(f"status must be integers 0 miss, 1 hit, 2 unresolved, got dtype {status.dtype}")
    bad = ~np.isin(status, (0, 1, 2))
    if content and bad.any():
        raise ValueError(f"status holds {np.unique(status[bad])[:5].tolist()} at {int(bad.sum())} pixels: "
                         "use only 0 (miss), 1 (hit) and 2 (unresolved)")
    hit = status == 1
    for problem, where in (("NaN", np.isnan(depth) & hit), ("infinite", np.isinf(depth) & hit),
                           ("negative", (depth < 0) & hit)):
        if content and where.any():
            raise ValueError(f"depth is {problem} at {int(where.sum())} hit pixels (first at row, col "
                             f"{tuple(int(v) for v in np.argwhere(where)[0])}): a hit needs its distance along the ray")
    normal = arrays.get("normal") if hasattr(arrays, "get") else None
    if normal is not None:
        normal = np.asarray(normal)
        if normal.shape != status.shape + (3,) or not np.issubdtype(normal.dtype, np.floating):
            raise ValueError(f"normal must be float (H, W, 3) = {status.shape + (3,)}, got {normal.dtype} {normal.shape}")
    color = arrays.get("color") if hasattr(arrays, "get") else None
    if color is not None:
        color = np.asarray(color)
        if color.shape != status.shape + (3,) or color.dtype != np.uint8:
            raise ValueError(f"color must be uint8 (H, W, 3) = {status.shape + (3,)}, got {color.dtype} {color.shape}")
    if status.min() < 0 or status.max() > 255:
        raise ValueError(f"status holds values outside 0..255 ({status.min()}..{status.max()}): use 0, 1 and 2")
    status = status.astype(np.uint8)
    normal = np.zeros(status.shape + (3,), np.float32) if normal is None else normal.astype(np.float32)
    return Frame(method=method, depth=depth.astype(np.float32), status=status, normal=normal,
                 color=shade(normal, status) if color is None else color, stats={})



def as_frame(frame):
    """A Frame, or a dict of your own arrays (``depth``, ``status``, optional ``normal``,
    ``color``, ``method``) turned into one by :func:`frame_from_arrays`; methods
    other than raster/march are held to trace's tolerances."""
    if not isinstance(frame, dict):
        return frame
    return frame_from_arrays(frame, method=frame.get("method", "yours"))


def check(frame, reference, scene, edge_px: int = tol.EDGE_PX) -> dict:
    """Compare ``frame`` (a Frame, or a dict of your arrays: see :func:`as_frame`)
    with ``reference`` and judge it.

    Returns
    -------
    dict
        ``passed`` (bool), ``failures`` (one line each), ``summary`` (from
        :func:`compare.metrics.compare_frames`, plus ``explained_subpixel``,
        ``unexplained`` and the depth limit used) and ``maps``.
    """
    frame, reference = as_frame(frame), as_frame(reference)
    summary, maps = metrics.compare_frames(frame, reference, edge_px=edge_px, flip=False)
    failures = []
    limit = depth_limit(frame, scene)
    summary["depth_limit"] = limit
    status = summary["status"]
    # Every mismatch must be explained by an edge closer to the pixel centre
    # than this method resolves; visible or not, none may be left over.
    mismatch = maps["status"]
    same_surface = max(limit["rel"], 1e-3)  # "same surface" for a jittered ray's hit
    explained = explained_by_jitter(frame, scene, mismatch, same_surface)
    unexplained = mismatch & ~explained
    maps["status_unexplained"] = unexplained
    status["explained_subpixel"] = int(explained.sum())
    status["unexplained"] = int(unexplained.sum())
    status["unexplained_off_edge"] = int((unexplained & maps["status_off_edge"]).sum())
    if unexplained.sum() > tol.UNEXPLAINED_MISMATCH:
        failures.append(
            f"{int(unexplained.sum())} status mismatches no sub-pixel edge explains "
            f"({status['unexplained_off_edge']} away from any visible edge; allowed {tol.UNEXPLAINED_MISMATCH})"
        )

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
