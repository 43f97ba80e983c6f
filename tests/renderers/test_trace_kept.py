"""trace kept (renderers.open): setup once, every frame the one-shot frame, the colour by scenes.shade's rule. No
test here asserts a speed or a timing.
"""
import gc
import sys

import numpy as np
import pytest

import renderers
from renderers import native
from renderers.trace import held, kernel
from scenes import Camera, Scene, default_camera, shade
from scenes.effects import parse

SIZE = (64, 48)
EFFECTS = [None, "shadows", "ao", "reflections:2", "soft-shadows", "repeat:4", "shadows,ao,reflections:2,lights:2"]


def _same(a, b):
    for name in ("color", "depth", "normal", "status"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.maps.keys() == b.maps.keys()
    for name in a.maps:
        assert np.array_equal(a.maps[name], b.maps[name]), name


@pytest.mark.parametrize("text", EFFECTS)
def test_the_second_frame_runs_no_setup_and_equals_a_one_shot_frame(text):
    effects = None if text is None else parse(text)
    camera, other = default_camera(*SIZE), Camera(eye=(-2.0, 0.55, 3.0), target=(0, 0, 0), width=SIZE[0],
                                                   height=SIZE[1])
    with renderers.open("trace", 3, effects, ao_rays=8, shadow_rays=8) as kept:
        first, moved, second = kept.render(camera), kept.render(other), kept.render(camera)
    once = renderers.render("trace", Scene(3, camera, effects), ao_rays=8, shadow_rays=8)
    assert first.stats["setup_ran"] and {"embree_copy_s", "bvh_build_s"} <= set(first.stats["setup_parts"])
    assert first.stats["setup_s"] > 0 and first.stats["setup_parts"]["bvh_build_s"] > 0
    for later in (moved, second):
        assert later.stats["setup_ran"] is False
        assert later.stats["setup_s"] == 0 and later.stats["setup_parts"] == {}
    assert second.stats.get("color_part", "shade_s") in second.stats["render_parts"]  # the colour inside the span
    _same(first, once)
    _same(second, once)
    assert not np.array_equal(moved.depth, second.depth)  # the other camera really drew something else


def test_a_one_shot_frame_reports_what_it_built():
    from renderers.meshes import gpu_mesh

    gpu_mesh.cache_clear()
    scene = Scene(4, default_camera(*SIZE))
    built, again = renderers.render("trace", scene), renderers.render("trace", scene)
    for frame in (built, again):
        assert frame.stats["setup_ran"] and frame.stats["setup_parts"]["bvh_build_s"] > 0  # Embree builds every time
    assert built.stats["setup_parts"]["mesh_build_s"] > 0
    assert again.stats["setup_parts"]["mesh_build_s"] == 0.0  # the process held the arrays: no build claimed
    assert again.stats["setup_parts"]["kernel_load_s"] == 0.0


def test_closing_frees_the_embree_scene_and_refuses_to_draw():
    kept = renderers.open("trace", 2)
    kept.render(default_camera(*SIZE))
    embree_scene = kept.level.embree_scene
    kept.close()
    gc.collect()
    assert kept.level is None
    assert sys.getrefcount(embree_scene) == 2  # ours and getrefcount's: dropping ours releases it
    with pytest.raises(ValueError, match="closed"):
        kept.render(default_camera(*SIZE))


@pytest.mark.parametrize("text", [None, "shadows,ao,reflections:2,repeat:4", "soft-shadows"])
def test_the_kernel_draws_what_embreex_draws(text):
    scene = Scene(4, Camera(eye=(0.4, 0.9, 2.0), target=(0.1, 0.0, 0.0), fov=60, width=80, height=60),
                  None if text is None else parse(text))
    compiled = renderers.render("trace", scene, ao_rays=8, shadow_rays=8)
    theirs = renderers.render("trace", scene, ao_rays=8, shadow_rays=8, cast="embreex")
    assert compiled.stats["cast_route"] == "compiled" and theirs.stats["cast_route"] == "embreex (asked for)"
    _same(compiled, theirs)


def _level(n):
    from renderers.meshes import gpu_mesh
    from renderers.trace import embree

    vertices, faces, _ = gpu_mesh(n)
    return embree.build(vertices, faces)[0]


def test_the_kernels_hits_equal_embreexs_bit_for_bit():
    from renderers.trace import embree

    scene = _level(4)
    ours = kernel.Kernel(scene)
    rng = np.random.default_rng(3)
    origins = (rng.normal(size=(20000, 3)) * 2.5).astype(np.float32)
    aims = rng.uniform(-0.9, 0.9, size=(20000, 3))  # towards the solid, with lengths far from 1
    directions = ((aims - origins) * rng.uniform(0.2, 3.0, (20000, 1))).astype(np.float32)
    theirs = embree.cast(scene, origins, directions)
    mine = ours.cast(origins, directions, threads=2)
    assert (theirs["prim"] >= 0).sum() > 1000  # enough rays hit for the comparison to mean something
    assert np.array_equal(mine["prim"], theirs["prim"])
    assert np.array_equal(mine["tfar"].view(np.uint32), theirs["tfar"].view(np.uint32))
    for limit in (0.5, 3.0):
        assert np.array_equal(ours.occluded(origins, directions, 2, limit),
                              embree.occluded(scene, origins, directions, limit))


@pytest.mark.parametrize("eye", [(4.8, 1.3, 1.6), (0.05, 0.5, 0.3), (0.4, 3.0, -0.2)])  # outside, inside the hull
def test_the_camera_rays_are_numpys_and_the_hull_changes_no_answer(eye):
    from renderers.trace import embree
    from renderers.trace.common import HULL, NORMAL_OF_CODE, surface_hits

    camera = Camera(eye=eye, target=(0.0, 0.1, 0.0), fov=70, width=90, height=70)
    directions = camera.directions().astype(np.float32)
    assert np.array_equal(kernel.directions(camera), directions)
    scene = _level(5)
    hits = surface_hits(embree.cast(scene, np.broadcast_to(np.float32(eye), (90 * 70, 3)),
                                    directions.reshape(-1, 3)), directions.reshape(-1, 3))
    culled = kernel.Kernel(scene).primary(camera, 2, NORMAL_OF_CODE, HULL)
    every = kernel.Kernel(scene).primary(camera, 2, NORMAL_OF_CODE)
    assert every["cast"] == 90 * 70 and culled["cast"] <= every["cast"]
    for out in (culled, every):
        assert np.array_equal(out["depth"].reshape(-1), hits["t"].astype(np.float32))
        assert np.array_equal(out["normal"].reshape(-1, 3), hits["normal"])
        assert np.array_equal(out["status"].reshape(-1), hits["hit"].astype(np.uint8))


def _random_cameras(count: int, seed: int = 3):
    """Eyes all round the hull, far and close (some of its corners behind the eye's plane), looking near it."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        direction = rng.normal(size=3)
        eye = direction / np.linalg.norm(direction) * rng.uniform(0.9, 6.0)
        target = rng.uniform(-0.4, 0.4, 3)
        yield Camera(eye=tuple(eye), target=tuple(target), fov=float(rng.uniform(20, 90)),
                     width=int(rng.integers(40, 90)), height=int(rng.integers(30, 70)))


def test_the_hulls_rows_change_no_answer_and_cast_every_ray_that_meets_the_hull():
    """Each row casts the columns of the hull's image, widened; the frames equal the frames of every ray cast."""
    from renderers.trace.common import HULL, NORMAL_OF_CODE

    scene = _level(4)
    bounded = 0
    for camera in _random_cameras(40):
        culled = kernel.Kernel(scene).primary(camera, 2, NORMAL_OF_CODE, HULL, cast_mask=True)
        every = kernel.Kernel(scene).primary(camera, 2, NORMAL_OF_CODE)
        for name in ("depth", "normal", "status", "code"):
            assert np.array_equal(culled[name], every[name]), (camera, name)
        assert not (every["status"].astype(bool) & ~culled["cast_mask"]).any()
        bounded += culled["cast"] < every["cast"]
    assert bounded >= 20  # most of these views leave rays out


def test_every_early_out_setting_draws_the_same_frame():
    camera = default_camera(*SIZE)
    frames = {way: renderers.render("trace", Scene(4, camera), early_outs=way) for way in ("rows", "rays", "none")}
    for way in ("rays", "none"):
        for name in ("color", "depth", "normal", "status"):
            assert np.array_equal(getattr(frames[way], name), getattr(frames["rows"], name)), (way, name)
    cast = {way: f.stats["rays_cast"] for way, f in frames.items()}
    assert cast["rays"] <= cast["rows"] < cast["none"] == camera.width * camera.height


def test_the_default_view_casts_only_the_rays_that_meet_the_hull():
    frame = renderers.render("trace", Scene(3, default_camera(*SIZE)))
    assert frame.hit.sum() <= frame.stats["rays_cast"] < frame.stats["rays"]


def test_the_colour_is_scenes_shades_rule():
    from renderers.trace.common import FIXED_COLOURS

    frame = renderers.render("trace", Scene(3, default_camera(*SIZE)))
    assert np.array_equal(frame.color, shade(frame.normal, frame.status))
    # Every rounding case: the halves between two bytes, below 0, above 1; misses and unresolved pixels.
    rng = np.random.default_rng(0)
    value = np.concatenate([(np.arange(256) + 0.5) / 255.0, rng.uniform(-0.5, 1.5, 3 * 4000),
                            [0.0, 1.0, -0.0, 1e-300]])
    value = np.resize(value, (50, 90, 3))
    normal = np.zeros((50, 90, 3))
    status = rng.choice(np.array([0, 1, 1, 1, 2], np.uint8), size=(50, 90))
    expected = shade(normal, status, value=value)
    assert np.array_equal(kernel.shade(value, None, status, FIXED_COLOURS, 2), expected)
    rows = value.reshape(-1, 3)[:200]
    codes = rng.integers(0, 200, size=(50, 90)).astype(np.uint8)
    assert np.array_equal(kernel.shade(rows, codes, status, FIXED_COLOURS, 2),
                          shade(normal, status, value=rows[codes]))


def test_the_layout_check_finds_a_wrong_declaration(monkeypatch):
    lib, problem, _ = kernel.loaded()
    assert problem is None
    monkeypatch.setitem(kernel.OFFSETS, "primID", kernel.OFFSETS["geomID"])
    assert "primID" in kernel.layout_problem(lib)
    monkeypatch.setattr(kernel, "RAYHIT_BYTES", 80)  # as if Embree's hit were shorter than it writes
    monkeypatch.setitem(kernel.OFFSETS, "primID", 68)
    assert "outside" in kernel.layout_problem(lib)


def test_without_a_compiler_trace_casts_through_embreex_and_says_why(monkeypatch):
    scene = Scene(3, default_camera(*SIZE))
    compiled = renderers.render("trace", scene)

    def no_compiler():
        raise native.Unavailable("no C compiler on PATH (set CC or install gcc)")

    monkeypatch.setattr(native, "compiler", no_compiler)
    native._library.cache_clear()
    kernel.loaded.cache_clear()
    try:
        fallback = renderers.render("trace", scene)
    finally:
        native._library.cache_clear()
        kernel.loaded.cache_clear()
    assert fallback.stats["cast_route"] == "embreex (fallback: no C compiler on PATH (set CC or install gcc))"
    assert {"rays_s", "cast_s", "convert_s", "shade_s"} == set(fallback.stats["render_parts"])
    _same(fallback, compiled)


def test_a_compile_error_is_unavailable_with_the_compilers_words(tmp_path):
    broken = tmp_path / "broken.c"
    broken.write_text("int f(void) { return undeclared; }\n")
    with pytest.raises(native.Unavailable, match="undeclared"):
        native.library("broken", broken)


def test_a_level_holds_what_it_built():
    level = held.build_level(2, parse("repeat:4"), "compiled")
    assert level.kernel is not None and level.route == "compiled"
    assert level.first_ground == 4 * 4**2 * 4 and level.triangles == level.first_ground + 2
