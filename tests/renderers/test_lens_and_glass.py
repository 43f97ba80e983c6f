"""Depth of field and refraction in trace and march, and the GLSL twin of the dielectric interface.

Tiny frames (<= 48 x 48, n <= 3): each march render compiles a shader on llvmpipe.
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
