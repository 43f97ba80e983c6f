"""The geometry behind the mesh methods' and march's explanations, against brute-force oracles:
``compare.coverage`` (projected silhouettes, the tetrahedra near a pixel, the faces a method may show) and
``compare.surface`` (faces near a point) against scipy's convex hulls and trimesh's closest points over every
leaf of a small level; ``compare.checks.raster_transform_px`` against a float32 emulation of GL's vertex
transform.
"""
import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, Delaunay

from compare import coverage
from compare.cameras import DRAWS, scene_from_draws
from compare.checks import raster_transform_px
from compare.surface import faces_near
from scenes import Camera, Scene
from scenes.sierpinski import FACE_CORNERS, FACE_NORMALS, faces, tetrahedra

RNG_SEED = 19


def _brute_hull_distance(point, corners):
    """Signed distance from a 2D point to the convex hull of ``corners`` by scipy: positive inside."""
    hull = ConvexHull(corners)
    ring = corners[hull.vertices]
    edges = [coverage.segment_distance(point, a, b) for a, b in zip(ring, np.roll(ring, -1, axis=0))]
    inside = Delaunay(corners).find_simplex(point) >= 0
    return min(edges) if inside else -min(edges)


def test_hull_signed_distance_matches_scipy():
    rng = np.random.default_rng(RNG_SEED)
    corners = rng.normal(size=(120, 4, 2))
    points = rng.normal(size=(120, 2)) * 0.8
    ours = coverage.hull_signed_distance(points, corners)
    brute = [_brute_hull_distance(p, c) for p, c in zip(points, corners)]
    assert np.allclose(ours, brute, atol=1e-12)
    assert (ours > 0).any() and (ours < 0).any()


@pytest.mark.parametrize("screen", [True, False], ids=["image plane", "about the ray"])
def test_near_tetrahedra_finds_every_leaf_within_the_radius(screen):
    rng = np.random.default_rng(RNG_SEED)
    scene = Scene(4, Camera(eye=(3.1, 1.2, -2.2), target=(0.1, 0, 0), fov=35, width=64, height=48))
    vertices, corners = tetrahedra(scene.n)
    leaves = vertices[corners]  # (4**n, 4, 3)
    rows, cols = rng.integers(0, 48, 40), rng.integers(0, 64, 40)
    view = (coverage._ScreenView if screen else coverage._RayView)(scene.camera, rows, cols)
    radius = 0.3
    owner, found = coverage.near_tetrahedra(scene, view, np.full(len(rows), radius))
    for pixel in range(len(rows)):
        flat, _ = view.project(np.full(len(leaves), pixel), leaves)
        near = coverage.hull_signed_distance(np.repeat(view.centres[pixel:pixel + 1], len(leaves), axis=0), flat)
        wanted = {tuple(c) for c in np.round(leaves[near >= -radius].mean(axis=1), 12)}
        got = {tuple(c) for c in np.round(found[owner == pixel].mean(axis=1), 12)}
        assert wanted <= got  # a superset: pruning never loses a leaf


def test_faces_near_matches_trimesh_closest_points():
    rng = np.random.default_rng(RNG_SEED)
    n = 3
    vertices, corners = tetrahedra(n)
    triangles = vertices[faces(corners)].reshape(-1, 3, 3)  # face 4t + k has normal FACE_NORMALS[k]
    points = rng.uniform(-1.1, 1.1, size=(60, 3))
    radius = 0.08
    ours = faces_near(points, n, radius)
    for point, row in zip(points, ours):
        closest = trimesh.triangles.closest_point(triangles, np.repeat(point[None], len(triangles), axis=0))
        distance = np.linalg.norm(closest - point, axis=1)
        brute = [(distance[k::4] <= radius).any() for k in range(4)]
        assert list(row) == brute
    assert ours.any() and not ours.all()


def test_faces_of_a_level_share_the_four_normals():
    # faces_near reports face k by its normal FACE_NORMALS[k]: the mesh's order must keep it so.
    vertices, corners = tetrahedra(2)
    tri = vertices[faces(corners)]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    assert np.allclose(normals, np.tile(FACE_NORMALS, (len(corners), 1)))
    assert FACE_CORNERS.shape == (4, 3)


def test_exact_frames_are_what_a_mesh_method_may_show():
    # The exact centre ray's outcome is always among the possible ones, at any resolution.
    from renderers import exact

    rng = np.random.default_rng(RNG_SEED)
    scene = scene_from_draws(rng.random(DRAWS), levels=(5, 5), side=(40, 40))
    frame = exact.render(scene)
    rows, cols = np.nonzero(np.ones(frame.status.shape, dtype=bool))
    for screen, edge in ((True, 0.003), (False, 1e-3), (True, 0.0)):
        assert coverage.explained(frame, scene, rows, cols, edge, 1e-6, screen).all()


