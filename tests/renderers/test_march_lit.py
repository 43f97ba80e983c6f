"""The lit scene's march (renderers.march.lit): its twins agree, its DE stays a bound, its maps mean what they
say. Small frames (<= 96 x 96, n <= 4): each render compiles a shader on llvmpipe.
"""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from compare.tolerances import DE_BOUND_ATOL, LIT_DE_F32_ATOL, ORBIT_TRAP_F32_ATOL
from renderers import march
from renderers.frame import MISS, UNRESOLVED
from renderers.march import common
from scenes import Scene, de, default_camera, exact, lit_de
from scenes.effects import (
    LIGHT_POSITIONS,
    Effects,
    ground_distance,
    ground_half,
    tile_offsets,
)

SIZE = 64
# Shadow checks judge faces the light meets at more than ~12 degrees from grazing.
GRAZING_COS = 0.2


def lit_frame(n=3, size=SIZE, **effects):
    return march.render(Scene(n, default_camera(size, size), Effects(**effects)))


def lit_frame_with(settings, n=3, size=SIZE, **effects):
    return march.render(Scene(n, default_camera(size, size), Effects(**effects)), **settings)


def assert_same(a, b, names=("color", "status", "depth", "normal", "steps")):
    for name in names:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def true_distance(points, n, copies):
    """Exact distance to the lit scene: every tile's solid (branch and bound) and the ground square."""
    points = np.asarray(points, dtype=np.float64)
    tiles = [exact.distance(points - offset, n) for offset in tile_offsets(copies)]
    return np.minimum(np.min(tiles, axis=0), ground_distance(points, copies))


def test_reflections_zero_is_the_light_only_frame(gl_context):
    assert_same(lit_frame(reflections=0), lit_frame())


def test_reflections_change_only_tetrahedron_colours(gl_context):
    plain, mirrored = lit_frame(), lit_frame(reflections=1)
    assert_same(plain, mirrored, names=("status", "depth", "normal", "steps"))
    ground = plain.maps["ground"]
    assert ground.any()
    np.testing.assert_array_equal(mirrored.color[ground], plain.color[ground])  # the ground does not reflect
    assert mirrored.stats["rays_by_kind"]["reflection"] == int((plain.hit & ~ground).sum())


def test_one_copy_is_the_light_only_frame(gl_context):
    assert_same(lit_frame(copies=1), lit_frame())
    points = np.random.default_rng(1).uniform(-3, 3, (500, 3))
    d, _ = lit_de.scene_distance(points, 3, Effects(copies=1))
    np.testing.assert_array_equal(d, np.minimum(de.distance(points, 3), ground_distance(points)))


@pytest.mark.parametrize("n", [0, 2, 4])
@pytest.mark.parametrize("copies", [1, 9])
def test_glsl_scene_de_agrees_with_numpy(gl_context, n, copies):
    effects = Effects(copies=copies)
    reach = ground_half(copies) + 1.0
    points = np.random.default_rng(n + copies).uniform([-reach, -2.0, -reach], [reach, 2.0, reach], (2000, 3))
    points = points.astype(np.float32).astype(np.float64)  # the points the shader sees
    glsl, glsl_ground, _ = march.evaluate_scene_de(points, n, effects)
    ref, ref_ground = lit_de.scene_distance(points, n, effects)
    np.testing.assert_allclose(glsl, ref, rtol=0, atol=LIT_DE_F32_ATOL)
    clear = np.abs(lit_de.tetra_distance(points, n, copies) - ground_distance(points, copies)) > LIT_DE_F32_ATOL
    np.testing.assert_array_equal(glsl_ground[clear], ref_ground[clear])


@pytest.mark.parametrize("n", [0, 1, 4])
def test_orbit_trap_twins_agree(gl_context, n):
    points = np.random.default_rng(n).uniform(-1.2, 1.2, (2000, 3)).astype(np.float32).astype(np.float64)
    _, _, glsl = march.evaluate_scene_de(points, n, Effects())
    np.testing.assert_allclose(glsl, de.orbit_trap(points, n), rtol=0, atol=ORBIT_TRAP_F32_ATOL)


def test_orbit_trap_lies_in_unit_cube_on_the_solid():
    # Points inside the level-n solid stay inside the level-0 tetrahedron along the whole orbit.
    rng = np.random.default_rng(5)
    points = rng.uniform(-1, 1, (4000, 3))
    inside = exact.distance(points, 3) == 0
    trap = de.orbit_trap(points[inside], 3)
    assert inside.any() and np.all((trap >= 0) & (trap <= 1 + 1e-12))


