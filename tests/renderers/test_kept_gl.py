"""Raster and march kept (renderers.open): what a level costs is built once, a camera only sets uniforms, every
frame equals a one-shot frame of its camera bit for bit, close() frees every GL object, and the colour the GPU
makes inside the span is the host's rule. Small frames and low levels: each open compiles shaders on llvmpipe.
"""
import numpy as np
import pytest

import renderers
from compare.tolerances import GPU_COLOUR_LEVELS
from renderers import meshes
from renderers.march import evaluate_colour
from renderers.march import lit as march_lit
from scenes import Camera, Scene, default_camera, shade, sierpinski, view_camera
from scenes.effects import parse
from scenes.lighting import radiance

pytestmark = pytest.mark.gl

N = 3
CAMERA = default_camera(40, 32)
# Another eye (other clip planes, the object seen from the other side) and another image size.
OTHER_EYE = Camera(eye=(-2.0, 0.55, 3.0), target=(0.0, 0.0, 0.0), fov=40, width=40, height=32)
OTHER_SIZE = view_camera(30, 26)
# A camera path: the second frame of a camera, a new eye, a new size, back to the first size.
PATH = (CAMERA, CAMERA, OTHER_EYE, OTHER_SIZE, CAMERA)
CASES = [("raster", None), ("raster", "shadows"), ("raster", "ao"), ("raster", "repeat:4,shadows,ao"),
         ("march", None), ("march", "shadows"), ("march", "soft-shadows"), ("march", "ao"), ("march", "glow"),
         ("march", "orbit-trap"), ("march", "reflections:2"), ("march", "repeat:4")]


def frame_arrays(frame) -> dict:
    out = {"color": frame.color, "depth": frame.depth, "normal": frame.normal, "status": frame.status}
    for name in ("steps", "coverage"):
        if getattr(frame, name) is not None:
            out[name] = getattr(frame, name)
    return {**out, **{f"maps.{k}": v for k, v in frame.maps.items()}}


def assert_same_frame(a, b, where: str) -> None:
    arrays, expected = frame_arrays(a), frame_arrays(b)
    assert arrays.keys() == expected.keys(), where
    for name in arrays:
        np.testing.assert_array_equal(arrays[name], expected[name], err_msg=f"{where}: {name}")


@pytest.mark.parametrize("method, effects", CASES)
def test_a_kept_frame_runs_setup_only_when_it_must_and_equals_the_one_shot_frame(gl_context, method, effects):
    lit = parse(effects) if effects else None
    with renderers.open(method, N, lit) as kept:
        frames = [kept.render(camera) for camera in PATH]
    first, again, new_eye, new_size, back = (frame.stats for frame in frames)
    assert first["setup_ran"] and "compile_s" in first["setup_parts"] and "jit_s" in first["setup_parts"]
    for stats in (again, new_eye):
        assert stats["setup_ran"] is False and stats["setup_s"] == 0 and stats["setup_parts"] == {}
    size_part = {"raster": {"targets_s"}, "march": {"buffers_s"}}[method]
    for stats in (new_size, back):  # only what the image size costs is built again
        assert stats["setup_ran"] and set(stats["setup_parts"]) == size_part
    for frame in frames:
        assert frame.stats["call_s"] >= frame.stats["render_s"] > 0
    for k, (camera, frame) in enumerate(zip(PATH, frames)):
        assert_same_frame(frame, renderers.render(method, Scene(N, camera, lit)), f"{method} {effects} frame {k}")
    assert not np.array_equal(frames[0].depth, frames[2].depth)  # the new eye really drew another picture


def test_a_kept_supersampled_raster_equals_the_one_shot_frame(gl_context):
    with renderers.open("raster", N, supersample=2) as kept:
        frames = [kept.render(camera) for camera in (CAMERA, CAMERA, OTHER_EYE)]
    assert frames[1].stats["setup_s"] == 0 and frames[1].stats["supersample"] == 2
    for camera, frame in zip((CAMERA, CAMERA, OTHER_EYE), frames):
        assert_same_frame(frame, renderers.render("raster", Scene(N, camera), supersample=2), "supersampled")


