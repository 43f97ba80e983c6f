"""Raster draws the lit scene: ground, lights, hard shadows (shadow maps), SSAO, instanced copies. The shadow
mask is held against a brute-force oracle written here from the scene's definition alone (its own subdivision,
its own Moller-Trumbore, its own primary hits): it shares no code with the renderer. AO is held against
trace's ray-traced AO, the reference.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from scipy.stats import spearmanr

from renderers import raster, registry, trace
from renderers.settings import find
from scenes import Scene
from scenes.camera import Camera
from scenes.effects import GROUND_Y, Effects, ground_half, parse
from scenes.scene import default_camera
from scenes.sierpinski import VERTICES

# The oracle's shadow mask is judged away from its boundaries: a shadow map
# moves a boundary by up to a texel, a few pixels at this image size.
EDGE_PX = 2
# Agreement: at most this share of the judged pixels may differ.
MAX_MISMATCH = 5e-3
# Shadow rays start this far (relative to the hit distance) along the normal.
ORACLE_OFFSET = 1e-6
# Looks at the side the first light's shadow falls on (behind the tetrahedron from the default view).
SHADOW_SIDE = Camera(eye=(-4.5, 4.0, 3.0), target=(-0.6, -0.6, -0.3), fov=45.0, width=160, height=160)
# Pulled back and up, to see a 2 x 2 grid of copies apart.
GRID_VIEW = Camera(eye=(1.0, 15.0, 3.0), target=(0.0, -1.0, 0.0), fov=40.0, width=120, height=120)
SSAO_MIN_SPEARMAN = 0.5


# --- the oracle -------------------------------------------------------------


def oracle_triangles(n: int) -> tuple[np.ndarray, int]:
    """(T, 3, 3) triangles: the 4 * 4**n faces of level n by subdivision, then the ground's two; and T - 2."""
    corners = VERTICES[None]
    for _ in range(n):
        corners = ((corners[:, :, None, :] + corners[:, None, :, :]) / 2.0).reshape(-1, 4, 3)
    tetra = corners[:, [(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)]].reshape(-1, 3, 3)
    h = ground_half(1)
    g = np.array([[-h, GROUND_Y, -h], [h, GROUND_Y, -h], [h, GROUND_Y, h], [-h, GROUND_Y, h]])
    return np.concatenate([tetra, g[[[0, 1, 2], [0, 2, 3]]]]), len(tetra)


def moller_trumbore(origins, directions, triangles):
    """Nearest hit parameter t > 0 (inf: none) and triangle index (-1) of each ray, two-sided."""
    best = np.full(len(origins), np.inf)
    which = np.full(len(origins), -1)
    for k, (a, b, c) in enumerate(triangles):
        e1, e2 = b - a, c - a
        p = np.cross(directions, e2)
        det = p @ e1
        ok = np.abs(det) > 1e-15
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = origins - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("ij,ij->i", directions, q) * inv
        t = (q @ e2) * inv
        hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0) & (t < best)
        best[hit], which[hit] = t[hit], k
    return best, which


def oracle_shadow(n: int, camera: Camera, light) -> dict:
    """Per pixel: the oracle's hit, depth, ground flag and whether the segment to ``light`` is blocked."""
    triangles, first_ground = oracle_triangles(n)
    d = camera.directions().reshape(-1, 3)
    eye = np.broadcast_to(np.asarray(camera.eye), d.shape)
    t, which = moller_trumbore(eye, d, triangles)
    hit = which >= 0
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    n_hit = normals[which[hit]]
    n_hit *= np.where(np.einsum("ij,ij->i", n_hit, d[hit]) > 0.0, -1.0, 1.0)[:, None]  # the side the eye sees
    start = eye[hit] + d[hit] * t[hit, None] + n_hit * (ORACLE_OFFSET * np.maximum(t[hit], 1.0))[:, None]
    reach, _ = moller_trumbore(start, np.asarray(light) - start, triangles)
    blocked = np.zeros(len(d), dtype=bool)
    blocked[hit] = reach < 1.0  # a hit before the segment's end, the light
    shape = (camera.height, camera.width)
    return {"hit": hit.reshape(shape), "depth": np.where(hit, t, np.inf).reshape(shape),
            "ground": (which >= first_ground).reshape(shape), "shadow": blocked.reshape(shape)}