@settings(max_examples=40, deadline=None)
@given(side=st.integers(1, 4), n=st.integers(0, 3), seed=st.integers(0, 2**31 - 1))
def test_repeated_de_never_exceeds_true_distance(side, n, seed):
    copies = side * side
    reach = ground_half(copies) * 0.6  # the tiles, their gaps and beyond the grid's edge
    points = np.random.default_rng(seed).uniform([-reach, -1.6, -reach], [reach, 1.6, reach], (64, 3))
    # Points near cell sides, where the own tile's DE alone would over-estimate.
    points[::2, 0] = np.round(points[::2, 0] / 1.5) * 1.5 + np.random.default_rng(seed + 1).normal(0, 0.1, 32)
    estimate, _ = lit_de.scene_distance(points, n, Effects(copies=copies))
    assert np.all(estimate <= true_distance(points, n, copies) + DE_BOUND_ATOL)


def test_own_tile_alone_would_over_estimate():
    # Why the neighbour gap is there: near a cell side the neighbour's tetrahedron can be nearer
    # than the own tile's DE says; the capped DE stays below the truth there.
    rng = np.random.default_rng(7)
    points = rng.uniform([-0.6, -1.0, -2.5], [0.6, 1.0, 2.5], (3000, 3))  # about the side between 2 x 2 tiles
    cells, local = lit_de.tile_cells(points, 4)
    truth = np.min([exact.distance(points - offset, 2) for offset in tile_offsets(4)], axis=0)  # tiles only
    assert np.any(de.distance(local, 2) > truth + 1e-3)
    assert np.all(lit_de.tetra_distance(points, 2, 4) <= truth + DE_BOUND_ATOL)


def _segment_classes(frame, scene, rows, cols, margin, start):
    """Per pixel: +1 clearly lit, -1 clearly blocked, 0 unclear, by the exact distance along the shadow segment.

    Samples every ``margin`` from ``start`` to the light: all farther than
    ``margin`` from the solid (1-Lipschitz: the segment clears it), or one deeper
    than ``margin`` inside it (signed).
    """
    cam = scene.camera
    directions = cam.directions(rows, cols)
    points = np.asarray(cam.eye) + directions * frame.depth[rows, cols, None].astype(np.float64)
    light = LIGHT_POSITIONS[0]
    classes = np.zeros(len(rows), dtype=int)
    for k, p in enumerate(points):
        length = np.linalg.norm(light - p)
        s = np.arange(start, length, margin)
        samples = p + (light - p) / length * s[:, None]
        signed = np.min([exact.distance(samples - o, scene.n, signed=True) for o in tile_offsets(scene.effects.copies)],
                        axis=0)
        classes[k] = 1 if np.all(signed > margin) else (-1 if np.any(signed < -margin) else 0)
    return classes


@pytest.mark.parametrize("copies", [1, 4])
def test_shadow_mask_is_really_occluded(gl_context, copies):
    scene = Scene(3, default_camera(SIZE, SIZE), Effects(shadows="hard", copies=copies))
    frame = march.render(scene)
    shadow = frame.maps["shadow"]
    hit = frame.hit
    assert shadow.any() and (hit & ~shadow).any()
    assert not (shadow & ~hit).any()
    rng = np.random.default_rng(copies)
    margin = 0.02  # world units: far above the march's hit threshold (~1e-4 here), well below a leaf (0.25)
    points = np.asarray(scene.camera.eye) + scene.camera.directions() * frame.depth[..., None].astype(np.float64)
    to_light = LIGHT_POSITIONS[0] - points
    facing = np.einsum("hwk,hwk->hw", frame.normal, to_light) / np.linalg.norm(to_light, axis=-1) > GRAZING_COS
    for mask, wrong in ((shadow & facing, 1), (hit & ~shadow & facing, -1)):
        rows, cols = np.nonzero(mask)
        pick = rng.choice(len(rows), size=min(60, len(rows)), replace=False)
        classes = _segment_classes(frame, scene, rows[pick], cols[pick], margin, start=3 * margin)
        assert not np.any(classes == wrong), "march's shadow mask disagrees with the exact distance"
        assert np.mean(classes != 0) > 0.3  # many picks are clear cut, so the check has teeth


