"""The techniques' effects held against trace's, the reference, with compare.effects' judges and each effect unit's
pass or fail (its tolerances named in compare.tolerances)."""
import numpy as np
import pytest

from compare import effects as judge
from compare import tolerances as tol
from compare.bench.effects.units import ao, reflections, shadows, soft_shadows
from renderers import render
from scenes import Scene, view_camera
from scenes.effects import parse

SIZE = (140, 120)
N = 3


@pytest.fixture(scope="module")
def frames(gl_context):
    out = {}
    for text in ("shadows", "soft-shadows", "ao", "reflections:2"):
        scene = Scene(N, view_camera(*SIZE), effects=parse(text))
        for method in ("trace", "march", "raster"):
            if method == "raster" and text in ("soft-shadows", "reflections:2"):
                continue
            out[(text, method)] = render(method, scene, **({"ao_rays": 128} if method == "trace" else {}))
    scene = Scene(N, view_camera(*SIZE), effects=parse("ao"))
    out[("ao5", "march")] = render("march", scene, ao_method="five-sample")
    return out


@pytest.mark.parametrize("method", ["march", "raster"])
def test_hard_shadow_masks_agree_with_trace(frames, method):
    agreement = judge.shadow_agreement(frames[("shadows", method)], frames[("shadows", "trace")])
    assert agreement["judged"] > 0.5 * SIZE[0] * SIZE[1]
    assert agreement["unexplained_fraction"] <= tol.SHADOW_UNEXPLAINED_FRACTION, agreement
    assert shadows.passes(agreement)


def test_one_shadow_march_gives_a_penumbra_close_to_the_area_light(frames):
    error = judge.penumbra_error(frames[("soft-shadows", "march")], frames[("soft-shadows", "trace")])
    assert soft_shadows.passes(error), error


@pytest.mark.parametrize("key, step_count", [(("ao5", "march"), False), (("ao", "raster"), False),
                                             (("ao", "march"), True)])
def test_ambient_occlusion_tracks_the_hemisphere_rays(frames, key, step_count):
    error = judge.ao_error(frames[key], frames[("ao", "trace")])
    assert np.isfinite(error["mean_abs_error"]) and 0 <= error["mean_abs_error"] <= 1
    assert ao.passes(error, step_count=step_count), error


def test_march_reflections_match_trace(frames):
    error = judge.image_error(frames[("reflections:2", "march")], frames[("reflections:2", "trace")])
    assert error["pixels"] > 0.5 * SIZE[0] * SIZE[1]
    assert reflections.passes(error), error
