"""Raster, trace and march draw the same thing, within the named tolerances."""
import pytest

from compare import tolerances as tol
from compare.checks import check
from renderers import march, raster, trace
from scenes import Camera, Scene

# Generic eyes: none lies in the plane of any face of any level (the plane
# offsets are dyadic), where a face is seen exactly edge-on and the
# rasterizer's depth for it is garbage; that case is a hard case of its own.
CAMERAS = {
    "default": dict(eye=(4.8, 1.3, 1.6), target=(0.0, 0.0, 0.0), fov=40),
    "side": dict(eye=(-2.0, 0.55, 3.0), target=(0.0, 0.0, 0.0), fov=40),
    "below": dict(eye=(1.5, -2.45, 2.1), target=(0.0, 0.0, 0.0), fov=50),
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
        status = verdict["summary"]["status"]
        assert status["count"] <= tol.EDGE_MISMATCH_FRACTION * status["pixels"], status["count"]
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
    assert wrong_level["summary"]["status"]["unexplained"] > 0


def test_march_reports_unresolved_when_steps_run_out(gl_context):
    scene = scene_for(2, "default")
    frame = march.render(scene, max_steps=3)
    unresolved = frame.status == 2
    assert unresolved.sum() > 0 and frame.stats["unresolved"] == unresolved.sum()
    assert (frame.steps[unresolved] == 3).all()
    assert not (frame.color[unresolved] == frame.color[frame.status == 0][0]).all(axis=-1).any()


def test_your_own_arrays_can_be_checked_as_a_dict():
    from renderers import exact

    scene = scene_for(3, "side")
    reference = exact.render(scene)
    mine = trace.render(scene)
    arrays = {"depth": mine.depth, "status": mine.status, "normal": mine.normal, "method": "mine"}
    assert check(arrays, reference, scene)["passed"]
    broken = dict(arrays, status=mine.status.copy())
    broken["status"][40:60, 100:140] = 1 - broken["status"][40:60, 100:140]
    verdict = check(broken, reference, scene)
    assert not verdict["passed"] and verdict["summary"]["status"]["unexplained"] > 100


def test_long_marches_span_passes_and_never_turn_into_false_misses(gl_context):
    """llvmpipe cuts every loop once a shader invocation has looped 65535 times (n + 2 per step);
    the marcher splits longer marches into passes, so a ray is decided or UNRESOLVED, never a false MISS."""
    from compare.metrics import status_mismatch
    from renderers import exact
    from renderers.march.budget import steps_per_pass

    scene = Scene(4, Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), fov=40, width=48, height=48))
    per_pass = steps_per_pass(scene.n)
    reference = exact.render(scene)
    # One stage (first_stage=0): the passes alone split the march (the first stage's split: test_march_speedups).
    long = march.render(scene, step_factor=0.002, max_steps=3 * per_pass + 7, first_stage=0)
    assert long.stats["passes"] == 4
    assert long.steps.max() > per_pass  # rays really marched on in later passes
    false_miss = (long.status == 0) & (reference.status == 1)
    off_edge = status_mismatch(long.status, reference.status)["off_edge_map"]
    assert not (false_miss & off_edge).any()
    # Cut at one pass's worth, the same rays are unresolved, not misses.
    short = march.render(scene, step_factor=0.002, max_steps=per_pass, first_stage=0)
    assert short.stats["passes"] == 1
    decided_later = (short.status == 2) & (long.status != 2)
    assert decided_later.any()
    assert not ((short.status == 0) & (long.status == 1) & off_edge).any()
