"""The exact references (renderers/exact.py, scenes/exact.py) against brute force, which visits every leaf
tetrahedron of ``scenes.sierpinski.tetrahedra``, so it shares no hierarchy, no node offsets and no pruning
with the code tested.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from renderers import HIT, MISS, UNRESOLVED
from renderers.exact import intersect, render, render64, sample_pixels
from scenes import Scene, de, default_camera
from scenes import exact as exact_distance
from scenes.de import sd_tetra_exact
from scenes.sierpinski import FACE_NORMALS, VERTICES, tetrahedra

# Both sides clip the same exact dyadic planes; only the order of float64 ops differs.
T_RTOL = 1e-12
# Brute-force and pruned distances run the same leaf formula, so rounding-level only.
DISTANCE_RTOL = 1e-12
# The fold DE may exceed the true distance by float64 rounding of |p|-sized numbers.
DE_SLACK = 1e-12
# An interval this short along the ray is a touch at a corner: hit or miss is rounding.
TOUCH_LENGTH = 1e-12
# Hit points are on the surface up to rounding of t (~1e-16 * |eye|).
ON_SURFACE = 1e-12

LEVELS = [0, 1, 2, 3]
_PLANES = -VERTICES  # integer outward face normals, as both sides use them


def brute_intersect(origins, directions, n):
    """t, face and hit-interval length of every ray against every leaf, nearest kept."""
    vertices, corners = tetrahedra(n)
    # Face k holds corner k+1 (mod 4); a_k . corner is an exact dyadic offset.
    on_face = vertices[corners[:, (np.arange(4) + 1) % 4]]
    offsets = np.einsum("kj,tkj->tk", _PLANES, on_face)
    num = offsets[None] - (origins @ _PLANES.T)[:, None]
    ad = np.broadcast_to((directions @ _PLANES.T)[:, None], num.shape)
    t = np.divide(num, ad, out=np.zeros_like(num), where=ad != 0)
    enter = np.where(ad < 0, t, -np.inf)
    leave = np.where(ad > 0, t, np.inf)
    never = (ad == 0) & (num < 0)
    enter[never], leave[never] = np.inf, -np.inf
    t_enter, t_exit = enter.max(axis=2), leave.min(axis=2)
    hit = (t_enter <= t_exit) & (t_exit > 0)
    surface = np.where(t_enter > 0, t_enter, t_exit)
    surface[~hit] = np.inf
    leaf = surface.argmin(axis=1)
    ray = np.arange(len(origins))
    best = surface[ray, leaf]
    face = np.where(t_enter[ray, leaf] > 0, enter[ray, leaf].argmax(axis=1), leave[ray, leaf].argmin(axis=1))
    face[~np.isfinite(best)] = -1
    length = np.where(np.isfinite(best), t_exit[ray, leaf] - np.maximum(t_enter[ray, leaf], 0), np.nan)
    return best, face, length


def brute_distance(points, n):
    vertices, corners = tetrahedra(n)
    scale = 0.5**n
    return np.min(
        [scale * np.maximum(sd_tetra_exact((points - c) / scale), 0.0) for c in vertices[corners].mean(axis=1)],
        axis=0,
    )


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def aimed_rays(count, seed):
    """Rays from a shell around the object towards random points of its bounding box."""
    rng = np.random.default_rng(seed)
    origins = unit(rng.normal(size=(count, 3))) * rng.uniform(2.5, 8.0, (count, 1))
    return origins, unit(rng.uniform(-1, 1, (count, 3)) - origins)


def camera_rays(width=40, height=40):
    camera = default_camera(width, height)
    directions = camera.directions().reshape(-1, 3)
    return np.broadcast_to(np.asarray(camera.eye), directions.shape).copy(), directions


def assert_matches_brute_force(origins, directions, n):
    t, normal, status, face = intersect(origins, directions, n)
    expect_t, expect_face, _ = brute_intersect(origins, directions, n)
    np.testing.assert_array_equal(status, np.isfinite(expect_t).astype(np.uint8))
    np.testing.assert_allclose(t, expect_t, rtol=T_RTOL, atol=0)
    np.testing.assert_array_equal(face, expect_face)
    expect_normal = np.where((expect_face >= 0)[:, None], FACE_NORMALS[expect_face], 0.0)
    np.testing.assert_array_equal(normal, expect_normal)
    return status


@pytest.mark.parametrize("n", LEVELS)
def test_aimed_rays_match_brute_force(n):
    status = assert_matches_brute_force(*aimed_rays(3000, seed=n), n)
    assert 0.2 < status.mean() < 0.9  # both hits and misses were exercised


@pytest.mark.parametrize("n", LEVELS)
def test_camera_rays_match_brute_force(n):
    status = assert_matches_brute_force(*camera_rays(), n)
    assert status.any() and not status.all()


def degenerate_rays(n, seed):
    """Rays along edges (inside two face planes at once) and through leaf corners.

    Leaf corners include every point where two tetrahedra of a level touch
    (the midpoints of their parents' edges). Everything is dyadic or a
    normalised integer vector, so a_k . d is exactly 0 where it should be.
    """
    rng = np.random.default_rng(seed)
    vertices, _ = tetrahedra(n)
    edges = np.array([VERTICES[i] - VERTICES[j] for i in range(4) for j in range(4) if i != j])
    along = rng.choice(len(vertices), 200)
    edge = edges[rng.integers(len(edges), size=200)]
    along_origins = vertices[along] - 3.0 * edge  # exact: dyadic minus small integers
    through = rng.choice(len(vertices), 200)
    through_origins = unit(rng.normal(size=(200, 3))) * 4.0
    return (
        np.concatenate([along_origins, through_origins]),
        np.concatenate([unit(edge), unit(vertices[through] - through_origins)]),
    )


@pytest.mark.parametrize("n", LEVELS)
def test_rays_along_faces_and_through_touching_points(n):
    origins, directions = degenerate_rays(n, seed=10 + n)
    assert np.sum(directions @ _PLANES.T == 0.0) >= 400  # the edge rays really lie in face planes
    t, normal, status, face = intersect(origins, directions, n)
    assert not np.isnan(t).any() and not np.isnan(normal).any()
    expect_t, _, length = brute_intersect(origins, directions, n)
    decided = ~(np.nan_to_num(length, nan=np.inf) <= TOUCH_LENGTH)
    np.testing.assert_array_equal(status[decided], np.isfinite(expect_t[decided]))
    both = (status == HIT) & np.isfinite(expect_t)
    np.testing.assert_allclose(t[both], expect_t[both], rtol=T_RTOL)
    np.testing.assert_array_equal(normal[status == HIT], FACE_NORMALS[face[status == HIT]])
    assert np.all(normal[status == MISS] == 0.0) and np.all(face[status == MISS] == -1)


def test_parallel_ray_outside_a_face_plane_misses():
    # Parallel to face 0 (x+y+z = -1), just below it (a_0 . d == 0 with num < 0),
    # on a line that, lifted into the plane, crosses the face at (-1/2, -1/2, 0).
    direction = unit(np.array([[1.0, -1.0, 0.0]]))
    origin = np.array([[-5.5, 4.5, -(2.0**-20)]])
    for n in LEVELS:
        t, _, status, _ = intersect(origin, direction, n)
        assert status[0] == MISS and t[0] == np.inf
    t, _, status, face = intersect(origin + [0, 0, 2.0**-20], direction, 0)
    assert status[0] == HIT and np.isfinite(t[0])  # on the plane itself: grazes the closed face


@pytest.mark.parametrize("n", LEVELS)
def test_origin_inside_a_leaf_gives_its_exit(n):
    rng = np.random.default_rng(20 + n)
    vertices, corners = tetrahedra(n)
    leaf = rng.integers(len(corners), size=500)
    centres = vertices[corners[leaf]].mean(axis=1)
    directions = unit(rng.normal(size=(500, 3)))
    t, normal, status, face = intersect(centres, directions, n)
    assert np.all(status == HIT)
    # From the centre of a leaf, face k is 2**-n / sqrt(3) away along its normal.
    along_normal = directions @ FACE_NORMALS.T
    with np.errstate(divide="ignore"):
        to_plane = np.where(along_normal > 0, 0.5**n / np.sqrt(3.0) / along_normal, np.inf)
    np.testing.assert_allclose(t, to_plane.min(axis=1), rtol=T_RTOL)
    np.testing.assert_array_equal(face, to_plane.argmin(axis=1))
    np.testing.assert_array_equal(normal, FACE_NORMALS[face])
    assert_matches_brute_force(centres, directions, n)


def test_deep_levels_hit_the_surface():
    origins, directions = camera_rays(24, 24)
    for n in (8, 16, 24):
        t, normal, status, _ = intersect(origins, directions, n)
        hits = status == HIT
        assert hits.any()
        points = origins[hits] + t[hits, None] * directions[hits]
        assert np.all(exact_distance.distance(points, n) <= ON_SURFACE)
        # The ray arrives from outside the face it hits.
        assert np.all(np.sum(normal[hits] * directions[hits], axis=1) < 0)


def test_intersect_rejects_bad_input():
    origins, directions = aimed_rays(4, seed=0)
    with pytest.raises(ValueError, match="shape"):
        intersect(origins[:, :2], directions, 2)
    with pytest.raises(ValueError, match="same"):
        intersect(origins[:3], directions, 2)
    with pytest.raises(ValueError, match="unit"):
        intersect(origins, 2 * directions, 2)
    with pytest.raises(ValueError, match="finite"):
        intersect(np.full((4, 3), np.nan), directions, 2)
    with pytest.raises(ValueError, match="non-negative"):
        intersect(origins, directions, -1)
    with pytest.raises(ValueError, match="at most"):
        intersect(origins, directions, 1000)


def test_render_and_render64_agree_with_intersect():
    scene = Scene(3, default_camera(32, 24))
    frame = render(scene)
    assert frame.method == "exact" and frame.depth.dtype == np.float32
    for key in ("setup_s", "render_s", "readback_s", "total_s", "triangles", "rays",
                "de_evals", "scene_bytes", "nodes_visited"):
        assert key in frame.stats
    assert frame.stats["rays"] == 32 * 24
    rows, cols = sample_pixels(scene.camera, 100, seed=1)
    exact64 = render64(scene, rows, cols)
    np.testing.assert_array_equal(frame.status[rows, cols], exact64["status"])
    np.testing.assert_array_equal(frame.depth[rows, cols], exact64["t"].astype(np.float32))
    origins, directions = camera_rays(32, 24)
    t = intersect(origins, directions, 3)[0].reshape(24, 32)
    np.testing.assert_array_equal(exact64["t"], t[rows, cols])

    partial = render(scene, rows, cols)
    traced = np.zeros((24, 32), dtype=bool)
    traced[rows, cols] = True
    np.testing.assert_array_equal(partial.status[traced], frame.status[traced])
    assert np.all(partial.status[~traced] == UNRESOLVED) and partial.stats["rays"] == 100


def test_sample_pixels_is_a_sample_without_replacement():
    camera = default_camera(50, 30)
    rows, cols = sample_pixels(camera, 700, seed=3)
    assert len(set(zip(rows.tolist(), cols.tolist()))) == 700
    assert rows.min() >= 0 and rows.max() < 30 and cols.min() >= 0 and cols.max() < 50
    np.testing.assert_array_equal(sample_pixels(camera, 700, seed=3)[0], rows)
    with pytest.raises(ValueError, match="count"):
        sample_pixels(camera, 50 * 30 + 1)


def distance_points(seed):
    rng = np.random.default_rng(seed)
    box = rng.uniform(-2, 2, (1500, 3))
    far = unit(rng.normal(size=(300, 3))) * 1e3
    # Near the surface: random points of random leaf faces, nudged by 1e-6..1e-2.
    vertices, corners = tetrahedra(3)
    leaf = vertices[corners[rng.integers(len(corners), size=1500)]]
    weights = rng.dirichlet([1, 1, 1], size=1500)
    on_face = np.einsum("pc,pcj->pj", weights, leaf[:, 1:])
    near = on_face + unit(rng.normal(size=(1500, 3))) * 10 ** rng.uniform(-6, -2, (1500, 1))
    return np.concatenate([box, far, near])


@pytest.mark.parametrize("n", LEVELS)
def test_distance_matches_brute_force(n):
    points = distance_points(seed=30 + n)
    got = exact_distance.distance(points, n)
    expect = brute_distance(points, n)
    np.testing.assert_allclose(got, expect, rtol=DISTANCE_RTOL, atol=0)
    assert np.any(got == 0) and np.any(got > 0)


def test_distance_keeps_shape_and_rejects_bad_input():
    assert exact_distance.distance(np.zeros((2, 5, 3)), 2).shape == (2, 5)
    with pytest.raises(ValueError, match="shape"):
        exact_distance.distance(np.zeros((4, 2)), 2)
    with pytest.raises(ValueError, match="finite"):
        exact_distance.distance([[np.inf, 0, 0]], 2)


_coordinates = arrays(np.float64, (20, 3), elements=st.floats(-3.0, 3.0))


@settings(max_examples=60, deadline=None)
@given(_coordinates, st.sampled_from([1.0, 1e-3, 30.0, 1e3]), st.integers(0, 3))
def test_fold_de_never_exceeds_the_exact_distance(coordinates, zoom, n):
    points = coordinates * zoom
    exact = exact_distance.distance(points, n)
    slack = DE_SLACK * np.maximum(1.0, np.linalg.norm(points, axis=1))
    for shape in ("planes", "exact"):
        assert np.all(de.distance(points, n, shape) <= exact + slack)
    # Folding only ever lands in the nearest child, so "exact" is exact outside.
    assert np.all(np.abs(np.maximum(de.distance(points, n, "exact"), 0.0) - exact) <= slack)
