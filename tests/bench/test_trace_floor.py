"""trace's same-rays floor (compare.bench.targets.floors.EmbreeFloor.rays_of / cast): Embree on exactly the rays
trace's kernel casts. Its hits are the kernel's, and its rays hold every one that meets the hull, found here by a
numpy check of its own. No test here asserts a speed or a timing.
"""
import numpy as np
import pytest

from renderers.trace import kernel
from renderers.trace.common import HULL, NORMAL_OF_CODE
from scenes import Camera, default_camera

# Outside the hull (the default view, another), inside it, and looking down at its top corner.
CAMERAS = [default_camera(120, 90),
           Camera(eye=(0.05, 0.5, 0.3), target=(0.0, 0.1, 0.0), fov=70, width=90, height=70),
           Camera(eye=(4.8, 1.3, 1.6), target=(0.0, 0.1, 0.0), fov=70, width=90, height=70),
           Camera(eye=(0.4, 3.0, -0.2), target=(0.0, 0.8, 0.0), fov=40, width=50, height=40)]


@pytest.fixture(scope="module")
def floor():
    from compare.bench.targets import floors

    return floors.EmbreeFloor(4)


def meets_hull(origin, directions, planes, radius2):
    """Whether each ray o + t d (t >= 0) meets both the sphere |x|^2 <= radius2 and the planes n . x <= h:
    the sphere by the ray's closest point to its centre, the planes by clipping [0, inf) to each half-space."""
    o = origin.astype(np.float64)
    d = directions.astype(np.float64)
    t_closest = np.maximum(-(d @ o) / np.einsum("ij,ij->i", d, d), 0.0)
    closest = o + t_closest[:, None] * d
    in_sphere = np.einsum("ij,ij->i", closest, closest) <= radius2
    low, high = np.zeros(len(d)), np.full(len(d), np.inf)
    for normal, h in zip(planes[:, :3], planes[:, 3]):
        towards = d @ normal
        room = h - o @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = room / towards
        high = np.where(towards > 0, np.minimum(high, t), high)
        low = np.where(towards < 0, np.maximum(low, t), low)
        high = np.where((towards == 0) & (room < 0), -np.inf, high)
    return in_sphere & (low <= high)


@pytest.mark.parametrize("camera", CAMERAS, ids=["default", "inside", "outside", "top-corner"])
def test_the_same_rays_floor_casts_the_kernels_rays_and_finds_its_hits(floor, camera):
    rays = floor.rays_of(camera, 2)
    ours = kernel.Kernel(floor.embree_scene).primary(camera, 2, NORMAL_OF_CODE, HULL, cast_mask=True)
    every = camera.directions().astype(np.float32).reshape(-1, 3)
    # The cast set: every ray that meets the hull (and the few of its rows' margins), each once, in the kernel's
    # tile order, with numpy's bits.
    meets = meets_hull(np.float32(camera.eye), every, HULL[:16].reshape(4, 4), HULL[16])
    expected = ours["cast_mask"].reshape(-1)
    assert not (meets & ~expected).any() and expected.sum() <= 1.1 * meets.sum() + 8 * camera.height
    assert len(rays["pixels"]) == ours["cast"] == expected.sum()
    assert np.array_equal(np.sort(rays["pixels"]), np.flatnonzero(expected))
    position = np.argsort(kernel.tile_order(camera.height, camera.width))
    assert np.all(np.diff(position[rays["pixels"]]) > 0)
    assert np.array_equal(rays["directions"].view(np.uint32), every[rays["pixels"]].view(np.uint32))
    # Its hits are the kernel's: the face (prim & 3) and the depth (tfar times |d|); the rest are misses.
    hit = floor.cast(rays, 2)
    code = np.where(hit["prim"] >= 0, (hit["prim"] & 3) + 1, 0)
    assert np.array_equal(ours["code"].reshape(-1)[rays["pixels"]], code)
    length = np.sqrt(np.einsum("ij,ij->i", rays["directions"].astype(np.float64), rays["directions"]))
    depth = np.where(code > 0, (hit["tfar"].astype(np.float64) * length).astype(np.float32), np.inf)
    assert np.array_equal(ours["depth"].reshape(-1)[rays["pixels"]].view(np.uint32),
                          depth.astype(np.float32).view(np.uint32))
    assert not ours["code"].reshape(-1)[~expected].any()


def test_a_frame_asks_for_no_cast_mask(floor):
    out = kernel.Kernel(floor.embree_scene).primary(CAMERAS[0], 2, NORMAL_OF_CODE, HULL)
    assert "cast_mask" not in out
