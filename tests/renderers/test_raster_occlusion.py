"""raster's occlusion test (renderers.raster.occlusion) leaves out only subtrees that draw nothing: the frame is the
same waves drawn whole's bit for bit (what the argument proves), and the frame without the test's (the mesh's order)
on every camera here; and it does leave subtrees out."""
import numpy as np
import pytest

import renderers
from compare.bench.path.camera_path import orbit
from renderers.raster import occlusion
from scenes import Camera, Scene, default_camera
from scenes.sierpinski import tetrahedra

from .test_raster_culling import CAMERAS

pytestmark = pytest.mark.gl

SIZE = (64, 48)
VIEWS = {
    **{name: Camera(eye=c.eye, target=c.target, fov=c.fov, width=SIZE[0], height=SIZE[1])
       for name, c in CAMERAS.items()},
    **{f"orbit{k}": c for k, c in enumerate(orbit(5, *SIZE))},
    "grazing": Camera(eye=(0.2, 0.3, 1.9), target=(-0.4, -0.3, -0.5), fov=80, width=SIZE[0], height=SIZE[1]),
    "in a hull": Camera(eye=(0.74, 0.76, 0.75), target=(-1.0, -1.0, -1.0), fov=90, width=SIZE[0], height=SIZE[1]),
    "far": Camera(eye=(9.0, 6.0, -12.0), target=(0, 0, 0), fov=12, width=SIZE[0], height=SIZE[1]),
}
RNG = np.random.default_rng(32)
VIEWS.update({f"random{k}": Camera(eye=tuple(RNG.normal(size=3) * 2.5 + 0.2), target=tuple(RNG.normal(size=3) * 0.3),
                                   fov=float(RNG.uniform(30, 90)), width=SIZE[0], height=SIZE[1]) for k in range(6)})
ARRAYS = ("color", "depth", "normal", "status")


def nothing_hidden(self, fbo, size, wave, ids):
    return ids[:0]


def assert_same(a, b, label):
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{label}: {name}")


@pytest.mark.parametrize("depth_format", ["float32", "unorm24"])
@pytest.mark.parametrize("n", [4, 5, 6, 7, 8])
def test_the_occlusion_test_draws_the_full_draws_frame(gl_context, n, depth_format):
    with renderers.open("raster", n, occlusion=True, depth_format=depth_format) as on, \
            renderers.open("raster", n, occlusion=True, depth_format=depth_format) as waves, \
            renderers.open("raster", n, depth_format=depth_format) as off:
        waves.render(VIEWS["default"])
        waves.level.occlusion.hidden = nothing_hidden.__get__(waves.level.occlusion)
        for name, camera in VIEWS.items():
            frame = on.render(camera)
            assert_same(frame, waves.render(camera), f"n={n} {name}, the same waves whole")
            assert_same(frame, off.render(camera), f"n={n} {name}, no test")
            assert frame.stats["subtrees_drawn"] <= frame.stats["subtrees"] == 4 ** min(n, occlusion.SUBTREE_LEVEL)


def test_the_occlusion_test_leaves_subtrees_out_on_the_default_camera(gl_context):
    scene = Scene(8, default_camera(160, 120))
    on = renderers.render("raster", scene, occlusion=True)
    off = renderers.render("raster", scene)
    assert on.stats["subtrees_drawn"] < on.stats["subtrees"] and on.stats["occlusion_waves"] > 1
    assert on.stats["drawn_triangles"] < off.stats["drawn_triangles"]
    assert off.stats["subtrees_drawn"] == off.stats["subtrees"] and off.stats["occlusion_waves"] == 1
    assert_same(on, off, "default")


def test_without_its_margins_the_test_drops_subtrees_that_draw(gl_context, monkeypatch):
    """Hulls neither widened past vertex snapping nor moved toward the eye: on an orbit, subtrees that draw a
    pixel are left out, and it shows (so the equality above is not for want of a test that can fail)."""
    monkeypatch.setattr(occlusion, "HULL_MARGIN_PX", 0.0)
    monkeypatch.setattr(occlusion, "DEPTH_OFFSET", 0.0)
    differing = 0
    with renderers.open("raster", 8, occlusion=True) as broken, renderers.open("raster", 8) as off:
        for camera in orbit(10, 160, 120):
            a, b = broken.render(camera), off.render(camera)
            differing += sum(int((getattr(a, name) != getattr(b, name)).sum()) for name in ARRAYS)
    assert differing > 0


def test_each_subtree_holds_its_run_of_the_mesh():
    """Subtree s of level L is faces s * 4**(n - L) onwards of every group: its hull holds those tetrahedra."""
    n, level = 6, 3
    vertices, corners = tetrahedra(n)
    centres = vertices[corners].mean(axis=1).reshape(4**level, -1, 3)
    hull_vertices, hull_corners = tetrahedra(level)
    hulls = hull_vertices[hull_corners]
    for s in range(4**level):
        # barycentric coordinates of the centres in hull s, all positive
        basis = (hulls[s, 1:] - hulls[s, 0]).T
        weights = np.linalg.solve(basis, (centres[s] - hulls[s, 0]).T)
        assert (weights > 0).all() and (weights.sum(axis=0) < 1).all()


def test_a_hull_near_the_eye_is_never_tested():
    scene = Scene(6, VIEWS["in a hull"])
    near, far = renderers.raster.clip_planes(scene)
    limit = occlusion.near_limit(near, far, True)
    assert near < limit < far
    assert occlusion.margin(scene, far) > 0
