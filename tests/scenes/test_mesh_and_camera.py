"""The mesh and the camera: counts, topology, orientation, the ray convention."""
import numpy as np
import pytest

from scenes import Camera, Scene, default_camera, sierpinski


@pytest.mark.parametrize("n", range(0, 6))
def test_counts_and_edges(n):
    mesh = sierpinski.mesh(n)
    assert len(mesh.faces) == 4 * 4**n
    assert len(mesh.vertices) == 2 * 4**n + 2
    # Every edge of the mesh is shared by exactly two faces.
    edges = np.sort(mesh.edges, axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert np.all(uses == 2)
    assert len(uses) == 6 * 4**n


@pytest.mark.parametrize("n", range(0, 5))
def test_vertices_are_distinct_and_faces_outward(n):
    mesh = sierpinski.mesh(n)
    assert len(np.unique(mesh.vertices, axis=0)) == len(mesh.vertices)
    # Outward: each face's normal points away from its tetrahedron's centroid.
    vertices, corners = sierpinski.tetrahedra(n)
    centroids = np.repeat(vertices[corners].mean(axis=1), 4, axis=0)
    to_face = mesh.triangles_center - centroids
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, to_face) > 0)
    np.testing.assert_allclose(mesh.face_normals, sierpinski.face_normals(np.arange(len(mesh.faces))), atol=1e-12)
    np.testing.assert_allclose(mesh.volume, (8 / 3) / 2**n, rtol=1e-12)


def test_children_follow_the_convention():
    # Child i of a tetrahedron with corners v0..v3 has corners (v_i + v_j) / 2, j = 0..3.
    vertices, corners = sierpinski.tetrahedra(2)
    parents = vertices[sierpinski.tetrahedra(1)[1]]
    for t, parent in enumerate(parents):
        for i in range(4):
            np.testing.assert_array_equal(vertices[corners[4 * t + i]], (parent[i] + parent) / 2)


def test_level_10_builds_and_small_levels_export(tmp_path):
    import time

    start = time.perf_counter()
    vertices, corners = sierpinski.tetrahedra(10)
    faces = sierpinski.faces(corners)
    elapsed = time.perf_counter() - start
    assert len(faces) == 4 * 4**10 and len(vertices) == 2 * 4**10 + 2
    print(f"level 10 built in {elapsed:.2f} s")  # reported, not asserted: shared machines are noisy
    small = sierpinski.mesh(2)
    for suffix in ("ply", "glb"):
        path = tmp_path / f"level2.{suffix}"
        small.export(path)
        assert path.stat().st_size > 0


def test_camera_convention_matches_the_formula():
    cam = Camera(eye=(0, 0, 5), target=(0, 0, 0), fov=90, width=4, height=2)
    d = cam.directions()
    # Pixel (0, 0) is top-left: x < 0, y > 0 in the camera frame; forward is -z.
    f, r, u = cam.basis()
    np.testing.assert_allclose(f, [0, 0, -1])
    np.testing.assert_allclose(r, [1, 0, 0])
    np.testing.assert_allclose(u, [0, 1, 0])
    x = ((0 + 0.5) / 4 * 2 - 1) * 1.0 * 4 / 2
    y = 1 - 0.5 / 2 * 2
    expected = np.array([x, y, -1.0]) / np.linalg.norm([x, y, -1.0])
    np.testing.assert_allclose(d[0, 0], expected)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(eye=(1, 1, 1), target=(1, 1, 1)), "eye equals target"),
        (dict(eye=(0, 3, 0), target=(0, 0, 0)), "parallel to the up axis"),
        (dict(eye=(0, 0, 3), target=(0, 0, 0), fov=0), "fov"),
        (dict(eye=(0, 0, 3), target=(0, 0, 0), fov=180), "fov"),
        (dict(eye=(0, 0, 3), target=(0, 0, 0), width=0), "width"),
        (dict(eye=(0, 0), target=(0, 0, 0)), "eye"),
    ],
)
def test_camera_rejects_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Camera(**kwargs)


def test_scene_rejects_negative_level():
    with pytest.raises(ValueError, match="non-negative"):
        Scene(n=-1, camera=default_camera(8, 8))


def test_the_repetition_camera_pulls_the_view_back_until_every_copy_is_in_frame():
    from scenes import repetition_camera, view_camera
    from scenes.effects import REPEAT_SPACING, scene_radius

    assert repetition_camera(1, 64, 48) == view_camera(64, 48)
    base, far = view_camera(), repetition_camera(4096)
    back, away = np.subtract(base.eye, base.target), np.subtract(far.eye, far.target)
    assert far.target == base.target and far.fov == base.fov
    assert np.allclose(np.cross(back, away), 0) and np.dot(back, away) > 0  # the same line of sight, farther
    # The grid's farthest copy centre (a corner of the 64 x 64 grid) lies inside the field of view.
    corner = np.array([31.5 * REPEAT_SPACING, 0.0, 31.5 * REPEAT_SPACING])
    to_corner = corner - np.asarray(far.eye)
    cos = np.dot(to_corner, -away) / (np.linalg.norm(to_corner) * np.linalg.norm(away))
    assert np.degrees(np.arccos(cos)) < far.fov / 2 and scene_radius(4096) > 30 * REPEAT_SPACING
