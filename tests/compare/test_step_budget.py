"""``compare.checks.may_run_out_of_steps``: a ray the march at its defaults may not finish within its step
budget. Here a ray straight at the object, and rays grazing a face of the hull at a clearance c, which a
sphere trace crosses in about 1 / c steps: past the budget (MARCH_MAX_STEPS x relax / MARCH_HIT_SLACK, about
200) at c = 1e-4, not at 1e-2.
"""
import numpy as np
import pytest

from compare.checks import may_run_out_of_steps
from scenes import Camera, Scene, default_camera
from scenes.sierpinski import FACE_NORMALS


def _centre(scene):
    return may_run_out_of_steps(scene, np.array([scene.camera.height // 2]), np.array([scene.camera.width // 2]))[0]


def test_a_ray_straight_at_the_object_finishes():
    assert not _centre(Scene(6, default_camera(33, 33)))


@pytest.mark.parametrize("clearance, runs_out", [(1e-2, False), (1e-4, True)])
def test_a_ray_grazing_a_face_runs_out_only_when_close(clearance, runs_out):
    normal = FACE_NORMALS[0]
    along = np.cross(normal, [0.3, 0.5, 0.7])
    along /= np.linalg.norm(along)
    base = normal * (1 / np.sqrt(3) + clearance)  # the hull's face k: n_k . p = 1 / sqrt(3)
    camera = Camera(eye=tuple(base - 3 * along), target=tuple(base + 3 * along), fov=1.0, width=33, height=33)
    assert bool(_centre(Scene(6, camera))) is runs_out
