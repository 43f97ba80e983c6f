"""The check can fail: frames made wrong on purpose fail for each method's tolerances, at n = 2, 6 and 10. Each
real frame passes first, so every failure below is the perturbation's.
"""
import itertools

import numpy as np
import pytest

from compare.checks import check
from renderers import exact, render
from scenes import HIT, MISS, Camera, Scene

from .spoils import WRONG, _arrays, nan_depth

SIZE = (96, 96)
LEVELS = (2, 6, 10)
METHODS = ("raster", "trace", "march")


@pytest.fixture(scope="module")
def scenes():
    return {n: Scene(n, Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), fov=40, width=SIZE[0], height=SIZE[1]))
            for n in LEVELS}


@pytest.fixture(scope="module")
def references(scenes):
    return {n: exact.render(scene) for n, scene in scenes.items()}


@pytest.fixture(scope="module")
def frames(scenes, gl_context):
    return {(m, n): render(m, scene) for m in METHODS for n, scene in scenes.items()}


@pytest.mark.parametrize("n", LEVELS)
@pytest.mark.parametrize("method", METHODS)
def test_real_frames_pass_and_judge_depth_on_most_hits(frames, scenes, references, method, n):
    verdict = check(frames[(method, n)], references[n], scenes[n])
    assert verdict["passed"], verdict["failures"]
    depth = verdict["summary"]["depth_judged"]
    hits = int((references[n].status == HIT).sum())
    assert depth["count"] >= 0.9 * hits  # depth is judged wherever both hit, not only on face interiors
    assert depth["same_surface"] + depth["subpixel_edge"] + depth["unexplained"] == depth["count"]
    assert depth["unexplained"] == 0 and depth["rel_max"] <= depth["limit_rel"]


@pytest.mark.parametrize("wrong", WRONG, ids=lambda f: f.__name__)
@pytest.mark.parametrize("n", LEVELS)
@pytest.mark.parametrize("method", METHODS)
def test_wrong_frames_fail(frames, scenes, references, method, n, wrong):
    bad = wrong(frames[(method, n)], scenes[n])
    verdict = check(bad, references[n], scenes[n], tolerances=method)
    assert not verdict["passed"], f"{wrong.__name__} passed for {method} at n={n}"
    assert verdict["failures"]


def test_content_failures_name_themselves(frames, scenes, references):
    frame = frames[("trace", 2)]
    cases = {
        "NaN depth": nan_depth(frame, scenes[2]),
        "not unit length": {**_arrays(frame), "normal": frame.normal * 2},
        "no normal": {**_arrays(frame), "normal": np.where(np.arange(SIZE[0])[None, :, None] < 48, frame.normal, 0)},
        "negative depth": {**_arrays(frame), "depth": np.where(frame.status == HIT, -frame.depth, frame.depth)},
        "status holds [7]": {**_arrays(frame), "status": np.where(frame.status == HIT, 7, frame.status).astype(np.uint8)},
        "NaN or infinite normal": {**_arrays(frame), "normal": np.full_like(frame.normal, np.nan)},
    }
    for (words, arrays), method in itertools.product(cases.items(), ("trace", "raster")):
        verdict = check(arrays, references[2], scenes[2], tolerances=method)
        assert not verdict["passed"]
        assert any(words in line for line in verdict["failures"]), (words, verdict["failures"])


def test_nothing_judged_is_not_a_pass(gl_context):
    away = Scene(3, Camera(eye=(4.8, 1.3, 1.6), target=(9.6, 2.6, 3.2), fov=20, width=32, height=32))
    reference = exact.render(away)
    assert (reference.status == MISS).all()
    verdict = check(render("trace", away), reference, away)
    assert not verdict["passed"]
    assert any("depth was not judged" in line for line in verdict["failures"])


def test_each_technique_is_held_to_the_tolerance_its_record_names():
    from compare import checks
    from renderers import registry

    assert set(checks._TOLERANCES) == set(registry.TOLERANCE_KINDS)
    scene = Scene(2, Camera(eye=(0.0, 0.4, 3.2), target=(0.0, 0.0, 0.0), width=32, height=24))
    for technique in registry.TECHNIQUES:
        rule = checks.tolerance(technique.name, scene)
        assert rule.kind == technique.tolerance and rule.method == technique.name
        assert rule.coverage == (technique.tolerance != "march eps")  # a marcher's mismatch: its eps cone
    assert checks.tolerance("raster", scene).screen and not checks.tolerance("trace", scene).screen


def test_a_raster_frame_is_held_to_the_subpixel_grid_of_the_gl_that_drew_it():
    from compare import checks

    scene = Scene(2, Camera(eye=(0.0, 0.4, 3.2), target=(0.0, 0.0, 0.0), width=32, height=24))
    coarse, fine = checks.tolerance("raster", scene, subpixel_bits=4), checks.tolerance("raster", scene, 8)
    assert coarse.edge_px > fine.edge_px and "the GL that drew the frame = 4" in coarse.source
    assert checks.tolerance("trace", scene, 4).edge_px == checks.tolerance("trace", scene).edge_px  # rays: no grid
