"""What a mesh method (raster, trace) may show at a pixel centre, given how finely it places edges on screen: the
faces it may show (:func:`candidates`) and whether a frame's pixel is one of them (:func:`explained`), in
float64, sharing no code with the renderers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS, VERTICES

from . import tolerances as tol

# Points nearer the eye plane than this (world units, along the view axis)
# cannot be projected; a tetrahedron with such a corner is judged by its exact
# ray test alone (sure when the centre ray enters it, else none).
_MIN_VIEW_DEPTH = 1e-9
# The six corner pairs of a tetrahedron, and for each the other two corners.
_PAIRS = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)])
_OTHERS = np.array([(2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1)])
_TRIPLES = np.array([(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)])
# Face k's edges: the pairs without corner k.
_FACE_PAIRS = np.array([[i for i, pair in enumerate(_PAIRS) if k not in pair] for k in range(4)])


@dataclass(frozen=True)
class Candidates:
    """Faces a method may show at the pixels asked about, one row per (pixel, face).

    ``pixel`` indexes the pixels asked about; ``t`` is the face plane's
    distance along the centre ray, ``normal`` its outward normal, ``low`` and
    ``high`` the depths the method may show for it. ``nothing`` (one per
    pixel) says whether the method may show nothing there.
    """

    pixel: np.ndarray
    t: np.ndarray
    normal: np.ndarray
    low: np.ndarray
    high: np.ndarray
    nothing: np.ndarray


def across(d):
    """Two unit vectors perpendicular to each unit direction ``d`` (N, 3) and to each other."""
    helper = np.where(np.abs(d[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(d, e1)


class _ScreenView:
    """Positions on the image plane, in pixels: pixel (i, j)'s centre at (j, i). Raster's view (GL snaps here)."""

    def __init__(self, camera, rows, cols):
        self.camera = camera
        self.centres = np.stack([cols, rows], axis=-1).astype(np.float64)
        f, r, u = camera.basis()
        self.axes = (f, r, u)
        self.angle_per_px = camera.pixel_angle * camera.axis_cosines()[rows, cols]  # the larger of the two directions
        self.principal = np.array([(camera.width - 1) / 2.0, (camera.height - 1) / 2.0])  # where the view axis lands

    def project(self, owner, points):
        f, r, u = self.axes
        camera = self.camera
        v = points - np.asarray(camera.eye)
        z = v @ f
        safe = np.where(z > _MIN_VIEW_DEPTH, z, 1.0)
        scale = 1.0 / camera.pixel_angle  # pixels per unit of the image plane, along both axes
        col = (v @ r) / safe * scale + (camera.width - 1) / 2.0
        row = -(v @ u) / safe * scale + (camera.height - 1) / 2.0
        return np.stack([col, row], axis=-1), z


class _RayView:
    """Angles about each pixel's centre ray, in units of the camera's pixel angle: a float32 ray's view.

    Rounding a ray turns it by an angle, the same in every direction; these
    coordinates measure that angle, wherever the pixel lies in the image.
    """

    def __init__(self, camera, rows, cols):
        self.camera = camera
        d = camera.directions(rows, cols)
        self.frames = np.stack([d, *across(d)], axis=1)  # (P, 3, 3)
        self.centres = np.zeros((len(d), 2))
        self.angle_per_px = np.full(len(d), camera.pixel_angle)
        self.principal = np.zeros(2)

    def project(self, owner, points):
        frame = self.frames[owner]  # (M, 3, 3)
        v = points - np.asarray(self.camera.eye)  # (M, k, 3)
        local = np.einsum("mkj,mij->mki", v, frame)
        z = local[..., 0]
        safe = np.where(z > _MIN_VIEW_DEPTH, z, 1.0)
        return local[..., 1:] / safe[..., None] / self.camera.pixel_angle, z


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def segment_distance(p, a, b):
    """Distance from points ``p`` to segments ``ab`` (..., D), any dimension D."""
    ab, ap = b - a, p - a
    length2 = (ab * ab).sum(axis=-1)
    s = np.clip((ap * ab).sum(axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(ap - s[..., None] * ab, axis=-1)


class _Outline:
    """A projected tetrahedron about a point: its six corner-pair segments and which triangles hold the point.

    Face k's triangle (corners other than k) is triple k; the hull is the
    union of the four (so the point is inside when one holds it) and its edges
    are the pairs with the other two corners on one side. Every edge of a face
    or of the hull is one of the six segments, whose distances are computed once.
    """

    def __init__(self, p, corners):
        a, b = corners[:, _PAIRS[:, 0]], corners[:, _PAIRS[:, 1]]  # (M, 6, 2)
        self.segment = segment_distance(p[:, None, :], a, b)  # (M, 6)
        side = [_cross(b - a, corners[:, _OTHERS[:, k]] - a) for k in (0, 1)]
        self.on_hull = (side[0] * side[1]) >= 0
        inside = []
        for triple in _TRIPLES:
            u, v, w = (corners[:, i] for i in triple)
            d1, d2, d3 = _cross(v - u, p - u), _cross(w - v, p - v), _cross(u - w, p - w)
            inside.append(((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0)))
        self.in_face = np.stack(inside, axis=1)  # (M, 4)
        # Face k's smallest height: twice its area over its longest edge.
        heights = []
        for triple in _TRIPLES:
            u, v, w = (corners[:, i] for i in triple)
            longest = np.max([np.linalg.norm(v - u, axis=-1), np.linalg.norm(w - v, axis=-1),
                              np.linalg.norm(u - w, axis=-1)], axis=0)
            heights.append(np.abs(_cross(v - u, w - u)) / np.where(longest > 0, longest, 1.0))
        self.height = np.stack(heights, axis=1)  # (M, 4)

    def hull(self):
        """Signed distance to the hull's boundary: positive inside."""
        inside = self.in_face.any(axis=1)
        along = np.where(self.on_hull, self.segment, np.inf).min(axis=1)
        return np.where(inside, along, -self.segment.min(axis=1))  # outside, the nearest segment is a hull edge

    def face(self, k: int):
        """Signed distance to face k's triangle: positive inside."""
        edge = self.segment[:, _FACE_PAIRS[k]].min(axis=1)
        return np.where(self.in_face[:, k], edge, -edge)


