"""raster's host culling (renderers.raster.culling) leaves out only faces that make no fragment: the frame is the
full draw's bit for bit, whichever way it draws, and the frames still pass check at every level."""
import numpy as np
import pytest

import renderers
from compare.checks import check
from renderers import exact
from renderers.raster import culling
from scenes import Camera, Scene, default_camera, view_camera

pytestmark = pytest.mark.gl

CAMERAS = {
    "default": default_camera(96, 80),
    "view": view_camera(96, 80),
    "below": Camera(eye=(1.5, -2.45, 2.1), target=(0, 0, 0), fov=50, width=96, height=80),
    "close": Camera(eye=(0.4, 0.9, 2.0), target=(0.1, 0.0, 0.0), fov=60, width=96, height=80),
    "inside": Camera(eye=(0.52, 0.5, 0.5), target=(0.0, 0.0, 0.0), fov=70, width=96, height=80),  # culling off
}


@pytest.mark.parametrize("n", [4, 6, 8])
@pytest.mark.parametrize("camera", CAMERAS)
def test_culling_draws_the_full_draws_frame(gl_context, monkeypatch, n, camera):
    plans = []
    real = culling.Culler.plan
    monkeypatch.setattr(culling.Culler, "plan", lambda self, *a: plans.append(real(self, *a)) or plans[-1])
    culled = renderers.render("raster", Scene(n, CAMERAS[camera]))
    full = renderers.render("raster", Scene(n, CAMERAS[camera]), host_culling=False)
    for name in ("color", "depth", "normal", "status"):
        np.testing.assert_array_equal(getattr(culled, name), getattr(full, name), err_msg=name)
    assert culled.stats["drawn_triangles"] <= full.stats["drawn_triangles"] == full.stats["triangles"]
    assert culled.stats["culled"] == (camera != "inside")
    if n == 8 and camera in ("default", "view"):  # sub-pixel tetrahedra: most faces left out, copied
        assert plans[0][0] == "copy" and culled.stats["drawn_triangles"] < 0.5 * culled.stats["triangles"]
    if n == 4 and camera == "default":  # faces of pixels: runs of the mesh, whole groups turned away left out
        assert plans[0][0] == "runs" and culled.stats["drawn_triangles"] <= 0.75 * culled.stats["triangles"]


def test_the_coverage_test_can_tell_a_missing_face(gl_context, monkeypatch):
    """Without its margin, and with a radius too small, the coverage test drops faces that make fragments."""
    monkeypatch.setattr(culling, "FACE_TEST_BELOW_PX", 0.0)  # the coverage test alone (no small-face test)
    scene = Scene(8, CAMERAS["default"])
    full = renderers.render("raster", scene)
    real_init = culling.Culler.__init__

    def shrunk(self, *args):
        real_init(self, *args)
        self.radius = self.radius * np.float32(0.3)

    monkeypatch.setattr(culling.Culler, "__init__", shrunk)
    monkeypatch.setattr(culling, "BOX_MARGIN_PX", 0.0)
    broken = renderers.render("raster", scene)
    assert (broken.status != full.status).any()


def test_the_safe_distance_grows_with_the_level_and_the_depth_range():
    assert culling.safe_distance(10, 3.5, 7.0, 800.0) > culling.safe_distance(8, 3.5, 7.0, 800.0) > 0
    assert culling.safe_distance(8, 1.0, 7.0, 800.0) > culling.safe_distance(8, 3.5, 7.0, 800.0)


@pytest.mark.parametrize("n", range(11))
def test_raster_and_march_pass_check_at_every_level_on_the_default_camera(gl_context, n):
    scene = Scene(n, default_camera(160, 120))
    reference = exact.render(scene)
    for method in ("raster", "march"):
        verdict = check(renderers.render(method, scene), reference, scene)
        assert verdict["passed"], f"{method} n={n}: {verdict['failures']}"