def held_objects(kept) -> list:
    return [obj for pipeline in kept.pipelines() for obj in pipeline._owned]


def released(obj) -> bool:
    return type(obj.mglo).__name__ == "InvalidObject"


@pytest.mark.parametrize("method, effects", [("raster", None), ("raster", "shadows,ao"), ("march", None),
                                             ("march", "shadows,glow")])
def test_close_releases_every_gl_object_and_a_closed_renderer_refuses_to_draw(gl_context, method, effects):
    kept = renderers.open(method, N, parse(effects) if effects else None)
    kept.render(CAMERA)
    before_resize = held_objects(kept)
    kept.render(OTHER_SIZE)  # the old size's objects go when the size changes
    held = held_objects(kept)
    gone = [obj for obj in before_resize if not any(obj is h for h in held)]
    assert gone and all(released(obj) for obj in gone)
    assert len(held) >= 4 and not any(released(obj) for obj in held)
    kept.close()
    assert all(released(obj) for obj in held) and kept.pipelines() == []
    with pytest.raises(ValueError, match="closed"):
        kept.render(CAMERA)
    kept.close()  # closing twice is harmless


def test_a_kept_raster_builds_the_mesh_once_and_a_one_shot_frame_builds_it_every_time(gl_context, monkeypatch):
    builds = []
    real = sierpinski.gpu_arrays
    monkeypatch.setattr(sierpinski, "gpu_arrays", lambda n: builds.append(n) or real(n))
    with renderers.open("raster", N) as kept:
        for camera in PATH:
            kept.render(camera)
    assert builds == [N]
    for _ in range(2):
        frame = renderers.render("raster", Scene(N, CAMERA))
        assert {"mesh_build_s", "group_s"} <= set(frame.stats["setup_parts"])
    assert builds == [N] * 3


def test_the_cached_mesh_reports_the_seconds_of_each_call_not_those_of_its_first_build(monkeypatch):
    built = []
    monkeypatch.setattr(meshes, "build_gpu_mesh", lambda n: built.append(n) or (np.zeros((4, 3)), np.zeros((4, 3)), 1e9))
    meshes.gpu_mesh.cache_clear()
    try:
        seconds = [meshes.gpu_mesh(2)[2] for _ in range(2)]
    finally:
        meshes.gpu_mesh.cache_clear()
    assert built == [2] and all(s < 1e9 for s in seconds)


# The colour: the GPU's is the host's rule.