def hull_signed_distance(p, corners):
    """Signed distance from ``p`` (M, 2) to the convex hull of four points ``corners`` (M, 4, 2): positive inside."""
    return _Outline(p, corners).hull()


def near_tetrahedra(scene, view, radius):
    """Level-n tetrahedra whose projection may pass within ``radius`` pixels of each centre (a superset).

    Every tetrahedron is found by descending the hierarchy: a child lies inside its parent, so a parent whose
    projection passes farther than the radius from the centre has no child nearer.

    Parameters
    ----------
    view : _ScreenView or _RayView
        The pixels' centres and how points are projected about them.
    radius : (P,) float
        Search radius per centre, in the view's pixels.

    Returns
    -------
    owner : (M,) int
        Which centre each tetrahedron was found for.
    corners : (M, 4, 3) float64
        Its corners, corner k playing the role of ``VERTICES[k]`` (exact dyadic values).
    """
    owner = np.arange(len(view.centres))
    centre = np.zeros((len(owner), 3))
    pixel_angle = view.camera.pixel_angle
    for level in range(scene.n + 1):
        # A node lies in its circumsphere (radius rho about its centre), whose
        # image lies within rho sqrt(2 + x^2 + y^2) / (z - rho) of the centre's
        # image (x, y on the image plane, z its depth): a cheap superset of its
        # projection, enough to prune by. The leaves' exact outlines are the caller's.
        rho = CIRCUMRADIUS * np.ldexp(1.0, -level)
        flat, z = view.project(owner, centre[:, None, :])
        flat, z = flat[:, 0], z[:, 0]
        image = (flat - view.principal) * pixel_angle
        reach = rho * np.sqrt(2.0 + (image * image).sum(axis=1)) / np.maximum(z - rho, _MIN_VIEW_DEPTH) / pixel_angle
        near = np.linalg.norm(flat - view.centres[owner], axis=1) <= reach + radius[owner]
        keep = (z - rho <= _MIN_VIEW_DEPTH) | near
        owner, centre = owner[keep], centre[keep]
        if level == scene.n:
            return owner, centre[:, None, :] + np.ldexp(VERTICES, -level)[None]
        if 4 * len(owner) > MAX_CANDIDATES:
            raise _PastBound(level + 1, 4 * len(owner))
        # Child i is its parent halved about corner i: centre + 2**-level * VERTICES[i] / 2.
        owner = np.repeat(owner, 4)
        centre = (centre[:, None, :] + np.ldexp(VERTICES, -level - 1)[None]).reshape(-1, 3)
    raise AssertionError("unreachable")