def judged_pixels(frame, oracle: dict, edge_px: int = EDGE_PX) -> np.ndarray:
    """Where frame and oracle see the same surface, at least ``edge_px`` from the oracle mask's and the surfaces' edges."""
    with np.errstate(invalid="ignore"):  # inf - inf on shared misses
        close = np.abs(frame.depth - oracle["depth"]) < 1e-3 * oracle["depth"]
    same = oracle["hit"] & frame.hit & (frame.maps["ground"] == oracle["ground"]) & close
    if edge_px == 0:  # ndimage reads 0 iterations as "until nothing changes"
        return same
    mask = oracle["shadow"]
    boundary = ndimage.binary_dilation(mask, iterations=edge_px) & ~ndimage.binary_erosion(mask, iterations=edge_px)
    return same & ~boundary & ~ndimage.binary_dilation(~same, iterations=edge_px)


def mismatch(mask, frame, oracle: dict, edge_px: int = EDGE_PX) -> float:
    judged = judged_pixels(frame, oracle, edge_px)
    assert judged.sum() > 0.5 * oracle["hit"].sum(), "too few pixels left to judge"
    return float(np.mean(mask[judged] != oracle["shadow"][judged]))


@pytest.fixture(scope="module", params=[default_camera(160, 160), SHADOW_SIDE], ids=["default", "shadow-side"])
def shadow_case(request):
    n = 2
    camera = request.param
    oracle = oracle_shadow(n, camera, Effects().light_positions()[0])
    assert oracle["shadow"].any() and (oracle["hit"] & ~oracle["shadow"]).any()
    return Scene(n, camera, Effects(shadows="hard")), oracle


# --- the lit scene ----------------------------------------------------------


def test_light_only_frame_hits_the_ground(gl_context):
    scene = Scene(2, default_camera(120, 120), Effects())
    frame = raster.render(scene)
    ground = frame.maps["ground"]
    assert ground.dtype == bool and ground.any() and (frame.hit & ~ground).any()
    assert np.all(frame.hit[ground]) and np.all(frame.normal[ground] == [0.0, 1.0, 0.0])
    # Ground depth is where the ray meets the plane y = GROUND_Y.
    d = scene.camera.directions()[ground]
    expected = (GROUND_Y - scene.camera.eye[1]) / d[:, 1]
    np.testing.assert_allclose(frame.depth[ground], expected, rtol=1e-4)
    assert not np.any(frame.maps["ground"][~frame.hit]) and np.all(np.isinf(frame.depth[~frame.hit]))
    assert frame.stats["passes_by_kind"] == {"main": 1, "shadow_map": 0, "ssao": 0, "shade": 1, "ssr": 0}


def test_one_copy_is_the_plain_lit_image(gl_context):
    camera = default_camera(120, 120)
    plain = raster.render(Scene(2, camera, parse("light")))
    one = raster.render(Scene(2, camera, parse("light,repeat:1")))
    for name in ("color", "depth", "normal", "status"):
        np.testing.assert_array_equal(getattr(one, name), getattr(plain, name))
    np.testing.assert_array_equal(one.maps["ground"], plain.maps["ground"])
    # The tetrahedron is the bare scene's (only the clip planes moved, to take in the ground).
    bare = raster.render(Scene(2, camera))
    tetra = plain.hit & ~plain.maps["ground"] & bare.hit
    assert tetra.sum() > 0.9 * bare.hit.sum()
    np.testing.assert_array_equal(plain.normal[tetra], bare.normal[tetra])
    np.testing.assert_allclose(plain.depth[tetra], bare.depth[tetra], rtol=1e-4)


