"""Hold a frame against a reference frame with the tolerances of ``compare.tolerances``.

Used by the tests and by ``python -m compare check``: one verdict, with the
numbers behind it and the maps that show where. Nothing is judged by a blanket
threshold: every pixel either agrees within the method's stated tolerance or
is explained, pixel by pixel, by an edge closer to its centre than the method
resolves, checked with exact float64 rays and the exact distance to the solid.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.status import HIT, MISS, UNRESOLVED

from . import tolerances as tol
from .score import compare_frames


@dataclass(frozen=True)
class Tolerance:
    """What ``method`` resolves: depth along the ray (relative) and edges across it (pixels)."""

    method: str
    depth_rel: float
    edge_px: float

    def surface_slack(self, t, cos, pixel_angle: float):
        """How far a hit point at distance ``t`` may lie off the true surface.

        A marcher's hit is a point whose DE fell below eps footprints, so its
        true distance is within ``edge_px`` (MARCH_HIT_SLACK eps) footprints.
        A mesh method's hit lies on a face plane: off it along the ray by the
        depth tolerance, and across it by ``edge_px`` footprints divided by
        the cosine between ray and face (a sub-pixel shift on screen slides a
        grazing face a long way; floored at GRAZING_COS_FLOOR).
        """
        if self.method == "march":
            return t * self.edge_px * pixel_angle
        return t * (self.depth_rel + self.edge_px * pixel_angle / np.maximum(cos, tol.GRAZING_COS_FLOOR))


def tolerance(method: str, scene) -> Tolerance:
    """The tolerance ``method`` is held to; methods other than raster and march get trace's.

    March is held to its default eps, not its own setting, so a coarse eps
    fails instead of excusing itself.
    """
    if method == "march":
        footprint = tol.MARCH_EPS_PX * scene.camera.pixel_angle
        return Tolerance("march", tol.MARCH_DEPTH_FOOTPRINTS * footprint, tol.MARCH_HIT_SLACK * tol.MARCH_EPS_PX)
    if method == "raster":
        return Tolerance("raster", tol.RASTER_DEPTH_REL, tol.EDGE_JITTER_PX["raster"])
    return Tolerance(method, tol.TRACE_DEPTH_REL, tol.EDGE_JITTER_PX["trace"])


def _exact_rays(scene, rows, cols):
    """Exact float64 hits of the rays through (fractional) pixel positions: t, normal, status, directions."""
    from renderers import exact

    d = scene.camera.directions(rows, cols)
    t, normal, status, _ = exact.intersect(np.broadcast_to(np.asarray(scene.camera.eye), d.shape), d, scene.n)
    return t, normal, status, d


def _jittered(scene, rows, cols, edge_px: float):
    """Exact hits of tol.JITTER_DIRECTIONS rays ``edge_px`` pixels off each centre: (t, normal, status) stacked on axis 0."""
    found = []
    for angle in np.arange(tol.JITTER_DIRECTIONS) * 2 * np.pi / tol.JITTER_DIRECTIONS:
        t, normal, status, _ = _exact_rays(scene, rows + edge_px * np.sin(angle), cols + edge_px * np.cos(angle))
        found.append((t, normal, status))
    return tuple(np.stack(parts) for parts in zip(*found))


def on_surface(frame, scene, rows, cols, tolerance: Tolerance) -> np.ndarray:
    """Whether each hit point of ``frame`` at (rows, cols) lies within the tolerance of the true surface.

    The distance is to the surface itself (``scenes.exact.distance(signed=True)``),
    so a point pushed inside the solid is off the surface too.
    """
    from scenes import exact as exact_distance

    cam = scene.camera
    d = cam.directions(rows, cols)
    t = frame.depth[rows, cols].astype(np.float64)
    normal = frame.normal[rows, cols].astype(np.float64)
    cos = np.abs(np.einsum("ij,ij->i", d, normal)) if normal.any() else np.ones(len(t))
    off = np.abs(exact_distance.distance(np.asarray(cam.eye) + t[:, None] * d, scene.n, signed=True))
    return off <= tolerance.surface_slack(t, cos, cam.pixel_angle)


def explain_status(frame, scene, candidates: np.ndarray, tolerance: Tolerance) -> np.ndarray:
    """Which status mismatches an edge closer than the method resolves explains.

    A candidate is explained when

    * the exact ray at the pixel centre sees what the frame saw (the *other*
      frame missed the edge: only when the reference is not exact), or
    * the frame hit, its hit point is on the true surface (:func:`on_surface`)
      and no exact surface lies in front of it, or
    * the frame saw nothing (miss or unresolved) and one of the exact rays
      ``edge_px`` pixels off the centre misses too: an edge passes that close.
    """
    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows) == 0:
        return explained
    got = frame.status[rows, cols]
    depth = frame.depth[rows, cols].astype(np.float64)
    t, _, status, _ = _exact_rays(scene, rows, cols)
    hit = (got == HIT) & np.isfinite(depth) & (depth >= 0)  # a hit without a real depth is explained by nothing
    ok = np.where(got == HIT, hit & (status == HIT), status == got)
    ok[hit] &= np.abs(t[hit] - depth[hit]) <= tolerance.depth_rel * t[hit]
    if hit.any():
        nothing_in_front = t[hit] >= depth[hit] * (1.0 - tolerance.depth_rel)
        ok[hit] |= on_surface(frame, scene, rows[hit], cols[hit], tolerance) & nothing_in_front
    blank = (got != HIT) & ~ok
    if blank.any():
        _, _, jittered = _jittered(scene, rows[blank], cols[blank], tolerance.edge_px)
        ok[np.flatnonzero(blank)] = (jittered != HIT).any(axis=0)
    explained[rows, cols] = ok
    return explained


def explain_depth(frame, scene, candidates: np.ndarray, tolerance: Tolerance) -> np.ndarray:
    """Which pixels where both hit but depths differ beyond the tolerance a sub-pixel edge explains.

    The frame saw another surface than the exact centre ray: its hit point
    must lie on the true surface (:func:`on_surface`), and when it lies
    *behind* the exact hit, an exact ray ``edge_px`` pixels off the centre
    must get past the occluder (the occluder's edge passes within the
    method's resolution).
    """
    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows) == 0:
        return explained
    depth = frame.depth[rows, cols].astype(np.float64)
    t, _, _, _ = _exact_rays(scene, rows, cols)
    ok = on_surface(frame, scene, rows, cols, tolerance)
    behind = ok & (depth > t * (1.0 + tolerance.depth_rel))
    if behind.any():
        # The occluder's silhouette passes within the method's resolution when a
        # ray that close to the centre gets past it (misses it, or hits behind it).
        jt, _, jstatus = _jittered(scene, rows[behind], cols[behind], tolerance.edge_px)
        reach = ((jstatus != HIT) | (jt > t[behind] * (1.0 + tolerance.depth_rel))).any(axis=0)
        ok[np.flatnonzero(behind)] = reach
    explained[rows, cols] = ok
    return explained


def explain_normals(frame, scene, candidates: np.ndarray, tolerance: Tolerance) -> np.ndarray:
    """Which same-depth pixels with another normal than the reference's show a face that is really there.

    At a crease, or where two faces lie closer in depth than the tolerance,
    the frame may see a different face than the exact centre ray. It is
    explained when the face it reports is really there: an exact ray
    ``edge_px`` pixels off the centre sees a face with the frame's normal, or
    an exact probe ray cast back along the frame's normal from just outside
    the hit point meets, within twice the surface tolerance, a face with it.
    """
    from renderers import exact

    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows) == 0:
        return explained
    cam = scene.camera
    d = cam.directions(rows, cols)
    t = frame.depth[rows, cols].astype(np.float64)
    mine = frame.normal[rows, cols].astype(np.float64)
    mine /= np.linalg.norm(mine, axis=1, keepdims=True)  # float32 normals are unit to ~1e-7 only
    cos = np.abs(np.einsum("ij,ij->i", d, mine))
    slack = tolerance.surface_slack(t, cos, cam.pixel_angle)[:, None]
    point = np.asarray(cam.eye) + t[:, None] * d
    # Probes start just outside the reported face, at its foot and up to the
    # slack across it (the face may end within the slack of the hit point).
    helper = np.where(np.abs(mine[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(mine, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(mine, u)
    agree = np.cos(np.radians(tol.NORMAL_DEG))
    probed = np.zeros(len(rows), dtype=bool)
    for angle in [None, *(np.arange(8) * np.pi / 4)]:
        across = 0.0 if angle is None else slack * (np.cos(angle) * u + np.sin(angle) * v)
        start = point + 2.0 * slack * mine + across
        probe_t, probe_normal, probe_status, _ = exact.intersect(start, -mine, scene.n)
        probed |= ((probe_status == HIT) & (probe_t <= 4.0 * slack[:, 0])
                   & (np.einsum("ij,ij->i", probe_normal, mine) >= agree))
    _, jnormal, jstatus = _jittered(scene, rows, cols, tolerance.edge_px)
    seen_nearby = ((jstatus == HIT) & (np.einsum("kij,ij->ki", jnormal, mine) >= agree)).any(axis=0)
    explained[rows, cols] = probed | seen_nearby
    return explained


def content_failures(frame) -> tuple[list[str], np.ndarray]:
    """Failures a frame shows on its own, each naming itself, and the hit pixels that are unusable.

    A status outside 0..2; a hit with NaN, infinite or negative depth; when
    the frame has normals at all, a hit without one or with one that is not
    unit length.
    """
    failures = []
    status = np.asarray(frame.status)
    bad_status = ~np.isin(status, (MISS, HIT, UNRESOLVED))
    if bad_status.any():
        failures.append(f"status holds {np.unique(status[bad_status])[:5].tolist()} at {int(bad_status.sum())} "
                        "pixels: only 0 (miss), 1 (hit) and 2 (unresolved) mean anything")
    hit = status == HIT
    depth = np.asarray(frame.depth, dtype=np.float64)
    unusable = np.zeros(status.shape, dtype=bool)
    for problem, where in (("NaN", np.isnan(depth)), ("infinite", np.isinf(depth)), ("negative", depth < 0)):
        where = where & hit
        if where.any():
            failures.append(f"{int(where.sum())} hit pixels have {problem} depth")
            unusable |= where
    normal = np.asarray(frame.normal, dtype=np.float64)
    if normal.any():
        length = np.linalg.norm(normal, axis=-1)
        missing = hit & (length == 0)
        if missing.any():
            failures.append(f"{int(missing.sum())} hit pixels have no normal")
        skewed = hit & (length > 0) & ~(np.abs(length - 1.0) <= tol.UNIT_NORMAL_ATOL)
        if skewed.any():
            failures.append(f"{int(skewed.sum())} hit pixels have a normal that is not unit length "
                            f"(|n| from {np.nanmin(length[skewed]):.3g} to {np.nanmax(length[skewed]):.3g})")
        unusable |= missing | skewed
    return failures, unusable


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
    bad = ~np.isin(status, (MISS, HIT, UNRESOLVED))
    if content and bad.any():
        raise ValueError(f"status holds {np.unique(status[bad])[:5].tolist()} at {int(bad.sum())} pixels: "
                         "use only 0 (miss), 1 (hit) and 2 (unresolved)")
    hit = status == HIT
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


def check(frame, reference, scene, edge_px: int = tol.EDGE_PX, tolerances: str | None = None, traced=None) -> dict:
    """Compare ``frame`` (a Frame, or a dict of your arrays: see :func:`as_frame`)
    with ``reference`` and judge it.

    Parameters
    ----------
    frame, reference : Frame or dict
    scene : scenes.Scene
        The scene both show (the exact rays and distances of the explanations use it).
    edge_px : int
        Width of the visible-edge band the status summary splits mismatches by.
    tolerances : str, optional
        Hold the frame to this method's tolerances (default: the frame's own
        method; unknown methods get trace's).
    traced : (H, W) bool array, optional
        Where a sampled reference was traced (``compare.crosscheck``): its
        feature edges are found between traced pixels only.

    Returns
    -------
    dict
        ``passed`` (bool), ``failures`` (one line each), ``summary`` (from
        :func:`compare.score.compare_frames`, plus how each pixel was judged:
        ``status`` gains ``explained_subpixel`` and ``unexplained``,
        ``depth_judged`` counts ``same_surface``, ``subpixel_edge`` and
        ``unexplained`` pixels where both hit with the depth error on the
        first, ``normal_judged`` likewise) and ``maps``.
    """
    frame, reference = as_frame(frame), as_frame(reference)
    rule = tolerance(tolerances or frame.method, scene)
    failures, unusable = content_failures(frame)
    if not np.isin(frame.status, (MISS, HIT, UNRESOLVED)).all():
        return {"passed": False, "failures": failures, "summary": {"method": frame.method, "vs": reference.method},
                "maps": {}}
    summary, maps = compare_frames(frame, reference, edge_px=edge_px, flip=False, traced=traced)
    summary["tolerance"] = {"method": rule.method, "depth_rel": rule.depth_rel, "edge_px": rule.edge_px}

    # Every status mismatch must be explained by an edge closer to the pixel
    # centre than this method resolves; visible or not, none may be left over.
    mismatch = maps["status"]
    explained = explain_status(frame, scene, mismatch, rule)
    unexplained = mismatch & ~explained
    maps["status_unexplained"] = unexplained
    status = summary["status"]
    status["explained_subpixel"] = int(explained.sum())
    status["unexplained"] = int(unexplained.sum())
    status["unexplained_off_edge"] = int((unexplained & maps["status_off_edge"]).sum())
    if status["unexplained"] > tol.UNEXPLAINED_MISMATCH:
        failures.append(f"{status['unexplained']} status mismatches no sub-pixel edge explains "
                        f"({status['unexplained_off_edge']} away from any visible edge; allowed {tol.UNEXPLAINED_MISMATCH})")

    # Depth on every pixel where both hit: the same surface within the
    # tolerance, or another surface that a sub-pixel edge explains.
    both = (frame.status == HIT) & (reference.status == HIT) & ~unusable
    t_ref = reference.depth.astype(np.float64)
    rel = np.full(both.shape, np.nan)
    rel[both] = np.abs(frame.depth[both].astype(np.float64) - t_ref[both]) / t_ref[both]
    same = both & (rel <= rule.depth_rel)
    edge = explain_depth(frame, scene, both & ~same, rule)
    bad_depth = both & ~same & ~edge
    maps["depth_unexplained"] = bad_depth
    same_rel = rel[same]
    summary["depth_judged"] = {
        "count": int(both.sum()), "same_surface": int(same.sum()), "subpixel_edge": int(edge.sum()),
        "unexplained": int(bad_depth.sum()), "limit_rel": rule.depth_rel,
        "rel_p99": float(np.percentile(same_rel, 99)) if same_rel.size else float("nan"),
        "rel_max": float(same_rel.max()) if same_rel.size else float("nan"),
    }
    if bad_depth.any():
        failures.append(f"{int(bad_depth.sum())} pixels where both hit have depth off by up to "
                        f"{np.nanmax(rel[bad_depth]):.2e} relative (allowed {rule.depth_rel:.2e}) on no true surface")
    if not both.any():
        failures.append("no pixel where both hit: depth was not judged (aim the camera at the object)")

    # Normals where the surface is the same: the same face, or a crease within reach.
    if summary["normal"] is not None and np.asarray(frame.normal).any():
        angle = np.nan_to_num(maps["normal_deg"], nan=180.0)
        off = same & (angle > tol.NORMAL_DEG)
        crease = explain_normals(frame, scene, off, rule)
        bad_normal = off & ~crease
        maps["normal_unexplained"] = bad_normal
        judged = same & ~crease
        summary["normal_judged"] = {
            "count": int(same.sum()), "crease": int(crease.sum()), "unexplained": int(bad_normal.sum()),
            "deg_max": float(angle[judged & ~bad_normal].max()) if (judged & ~bad_normal).any() else float("nan"),
        }
        if bad_normal.any():
            failures.append(f"{int(bad_normal.sum())} pixels on the same surface have normals off by up to "
                            f"{angle[bad_normal].max():.3g} deg (allowed {tol.NORMAL_DEG})")
    return {"passed": not failures, "failures": failures, "summary": summary, "maps": maps}