def candidates(scene, rows, cols, edge_px: float, depth_rel: float, screen: bool,
               back_faces: bool = True, vertex_px: float = 0.0) -> Candidates:
    """The faces a method placing edges within ``edge_px`` pixels may show at pixels (rows, cols).

    ``screen``: ``edge_px`` is a distance on the image plane (raster's
    sub-pixel grid); otherwise an angle about the centre ray, in pixel angles
    (a float32 ray's rounding). ``back_faces``: whether the method draws back
    faces at all (raster culls them; at a silhouette a float32 ray may meet
    the back face that shares the silhouette edge). ``vertex_px``: how far
    raster's float32 corners may lie off before snapping (its depth is set up
    from them).

    A mesh method decides coverage per triangle. Its triangles' edges land on screen a little off where
    float64 puts them: raster snaps every projected vertex to GL's sub-pixel grid (and rounds the float32
    vertex transform before that), trace intersects float32 rays with float32 arithmetic. Each tetrahedron's
    faces share their vertices, so its silhouette moves as a whole and no ray slips between two of its faces;
    but two different tetrahedra move apart, each by up to the method's ``edge_px``.

    So for each pixel centre and each level-n tetrahedron near it, float64 says whether the centre lies inside
    the tetrahedron's projected silhouette by more than ``edge_px`` (*sure*: the method covers it too), within
    ``edge_px`` of it (*maybe*) or outside by more (*none*). The method may show:

    * nothing, when no tetrahedron is sure;
    * face F of tetrahedron A, when A is sure or maybe, the centre lies within
      ``edge_px`` of F's projected triangle, F faces the eye (or is seen so nearly
      edge-on that moving its corners by ``edge_px`` can turn its winding), and no
      sure tetrahedron lies wholly in front of F at the centre (depths compared
      over the range each face may show: see :func:`_depth_range`).
    """
    camera = scene.camera
    rows, cols = np.asarray(rows), np.asarray(cols)
    count = len(rows)
    view = (_ScreenView if screen else _RayView)(camera, rows, cols)
    edge_px = np.full(count, float(edge_px))
    owner, corners = near_tetrahedra(scene, view, edge_px)
    eye = np.asarray(camera.eye)
    d = camera.directions(rows, cols)[owner]  # (M, 3) centre rays
    centres = view.centres
    flat, z = view.project(owner, corners)
    exact_only = (z <= _MIN_VIEW_DEPTH).any(axis=1)
    margin = edge_px[owner]

    # Face k's plane: normal FACE_NORMALS[k], through any corner but k (corner k+1 mod 4).
    face_point = corners[:, (np.arange(4) + 1) % 4]  # (M, 4, 3)
    along = d @ FACE_NORMALS.T  # (M, 4): n_k . d
    ahead = np.einsum("mkj,kj->mk", face_point - eye, FACE_NORMALS)  # n_k . (a_k - eye)
    t_face = np.divide(ahead, along, out=np.full_like(ahead, np.inf), where=along != 0)
    front = ahead < 0  # the eye sees face k's outer side
    enter = np.where(along < 0, t_face, -np.inf).max(axis=1)  # the centre ray's slab entry and exit
    leave = np.where(along > 0, t_face, np.inf).min(axis=1)
    entered = (enter <= leave) & (leave > 0)

    outline = _Outline(centres[owner], np.where(exact_only[:, None, None], 0.0, flat))
    silhouette = np.where(exact_only, np.where(entered, np.inf, -np.inf), outline.hull())
    sure = silhouette > margin
    maybe = ~sure & (silhouette >= -margin)
    low, high = _depth_range(camera, screen, corners, flat, centres[owner], d, along, ahead, vertex_px, margin,
                             depth_rel)

    # A sure tetrahedron blocks every face behind its entry (beyond both ranges).
    entry_face = np.argmax(np.where(along < 0, t_face, -np.inf), axis=1)
    front_of = np.where(sure, high[np.arange(len(owner)), entry_face], np.inf)
    first, second = _two_smallest(owner, front_of, count)
    blocker = np.where(front_of == first[owner], second[owner], first[owner])  # another tetrahedron's

    face_distance = np.stack([outline.face(k) for k in range(4)], axis=1)  # (M, 4)
    face_distance = np.where(exact_only[:, None], np.where(front, np.inf, -np.inf), face_distance)
    shown = (sure | maybe)[:, None] & (face_distance >= -margin[:, None]) & np.isfinite(low)
    # A face seen so nearly edge-on that moving its corners by ``margin`` can
    # turn its winding may be drawn as a front face (measured: raster drew a
    # back face 0.16 degrees from edge-on, snapped to front).
    facing = front | (outline.height <= 2.0 * margin[:, None])
    if back_faces:
        facing |= (np.abs(silhouette) <= margin)[:, None]
    shown &= facing
    shown &= blocker[:, None] >= low
    m, k = np.nonzero(shown)
    nothing = np.ones(count, dtype=bool)
    nothing[owner[sure]] = False
    return Candidates(pixel=owner[m], t=t_face[m, k], normal=FACE_NORMALS[k], low=low[m, k], high=high[m, k],
                      nothing=nothing)