def test_a_face_far_from_the_pixel_is_not_explained():
    from renderers import exact

    scene = Scene(3, Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), fov=40, width=48, height=48))
    frame = exact.render(scene)
    hit = np.argwhere(frame.status == 1)
    shifted = exact.render(scene)
    shifted.depth[:] = np.roll(frame.depth, 3, axis=1)  # what lies three pixels away
    shifted.status[:] = np.roll(frame.status, 3, axis=1)
    shifted.normal[:] = np.roll(frame.normal, 3, axis=1)
    ok = coverage.explained(shifted, scene, hit[:, 0], hit[:, 1], 0.003, 3e-5, True)
    assert ok.mean() < 0.5  # only where the surface three pixels away is the same face at the same depth


def test_raster_transform_bound_holds_a_float32_emulation():
    from renderers.raster import clip_planes, view_projection

    rng = np.random.default_rng(RNG_SEED)
    points = tetrahedra(4)[0]
    for _ in range(6):
        scene = scene_from_draws(rng.random(DRAWS), levels=(4, 4), side=(32, 8192))
        if scene is None:
            continue
        cam = scene.camera
        near, far = clip_planes(scene)
        matrix = view_projection(scene, near, far, reversed_z=True).astype(np.float32)
        clip = (np.c_[points, np.ones(len(points))].astype(np.float32) @ matrix.T).astype(np.float32)
        ndc = clip[:, :2] / clip[:, 3:4]
        half = np.array([cam.width / 2, cam.height / 2], dtype=np.float32)
        window = (ndc * half + half).astype(np.float64)
        exact_window, _ = coverage._ScreenView(cam, np.zeros(1, int), np.zeros(1, int)).project(
            np.zeros(len(points), int), points[:, None, :])
        exact_window = np.stack([exact_window[:, 0, 0] + 0.5, cam.height - exact_window[:, 0, 1] - 0.5], axis=1)
        assert np.abs(window - exact_window).max() <= raster_transform_px(scene)


def test_chunks_of_pixels_give_the_same_answers(monkeypatch):
    # Each pixel's answer rests on its own candidates, so cutting the pixels into chunks (bounding the memory
    # a level-12 frame needs) changes nothing.
    from renderers import exact

    scene = Scene(3, Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), fov=40, width=24, height=20))
    frame = exact.render(scene)
    shifted = exact.render(scene)
    shifted.depth[:] = np.roll(frame.depth, 2, axis=1)
    shifted.status[:] = np.roll(frame.status, 2, axis=1)
    shifted.normal[:] = np.roll(frame.normal, 2, axis=1)
    rows, cols = np.nonzero(np.ones(frame.status.shape, dtype=bool))
    whole = coverage.explained(shifted, scene, rows, cols, 0.003, 3e-5, True)
    far = coverage.silhouette_distance(scene, rows, cols)
    monkeypatch.setattr(coverage, "PIXELS_PER_CHUNK", 7)  # 480 pixels in 69 chunks, the last of 4
    assert np.array_equal(coverage.explained(shifted, scene, rows, cols, 0.003, 3e-5, True), whole)
    assert np.array_equal(coverage.silhouette_distance(scene, rows, cols), far)
    assert not whole.all() and whole.any()  # both answers occur, so the comparison can tell them apart


def test_a_pixel_past_the_walks_bound_is_refused_naming_it_and_what_to_do(monkeypatch):
    # A chunk past MAX_CANDIDATES is halved until it fits; one pixel alone past it is refused, never judged on
    # part of its candidates. The bound lowered here so that a level-3 pixel is past it; the frame shifted by a
    # pixel, so that some pixels disagree with the reference and are explained by the walk.
    from compare.checks import check
    from renderers import exact

    scene = Scene(3, Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), fov=40, width=24, height=20))
    reference = exact.render(scene)
    shifted = exact.render(scene)
    for name in ("depth", "status", "normal"):
        getattr(shifted, name)[:] = np.roll(getattr(reference, name), 1, axis=1)
    check(shifted, reference, scene)  # judged, whatever the verdict, within the real bound
    monkeypatch.setattr(coverage, "MAX_CANDIDATES", 3)
    with pytest.raises(coverage.TooManyCandidates, match=r"^judging pixel \(row \d+, col \d+\) means walking more "
                                                          r"than 3 of the level-\d tetrahedra .*check at n = \d"):
        check(shifted, reference, scene)