def test_bare_scene_ignores_the_lit_settings(gl_context):
    scene = Scene(2, default_camera(100, 100))
    a, b = raster.render(scene), raster.render(scene, shadow_map=256, ssao_samples=64)
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
    assert a.maps == {} and "passes_by_kind" not in a.stats


# --- hard shadows -----------------------------------------------------------


def test_shadow_mask_matches_the_oracle(gl_context, shadow_case):
    scene, oracle = shadow_case
    frame = raster.render(scene, shadow_map=2048)
    shadow = frame.maps["shadow"]
    assert shadow.dtype == bool and not shadow[~frame.hit].any()
    assert mismatch(shadow, frame, oracle) <= MAX_MISMATCH
    assert frame.stats["passes_by_kind"] == {"main": 1, "shadow_map": 1, "ssao": 0, "shade": 1, "ssr": 0}
    assert frame.stats["shadow_map"] == 2048


def test_shadow_mismatch_falls_with_the_map_size(gl_context, shadow_case):
    scene, oracle = shadow_case
    coarse, fine = (raster.render(scene, shadow_map=size) for size in (256, 2048))
    assert mismatch(coarse.maps["shadow"], coarse, oracle) <= MAX_MISMATCH
    # Boundaries included, where the map's texels show: finer texels, fewer wrong pixels.
    assert mismatch(fine.maps["shadow"], fine, oracle, edge_px=0) < mismatch(coarse.maps["shadow"], coarse, oracle,
                                                                              edge_px=0)


def test_shadow_comparison_can_fail(gl_context, shadow_case):
    scene, oracle = shadow_case
    frame = raster.render(scene)
    hit = frame.hit
    inverted = hit & ~frame.maps["shadow"]
    shifted = hit & np.roll(frame.maps["shadow"], 6, axis=1)
    assert mismatch(inverted, frame, oracle) > 0.5
    assert mismatch(shifted, frame, oracle) > MAX_MISMATCH
    # And a wrong light: the oracle's own mask for another light disagrees with light 0's.
    other = oracle_shadow(scene.n, scene.camera, Effects(lights=2).light_positions()[1])
    assert mismatch(other["shadow"], frame, oracle) > MAX_MISMATCH


def test_every_light_shades_and_casts(gl_context):
    camera = default_camera(100, 100)
    one = raster.render(Scene(2, camera, Effects(shadows="hard")))
    four = raster.render(Scene(2, camera, Effects(lights=4, shadows="hard")))
    assert four.stats["passes_by_kind"]["shadow_map"] == 4 and len(four.stats["light_fov_deg"]) == 4
    # More light on every surface that is not in shadow from all of them.
    lit = one.hit & ~one.maps["shadow"]
    assert np.mean(four.color[lit].astype(int).sum(axis=1) >= one.color[lit].astype(int).sum(axis=1)) > 0.99
    # The shadow map is of light 0 in both.
    np.testing.assert_array_equal(one.maps["shadow"], four.maps["shadow"])


# --- ambient occlusion ------------------------------------------------------


def test_ssao_range_misses_and_reference(gl_context):
    scene = Scene(3, default_camera(100, 100), Effects(ao=True))
    frame = raster.render(scene)
    ao = frame.maps["ao"]
    assert ao.dtype == np.float32 and ao.min() >= 0.0 and ao.max() <= 1.0
    assert np.all(ao[~frame.hit] == 1.0) and ao[frame.hit].min() < 0.9
    assert frame.stats["passes_by_kind"] == {"main": 1, "shadow_map": 0, "ssao": 1, "shade": 1, "ssr": 0}
    assert frame.stats["ssao_samples"] == find(raster.SETTINGS, "ssao_samples").default
    reference = trace.render(scene)
    assert "ao" in reference.maps  # trace is the reference
    both = frame.hit & reference.hit & (frame.maps["ground"] == reference.maps["ground"])
    rho = spearmanr(ao[both], reference.maps["ao"][both]).statistic
    assert rho > SSAO_MIN_SPEARMAN
    # The rule can fail: against a shuffled reference the correlation vanishes.
    shuffled = np.random.default_rng(0).permutation(reference.maps["ao"][both])
    assert spearmanr(ao[both], shuffled).statistic < SSAO_MIN_SPEARMAN