def _depth_range(camera, screen, corners, flat, centres, d, along, ahead, vertex_px, edge_px, depth_rel):
    """The depths (along each centre ray) each face may show there, (M, 4) each: low and high (inf: any).

    * raster (``screen``): GL decides coverage with snapped corners but sets
      up the depth plane from their float32 positions (measured: the depth a
      raster pixel shows is its face's plane at the centre, not the snapped
      one's), interpolating window depth, an affine function of 1 / z (view
      depth), and extrapolating it where the centre lies outside the
      triangle. Corners off by up to ``vertex_px`` pixels change 1 / z at the
      centre by at most sum |barycentric| x (its gradient on the image x
      ``vertex_px`` + its own rounding, ``depth_rel``): a face seen nearly
      edge-on (its plane passing near the eye) may show nearly any depth;
    * float32 rays: a ray turned by up to ``edge_px`` pixel angles meets the
      face's plane at D / (cos +- angle sin) (D the eye's distance to it), on
      the face, so no farther than its farthest corner.
    """
    eye = np.asarray(camera.eye)
    distance = np.abs(ahead)  # the eye's distance to each face's plane
    others = ~np.eye(4, dtype=bool)  # face k's corners: all but k
    if screen:
        f, r, u = camera.basis()
        axial = (d @ f)[:, None]  # view depth per unit of t
        inverse = along / np.where(ahead != 0, ahead, -1e-300) / axial  # 1 / z of the face's plane at the centre
        slope = camera.pixel_angle * np.hypot(FACE_NORMALS @ r, FACE_NORMALS @ u)[None, :] / np.maximum(distance, 1e-300)
        largest = 1.0 / np.maximum((corners - eye) @ f, 1e-300)  # 1 / z of each corner, (M, 4)
        spread = np.empty_like(inverse)
        for k, (a, b, c) in enumerate(_TRIPLES):
            pa_, pb, pc = flat[:, a], flat[:, b], flat[:, c]
            area = _cross(pb - pa_, pc - pa_)
            weights = [_cross(pb - centres, pc - centres), _cross(pc - centres, pa_ - centres),
                       _cross(pa_ - centres, pb - centres)]
            lebesgue = np.divide(np.abs(weights[0]) + np.abs(weights[1]) + np.abs(weights[2]), np.abs(area),
                                 out=np.full_like(area, np.inf), where=area != 0)
            spread[:, k] = lebesgue * (slope[:, k] * vertex_px + depth_rel * largest[:, others[k]].max(axis=1))
        low = np.divide(1.0, (inverse + spread) * axial, out=np.full_like(inverse, np.inf), where=inverse + spread > 0)
        high = np.divide(1.0, (inverse - spread) * axial, out=np.full_like(inverse, np.inf), where=inverse - spread > 0)
        return low, high
    angle = edge_px[:, None] * camera.pixel_angle
    cos = np.abs(along)
    sin = np.sqrt(np.maximum(0.0, 1.0 - cos * cos))
    low = distance / (cos + angle * sin)
    far = np.divide(distance, cos - angle * sin, out=np.full_like(cos, np.inf), where=cos > angle * sin)
    reach = np.linalg.norm(corners - eye, axis=-1)  # (M, 4)
    high = np.minimum(far, np.stack([reach[:, others[k]].max(axis=1) for k in range(4)], axis=1))
    return low * (1.0 - depth_rel), high * (1.0 + depth_rel)


