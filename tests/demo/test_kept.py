"""The demo keeps renderers (compare.demo.kept): moving the camera over a level it holds builds nothing. A build is
a frame whose stats say ``setup_ran``. Each of our techniques keeps its level (its module's ``open``); the demo's
own bookkeeping (one renderer per level and settings, built once) is held with a fake kept method (a module
``open`` patched in, counting opens) and with a kept peer.
"""
from __future__ import annotations

import pytest

from compare.demo.cache import LRUCache
from compare.demo.comparison import Comparison
from compare.demo.kept import KeptRenderers
from compare.demo.params import parse_request
from renderers import registry
from renderers.kept import Renderer
from scenes import Camera, Scene, default_camera


def views(method: str, n: int, count: int = 4):
    """``count`` requests for level n, each from another eye: a camera being dragged round."""
    return [parse_request(f"method={method}&n={n}&size=32x32&eye={4.8 - 0.3 * k},{1.3 + 0.1 * k},1.6")
            for k in range(count)]


def builds_while_moving(method: str, n: int, comparison=None) -> tuple[int, int]:
    comparison = comparison or Comparison(LRUCache(8), LRUCache(8))
    records = [comparison.render(view).record for view in views(method, n)]
    assert len({r["key"] for r in records}) == len(records)  # every view is a new request, none from a cache
    return sum(bool(r["stats"]["setup_ran"]) for r in records), comparison.kept.stats()["builds"]


@pytest.mark.gl
@pytest.mark.parametrize("method", ["raster", "trace", "march"])
def test_moving_the_camera_at_n_10_builds_the_level_once(method):
    in_records, counted = builds_while_moving(method, 10)
    assert in_records == counted == 1


_MARCH_OPEN = registry.module("march").open  # march's own, before a test patches a counting one in


class _Counting(Renderer):
    """A kept method that counts how often the demo opens it: march's kept renderer inside."""

    opened = 0

    def __init__(self, n, effects, **settings):  # a module's open(n, effects, **checked_settings)
        super().__init__("march", n, effects, settings)
        type(self).opened += 1
        self.inner = _MARCH_OPEN(n, effects, **settings)

    def _render(self, scene):
        return self.inner.render(scene.camera)

    def _release(self):
        self.inner.close()


@pytest.mark.gl
def test_the_demo_draws_through_the_renderer_it_holds(monkeypatch):
    monkeypatch.setattr(registry.module("march"), "open", _Counting, raising=False)
    _Counting.opened = 0
    comparison = Comparison(LRUCache(8), LRUCache(8))
    assert builds_while_moving("march", 10, comparison) == (1, 1)
    assert _Counting.opened == 1 and comparison.kept.stats()["frames"] == 4
    # Another level, or other settings, is another renderer: built once more each.
    comparison.render(parse_request("method=march&n=9&size=32x32"))
    comparison.render(parse_request("method=march&n=10&size=32x32&eps=0.5"))
    assert _Counting.opened == 3 and comparison.kept.stats()["builds"] == 3


def test_a_kept_peer_moves_without_building_through_the_demos_keeper():
    pytest.importorskip("open3d", exc_type=ImportError)
    kept = KeptRenderers()
    frames = [kept.render("peer-open3d", Scene(6, Camera(eye=(4.8 - 0.3 * k, 1.3, 1.6), target=(0, 0, 0), fov=40,
                                                          width=24, height=24)), {}) for k in range(3)]
    assert [f.stats["setup_ran"] for f in frames] == [True, False, False] and kept.stats()["builds"] == 1
    kept.close()
    assert kept.stats()["entries"] == 0


class _Fake:
    def __init__(self, name, fail=False):
        self.name, self.fail, self.closed, self.frames = name, fail, False, 0

    def render(self, camera):
        if self.fail:
            raise ValueError("no")
        self.frames += 1
        return type("F", (), {"stats": {"setup_ran": self.frames == 1, "scene_bytes": 100}})()

    def close(self):
        self.closed = True


def test_the_keeper_is_a_bounded_lru_that_closes_what_it_lets_go():
    opened = []

    def opener(method, n, effects=None, **settings):
        opened.append(_Fake(f"{method}{n}{settings}"))
        return opened[-1]

    camera = default_camera(8, 8)
    for bounds in ({"max_entries": 2}, {"max_entries": 5, "max_bytes": 250}):  # each frame says 100 scene bytes
        opened.clear()
        kept = KeptRenderers(**bounds, opener=opener)
        for n in (1, 2, 1, 3):  # n = 1 used again before 3 arrives: 2 is the least recently used
            kept.render("trace", Scene(n, camera), {})
        assert [f.name for f in opened] == ["trace1{}", "trace2{}", "trace3{}"]
        assert [f.closed for f in opened] == [False, True, False], bounds
        assert kept.stats()["builds"] == 3 and kept.stats()["frames"] == 4 and kept.stats()["entries"] == 2
        kept.render("trace", Scene(1, camera), {"threads": 1})  # other settings: another renderer
        assert len(opened) == 4 and opened[0].closed and not opened[2].closed  # 1 was used before 3
        kept.close()
        assert all(f.closed for f in opened)


def test_a_renderer_that_fails_is_closed_and_not_kept():
    made = []

    def opener(method, n, effects=None, **settings):
        made.append(_Fake("x", fail=not made))
        return made[-1]

    kept = KeptRenderers(opener=opener)
    with pytest.raises(ValueError, match="no"):
        kept.render("trace", Scene(1, default_camera(8, 8)), {})
    assert made[0].closed and kept.stats()["entries"] == 0
    kept.render("trace", Scene(1, default_camera(8, 8)), {})  # the next request opens a new one
    assert len(made) == 2 and not made[1].closed


def test_the_keeper_tells_effects_apart():
    from scenes.effects import Effects

    camera = default_camera(8, 8)
    bare, lit = Scene(2, camera), Scene(2, camera, Effects(shadows="hard"))
    assert KeptRenderers.key("march", bare, {}) != KeptRenderers.key("march", lit, {})
    assert KeptRenderers.key("march", bare, {"eps": 0.1, "max_steps": 9}) == KeptRenderers.key(
        "march", bare, {"max_steps": 9, "eps": 0.1})