def test_the_colour_twin_is_the_host_rule_bit_for_bit(gl_context):
    rng = np.random.default_rng(18)
    normals = rng.normal(size=(3000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.concatenate([normals, sierpinski.FACE_NORMALS.astype(np.float32), [[0.0, 1.0, 0.0]]])
    status = rng.choice([0, 1, 1, 1, 2], size=len(normals))
    np.testing.assert_array_equal(evaluate_colour(normals, status), shade(normals[None], status[None])[0])
    # Given radiance: clipped below 0 and above 1, and values whose x 255 lies on or next to a half.
    halves = (np.arange(256)[:, None] + 0.5 + np.array([-1e-9, 0.0, 1e-9])) / 255.0
    values = np.concatenate([rng.uniform(-0.2, 1.2, (3000, 3)), halves.reshape(-1, 3)])
    hits = np.ones(len(values), dtype=int)
    got = evaluate_colour(np.zeros_like(values), hits, values)
    np.testing.assert_array_equal(got, shade(np.zeros_like(values)[None], hits[None], value=values[None])[0])


@pytest.mark.parametrize("method", ["raster", "march"])
@pytest.mark.parametrize("camera", [CAMERA, OTHER_EYE, view_camera(48, 40)])
def test_a_bare_frames_colour_is_scenes_shade_of_its_normals_bit_for_bit(gl_context, method, camera):
    frame = renderers.render(method, Scene(4, camera))
    assert frame.hit.any() and (~frame.hit).any()
    np.testing.assert_array_equal(frame.color, shade(frame.normal, frame.status))
    assert frame.stats["color_part"] in frame.stats["render_parts"]


def test_unresolved_march_pixels_are_magenta(gl_context):
    frame = renderers.render("march", Scene(2, CAMERA), max_steps=3)
    assert (frame.status == 2).any()
    np.testing.assert_array_equal(frame.color, shade(frame.normal, frame.status))


def host_lit_colour(frame, camera, effects) -> np.ndarray:
    """scenes.lighting.radiance then scenes.shade, from the frame's own arrays (one light: its shadow map is its visibility)."""
    hit = frame.status == 1
    points = np.asarray(camera.eye) + camera.directions()[hit] * frame.depth[hit, None].astype(np.float64)
    visibility = (~frame.maps["shadow"][hit]).astype(np.float64)[:, None] if "shadow" in frame.maps else None
    ao = frame.maps["ao"][hit] if "ao" in frame.maps else None
    value = np.zeros(frame.depth.shape + (3,))
    value[hit] = radiance(points, frame.normal[hit], frame.maps["ground"][hit], effects, visibility=visibility, ao=ao)
    return shade(frame.normal, frame.status, value=value)


@pytest.mark.parametrize("effects", ["light", "shadows", "ao", "repeat:4,shadows,ao"])
def test_a_lit_raster_frames_colour_is_the_host_rule_bit_for_bit(gl_context, effects):
    camera, lit = view_camera(64, 56), parse(effects)
    frame = renderers.render("raster", Scene(4, camera, lit))
    assert frame.hit.any() and frame.maps["ground"].any()
    np.testing.assert_array_equal(frame.color, host_lit_colour(frame, camera, lit))
    assert frame.stats["color_part"] == "shade_s" and "shade_s" in frame.stats["render_parts"]


def last_planes(kept, camera) -> dict:
    """The lit marcher's result planes of its last frame, by name, read from the buffer it holds."""
    count = camera.width * camera.height
    planes = np.frombuffer(kept.sized.result.read(), dtype=np.float32)
    return {name: planes[k * count:(k + 1) * count].reshape(camera.height, camera.width)
            for k, name in enumerate(march_lit.PLANES)}


@pytest.mark.parametrize("effects", ["shadows,ao", "soft-shadows", "glow", "orbit-trap,reflections:2", "repeat:4,glow"])
def test_a_lit_march_frames_colour_is_the_host_rule_of_its_radiance(gl_context, effects):
    camera, lit = view_camera(64, 56), parse(effects)
    with renderers.open("march", N, lit) as kept:
        frame = kept.render(camera)
        host = march_lit.host_color(last_planes(kept, camera), lit)
    glow_misses = (frame.status == 0) & bool(lit.glow)
    np.testing.assert_array_equal(frame.color[~glow_misses], host[~glow_misses])  # the same float32 radiance
    difference = np.abs(frame.color.astype(int) - host.astype(int))
    assert difference.max() <= GPU_COLOUR_LEVELS  # the glow's float32 exponential
    if lit.glow:
        assert glow_misses.any() and (frame.color[glow_misses] != shade(frame.normal, frame.status)[glow_misses]).any()


def test_a_lit_march_frames_colour_follows_the_float64_rule_within_its_tolerance(gl_context):
    camera, lit = view_camera(64, 56), parse("shadows,ao")
    frame = renderers.render("march", Scene(N, camera, lit))
    difference = np.abs(frame.color.astype(int) - host_lit_colour(frame, camera, lit).astype(int))
    assert frame.hit.sum() > 200 and difference.max() <= GPU_COLOUR_LEVELS


def test_the_colour_comparisons_can_fail(gl_context):
    frame = renderers.render("raster", Scene(4, CAMERA))
    broken = frame.color.copy()
    broken[frame.hit] += 1  # one level off on every hit
    assert not np.array_equal(broken, shade(frame.normal, frame.status))
    camera, lit = view_camera(64, 56), parse("shadows")
    lit_frame = renderers.render("raster", Scene(4, camera, lit))
    assert lit_frame.maps["shadow"].any()
    lit_frame.maps["shadow"][:] = False  # claim that every point sees the light: the host's colour differs
    assert not np.array_equal(host_lit_colour(lit_frame, camera, lit), lit_frame.color)
