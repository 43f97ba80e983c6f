"""The bytes each technique's frame says its scene holds (``stats["scene_memory"]``), against figures worked out
apart from the renderers: the level's corner count by brute-force subdivision, the triangle count, Embree's own
count growing with the mesh, march's scene not growing at all."""
import itertools

import numpy as np
import pytest

from renderers import render
from renderers.trace import embree, held, kernel
from scenes import Scene, default_camera
from scenes.sierpinski import VERTICES

FLOAT3_BYTES, INDEX3_BYTES = 12, 12  # a float32 xyz vertex; three 32-bit indices a triangle
# Embree pads its geometry buffers so that its 16-byte loads stay inside them (4 bytes here).
EMBREE_PADDING_BYTES = 64


def distinct_corners(n: int) -> int:
    """The distinct corners of level n's 4**n tetrahedra, by subdividing in integers (coordinates x 2**n)."""
    tetras = [tuple(tuple(int(c) * 2 ** n for c in corner) for corner in VERTICES)]
    for _ in range(n):
        children = []
        for tetra in tetras:
            for k, corner in enumerate(tetra):  # child k: corner k and the midpoints of its three edges
                children.append(tuple(corner if j == k else tuple((a + b) // 2 for a, b in zip(corner, other))
                                      for j, other in enumerate(tetra)))
        tetras = children
    return len(set(itertools.chain.from_iterable(tetras)))


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_raster_buffers_hold_the_mesh_and_nothing_of_the_image(gl_context, n):
    frame = render("raster", Scene(n, default_camera(24, 16)))
    scene, image = frame.stats["scene_memory"], frame.stats["image_memory"]
    triangles = 4 * 4 ** n
    assert scene["vertex buffer"] == FLOAT3_BYTES * distinct_corners(n)
    assert scene["index buffer"] == scene["culled index buffer"] == INDEX3_BYTES * triangles
    # colour RGBA8, float32 distance, float32 depth: 4 bytes a pixel each
    assert image == {"colour texture": 24 * 16 * 4, "distance texture": 24 * 16 * 4, "depth texture": 24 * 16 * 4}


def test_the_corner_oracle_counts_shared_corners_once():
    assert [distinct_corners(n) for n in range(4)] == [4, 10, 34, 130]  # 2 * 4**n + 2


def _embree_parts(n: int) -> dict:
    memory = render("trace", Scene(n, default_camera(8, 8))).stats
    if "Embree BVH" not in memory["scene_memory"]:
        pytest.skip(f"no memory monitor here: {memory['memory_source']}")
    return memory["scene_memory"]


def test_trace_reports_embrees_own_count_of_its_bvh_growing_about_fourfold_a_level():
    bvh = {n: _embree_parts(n)["Embree BVH"] for n in (3, 4, 5)}
    assert bvh[3] > 0
    # 4x the triangles a level; Embree allocates in blocks, so a level's step is 2.3x-5x at these sizes
    for n in (4, 5):
        assert 2.0 < bvh[n] / bvh[n - 1] < 8.0, bvh
    assert 8.0 < bvh[5] / bvh[3] < 32.0, bvh


@pytest.mark.parametrize("n", [0, 3])
def test_embrees_geometry_buffers_are_the_mesh_arrays_padded(n):
    parts = _embree_parts(n)
    arrays = FLOAT3_BYTES * distinct_corners(n) + INDEX3_BYTES * 4 * 4 ** n
    assert parts["vertex array (host, handed to Embree)"] + parts["index array (host, handed to Embree)"] == arrays
    assert 0 <= parts["Embree geometry buffers"] - arrays <= EMBREE_PADDING_BYTES


def test_the_monitor_counts_what_each_build_holds_and_is_detached_after():
    monitor, why_not = kernel.memory_monitor()
    if monitor is None:
        pytest.skip(f"no compiled kernel here: {why_not}")
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    faces = np.array([[0, 1, 2]], np.int32)
    scene, _, memory = embree.build(vertices, faces, monitor=monitor)
    again = embree.build(vertices, faces, monitor=monitor)[2]
    assert memory["monitor_calls"] > 0 and memory["bvh_bytes"] > 0
    assert memory["build_peak_bytes"] >= memory["geometry_bytes"] + memory["bvh_bytes"]
    assert {k: memory[k] for k in ("geometry_bytes", "bvh_bytes")} == {k: again[k] for k in ("geometry_bytes", "bvh_bytes")}
    del scene  # frees reach no counter: the monitor was detached when build returned
    assert "bvh_bytes" not in embree.build(vertices, faces)[2]  # no monitor asked for, none attached


def test_without_a_monitor_trace_names_the_resident_memory_it_falls_back_on():
    v, f = np.zeros((3, 3), np.float32), np.zeros((1, 3), np.int32)
    parts, source = held.scene_memory(v, f, {"rss_bytes": 4096}, "no C compiler on PATH")
    assert parts["Embree geometry and BVH (resident memory the build added)"] == 4096
    assert "no C compiler on PATH" in source and "Embree BVH" not in parts


def test_march_scene_memory_does_not_grow_with_the_level(gl_context):
    figures = {n: render("march", Scene(n, default_camera(8, 8))).stats["scene_memory"] for n in (0, 6)}
    assert figures[0] == figures[6] and 0 < sum(figures[0].values()) < 1024
