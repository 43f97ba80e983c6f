"""Trace's secondary rays: counted by kind the way the ray-budget seed counts them."""
import numpy as np
import pytest

from renderers import trace
from scenes import Scene, default_camera


@pytest.fixture(scope="module")
def scene():
    return Scene(4, default_camera(160, 160))


def test_shadow_and_reflection_rays_are_counted_per_hit(scene):
    plain = trace.render(scene)
    hits = int(plain.hit.sum())
    shadowed = trace.render(scene, shadows=True)
    assert shadowed.stats["rays_by_kind"] == {"primary": 160 * 160, "shadow": hits, "reflection": 0}
    one = trace.render(scene, shadows=True, bounces=1)
    kinds = one.stats["rays_by_kind"]
    assert kinds["reflection"] == hits
    # Second-level shadow rays go only from reflection rays that hit something.
    assert hits < kinds["shadow"] < 2 * hits
    assert one.stats["rays"] == sum(kinds.values())


def test_secondary_rays_change_colour_only(scene):
    plain = trace.render(scene)
    lit = trace.render(scene, shadows=True, bounces=2)
    for name in ("depth", "normal", "status"):
        np.testing.assert_array_equal(getattr(lit, name), getattr(plain, name))
    # The fractal shadows itself: some hit pixels lose their direct light...
    darker = (lit.color.astype(int).sum(-1) < plain.color.astype(int).sum(-1)) & plain.hit
    assert darker.sum() > 0.01 * plain.hit.sum()
    # ...and the background stays background.
    np.testing.assert_array_equal(lit.color[~plain.hit], plain.color[~plain.hit])


def test_bounces_must_be_a_count(scene):
    with pytest.raises(ValueError, match="bounces"):
        trace.render(scene, bounces=-1)