def _two_smallest(group, value, groups):
    """Per group, the smallest value and the second smallest (inf where a group has fewer)."""
    order = np.lexsort((value, group))
    g, v = group[order], value[order]
    start = np.searchsorted(g, np.arange(groups))
    stop = np.searchsorted(g, np.arange(groups), side="right")
    first = np.where(stop > start, v[np.minimum(start, len(v) - 1)] if len(v) else np.inf, np.inf)
    second = np.where(stop > start + 1, v[np.minimum(start + 1, len(v) - 1)] if len(v) else np.inf, np.inf)
    return first, second


# Pixels whose candidate tetrahedra are found at once. Each pixel's answer depends on its own candidates alone,
# so chunks give the same answer with less memory.
PIXELS_PER_CHUNK = 64
# (pixel, tetrahedron) pairs walked at once, about 1 kB each at the leaves: a chunk past it is halved, and one
# pixel past it alone is refused. Rays grazing a high level meet millions of tetrahedra a pixel (their number
# grows 4x a level once they are smaller than the pixel).
MAX_CANDIDATES = 1_000_000


class _PastBound(Exception):
    """A walk that would hold more than MAX_CANDIDATES pairs at ``level``."""

    def __init__(self, level: int, pairs: int):
        super().__init__(level, pairs)
        self.level, self.pairs = level, pairs


class TooManyCandidates(ValueError):
    """One pixel meets more of the level's tetrahedra than can be walked in bounded memory."""


def _by_chunks(each, rows, cols) -> np.ndarray:
    """``each(rows, cols)`` over chunks of at most PIXELS_PER_CHUNK pixels, concatenated; a chunk whose walk
    passes MAX_CANDIDATES is halved until it fits (TooManyCandidates where one pixel alone does not)."""
    rows, cols = np.asarray(rows), np.asarray(cols)
    if len(rows) == 0:
        return each(rows, cols)
    return np.concatenate([_fitted(each, rows[k:k + PIXELS_PER_CHUNK], cols[k:k + PIXELS_PER_CHUNK])
                           for k in range(0, len(rows), PIXELS_PER_CHUNK)])


