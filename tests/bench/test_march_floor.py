"""compare.bench.targets.march_floor: the lanes' work against a brute-force loop, and the divergent floor's bounds."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from compare.bench.targets import march_floor


def brute_lane_steps(steps, across, down):
    """Each block's most steps times the block's lanes, block by block, pixel by pixel."""
    h, w = steps.shape
    total = 0
    for top in range(0, h, down):
        for left in range(0, w, across):
            most = 0
            for y in range(top, min(top + down, h)):
                for x in range(left, min(left + across, w)):
                    most = max(most, int(steps[y, x]))
            total += most * across * down
    return total


step_planes = arrays(np.int32, st.tuples(st.integers(1, 13), st.integers(1, 19)), elements=st.integers(0, 200))


@settings(max_examples=200, deadline=None)
@given(step_planes, st.sampled_from([(8, 4), (4, 2), (4, 4), (2, 2), (1, 1), (3, 5)]))
def test_lane_steps_are_the_brute_force_sum_of_block_maxima(steps, block):
    work = march_floor.lane_work(steps, np.zeros(steps.shape, bool), block)
    assert work["lane_steps"] == brute_lane_steps(steps, *block)
    assert work["useful_steps"] == int(steps.sum())


def test_lane_normals_count_every_lane_of_a_block_with_a_hit():
    hits = np.zeros((8, 16), bool)
    hits[0, 0] = hits[5, 15] = hits[6, 14] = True  # two blocks of 8x4 (the last two in one)
    work = march_floor.lane_work(np.ones((8, 16), np.int32), hits, (8, 4))
    assert work["lane_normals"] == 2 * 32 and work["blocks"] == 4


class _Frame:
    def __init__(self, steps, status, packet=4):
        self.steps, self.status = steps, status
        de_evals = int(steps.sum()) + int((status == 1).sum())
        self.stats = {"de_evals": de_evals, "render_s": 1.0, "setup_s": 0.0, "stages": 1,
                      "settings": {"packet": packet},
                      "render_parts": {"march_shade_s": 0.9, "readback_s": 0.05, "convert_s": 0.05}}


@settings(max_examples=200, deadline=None)
@given(step_planes, st.sampled_from([1, 2, 4]))
def test_the_divergent_floor_is_at_least_the_plain_floor(steps, packet):
    status = (steps % 3 == 1).astype(np.uint8)  # hits where the step count says so: any pattern will do
    out = march_floor.divergent_floor(_Frame(steps, status, packet), 10, 1e9)
    assert out["divergent_floor_s"] >= out["floor_s"]  # whole flops, one division each: exact
    assert 0 < out["lane_efficiency"] <= 1


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 4).map(lambda k: (4 * k, 8 * k)), st.integers(0, 300), st.sampled_from([1, 2, 4]))
def test_equal_steps_everywhere_give_the_plain_floor(shape, count, packet):
    steps = np.full(shape, count, np.int32)
    status = np.ones(shape, np.uint8)  # every pixel a hit: every block evaluates its normal
    out = march_floor.divergent_floor(_Frame(steps, status, packet), 20, 1e9)
    assert out["divergent_floor_s"] == out["floor_s"]
    assert out["lane_efficiency"] == 1.0


def brute_two_stage(steps, across, down, first):
    """The first stage's capped block maxima, then the rays left, block by block, in vectors of the same lanes."""
    h, w = steps.shape
    lanes, total, left = across * down, 0, []
    for top in range(0, h, down):
        for left_x in range(0, w, across):
            most = 0
            for y in range(top, min(top + down, h)):
                for x in range(left_x, min(left_x + across, w)):
                    most = max(most, min(int(steps[y, x]), first))
                    if steps[y, x] > first:
                        left.append(int(steps[y, x]) - first)
            total += most * lanes
    for start in range(0, len(left), lanes):
        total += max(left[start:start + lanes]) * lanes
    return total


@settings(max_examples=200, deadline=None)
@given(step_planes, st.sampled_from([(8, 4), (4, 2), (3, 5)]), st.integers(1, 60))
def test_a_short_first_stage_lists_the_rest_densely_as_a_brute_force_loop(steps, block, first):
    work = march_floor.lane_work(steps, np.zeros(steps.shape, bool), block, first)
    assert work["lane_steps"] == brute_two_stage(steps, *block, first)
    assert work["listed_rays"] == int((steps > first).sum())
