"""Depth of field's thin lens and refraction's dielectric: the parser, the physics, and the interior bound."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from renderers.samplers import lens_points
from scenes import de, exact, view_camera
from scenes.effects import DEFAULT_LENS_SAMPLES, Effects, parse
from scenes.lighting import dielectric, mix_refraction
from scenes.sierpinski import tetrahedra


def test_dof_and_refraction_read_back_what_describe_writes():
    for text in ("dof:0.15@5.75x16", "refraction:3@1.33", "shadows,refraction:2,dof:0.2@4"):
        effects = parse(text)
        assert parse(effects.describe()) == effects
    assert parse("refraction") == Effects(refraction=1)
    assert parse("dof:0.1@5").lens_samples == DEFAULT_LENS_SAMPLES and parse("dof:0.1@5").dof
    assert not parse("light").dof
    assert parse("dof:0.1@5x4,refraction:2").without(["dof", "refraction"]) == Effects()


@pytest.mark.parametrize("text, words", [
    ("dof", "needs a value"), ("dof:0.1", "A@F"), ("dof:0@5", "above 0"), ("dof:x@5", "needs a number"),
    ("dof:0.1@5x", "A@F"), ("dof:0.1@-2", "focus"), ("dof:0.1@5x0", "lens samples"), ("dof:5@5", "aperture"),
    ("dof:nan@5", "finite"), ("refraction:7", "0 to 6"), ("refraction:1@0.9", "ior"), ("refraction:a", "whole"),
    ("reflections:1,refraction:1", "not both"),
])
def test_malformed_dof_and_refraction_are_refused_in_one_line(text, words):
    with pytest.raises(ValueError, match=words) as error:
        parse(text)
    assert "\n" not in str(error.value)


def unit(rng, count):
    v = rng.normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_fresnel_at_normal_incidence_and_past_the_critical_angle():
    ior = 1.5
    n = np.array([[0.0, 0.0, 1.0]])
    reflectance, refracted, entering = dielectric(-n, n, ior)
    assert entering[0] and reflectance[0] == pytest.approx(((ior - 1) / (ior + 1)) ** 2, rel=1e-12)
    np.testing.assert_allclose(refracted, -n, atol=1e-15)
    # From inside, beyond asin(1 / ior): total internal reflection, the mirror direction.
    angle = np.arcsin(1 / ior) + 0.05
    d = np.array([[np.sin(angle), 0.0, np.cos(angle)]])
    reflectance, refracted, entering = dielectric(d, n, ior)
    assert not entering[0] and reflectance[0] == 1.0
    np.testing.assert_allclose(refracted, [[np.sin(angle), 0.0, -np.cos(angle)]], atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1.0, 3.0))
def test_refraction_obeys_snell_and_reversibility(seed, ior):
    rng = np.random.default_rng(seed)
    d, n = unit(rng, 64), unit(rng, 64)
    reflectance, t, entering = dielectric(d, n, ior)
    assert np.all((reflectance >= 0) & (reflectance <= 1))
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    through = reflectance < 1
    index_in, index_out = np.where(entering, 1.0, ior), np.where(entering, ior, 1.0)
    sin_in = np.linalg.norm(np.cross(d, n), axis=1)
    sin_out = np.linalg.norm(np.cross(t, n), axis=1)
    np.testing.assert_allclose((index_in * sin_in)[through], (index_out * sin_out)[through], atol=1e-9)
    # The refracted ray crosses the interface; run backwards it comes out along -d with the same reflectance.
    assert np.all((np.einsum("ij,ij->i", t, n) * np.einsum("ij,ij->i", d, n))[through] > 0)
    back_r, back_t, _ = dielectric(-t[through], n[through], ior)
    np.testing.assert_allclose(back_t, -d[through], atol=1e-9)
    np.testing.assert_allclose(back_r, reflectance[through], atol=1e-9)


def test_mix_refraction_keeps_the_ground_and_weighs_by_reflectance():
    surface, through = np.array([[0.2, 0.2, 0.2]] * 2), np.array([[1.0, 0.0, 0.0]] * 2)
    out = mix_refraction(surface, through, np.array([0.25, 0.25]), np.array([False, True]))
    np.testing.assert_allclose(out, [[0.8, 0.05, 0.05], [0.2, 0.2, 0.2]])


@pytest.mark.parametrize("n", [0, 2, 5])
def test_negated_de_inside_the_solid_is_the_exact_distance_to_its_boundary(n):
    """March's refraction steps inside the solid on -DE: inside every leaf it equals the exact distance to the
    level-n solid's boundary (leaves touch only at corners), so it is a bound the ray may step."""
    rng = np.random.default_rng(n)
    vertices, corners = tetrahedra(n)
    leaf = rng.integers(0, len(corners), 3000)
    points = np.einsum("ij,ijk->ik", rng.dirichlet(np.ones(4), 3000), vertices[corners[leaf]])
    inside = exact.distance(points, n, signed=True)
    assert np.all(inside < 0)
    np.testing.assert_allclose(-de.distance(points, n), -inside, rtol=1e-9, atol=1e-14)


def test_lens_rays_meet_on_the_plane_in_focus_and_a_point_lens_is_the_pinhole():
    cam = view_camera(9, 7)
    f = cam.basis()[0]
    focus, aperture = 4.0, 0.3
    meets = []
    for point in lens_points(5):
        origin, d = cam.lens_rays(point, aperture, focus)
        np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)
        s = (focus - (origin - np.asarray(cam.eye)) @ f) / (d @ f)  # along each ray to the plane in focus
        meets.append(origin + d * s[..., None])
    np.testing.assert_allclose(np.max(np.ptp(np.array(meets), axis=0)), 0.0, atol=1e-12)
    origin, d = cam.lens_rays((0.0, 0.0), aperture, focus)
    np.testing.assert_allclose(d, cam.directions(), atol=1e-15)
    assert origin.tolist() == list(cam.eye)


def test_lens_points_fill_the_unit_disk_evenly_and_are_fixed():
    points = lens_points(256)
    assert points.shape == (256, 2) and np.all(np.hypot(*points.T) < 1)
    np.testing.assert_array_equal(points, lens_points(256))
    # Equal area: the inner disk of radius 1/sqrt(2) holds half of them.
    assert abs(np.mean(np.hypot(*points.T) < 2**-0.5) - 0.5) <= 1 / 256
    assert abs(points.mean(axis=0)).max() < 0.02
    with pytest.raises(ValueError, match="lens samples"):
        lens_points(0)
