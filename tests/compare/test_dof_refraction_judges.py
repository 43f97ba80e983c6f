"""Depth of field, refraction and the mesh methods' orbit trap and glow held against their references by each effect
unit's pass or fail (its tolerances named in compare.tolerances), and the same judges failing a wrong image (tiny
frames, n = 3)."""
import pytest

from compare import effects as judge
from compare.bench.effects.units import dof, glow, orbit_trap, reflections, refraction
from renderers import render
from scenes import Scene, view_camera
from scenes.effects import parse

SIZE = (72, 64)
N = 3
TEXTS = ("shadows,refraction:3@1.5", "shadows,refraction:3@2.4", "shadows,dof:0.15@5.75x4", "shadows,dof:0.15@4x4",
         "orbit-trap", "light", "glow", "reflections:1")


@pytest.fixture(scope="module")
def frames(gl_context):
    out = {}
    for text in TEXTS:
        scene = Scene(N, view_camera(*SIZE), effects=parse(text))
        for method in ("trace", "march", "raster")[:2 if "refraction" in text else 3]:
            out[(text, method)] = render(method, scene)
    return out


def refraction_passes(frame, reference):
    return refraction.passes(judge.image_error(frame, reference))


def dof_passes(frame, reference):
    return dof.passes(judge.whole_image_error(frame, reference))


def trap_passes(frame, reference):
    return orbit_trap.passes(judge.image_error(frame, reference))


def test_march_refraction_matches_trace(frames):
    text = "shadows,refraction:3@1.5"
    assert refraction_passes(frames[(text, "march")], frames[(text, "trace")]), \
        judge.image_error(frames[(text, "march")], frames[(text, "trace")])


@pytest.mark.parametrize("method", ["march", "raster"])
def test_depth_of_field_matches_trace_at_the_same_lens_points(frames, method):
    text = "shadows,dof:0.15@5.75x4"
    assert dof_passes(frames[(text, method)], frames[(text, "trace")]), \
        judge.whole_image_error(frames[(text, method)], frames[(text, "trace")])


@pytest.mark.parametrize("method", ["trace", "raster"])
def test_mesh_orbit_trap_colours_its_hits_as_march_does(frames, method):
    assert trap_passes(frames[("orbit-trap", method)], frames[("orbit-trap", "march")])


def glow_passes(frame, reference):
    return glow.passes(judge.whole_image_error(frame, reference))


@pytest.mark.parametrize("method", ["trace", "raster"])
def test_mesh_glow_is_the_closest_approach_march_keeps(frames, method):
    assert glow_passes(frames[("glow", method)], frames[("glow", "march")])
    assert not glow_passes(frames[("light", method)], frames[("glow", "march")])  # the checker can fail


def test_raster_screen_space_reflections_approach_trace_mirror_rays(frames):
    def passes(frame):
        return reflections.passes(judge.image_error(frame, frames[("reflections:1", "trace")]), approximation=True)

    assert passes(frames[("reflections:1", "raster")])
    assert not passes(frames[("light", "raster")])  # the unreflected frame fails: the check has teeth


def test_raster_depth_blur_approaches_the_lens_where_the_pinhole_frame_does_not(gl_context):
    camera = view_camera(*SIZE)
    reference = render("trace", Scene(N, camera, effects=parse("dof:0.3@4.5x32")))
    blurred = render("raster", Scene(N, camera, effects=parse("dof:0.3@4.5x16")), dof_method="blur")
    pinhole = render("raster", Scene(N, camera, effects=parse("light")))
    assert blurred.stats["passes_by_kind"]["dof_blur"] == 1 and blurred.stats["passes_by_kind"]["main"] == 1
    pinhole_error = judge.whole_image_error(pinhole, reference)
    assert dof.blur_passes(judge.whole_image_error(blurred, reference), pinhole_error)
    # The same judge fails a blur focused elsewhere.
    elsewhere = render("raster", Scene(N, camera, effects=parse("dof:0.3@9x16")), dof_method="blur")
    assert not dof.blur_passes(judge.whole_image_error(elsewhere, reference), pinhole_error)


def test_the_judges_fail_a_wrong_image(frames):
    assert not refraction_passes(frames[("shadows,refraction:3@2.4", "march")], frames[("shadows,refraction:3@1.5", "trace")])
    assert not dof_passes(frames[("shadows,dof:0.15@4x4", "march")], frames[("shadows,dof:0.15@5.75x4", "trace")])
    assert not dof_passes(frames[("shadows,dof:0.15@4x4", "raster")], frames[("shadows,dof:0.15@5.75x4", "trace")])
    assert not trap_passes(frames[("light", "trace")], frames[("orbit-trap", "march")])
    assert not trap_passes(frames[("light", "raster")], frames[("orbit-trap", "march")])
