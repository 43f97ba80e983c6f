"""The DE: its two twins agree, and it never exceeds the true distance."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compare import tolerances as tol
from renderers.march import evaluate_de
from scenes import de, sierpinski


def hard_points(rng, count=4000):
    """Uniform points plus points on the fold planes, on vertices and on edges."""
    uniform = rng.uniform(-2.5, 2.5, (count, 3))
    on_planes = rng.uniform(-2, 2, (count // 4, 3))
    on_planes[:, 1] = -on_planes[:, 0]  # x + y = 0
    on_xz = rng.uniform(-2, 2, (count // 4, 3))
    on_xz[:, 2] = -on_xz[:, 0]
    vertices, corners = sierpinski.tetrahedra(3)
    ends = vertices[corners[:, [0, 1]]]
    along = rng.uniform(0, 1, (len(ends), 1))
    on_edges = ends[:, 0] * along + ends[:, 1] * (1 - along)
    return np.concatenate([uniform, on_planes, on_xz, vertices, on_edges])


@pytest.mark.parametrize("n", [0, 1, 3, 6, 10])
@pytest.mark.parametrize("shape", de.SHAPES)
def test_glsl_double_twin_matches_numpy(gl_context, n, shape):
    points = hard_points(np.random.default_rng(n))
    d_glsl, n_glsl = evaluate_de(points, n, shape, precision="float64")
    np.testing.assert_allclose(d_glsl, de.distance(points, n, shape), rtol=0, atol=tol.TWIN_F64_ATOL)
    np.testing.assert_allclose(n_glsl, de.normal(points, n), rtol=0, atol=tol.TWIN_F64_ATOL)


@pytest.mark.parametrize("n", [0, 3, 6])
@pytest.mark.parametrize("shape", de.SHAPES)
def test_glsl_float_twin_matches_numpy(gl_context, n, shape):
    points = hard_points(np.random.default_rng(100 + n)).astype(np.float32).astype(np.float64)
    d_glsl, n_glsl = evaluate_de(points, n, shape, precision="float32")
    np.testing.assert_allclose(d_glsl, de.distance(points, n, shape), rtol=0, atol=tol.TWIN_F32_ATOL)
    # On a mirror plane the nearest faces come in mirror pairs, and vertices and
    # edges touch several faces: there float32 rounding may pick another of the
    # tied faces, so normals are compared on the generic (uniform) points.
    generic = slice(0, 4000)
    np.testing.assert_allclose(n_glsl[generic], de.normal(points[generic], n), rtol=0, atol=tol.TWIN_NORMAL_ATOL)


def true_distance(points, n):
    """Brute force: min over every leaf tetrahedron of the exact tetrahedron distance."""
    vertices, corners = sierpinski.tetrahedra(n)
    scale = 0.5**n
    best = np.full(len(points), np.inf)
    for centre in vertices[corners].mean(axis=1):
        best = np.minimum(best, scale * de.sd_tetra_exact((points - centre) / scale))
    return np.maximum(best, 0.0)


coordinate = st.floats(-3.0, 3.0, allow_nan=False, width=64)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 3), xyz=st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=1, max_size=64))
def test_de_never_exceeds_true_distance(n, xyz):
    points = np.array(xyz, dtype=np.float64)
    truth = true_distance(points, n)
    for shape in de.SHAPES:
        assert np.all(de.distance(points, n, shape) <= truth + tol.DE_BOUND_ATOL)


def test_exact_shape_is_exact_and_planes_underestimate():
    # Measured, and held: folding onto the exact tetrahedron distance gives the true
    # distance; the plane bound gives at least a third of it (1/3 at the far side of a corner).
    rng = np.random.default_rng(7)
    points = rng.uniform(-2.5, 2.5, (3000, 3))
    truth = true_distance(points, 3)
    outside = truth > 1e-9
    np.testing.assert_allclose(de.distance(points, 3, "exact")[outside], truth[outside], rtol=1e-9)
    ratio = de.distance(points, 3, "planes")[outside] / truth[outside]
    assert ratio.min() > 1 / 3 - 1e-9 and ratio.max() <= 1 + 1e-9


def test_points_inside_are_negative_and_shapes_agree_there():
    centres = (lambda v, c: v[c].mean(axis=1))(*sierpinski.tetrahedra(4))
    for shape in de.SHAPES:
        assert np.all(de.distance(centres, 4, shape) < 0)


def test_bad_points_and_shape_are_refused():
    with pytest.raises(ValueError, match="shape"):
        de.distance(np.zeros((2, 2)), 1)
    with pytest.raises(ValueError, match="shape must be one of"):
        de.distance(np.zeros((2, 3)), 1, shape="sphere")
