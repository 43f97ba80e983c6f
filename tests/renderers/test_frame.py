"""renderers.frame: the one thing every renderer returns, its shape checks, its arrays and its cost record."""
import numpy as np
import pytest

from renderers.frame import HIT, MAP_NAMES, MISS, SPAN, Frame, Timer, cost


def frame(h=3, w=4, **extra):
    status = np.zeros((h, w), np.uint8)
    status[1, 2] = HIT
    parts = {"color": np.zeros((h, w, 3), np.uint8), "depth": np.where(status == HIT, 2.0, np.inf).astype(np.float32),
             "normal": np.zeros((h, w, 3), np.float32), "status": status}
    return Frame(method="mine", **{**parts, **extra})


@pytest.mark.parametrize("name, bad", [("color", np.zeros((3, 4), np.uint8)), ("depth", np.zeros((4, 3), np.float32)),
                                       ("normal", np.zeros((3, 4, 4), np.float32))])
def test_arrays_must_match_the_status_shape(name, bad):
    with pytest.raises(ValueError, match=f"^{name} has shape .*, expected"):
        frame(**{name: bad})


def test_steps_and_maps_must_match_too():
    with pytest.raises(ValueError, match="steps has shape"):
        frame(steps=np.zeros((2, 2), np.int32))
    with pytest.raises(ValueError, match="map 'shadow' has shape"):
        frame(maps={"shadow": np.zeros((3, 5), bool)})
    with pytest.raises(ValueError, match="map 'sparkle'.*maps are"):
        frame(maps={"sparkle": np.zeros((3, 4), bool)})


def test_arrays_are_what_the_npz_holds_and_hit_is_the_status():
    plain = frame()
    assert set(plain.arrays()) == {"depth", "normal", "status"}
    assert plain.hit.sum() == 1 and plain.hit[1, 2]
    full = frame(steps=np.ones((3, 4), np.int32), maps={"ao": np.ones((3, 4), np.float32),
                                                       "ground": np.zeros((3, 4), bool)})
    assert set(full.arrays()) == {"depth", "normal", "status", "steps", "ao", "ground"}
    assert full.arrays()["steps"] is full.steps
    assert set(MAP_NAMES) == {"shadow", "visibility", "ao", "glow", "ground"}
    assert MISS == 0


def test_cost_sums_the_one_span_and_keeps_extras():
    stats = cost({"mesh_build_s": 1.0, "jit_s": 0.5}, {"draw_s": 0.25, "readback_s": 0.125}, triangles=4, rays=7,
                 near=0.5)
    assert stats["setup_s"] == 1.5 and stats["render_s"] == 0.375 and stats["total_s"] == 1.875
    assert stats["readback_s"] == 0.125 and stats["span"] == SPAN
    assert stats["triangles"] == 4 and stats["rays"] == 7 and stats["de_evals"] == 0 and stats["near"] == 0.5


def test_timer_adds_up_each_part_even_when_the_timed_code_raises():
    timer = Timer()
    for _ in range(2):
        with timer("cast_s"):
            pass
    with pytest.raises(RuntimeError):
        with timer("draw_s"):
            raise RuntimeError
    assert set(timer.parts) == {"cast_s", "draw_s"} and all(v >= 0 for v in timer.parts.values())
