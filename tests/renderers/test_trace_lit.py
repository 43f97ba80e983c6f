"""Trace's effects (the reference): exact identities, counted rays, and a brute-force shadow oracle."""
from dataclasses import replace

import numpy as np
import pytest

from compare import effects as judge
from renderers import render
from scenes import Scene, default_camera
from scenes.effects import LIGHT_POSITIONS, parse
from scenes.status import HIT

SIZE = (120, 100)


def lit(n, text, size=SIZE):
    return Scene(n, default_camera(*size), effects=parse(text))


def solid_tetrahedra(n):
    """Corners (4**n, 4, 3) of level n, from the definition (child i: midpoints of corner i and each corner)."""
    level = np.array([[[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]])
    for _ in range(n):
        level = np.concatenate([(level[:, i:i + 1] + level) / 2.0 for i in range(4)])
    return level


def segment_blocked(starts, end, tetrahedra):
    """Whether each segment start -> end passes through the inside of any solid tetrahedron (clipping)."""
    blocked = np.zeros(len(starts), dtype=bool)
    d = end - starts
    for corners in tetrahedra:
        t0, t1 = np.zeros(len(starts)), np.ones(len(starts))
        for k in range(4):
            a, b, c = np.delete(corners, k, axis=0)
            normal = np.cross(b - a, c - a)
            if normal @ (corners[k] - a) > 0:
                normal = -normal  # outward: away from the opposite corner
            num, den = normal @ a - starts @ normal, d @ normal  # inside: normal . x <= normal . a
            with np.errstate(divide="ignore", invalid="ignore"):
                t = num / den
            t0 = np.where(den < 0, np.maximum(t0, t), t0)
            t1 = np.where(den > 0, np.minimum(t1, t), t1)
            t1 = np.where((den == 0) & (num < 0), -1.0, t1)
        blocked |= t0 < t1 - 1e-9
    return blocked


@pytest.mark.parametrize("n", [0, 2])
def test_hard_shadow_mask_matches_a_brute_force_segment_test(n):
    frame = render("trace", lit(n, "shadows"))
    hit = frame.status == HIT
    camera = default_camera(*SIZE)
    points = camera.directions()[hit] * frame.depth[hit, None] + np.asarray(camera.eye)
    normals = frame.normal[hit].astype(np.float64)
    oracle = segment_blocked(points + 1e-6 * normals, LIGHT_POSITIONS[0], solid_tetrahedra(n))
    mismatch = np.mean(oracle != frame.maps["shadow"][hit])
    assert frame.maps["shadow"][hit].any() and (~frame.maps["shadow"][hit]).any()
    assert mismatch <= 1e-3, mismatch  # boundary pixels whose hit point rounds across the shadow's edge


def test_reflection_depth_zero_and_one_copy_are_the_plain_lit_image():
    plain = render("trace", lit(3, "light"))
    for text in ("reflections:0", "repeat:1"):
        other = render("trace", lit(3, text))
        assert np.array_equal(other.color, plain.color), text
        assert np.array_equal(other.depth, plain.depth), text


def test_rays_are_counted_the_way_the_seed_counts_them():
    frame = render("trace", lit(3, "lights:2,shadows,reflections:1"))
    kinds = frame.stats["rays_by_kind"]
    hits = int((frame.status == HIT).sum())
    tetra_hits = int(((frame.status == HIT) & ~frame.maps["ground"]).sum())
    assert kinds["primary"] == SIZE[0] * SIZE[1]
    assert kinds["reflection"] == tetra_hits  # one mirror ray per tetrahedron hit, one bounce
    reflected_hits = kinds["shadow"] // 2 - hits  # every hit shadow-tests both lights, mirror hits included
    assert kinds["shadow"] % 2 == 0 and 0 <= reflected_hits <= kinds["reflection"]


def test_reflections_change_only_the_tetrahedron():
    plain, mirrored = render("trace", lit(3, "light")), render("trace", lit(3, "reflections:2"))
    changed = np.any(plain.color != mirrored.color, axis=-1)
    assert changed.any() and not (changed & mirrored.maps["ground"]).any()


def test_soft_shadow_visibility_brackets_the_hard_shadow():
    hard, soft = render("trace", lit(2, "shadows")), render("trace", lit(2, "soft-shadows"), shadow_rays=32)
    vis = soft.maps["visibility"]
    hit = (hard.status == HIT) & (soft.status == HIT)
    assert vis.min() >= 0 and vis.max() <= 1
    # deep in the hard shadow the sphere light is mostly hidden, far from it mostly seen
    assert vis[hit & hard.maps["shadow"]].mean() < 0.5 < vis[hit & ~hard.maps["shadow"]].mean()
    assert ((vis > 0) & (vis < 1)).any()  # a penumbra exists


def test_ao_is_a_fraction_and_darker_in_creases():
    frame = render("trace", lit(3, "ao"), ao_rays=16)
    ao = frame.maps["ao"]
    assert ao.min() >= 0 and ao.max() <= 1 and np.all(ao[frame.status != HIT] == 1)
    assert (ao[frame.status == HIT] < 1).any()


def test_the_judges_pass_a_frame_against_itself_and_fail_a_wrong_one():
    frame = render("trace", lit(2, "shadows,ao"), ao_rays=8)
    same = judge.shadow_agreement(frame, frame)
    assert judge.shadow_passes(same) and same["mismatch"] == 0
    wrong = replace(frame, method="march", maps={**frame.maps, "shadow": ~frame.maps["shadow"]})
    assert not judge.shadow_passes(judge.shadow_agreement(wrong, frame))
    assert judge.ao_error(frame, frame)["mean_abs_error"] == 0
    flat = replace(frame, maps={**frame.maps, "ao": np.ones_like(frame.maps["ao"])})
    assert judge.ao_error(flat, frame)["mean_abs_error"] > 0
    with pytest.raises(ValueError, match="no 'visibility' map"):
        judge.penumbra_error(frame, frame)


def test_shadows_are_an_effect_not_a_trace_setting():
    with pytest.raises(ValueError, match="no such setting"):
        render("trace", lit(1, "light"), shadows=True)


@pytest.mark.parametrize("method", ["raster", "trace", "march"])
def test_each_effects_table_names_every_effect_with_a_known_kind(method):
    from renderers.registry import EFFECT_KINDS, effect_support
    from scenes.effects import NAMES

    table = effect_support(method)
    assert set(table) == set(NAMES)
    for name, (kind, how) in table.items():
        assert kind in EFFECT_KINDS and how, (method, name)


def test_sample_rays_in_batches_count_the_same_and_agree(monkeypatch):
    from renderers.trace import lit as trace_lit

    whole = render("trace", lit(2, "soft-shadows,ao"), ao_rays=32, shadow_rays=32)
    monkeypatch.setattr(trace_lit, "SAMPLE_BATCH_RAYS", 1000)  # many batches
    batched = render("trace", lit(2, "soft-shadows,ao"), ao_rays=32, shadow_rays=32)
    assert batched.stats["rays_by_kind"] == whole.stats["rays_by_kind"]
    for name in ("visibility", "ao"):
        a, b = whole.maps[name], batched.maps[name]
        assert 0 <= b.min() and b.max() <= 1
        assert abs(float(a.mean()) - float(b.mean())) < 0.02  # other random samples, the same estimate


def test_the_sample_rays_seed_is_a_setting():
    scene = lit(2, "soft-shadows,ao", size=(48, 40))
    first = render("trace", scene, ao_rays=8, shadow_rays=8, seed=7)
    again = render("trace", scene, ao_rays=8, shadow_rays=8, seed=7)
    other = render("trace", scene, ao_rays=8, shadow_rays=8, seed=8)
    assert first.stats["seed"] == 7
    for name in ("ao", "visibility"):
        assert np.array_equal(first.maps[name], again.maps[name])
        assert not np.array_equal(first.maps[name], other.maps[name])
    with pytest.raises(ValueError, match="seed must be a whole number from 0"):
        render("trace", scene, seed=-1)


def test_reflections_with_no_tetrahedron_in_view_draw_the_ground_alone():
    # The eye under the ground looks up at its underside: no primary ray meets a tetrahedron, so no
    # mirror ray starts (this used to fail with a TypeError); every hit is the ground.
    from scenes.camera import Camera

    cam = Camera(eye=(2.1, -1.3, 3.7), target=(0.1, 0.2, -0.1), fov=55.0, width=40, height=30)
    frame = render("trace", Scene(3, cam, effects=parse("reflections:2")))
    assert frame.status.any() and frame.maps["ground"][frame.status == HIT].all()
    assert frame.stats["rays_by_kind"]["reflection"] == 0
