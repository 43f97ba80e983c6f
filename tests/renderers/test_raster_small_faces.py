"""raster's small-face test (renderers.raster.small_faces) leaves out only faces that make no fragment: the compiled
pass is its numpy reference bit for bit, the frame is the full draw's bit for bit, and it does leave faces out."""
import numpy as np
import pytest

import renderers
from compare.bench.path.camera_path import orbit
from renderers.raster import culling, small_faces
from renderers.raster.common import clip_planes, view_projection
from scenes import Camera, Scene, default_camera
from scenes.sierpinski import FACE_CORNERS, VERTICES, tetrahedra

from .test_raster_occlusion import VIEWS

pytestmark = pytest.mark.gl
ARRAYS = ("color", "depth", "normal", "status")


@pytest.fixture(scope="module")
def compiled():
    if not small_faces.available():
        pytest.skip("no C compiler: raster draws the faces untested")


def centres_of(n):
    vertices, corners = tetrahedra(n)
    return np.ascontiguousarray(vertices[corners].mean(axis=1).T.astype(np.float32))


@pytest.mark.parametrize("n", [5, 7, 8])
def test_the_compiled_pass_is_the_numpy_reference_bit_for_bit(compiled, n):
    centres = centres_of(n)
    chunks = 4 ** min(n, culling.CHUNK_LEVEL)
    facing = np.random.default_rng(n).random((chunks, 4)) < 0.8
    cameras = [*VIEWS.values(), default_camera(600, 600), *orbit(3, 300, 200)]
    for camera in cameras:
        scene = Scene(n, camera)
        near, far = clip_planes(scene)
        vp = view_projection(scene, near, far, True)
        reference = small_faces.faces_covering(centres, n, vp, camera.size)
        reference &= np.repeat(facing, len(centres[0]) // chunks, axis=0).T
        np.testing.assert_array_equal(small_faces.faces_left(centres, n, vp, camera.size, facing,
                                                             len(centres[0]) // chunks), reference)


def test_a_tetrahedron_is_its_centre_plus_level_zero_halved():
    n = 6
    vertices, corners = tetrahedra(n)
    centres = vertices[corners].mean(axis=1)
    np.testing.assert_allclose(vertices[corners], centres[:, None] + VERTICES[None] * 0.5**n, atol=1e-12)
    assert FACE_CORNERS.shape == (4, 3)


@pytest.mark.parametrize("n, size", [(8, (160, 120)), (9, (96, 80)), (9, (200, 150))])
def test_the_face_test_draws_the_full_draws_frame(compiled, gl_context, n, size):
    views = {name: Camera(eye=c.eye, target=c.target, fov=c.fov, width=size[0], height=size[1])
             for name, c in VIEWS.items()}
    with renderers.open("raster", n) as tested, renderers.open("raster", n, host_culling=False) as full:
        applied = 0
        for name, camera in views.items():
            frame, whole = tested.render(camera), full.render(camera)
            for array in ARRAYS:
                np.testing.assert_array_equal(getattr(frame, array), getattr(whole, array), err_msg=f"{name} {array}")
            applied += frame.stats["drawn_triangles"] < 0.5 * whole.stats["drawn_triangles"]
        assert applied > len(views) // 2


def test_the_face_test_leaves_faces_out_at_level_ten(compiled, gl_context, monkeypatch):
    camera = default_camera(120, 90)
    with renderers.open("raster", 10) as kept:
        tested = kept.render(camera)
        monkeypatch.setattr(culling, "FACE_TEST_BELOW_PX", 0.0)
        untested = kept.render(camera)
    for array in ARRAYS:
        np.testing.assert_array_equal(getattr(tested, array), getattr(untested, array), err_msg=array)
    assert tested.stats["drawn_triangles"] < 0.5 * untested.stats["drawn_triangles"]


def test_without_its_margin_the_face_test_drops_faces_that_draw(compiled, gl_context, monkeypatch):
    """Faces shrunk by a tenth of a pixel instead of widened: faces that make fragments are left out, and it shows."""
    camera = default_camera(160, 120)
    full = renderers.render("raster", Scene(8, camera), host_culling=False)
    monkeypatch.setattr(small_faces, "FACE_MARGIN_PX", -0.1)
    broken = renderers.render("raster", Scene(8, camera))
    assert any((getattr(broken, name) != getattr(full, name)).any() for name in ARRAYS)


def test_the_setting_switches_the_face_test_off(compiled, gl_context):
    scene = Scene(9, default_camera(96, 80))
    on, off = renderers.render("raster", scene), renderers.render("raster", scene, small_faces=False)
    for array in ARRAYS:
        np.testing.assert_array_equal(getattr(on, array), getattr(off, array), err_msg=array)
    assert on.stats["cull_plan"] == "copy" and on.stats["drawn_triangles"] < off.stats["drawn_triangles"]