def _fitted(each, rows, cols) -> np.ndarray:
    try:
        return each(rows, cols)
    except _PastBound as past:
        if len(rows) == 1:
            raise TooManyCandidates(
                f"judging pixel (row {int(rows[0])}, col {int(cols[0])}) means walking more than "
                f"{MAX_CANDIDATES:,} of the level-{past.level} tetrahedra near it, smaller than its pixel: check "
                f"at n = {past.level - 1} or below, or from closer") from None
        half = len(rows) // 2
        return np.concatenate([_fitted(each, rows[:half], cols[:half]), _fitted(each, rows[half:], cols[half:])])


def explained(frame, scene, rows, cols, edge_px: float, depth_rel: float, screen: bool,
              back_faces: bool = True, vertex_px: float = 0.0) -> np.ndarray:
    """Whether what ``frame`` shows at each pixel (rows, cols) is something the method may show there
    (in chunks of :data:`PIXELS_PER_CHUNK` pixels).

    A pixel that shows nothing (miss or unresolved) needs no sure tetrahedron;
    a hit needs a candidate face whose depth range holds the frame's and,
    when the frame has normals, whose normal is the frame's
    within ``tolerances.NORMAL_DEG``. A hit without a finite, non-negative
    depth is explained by nothing.
    """
    rows, cols = np.asarray(rows), np.asarray(cols)
    if len(rows) == 0:
        return np.zeros(0, dtype=bool)
    return _by_chunks(lambda r, c: _explained(frame, scene, r, c, edge_px, depth_rel, screen, back_faces, vertex_px),
                      rows, cols)


def _explained(frame, scene, rows, cols, edge_px, depth_rel, screen, back_faces, vertex_px) -> np.ndarray:
    from scenes.status import HIT

    found = candidates(scene, rows, cols, edge_px, depth_rel, screen, back_faces, vertex_px)
    status = frame.status[rows, cols]
    depth = frame.depth[rows, cols].astype(np.float64)
    normal = frame.normal[rows, cols].astype(np.float64)
    has_normal = np.linalg.norm(normal, axis=1) > 0
    unit = normal / np.where(has_normal, np.linalg.norm(normal, axis=1), 1.0)[:, None]
    p = found.pixel
    match = (found.low <= depth[p]) & (depth[p] <= found.high)
    agree = np.cos(np.radians(tol.NORMAL_DEG))
    match &= ~has_normal[p] | (np.einsum("ij,ij->i", unit[p], found.normal) >= agree)
    hit_ok = np.zeros(len(rows), dtype=bool)
    np.logical_or.at(hit_ok, p, match)
    usable = np.isfinite(depth) & (depth >= 0)
    return np.where(status == HIT, hit_ok & usable, found.nothing)


def silhouette_distance(scene, rows, cols, search_px: float = 2.0) -> np.ndarray:
    """Distance (image-plane pixels) from each pixel centre to the nearest level-n tetrahedron's silhouette.

    Only silhouettes within ``search_px`` are found: farther ones give inf.
    The figure a failure is reported with: how far the pixel lies from any
    edge a method could have placed wrong.
    """
    return _by_chunks(lambda r, c: _silhouette_distance(scene, r, c, search_px), rows, cols)


def _silhouette_distance(scene, rows, cols, search_px) -> np.ndarray:
    view = _ScreenView(scene.camera, rows, cols)
    owner, corners = near_tetrahedra(scene, view, np.full(len(rows), float(search_px)))
    flat, z = view.project(owner, corners)
    seen = ~(z <= _MIN_VIEW_DEPTH).any(axis=1)
    distance = np.full(len(rows), np.inf)
    np.minimum.at(distance, owner[seen], np.abs(hull_signed_distance(view.centres[owner[seen]], flat[seen])))
    return np.where(distance <= search_px, distance, np.inf)
