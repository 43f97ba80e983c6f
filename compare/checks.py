"""Hold a frame against a reference frame with the tolerances of ``compare.tolerances`` (:func:`check`): one
verdict, with the numbers behind it and the maps that show where, for the tests and ``python -m compare
check``. Nothing is judged by a blanket threshold: every pixel either agrees within the method's stated
tolerance or is explained, pixel by pixel, by an edge closer to its centre than the method resolves. Why each
model is what it is: ``compare/CHECK_DIAGNOSIS.md``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.status import HIT, MISS, UNRESOLVED

from . import tolerances as tol
from .score import compare_frames


@dataclass(frozen=True)
class Tolerance:
    """What ``method`` resolves: depth along the ray (relative) and where it places edges.

    ``edge_px`` is how far off float64 the method may place an edge: on the
    image plane in pixels when ``screen`` (raster's sub-pixel grid), else as
    an angle about the centre ray in pixel angles (a float32 ray, march's eps
    cone). ``source`` says where the figure comes from. ``vertex_px``:
    raster's float32 corner positions, before snapping, from which its depth
    is set up. ``kind``: the technique record's ``tolerance`` (``renderers.registry.TOLERANCE_KINDS``).
    """

    method: str
    kind: str
    depth_rel: float
    edge_px: float
    screen: bool = False
    source: str = ""
    vertex_px: float = 0.0

    @property
    def coverage(self) -> bool:
        """Whether a mismatch is explained by what each triangle may cover (``compare.coverage``); a marcher's by
        its eps cone instead."""
        return self.kind != "march eps"

    def surface_slack(self, t, pixel_angle: float):
        """How far a march hit point at distance ``t`` may lie off the true surface.

        A marcher's hit is a point whose DE fell below eps footprints, so its
        true distance is within ``edge_px`` (MARCH_HIT_SLACK eps) footprints.
        """
        return t * self.edge_px * pixel_angle


def subpixel_bits() -> tuple[int, str]:
    """GL's sub-pixel grid, ``(bits, where the number comes from)``: asked of GL, else the spec's minimum."""
    from renderers import gl

    try:
        return gl.subpixel_bits(), f"GL_SUBPIXEL_BITS of {gl.renderer_info()['GL_RENDERER']}"
    except gl.GLUnavailable:
        return tol.SPEC_MIN_SUBPIXEL_BITS, "no GL here: the OpenGL spec's minimum GL_SUBPIXEL_BITS"


def raster_transform_px(scene) -> float:
    """A bound, in pixels per axis, on the float32 rounding of a vertex's window position in GL.

    The clip coordinates ``M (v, 1)`` round by ``RASTER_CLIP_ROUNDINGS u`` of
    ``sum |M_ij| |v_j|`` (every vertex lies in [-1, 1]^3); dividing by w and
    the viewport transform ``ndc W/2 + W/2`` add ``u (4 |ndc| + 1) W/2``. w and
    |ndc| are bounded by the level-0 corners (the hull's extremes); corners
    behind the eye leave the bound to the near plane.
    """
    from renderers.raster import clip_planes, view_projection
    from scenes.sierpinski import VERTICES

    u = 2.0**-24
    near, far = clip_planes(scene)
    matrix = view_projection(scene, near, far, reversed_z=True)
    clip = np.c_[VERTICES, np.ones(4)] @ matrix.T
    w = np.maximum(clip[:, 3], near)
    sums = np.abs(matrix).sum(axis=1)
    worst = 0.0
    for axis, side in ((0, scene.camera.width), (1, scene.camera.height)):
        ndc = np.abs(clip[:, axis] / w).max()
        worst = max(worst, u * side / 2 * (tol.RASTER_CLIP_ROUNDINGS * (sums[axis] + ndc * sums[3]) / w.min()
                                           + 4 * ndc + 1))
    return worst


def trace_turn_px(scene) -> float:
    """A bound on the turn of a float32 ray, in pixel angles: TRACE_RAY_ROUNDINGS u (1 + |eye| / t_near)."""
    from scenes import exact as exact_distance

    eye = np.asarray(scene.camera.eye)
    nearest = float(exact_distance.distance(eye[None], 0)[0])  # to the level-0 tetrahedron, the hull of every level
    nearest = max(nearest, 1e-3 * float(np.linalg.norm(eye)))
    return tol.TRACE_RAY_ROUNDINGS * 2.0**-24 * (1.0 + float(np.linalg.norm(eye)) / nearest) / scene.camera.pixel_angle


def _march_tolerance(method: str, scene, subpixel_bits=None) -> Tolerance:
    footprint = tol.MARCH_EPS_PX * scene.camera.pixel_angle
    return Tolerance(method, "march eps", tol.MARCH_DEPTH_FOOTPRINTS * footprint, tol.MARCH_HIT_SLACK * tol.MARCH_EPS_PX,
                     source=f"{tol.MARCH_HIT_SLACK:g} x the default eps ({tol.MARCH_EPS_PX:g} pixel footprints)")


def _raster_tolerance(method: str, scene, bits=None) -> Tolerance:
    bits, source = subpixel_bits() if bits is None else (int(bits), "GL_SUBPIXEL_BITS of the GL that drew the frame")
    transform = raster_transform_px(scene)
    edge = np.sqrt(2.0) * (2.0 ** -(bits + 1) + transform)
    return Tolerance(method, "snapped raster", tol.RASTER_DEPTH_REL, float(edge), screen=True,
                     source=f"{source} = {bits}: snapped to 1/{2**bits} px, plus float32 transform rounding",
                     vertex_px=float(np.sqrt(2.0) * transform))


def _ray_tolerance(method: str, scene, subpixel_bits=None) -> Tolerance:
    return Tolerance(method, "float32 rays", tol.TRACE_DEPTH_REL, trace_turn_px(scene),
                     source=f"float32 rays: {tol.TRACE_RAY_ROUNDINGS} roundings of u (1 + |eye| / t)")


_TOLERANCES = {"march eps": _march_tolerance, "snapped raster": _raster_tolerance, "float32 rays": _ray_tolerance}


def tolerance(method: str, scene, subpixel_bits: int | None = None) -> Tolerance:
    """The tolerance ``method`` is held to: the one its technique record names (``Technique.tolerance``); a method
    of the user's own (a frame file of theirs), float32 rays'.

    March is held to its default eps, not its own setting, so a coarse eps
    fails instead of excusing itself. ``subpixel_bits``: the sub-pixel grid of the GL that drew a raster frame
    (a browser's), where it is not this process's GL's.
    """
    from renderers import registry

    kind = registry.technique(method).tolerance if method in registry.METHODS else "float32 rays"
    return _TOLERANCES[kind](method, scene, subpixel_bits)


def _exact_rays(scene, rows, cols):
    """Exact float64 hits of the centre rays of pixels (rows, cols): t, normal, status, directions."""
    from renderers import exact

    d = scene.camera.directions(rows, cols)
    t, normal, status, _ = exact.intersect(np.broadcast_to(np.asarray(scene.camera.eye), d.shape), d, scene.n)
    return t, normal, status, d


def _jittered(scene, rows, cols, edge_px: float):
    """Exact hits of tol.JITTER_DIRECTIONS rays turned by ``edge_px`` pixel angles off each centre ray,
    in a ring about it: (t, normal, status) stacked on axis 0."""
    from renderers import exact

    from .coverage import across

    d = scene.camera.directions(rows, cols)
    e1, e2 = across(d)
    turn = np.tan(edge_px * scene.camera.pixel_angle)
    eye = np.broadcast_to(np.asarray(scene.camera.eye), d.shape)
    found = []
    for angle in np.arange(tol.JITTER_DIRECTIONS) * 2 * np.pi / tol.JITTER_DIRECTIONS:
        ray = d + turn * (np.cos(angle) * e1 + np.sin(angle) * e2)
        t, normal, status, _ = exact.intersect(eye, ray / np.linalg.norm(ray, axis=1, keepdims=True), scene.n)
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
    off = np.abs(exact_distance.distance(np.asarray(cam.eye) + t[:, None] * d, scene.n, signed=True))
    return off <= tolerance.surface_slack(t, cam.pixel_angle)


def explain_status(frame, scene, candidates: np.ndarray, tolerance: Tolerance) -> np.ndarray:
    """Which status mismatches an edge closer than the method resolves explains.

    A candidate is explained when

    * the exact ray at the pixel centre sees what the frame saw (the *other*
      frame missed the edge: only when the reference is not exact), or
    * the frame hit, its hit point is on the true surface (:func:`on_surface`)
      and no exact surface lies in front of it, or
    * the frame saw nothing (miss or unresolved) and one of the exact rays
      turned ``edge_px`` pixel angles off the centre misses too: an edge
      passes that close, or
    * the frame ran out of steps (unresolved, its steps the default budget)
      where the ray runs so long so near a surface (grazing a face, or
      passing just outside eps of one) that the march may need more
      (:func:`may_run_out_of_steps`).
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
    spent = (got == UNRESOLVED) & ~ok & (status == HIT)
    if frame.steps is not None:
        spent &= frame.steps[rows, cols] >= tol.MARCH_MAX_STEPS
    if spent.any():
        ok[spent] = may_run_out_of_steps(scene, rows[spent], cols[spent])
    explained[rows, cols] = ok
    return explained


def may_run_out_of_steps(scene, rows, cols) -> np.ndarray:
    """Whether the march at its defaults may spend its step budget before it reaches a surface, for each ray.

    See ``tolerances.MARCH_MAX_STEPS``. The march moves at most relax x DE a
    step and its DE may under-estimate the distance MARCH_HIT_SLACK-fold, so
    it may take MARCH_HIT_SLACK / relax times the steps of a sphere trace with
    the exact distance (``scenes.exact.distance``), from where its bound
    starts the ray (the level-0 hull pushed out by twice the hit threshold at
    the sphere's far side, as march.frag does) to where the exact distance
    falls below the hit threshold (there the march hits, whatever its DE). A
    ray still short of that after MARCH_MAX_STEPS x relax / MARCH_HIT_SLACK
    exact steps is one the march may not finish.
    """
    from renderers.march.common import SPHERE_MARGIN
    from scenes import exact as exact_distance
    from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS

    cam = scene.camera
    d = cam.directions(rows, cols)
    eye = np.asarray(cam.eye)
    threshold = tol.MARCH_EPS_PX * cam.pixel_angle  # per unit of t
    radius = CIRCUMRADIUS * SPHERE_MARGIN
    b = d @ eye
    root = np.sqrt(np.maximum(b * b - (eye @ eye - radius * radius), 0.0))
    t_exit = -b + root
    push = 2.0 * threshold * t_exit + 1e-6 * (np.linalg.norm(eye) + radius)
    along = d @ FACE_NORMALS.T
    room = 1.0 / np.sqrt(3.0) + push[:, None] - eye @ FACE_NORMALS.T  # face k of the pushed-out hull: n_k . p <= 1/sqrt(3) + push
    entry = np.where(along < 0, room / np.where(along < 0, along, -1.0), -np.inf).max(axis=1)
    t = np.maximum(np.maximum(entry, -b - root), 0.0)
    going = np.ones(len(t), dtype=bool)
    for _ in range(int(np.ceil(tol.MARCH_MAX_STEPS * tol.MARCH_RELAX / tol.MARCH_HIT_SLACK))):
        at = np.flatnonzero(going)
        if not len(at):
            break
        dist = exact_distance.distance(eye + t[at, None] * d[at], scene.n)
        done = (dist < threshold * t[at]) | (t[at] > t_exit[at])
        going[at[done]] = False
        t[at[~done]] += dist[~done]
    return going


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
    """Which same-depth march pixels with another normal than the reference's show a face that is really there.

    A march reports the normal of the face its DE finds nearest its hit
    point, which lies within the hit slack (``surface_slack``) of it: at a
    crease, or where leaves are smaller than the slack (n = 12 on small
    images), that can be another face than the exact centre ray's. It is
    explained when a face with the frame's normal lies within the slack of
    the frame's hit point (:func:`compare.surface.faces_near`).
    """
    from scenes.sierpinski import FACE_NORMALS

    from .surface import faces_near

    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows) == 0:
        return explained
    cam = scene.camera
    d = cam.directions(rows, cols)
    t = frame.depth[rows, cols].astype(np.float64)
    mine = frame.normal[rows, cols].astype(np.float64)
    mine /= np.linalg.norm(mine, axis=1, keepdims=True)  # float32 normals are unit to ~1e-7 only
    slack = tolerance.surface_slack(t, cam.pixel_angle)
    near = faces_near(np.asarray(cam.eye) + t[:, None] * d, scene.n, slack)  # (P, 4)
    agree = (mine @ FACE_NORMALS.T) >= np.cos(np.radians(tol.NORMAL_DEG))
    explained[rows, cols] = (near & agree).any(axis=1)
    return explained


def content_failures(frame) -> tuple[list[str], np.ndarray]:
    """Failures a frame shows on its own, each naming itself, and the hit pixels that are unusable.

    A status outside 0..2; a hit with NaN, infinite or negative depth; when
    the frame has normals at all, a hit without one, with a NaN or infinite one,
    or with one that is not unit length.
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
    if normal.any():  # NaN counts as any: a frame of NaN normals has normals, all of them broken
        length = np.linalg.norm(normal, axis=-1)
        broken = hit & ~np.isfinite(normal).all(axis=-1)
        if broken.any():
            failures.append(f"{int(broken.sum())} hit pixels have a NaN or infinite normal")
        missing = hit & (length == 0)
        if missing.any():
            failures.append(f"{int(missing.sum())} hit pixels have no normal")
        skewed = hit & np.isfinite(length) & (length > 0) & ~(np.abs(length - 1.0) <= tol.UNIT_NORMAL_ATOL)
        if skewed.any():
            failures.append(f"{int(skewed.sum())} hit pixels have a normal that is not unit length "
                            f"(|n| from {np.nanmin(length[skewed]):.3g} to {np.nanmax(length[skewed]):.3g})")
        unusable |= broken | missing | skewed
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



def as_frame(frame, name: str = "frame", size=None):
    """A Frame, or a dict of your own arrays (``depth``, ``status``, optional ``normal``,
    ``color``, ``method``) turned into one by :func:`frame_from_arrays`; methods
    other than raster/march are held to trace's tolerances.

    ValueError (naming ``name``) for anything else, and for a frame whose
    (H, W) is not ``size`` (width, height) when given.
    """
    from renderers.frame import Frame

    if isinstance(frame, dict):
        frame = frame_from_arrays(frame, method=frame.get("method", "yours"))
    elif not isinstance(frame, Frame):
        raise ValueError(f"{name} must be a renderers.Frame (from renderers.render) or a dict of arrays "
                         f"(depth and status (H, W), optional normal (H, W, 3)), got {type(frame).__name__}")
    if size is not None and frame.status.shape != (size[1], size[0]):
        raise ValueError(f"{name} is {frame.status.shape[1]}x{frame.status.shape[0]} but the scene's camera is "
                         f"{size[0]}x{size[1]}: render it with that scene, or pass the scene it was rendered with")
    return frame


def _explain(kind: str, frame, scene, candidates: np.ndarray, rule: Tolerance) -> np.ndarray:
    """Which ``candidates`` (an (H, W) mask) the method's resolution explains; ``kind`` is status, depth or normal.

    Mesh methods: what the frame shows must be something the method may show
    there (:func:`compare.coverage.explained`); march: the eps-cone tests of
    :func:`explain_status`, :func:`explain_depth` and :func:`explain_normals`.
    """
    if not rule.coverage:
        return {"status": explain_status, "depth": explain_depth, "normal": explain_normals}[kind](
            frame, scene, candidates, rule)
    from . import coverage

    explained = np.zeros_like(candidates)
    rows, cols = np.nonzero(candidates)
    if len(rows):
        back_faces = not frame.stats.get("culled", False)  # raster culls them wherever that changes nothing
        explained[rows, cols] = coverage.explained(frame, scene, rows, cols, rule.edge_px, rule.depth_rel,
                                                   rule.screen, back_faces, rule.vertex_px)
    return explained


def check(frame, reference, scene, edge_px: int = tol.EDGE_PX, tolerances: str | None = None, traced=None,
          subpixel_bits: int | None = None) -> dict:
    """Compare ``frame`` (a Frame, or a dict of your arrays: see :func:`as_frame`)
    with ``reference`` and judge it.

    A pixel that does not agree is explained with exact float64 rays and the exact distance to the solid: for
    the mesh methods by what each tetrahedron may cover (``compare.coverage``), for march by its eps cone, its
    hit slack and its step budget.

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
    subpixel_bits : int, optional
        The sub-pixel grid of the GL that drew a raster frame, where it is not
        this process's (a browser's); default: asked of this process's GL.

    Returns
    -------
    dict
        ``passed`` (bool), ``failures`` (one line each), ``summary`` (from
        :func:`compare.score.compare_frames`, plus how each pixel was judged:
        ``status`` gains ``explained_subpixel`` and ``unexplained``,
        ``depth_judged`` counts ``same_surface``, ``subpixel_edge`` and
        ``unexplained`` pixels where both hit with the depth error on the
        first, ``normal_judged`` likewise; ``tolerance`` the resolution held
        to and where it comes from) and ``maps`` (``status_unexplained``,
        ``depth_unexplained``, ``depth_rel``, ``normal_unexplained``, ...).

    Raises
    ------
    ValueError
        When ``frame`` or ``reference`` is neither a Frame nor a dict of
        arrays, when either's size is not the scene camera's, or when
        ``scene`` is not a ``scenes.Scene``.
    """
    from scenes import Scene

    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a scenes.Scene (the level and camera both frames show), "
                         f"got {type(scene).__name__}")
    frame = as_frame(frame, "frame", scene.camera.size)
    reference = as_frame(reference, "reference", scene.camera.size)
    rule = tolerance(tolerances or frame.method, scene, subpixel_bits)
    failures, unusable = content_failures(frame)
    if not np.isin(frame.status, (MISS, HIT, UNRESOLVED)).all():
        return {"passed": False, "failures": failures, "summary": {"method": frame.method, "vs": reference.method},
                "maps": {}}
    summary, maps = compare_frames(frame, reference, edge_px=edge_px, flip=False, traced=traced)
    summary["tolerance"] = {"method": rule.method, "depth_rel": rule.depth_rel, "edge_px": rule.edge_px,
                            "edge_on": "image plane" if rule.screen else "angle about the ray", "source": rule.source}

    # Every status mismatch must be explained by an edge closer to the pixel
    # centre than this method resolves; visible or not, none may be left over.
    mismatch = maps["status"]
    explained = _explain("status", frame, scene, mismatch, rule)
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
    edge = _explain("depth", frame, scene, both & ~same, rule)
    bad_depth = both & ~same & ~edge
    maps["depth_unexplained"] = bad_depth
    maps["depth_rel"] = rel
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
        crease = _explain("normal", frame, scene, off, rule)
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
