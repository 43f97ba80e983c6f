"""Matched error: a marcher's eps tuned until its error on the exact reference's pixel sample meets a target."""
import math

import pytest

from compare.bench.runs import matching
from compare.score import PixelSample
from scenes import Scene, default_camera


@pytest.fixture(scope="module")
def scene_and_sample():
    scene = Scene(3, default_camera(48, 48))
    return scene, PixelSample.exact(scene, 1000)


def test_the_tuned_eps_is_the_largest_that_meets_the_target(gl_context, scene_and_sample):
    scene, sample = scene_and_sample
    target = matching.mismatches("march", scene, {"eps": 0.2}, sample)  # what march itself does at eps = 0.2
    tuned = matching.tune_eps("march", scene, {}, sample, target)
    assert tuned["reached"] and tuned["start"] == 0.01 and matching.meets(tuned["error"], target)
    # 0.2 meets its own error, so the bisection ends at 0.2 or above, within its last step (2^(12/256)).
    assert tuned["value"] >= 0.2 / 2 ** (12 / 2 ** matching.HALVINGS)
    failing = [t for t in tuned["tried"] if not matching.meets(t, target)]
    assert failing and min(t["eps"] for t in failing) > tuned["value"]  # every eps that failed lies above it
    assert "eps tuned from 0.01 to" in matching.sentence(tuned)


def test_a_target_no_eps_reaches_says_not_matched(gl_context, scene_and_sample):
    scene, sample = scene_and_sample
    tuned = matching.tune_eps("march", scene, {}, sample, {"count": -1, "depth_rel_p99": None})
    assert not tuned["reached"] and tuned["value"] == pytest.approx(0.01 / matching.BRACKET)
    assert len(tuned["tried"]) == 2 and matching.sentence(tuned).endswith("NOT matched")


def test_meets_reads_both_axes():
    target = {"count": 10, "depth_rel_p99": 0.02}
    assert matching.meets({"count": 10, "depth_rel_p99": 0.02}, target)
    assert not matching.meets({"count": 11, "depth_rel_p99": 0.01}, target)
    assert not matching.meets({"count": 3, "depth_rel_p99": 0.03}, target)
    assert not matching.meets({"count": 3, "depth_rel_p99": math.nan}, target)  # no depth to compare: not shown
    assert matching.meets({"count": 3, "depth_rel_p99": math.nan}, {"count": 3, "depth_rel_p99": None})
