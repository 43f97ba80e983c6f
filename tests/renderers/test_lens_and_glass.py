"""Depth of field and refraction in trace and march, and the GLSL twin of the dielectric interface. Tiny frames
(<= 48 x 48, n <= 3): each march render compiles a shader on llvmpipe.
"""
import numpy as np
import pytest

from compare.tolerances import DIELECTRIC_F32_ATOL, TWIN_F64_ATOL
from renderers import march, render
from renderers.march.twins import evaluate_dielectric
from scenes import Scene, view_camera
from scenes.effects import parse
from scenes.lighting import dielectric

SIZE = 40
N = 3


def frame(method, text, size=SIZE, **settings):
    return render(method, Scene(N, view_camera(size, size), effects=parse(text)), **settings)


@pytest.mark.parametrize("method", ["trace", "march"])
def test_refraction_depth_zero_is_the_opaque_frame_and_one_counts_a_ray_per_tetrahedron_hit(method, request):
    if method == "march":
        request.getfixturevalue("gl_context")
    plain, zero, one = frame(method, "shadows"), frame(method, "shadows,refraction:0"), frame(method, "shadows,refraction:1")
    np.testing.assert_array_equal(zero.color, plain.color)
    tetra = int(((plain.status == 1) & ~plain.maps["ground"]).sum())
    assert one.stats["rays_by_kind"]["refraction"] == tetra
    assert plain.stats["rays_by_kind"]["refraction"] == 0
    changed = np.any(one.color != plain.color, axis=-1)
    assert changed.any() and not changed[plain.maps["ground"]].any()  # only the glass changes


def test_trace_refraction_paths_go_deeper_until_they_leave():
    counts = [frame("trace", f"refraction:{d}").stats["rays_by_kind"]["refraction"] for d in (1, 2, 4)]
    # Every ray entering a leaf leaves it through another face: depth 2 casts as many again.
    assert counts[1] == 2 * counts[0] and counts[2] > counts[1]


@pytest.mark.parametrize("method", ["trace", "march", "raster"])
def test_a_point_lens_is_the_pinhole_and_lens_rays_are_counted(method, request):
    if method != "trace":
        request.getfixturevalue("gl_context")
    pinhole, point = frame(method, "light"), frame(method, "dof:1e-9@5.75x3")
    if method == "raster":  # a main and a colour pass per lens view, after the pinhole's
        assert point.stats["passes_by_kind"]["main"] == point.stats["passes_by_kind"]["shade"] == 1 + 3
    else:
        assert point.stats["rays_by_kind"]["lens"] == 3 * SIZE * SIZE
        assert point.stats["rays_by_kind"]["primary"] == SIZE * SIZE
    np.testing.assert_array_equal(point.status, pinhole.status)
    assert np.abs(point.color.astype(int) - pinhole.color).max() <= 1  # the mean of three equal radiances
    blurred = frame(method, "dof:0.4@3x3")
    assert np.abs(blurred.color.astype(int) - pinhole.color).max() > 32


def test_raster_refuses_depth_of_field_with_ssao_in_one_line():
    from renderers import raster

    with pytest.raises(ValueError, match="drop ao") as error:
        raster.check_scene(Scene(2, view_camera(8, 8), effects=parse("ao,dof:0.1@5")))
    assert "\n" not in str(error.value)


def test_march_refuses_more_lens_marches_than_its_loop_budget():
    with pytest.raises(ValueError, match="lower max_steps"):
        march.check_scene(Scene(6, view_camera(8, 8), effects=parse("shadows,dof:0.1@5x64")))


@pytest.mark.parametrize("precision, atol", [("float32", DIELECTRIC_F32_ATOL), ("float64", TWIN_F64_ATOL)])
def test_dielectric_twins_agree(gl_context, precision, atol):
    rng = np.random.default_rng(7)
    d, n = rng.normal(size=(2, 4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    ior = 1.5
    reflectance, refracted, entering = dielectric(d, n, ior)
    # Away from the critical angle, where float32 may round to the other side of total internal reflection.
    cos = np.abs(np.einsum("ij,ij->i", d, n))
    sin2 = np.where(entering, 1 / ior, ior) ** 2 * (1 - cos**2)
    clear = np.abs(sin2 - 1) > 1e-3
    glsl_r, glsl_t, glsl_entering = evaluate_dielectric(d, n, ior, precision)
    np.testing.assert_array_equal(glsl_entering, entering)
    np.testing.assert_allclose(glsl_r[clear], reflectance[clear], atol=atol)
    np.testing.assert_allclose(glsl_t[clear], refracted[clear], atol=atol)
    assert (reflectance == 1).any() and (reflectance < 1).any()  # both branches are held


def test_trace_glow_is_each_missed_ray_closest_approach_with_its_de_steps_counted():
    from scenes import exact

    glow = frame("trace", "glow")
    missed = glow.status == 0
    closest = glow.maps["glow"]
    assert np.all(closest[~missed] == 0) and np.all(closest[missed] > 0)
    assert glow.stats["steps_by_kind"]["glow"] >= missed.sum()
    # Within the scene's box (where march keeps its glow too) the smallest DE met exceeds the exact distance from
    # no point of the ray by more than the graze that stops the trace (GLOW_HIT_PX of a pixel's footprint, at most
    # 12 away): checked at 256 points along each of 40 missed rays.
    from scenes.effects import GROUND_Y, ground_half
    from scenes.lighting import GLOW_HIT_PX
    from scenes.lit_de import BOX_HALF

    cam = view_camera(SIZE, SIZE)
    rows, cols = np.nonzero(missed)
    pick = np.random.default_rng(3).choice(len(rows), 40, replace=False)
    d = cam.directions(rows[pick], cols[pick])
    points = np.asarray(cam.eye) + d[:, None] * np.linspace(0.0, 12.0, 256)[None, :, None]
    half = ground_half()
    inside = np.all((points >= [-half, GROUND_Y, -half]) & (points <= [half, BOX_HALF, half]), axis=-1)
    distance = np.where(inside, exact.distance(points.reshape(-1, 3), N).reshape(inside.shape), np.inf)
    through = np.isfinite(distance.min(axis=1))  # rays that cross the box (the others glow by their first step)
    assert through.sum() >= 30
    graze = GLOW_HIT_PX * cam.pixel_angle * 12.0
    gap = closest[rows[pick], cols[pick]][through] - distance.min(axis=1)[through]
    assert np.all(gap <= graze) and np.median(gap) <= 1e-3  # and mostly it meets the exact closest approach
