"""renderers.meshes: refused before allocating when it would not fit, and the uploaded arrays are the float64 build."""
import numpy as np
import pytest

from renderers import meshes
from scenes import sierpinski


def test_check_fits_refuses_a_level_that_would_not_fit(monkeypatch):
    need = sierpinski.build_peak_bytes(6)
    monkeypatch.setattr(meshes, "available_bytes", lambda: need - 1)
    with pytest.raises(meshes.MeshTooLarge, match=r"the level-6 mesh \(16,384 triangles\) needs .*: use a smaller n, "
                                                  r"or --method march, which needs no mesh"):
        meshes.check_fits(6)
    monkeypatch.setattr(meshes, "available_bytes", lambda: need)
    meshes.check_fits(6)  # exactly enough is enough


def test_check_fits_counts_the_copies_and_says_fewer_copies(monkeypatch):
    monkeypatch.setattr(meshes, "available_bytes", lambda: sierpinski.build_peak_bytes(3) * 2)
    meshes.check_fits(3, copies=1)
    with pytest.raises(meshes.MeshTooLarge, match=r"4,096 copies of the level-3 mesh .* or fewer copies"):
        meshes.check_fits(3, copies=4096)


def test_available_bytes_is_a_positive_count():
    assert meshes.available_bytes() > 0


@pytest.mark.parametrize("exact_level", [sierpinski.FLOAT32_EXACT_LEVEL, -1])  # -1: the float64 path at every level
def test_gpu_mesh_arrays_equal_the_float64_build(monkeypatch, exact_level):
    monkeypatch.setattr(sierpinski, "FLOAT32_EXACT_LEVEL", exact_level)
    meshes.gpu_mesh.cache_clear()
    try:
        for n in (0, 3, 5):
            vertices, faces, seconds = meshes.gpu_mesh(n)
            want_v, corners = sierpinski.tetrahedra(n)
            assert vertices.dtype == np.float32 and faces.dtype == np.int32 and seconds >= 0
            assert vertices.flags.c_contiguous and faces.flags.c_contiguous
            assert np.array_equal(vertices, want_v.astype(np.float32))
            assert np.array_equal(faces, sierpinski.faces(corners).astype(np.int32))
    finally:
        meshes.gpu_mesh.cache_clear()


def test_gpu_mesh_refuses_before_building(monkeypatch):
    monkeypatch.setattr(meshes, "available_bytes", lambda: 1)
    meshes.gpu_mesh.cache_clear()
    with pytest.raises(meshes.MeshTooLarge):
        meshes.gpu_mesh(4)
    meshes.gpu_mesh.cache_clear()


def test_gpu_mesh_reports_a_build_only_when_it_builds():
    meshes.gpu_mesh.cache_clear()
    first, again = meshes.gpu_mesh(3), meshes.gpu_mesh(3)
    assert first[2] > 0 and again[2] == 0.0
    assert again[0] is first[0] and again[1] is first[1]  # the held arrays, not a rebuild
    meshes.gpu_mesh.cache_clear()
    assert meshes.gpu_mesh(3)[2] > 0