def test_ao_darkens_only_the_ambient_term(gl_context):
    camera = default_camera(100, 100)
    plain = raster.render(Scene(2, camera, Effects()))
    occluded = raster.render(Scene(2, camera, Effects(ao=True)))
    np.testing.assert_array_equal(occluded.depth, plain.depth)
    darker = occluded.color.astype(int) <= plain.color.astype(int)
    assert darker.all()
    assert (occluded.color != plain.color).any()


# --- repetition -------------------------------------------------------------


def test_four_copies_draw_four_tetrahedra(gl_context):
    n = 1
    one = raster.render(Scene(n, GRID_VIEW, Effects()))
    four = raster.render(Scene(n, GRID_VIEW, Effects(copies=4)))
    tetra_one, tetra_four = (f.hit & ~f.maps["ground"] for f in (one, four))
    assert tetra_four.sum() > 2 * tetra_one.sum()
    assert ndimage.label(tetra_one)[1] == 1 and ndimage.label(tetra_four)[1] == 4
    assert four.stats["instances"] == 4 and four.stats["triangles"] == 4 * 4 * 4**n + 2
    assert one.stats["instances"] == 1 and one.stats["triangles"] == 4 * 4**n + 2


def test_copies_all_within_the_clip_planes(gl_context):
    # From the default camera the grid's far copies sit beyond the bare scene's far plane.
    scene = Scene(1, default_camera(100, 100), Effects(copies=9))
    far = raster.clip_planes(Scene(1, scene.camera))[1]
    frame = raster.render(scene)
    assert frame.stats["far"] > far and np.nanmax(np.where(frame.hit, frame.depth, np.nan)) > far
    assert frame.stats["near"] <= np.min(frame.depth[frame.hit])


# --- settings and refusals --------------------------------------------------


@pytest.mark.parametrize("settings, match", [({"shadow_map": 10}, "shadow_map"), ({"shadow_map": 9000}, "shadow_map"),
                                             ({"ssao_samples": 0}, "ssao_samples"),
                                             ({"ssao_samples": 2.5}, "ssao_samples")])
def test_bad_settings_say_what_to_pass(settings, match):
    with pytest.raises(ValueError, match=match):
        raster.check_settings(**settings)
    with pytest.raises(ValueError, match=match):
        registry.check_settings("raster", **settings)


def test_supersampled_effects_are_refused():
    scene = Scene(1, default_camera(50, 50), Effects())
    with pytest.raises(ValueError, match="supersample"):
        raster.check_scene(scene, supersample=2)


@pytest.mark.parametrize("effects, name", [(Effects(refraction=1), "refraction"),
                                           (Effects(shadows="soft"), "soft-shadows")])
def test_effects_raster_cannot_draw_are_refused_in_one_line(effects, name):
    with pytest.raises(ValueError, match=f"raster cannot draw {name}") as error:
        registry.check_effects("raster", effects)
    assert "\n" not in str(error.value)


def test_stats_time_every_pass(gl_context):
    frame = raster.render(Scene(1, default_camera(80, 80), Effects(lights=2, shadows="hard", ao=True)),
                          shadow_map=256, ssao_samples=8)
    stats = frame.stats
    assert stats["passes_by_kind"] == {"main": 1, "shadow_map": 2, "ssao": 1, "shade": 1, "ssr": 0}
    assert {"shadow_map_s", "draw_s", "ssao_s", "readback_s", "convert_s"} <= set(stats["render_parts"])
    assert {"mesh_build_s", "compile_s", "upload_s", "jit_s"} <= set(stats["setup_parts"])
    assert stats["render_s"] == pytest.approx(sum(stats["render_parts"].values()))
    assert stats["shadow_map"] == 256 and stats["ssao_samples"] == 8 and stats["scene_bytes"] > 0