def test_shadow_mask_agrees_with_trace_where_trace_has_one(gl_context):
    from renderers import trace

    scene = Scene(3, default_camera(SIZE, SIZE), Effects(shadows="hard"))
    reference = trace.render(scene)
    assert "shadow" in reference.maps
    frame = march.render(scene)
    # Judged: both hit the same surface, which faces the light clearly (grazing faces go
    # either way between techniques), off trace's shadow boundary by more than a pixel.
    from compare.effects import same_surface

    same = same_surface(frame, reference)
    points = np.asarray(scene.camera.eye) + scene.camera.directions() * frame.depth[..., None].astype(np.float64)
    to_light = LIGHT_POSITIONS[0] - points
    facing = np.einsum("hwk,hwk->hw", frame.normal, to_light) / np.linalg.norm(to_light, axis=-1) > GRAZING_COS
    from compare.tolerances import (  # beside trace's effects
        SHADOW_EDGE_PX,
        SHADOW_UNEXPLAINED_FRACTION,
    )

    shadow = reference.maps["shadow"]
    band = int(np.ceil(SHADOW_EDGE_PX["march"]))
    boundary = ndimage.binary_dilation(shadow, iterations=band) & ~ndimage.binary_erosion(shadow, iterations=band)
    judged = same & facing & ~boundary
    assert judged.mean() > 0.3
    # The plane DE under-estimates beside edges, so a shadow ray skimming one can stop
    # short of the light where trace's passes (measured: 1 pixel of ~1900 here).
    assert (judged & (frame.maps["shadow"] != shadow)).sum() <= SHADOW_UNEXPLAINED_FRACTION * judged.sum()


@pytest.mark.parametrize("method", common.AO_METHODS)
def test_ao_is_a_fraction_and_one_on_misses(gl_context, method):
    frame = lit_frame_with({"ao_method": method}, ao=True)
    ao = frame.maps["ao"]
    assert ao.dtype == np.float32 and np.all((ao >= 0) & (ao <= 1))
    assert np.all(ao[frame.status == MISS] == 1) and (ao[frame.hit] < 1).any()


def test_glow_is_finite_on_misses(gl_context):
    frame = lit_frame(glow=True)
    glow = frame.maps["glow"]
    miss = frame.status == MISS
    assert miss.any() and np.all(np.isfinite(glow[miss])) and np.all(glow[miss] >= 0)
    assert np.all(glow[frame.hit] == 0)


def test_soft_shadow_visibility(gl_context):
    frame = lit_frame(shadows="soft")
    vis = frame.maps["visibility"]
    assert vis.dtype == np.float32 and np.all((vis >= 0) & (vis <= 1))
    assert np.all(vis[frame.maps["shadow"]] == 0)
    assert ((vis > 0) & (vis < 1) & frame.hit).any()  # a penumbra


def test_bad_ao_method_says_what_to_pass():
    with pytest.raises(ValueError, match="ao_method must be one of"):
        march.check_settings(ao_method="ssao")


def test_loop_budget_refuses_and_says_what_to_lower():
    scene = Scene(6, default_camera(8, 8), Effects(lights=4, shadows="hard", reflections=6))
    with pytest.raises(ValueError, match="lower max_steps to at most"):
        march.render(scene)


def test_marches_out_of_steps_are_unresolved(gl_context):
    frame = lit_frame_with({"max_steps": 6}, shadows="hard")
    assert (frame.status == UNRESOLVED).any()
    assert frame.stats["unresolved"] == int((frame.status == UNRESOLVED).sum())


def test_stats_count_rays_and_steps_by_kind(gl_context):
    frame = lit_frame(lights=2, shadows="hard", reflections=1)
    stats = frame.stats
    hits = int(frame.hit.sum())
    assert stats["rays_by_kind"]["primary"] == SIZE * SIZE
    # Unresolved pixels (none expected here) would still have cast their rays.
    assert stats["rays_by_kind"]["shadow"] >= 2 * hits
    assert stats["steps_by_kind"]["primary"] == int(frame.steps.sum())
    assert set(stats["steps_by_kind"]) == {"primary", "shadow", "ao", "reflection", "refraction", "lens"}
    assert stats["de_evals"] >= sum(stats["steps_by_kind"].values())
    assert {"compile_s", "buffers_s", "jit_s"} <= set(stats["setup_parts"])
