"""Correctness of the raster/trace speed work. No test here asserts a speed or a timing."""
from dataclasses import replace

import numpy as np
import pytest

from renderers import render
from renderers.meshes import gpu_mesh
from scenes import Scene, default_camera, sierpinski

pytestmark = pytest.mark.gl  # raster and march render here (in this process or its children)


@pytest.mark.parametrize("n", range(0, 8))
def test_low_memory_build_equals_float64_build_cast(n):
    vertices, corners = sierpinski.tetrahedra(n)
    want_v, want_f = vertices.astype(np.float32), sierpinski.faces(corners).astype(np.int32)
    got_v, got_f = sierpinski.gpu_arrays(n)
    assert got_v.dtype == np.float32 and got_f.dtype == np.int32
    assert got_v.flags.c_contiguous and got_f.flags.c_contiguous
    assert np.array_equal(got_v, want_v) and np.array_equal(got_f, want_f)
    assert np.array_equal(got_v.astype(np.float64), vertices)  # exact: nothing rounded


def test_gpu_mesh_uses_an_equal_build():
    v, f, _ = gpu_mesh(5)
    vertices, corners = sierpinski.tetrahedra(5)
    assert np.array_equal(v, vertices.astype(np.float32))
    assert np.array_equal(f, sierpinski.faces(corners).astype(np.int32))


def test_face_groups_are_a_permutation_by_face_index():
    from renderers.raster.common import face_groups

    f = gpu_mesh(4)[1]
    g = face_groups(f).reshape(4, -1, 3)
    for k in range(4):
        assert np.array_equal(g[k], f[k::4])


@pytest.fixture(scope="module")
def outside():
    return Scene(5, default_camera(120, 120))


def test_culling_is_safe_from_outside_and_matches_no_culling(outside, monkeypatch):
    from renderers.raster import bare

    culled = render("raster", outside)
    assert culled.stats["culled"]
    monkeypatch.setattr(bare, "cull_safe", lambda eye, forward, near, offsets: False)
    full = render("raster", outside)
    assert not full.stats["culled"]
    assert np.array_equal(culled.status, full.status)
    # Only pixels on an edge, where two faces tie in depth, may take the other face.
    differ = (culled.depth != full.depth) | (culled.normal != full.normal).any(axis=-1)
    assert differ.mean() < 2e-3


def test_eye_inside_the_solid_turns_culling_off_and_passes_check():
    from compare.checks import check

    cam = replace(default_camera(64, 64), eye=(0.55, 0.5, 0.5), target=(0.0, 0.0, 0.0))
    scene = Scene(3, cam)
    frame = render("raster", scene)
    assert not frame.stats["culled"]
    verdict = check(frame, render("exact", scene), scene)
    assert verdict["passed"], verdict["failures"]


@pytest.mark.parametrize("depth_format", ["float32", "unorm24"])
def test_raster_passes_check_and_normals_are_the_face_table(outside, depth_format):
    from compare.checks import check

    frame = render("raster", outside, depth_format=depth_format)
    verdict = check(frame, render("exact", outside), outside)
    assert verdict["passed"], verdict["failures"]
    hit = frame.status == 1
    table = np.concatenate([sierpinski.FACE_NORMALS.astype(np.float32)])
    assert (frame.normal[hit][:, None, :] == table[None]).all(axis=-1).any(axis=1).all()
    assert np.all(frame.normal[~hit] == 0) and np.all(np.isinf(frame.depth[~hit]))


def test_direct_embree_copy_gives_identical_hits():
    from renderers.trace import embree, kernel

    if kernel.loaded()[0] is None:
        pytest.skip(f"no compiled kernel here: {kernel.loaded()[1]}")
    v, f, _ = gpu_mesh(4)
    cam = default_camera(64, 64)
    d = cam.directions().reshape(-1, 3).astype(np.float32)
    o = np.ascontiguousarray(np.broadcast_to(np.asarray(cam.eye, np.float32), d.shape))
    direct = embree.build(v, f, copy_path="direct")[0]
    embreex = embree.build(v, f, copy_path="embreex")[0]
    assert direct.pointer and embreex.pointer is None
    held_v, held_f = direct.own.arrays()  # Embree's own buffers hold the arrays exactly
    assert np.array_equal(held_v, v) and np.array_equal(held_f, f)
    ours, theirs = kernel.Kernel(direct).cast(o, d, threads=2), embreex.run(o, d, output=1)
    assert np.array_equal(ours["prim"], theirs["primID"])
    assert np.array_equal(ours["tfar"].view(np.uint32), theirs["tfar"].view(np.uint32))
    assert (ours["prim"] >= 0).any()
    # embreex's loop on our scene runs on a twin made from Embree's buffers: the same hits again.
    twin = direct.run(o, d, output=1)
    for key in ("primID", "tfar", "u", "v", "geomID", "Ng"):
        assert np.array_equal(twin[key], theirs[key]), key


def test_direct_path_is_taken_and_falls_back(monkeypatch):
    from renderers import native
    from renderers.trace import capi, embree, kernel

    v, f, _ = gpu_mesh(2)
    scene = embree.build(v, f)[0]
    assert scene.pointer and scene.own.device and scene._embreex is None  # no twin until embreex's loop is asked for
    scene.close()
    scene.close()  # releasing twice releases once
    assert scene.pointer is None
    monkeypatch.setattr(capi.Scene, "new", classmethod(lambda cls: None))  # as if Embree's library were not found
    scene = embree.build(v, f)[0]  # falls back to embreex's TriangleMesh
    assert scene.pointer is None
    hit = scene.run(np.zeros((1, 3), np.float32) + 3, -np.ones((1, 3), np.float32), output=1)
    assert hit["primID"][0] >= 0
    with pytest.raises(native.Unavailable, match="no handle"):
        kernel.tracer_of(scene)


def test_trace_reports_rays_per_second_per_core():
    frame = render("trace", Scene(3, default_camera(48, 48)))
    assert frame.stats["rays_per_s_per_core"] > 0
    assert set(frame.stats["setup_parts"]) >= {"mesh_build_s", "embree_copy_s", "bvh_build_s"}
