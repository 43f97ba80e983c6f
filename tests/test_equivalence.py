"""Raster, trace and march draw the same thing, within the named tolerances."""
import pytest

from compare.checks import check
from renderers import march, raster, trace
from scenes import Camera, Scene

CAMERAS = {
    "default": dict(eye=(3.0, 2.2, 3.8), target=(0.0, 0.0, 0.0), fov=40),
    "side": dict(eye=(-2.0, 0.5, 3.0), target=(0.0, 0.0, 0.0), fov=40),
    "below": dict(eye=(1.5, -2.5, 2.0), target=(0.0, 0.0, 0.0), fov=50),
    "close": dict(eye=(0.4, 0.9, 2.0), target=(0.1, 0.0, 0.0), fov=60),
}


def scene_for(n, camera):
    # Faces must span several pixels for interior depth to be measurable at all.
    width, height = (120, 90) if n < 3 else (240, 180)
    return Scene(n, Camera(width=width, height=height, **CAMERAS[camera]))


@pytest.mark.parametrize("camera", CAMERAS)
@pytest.mark.parametrize("n", range(6))
def test_raster_and_march_agree_with_trace(gl_context, n, camera):
    scene = scene_for(n, camera)
    reference = trace.render(scene)
    assert reference.hit.sum() > 0.02 * reference.hit.size, "camera must see the object"
    for frame in (raster.render(scene), march.render(scene)):
        verdict = check(frame, reference, scene)
        assert verdict["passed"], f"{frame.method} vs trace, n={n}, {camera}: {verdict['failures']}"
        if n < 3:  # interior pixels exist: the depth comparison really ran
            assert verdict["summary"]["depth_judged"]["count"] > 50


def test_check_fails_when_a_renderer_is_broken(gl_context):
    scene = scene_for(3, "default")
    reference = trace.render(scene)
    coarse = check(march.render(scene, eps=5.0), reference, scene)
    assert not coarse["passed"]
    assert any("depth" in f or "status" in f for f in coarse["failures"])
    wrong_level = check(trace.render(Scene(2, scene.camera)), reference, scene)
    assert not wrong_level["passed"]
    assert wrong_level["summary"]["status"]["unexplained_off_edge"] > 0


def test_march_reports_unresolved_when_steps_run_out(gl_context):
    scene = scene_for(2, "default")
    frame = march.render(scene, max_steps=3)
    unresolved = frame.status == 2
    assert unresolved.sum() > 0 and frame.stats["unresolved"] == unresolved.sum()
    assert (frame.steps[unresolved] == 3).all()
    assert not (frame.color[unresolved] == frame.color[frame.status == 0][0]).all(axis=-1).any()
