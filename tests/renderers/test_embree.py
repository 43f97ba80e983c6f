"""renderers.trace.embree: the one Embree layer that trace, the lit trace, the claims and the hard cases cast through."""
import numpy as np

from renderers.meshes import gpu_mesh
from renderers.trace import embree


def _level0():
    v, f, _ = gpu_mesh(0)
    return embree.build(v, f)[0]


def test_occluded_respects_max_distance():
    scene = _level0()
    o = np.array([[5.0, 0.0, 0.0]] * 2)
    d = np.array([[-1.0, 0.0, 0.0]] * 2)
    # The level-0 tetrahedron's face x = ... is within 5 of (5,0,0) along -x but not within 1.
    assert embree.occluded(scene, o[:1], d[:1], 1.0).tolist() == [False]
    assert embree.occluded(scene, o[1:], d[1:], 10.0).tolist() == [True]


def test_cast_gives_the_distance_to_the_face_and_misses_as_minus_one():
    scene = _level0()
    # Face 3 of level 0 (opposite corner (-1, -1, 1)): centre (1, 1, -1) / 3, outward normal (1, 1, -1) / sqrt 3.
    normal = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0)
    centre = np.array([1.0, 1.0, -1.0]) / 3.0
    o = np.array([centre + 4.0 * normal, centre + 4.0 * normal])
    d = np.array([-normal, normal])
    hits = embree.cast(scene, o, d)
    assert hits["prim"][0] >= 0 and abs(hits["tfar"][0] - 4.0) < 1e-5
    assert hits["prim"][1] == -1


def test_unblocked_fraction_counts_each_point_and_does_not_depend_on_the_batch():
    scene = _level0()
    points = np.array([[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [9.0, 9.0, 9.0]])

    def towards_origin(batch, origins):
        # Half the rays of each point aim at the origin (inside the solid), half straight away from it.
        aim = -origins / np.linalg.norm(origins, axis=1, keepdims=True)
        aim[1::2] *= -1
        return aim

    whole = embree.unblocked_fraction(scene, points, 4, towards_origin, 100.0, batch_rays=1 << 20)
    one_at_a_time = embree.unblocked_fraction(scene, points, 4, towards_origin, 100.0, batch_rays=1)
    assert whole.tolist() == [0.5, 0.5, 0.5] and one_at_a_time.tolist() == whole.tolist()
    # Too short to reach the solid: nothing is blocked.
    assert embree.unblocked_fraction(scene, points, 4, towards_origin, 0.1, batch_rays=8).tolist() == [1.0] * 3


def test_lift_moves_off_the_surface_along_the_normal_by_a_relative_step():
    points = np.zeros((2, 3))
    normals = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    lifted = embree.lift(points, normals, np.array([0.5, 100.0]))
    assert np.allclose(lifted, [[0.0, embree.SECONDARY_OFFSET, 0.0], [100.0 * embree.SECONDARY_OFFSET, 0.0, 0.0]])
