"""renderers.samplers: the one copy of the hemisphere, light-disk and radical-inverse samplers."""
import numpy as np
import pytest

from renderers import samplers


def test_cosine_hemisphere_is_unit_and_cosine_weighted():
    rng = np.random.default_rng(1)
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [1.0, 1.0, 1.0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d = samplers.cosine_hemisphere(normals, 20000, rng)
    assert d.shape == (4, 20000, 3) and d.dtype == np.float64
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    cos = np.einsum("nkj,nj->nk", d, normals)
    assert (cos >= 0).all()
    # Cosine-weighted: E[cos] = 2/3 (uniform would give 1/2).
    assert np.allclose(cos.mean(axis=1), 2 / 3, atol=0.01)


def test_a_seed_fixes_the_samples():
    normals = np.array([[0.0, 1.0, 0.0]])
    a = samplers.cosine_hemisphere(normals, 8, np.random.default_rng(3))
    b = samplers.cosine_hemisphere(normals, 8, np.random.default_rng(3))
    c = samplers.cosine_hemisphere(normals, 8, np.random.default_rng(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_light_disk_points_lie_on_the_disk_facing_each_point():
    rng = np.random.default_rng(2)
    centre, radius = np.array([3.0, 5.0, 2.5]), 0.3
    points = np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [3.0, 0.0, 2.5]])
    disk = samplers.light_disk(centre, radius, points, 5000, rng)
    assert disk.shape == (3, 5000, 3)
    axis = (centre - points) / np.linalg.norm(centre - points, axis=1, keepdims=True)
    offset = disk - centre
    assert np.allclose(np.einsum("nkj,nj->nk", offset, axis), 0.0, atol=1e-12)  # in the plane facing the point
    r = np.linalg.norm(offset, axis=-1)
    assert r.max() <= radius + 1e-12
    # Uniform over the disk: the mean squared radius is radius**2 / 2.
    assert np.allclose((r ** 2).mean(axis=1), radius ** 2 / 2, rtol=0.05)


@pytest.mark.parametrize("base, first", [(2, [0.0, 0.5, 0.25, 0.75, 0.125]), (3, [0.0, 1 / 3, 2 / 3, 1 / 9, 4 / 9])])
def test_radical_inverse_mirrors_the_digits(base, first):
    assert np.allclose(samplers.radical_inverse(np.arange(5), base), first)


def test_cosine_directions_are_unit_from_any_uniform_numbers():
    u1, u2 = np.random.default_rng(0).random((2, 1000))
    d = samplers.cosine_directions(u1, u2)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0) and (d[:, 2] >= 0).all()
