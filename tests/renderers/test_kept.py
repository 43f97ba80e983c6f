"""Renderers you keep (renderers.open): every call says what it cost, and draws what a one-shot render draws."""
import numpy as np
import pytest

import renderers
from scenes import Scene, default_camera


def _same(a, b):
    for name in ("color", "depth", "normal", "status"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_a_kept_renderer_draws_what_a_one_shot_render_draws(method):
    camera = default_camera(48, 40)
    with renderers.open(method, 3) as kept:
        first, second = kept.render(camera), kept.render(camera)
    once = renderers.render(method, Scene(3, camera))
    _same(first, once)
    _same(second, once)
    for frame in (first, second):
        assert isinstance(frame.stats["setup_ran"], bool)
        assert frame.stats["call_s"] >= frame.stats["render_s"] > 0


def test_a_closed_renderer_draws_nothing():
    kept = renderers.open("trace", 1)
    kept.close()
    with pytest.raises(ValueError, match="closed"):
        kept.render(default_camera(8, 8))


@pytest.mark.parametrize("args, words", [
    (("trace", -1), "n must be"),
    (("nothing", 2), "unknown method"),
    (("trace", 2), "camera must be a scenes.Camera"),
])
def test_bad_arguments_are_refused_with_what_to_pass(args, words):
    with pytest.raises(ValueError, match=words):
        renderers.open(*args).render("not a camera")


def test_unknown_settings_are_refused_at_open():
    with pytest.raises(ValueError, match="no such setting"):
        renderers.open("trace", 2, eps=0.1)
