"""Peers (renderers/peers/) draw the same scene as ours, held to measured bounds (the figures are in the comment
below the imports).
"""
import os

# pytest.importorskip("pyrender") imports PyOpenGL, which fixes its platform
# for the process: choose EGL first, as renderers.peers.pyrender_raster does.
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import renderers  # noqa: E402
from compare import metrics  # noqa: E402
from renderers import (  # noqa: E402
    exact,
    march,
    peers,  # noqa: E402
    raster,
    trace,
)
from renderers.frame import Frame  # noqa: E402
from renderers.peers import numpy_march, pyrender_raster, trimesh_ray  # noqa: E402
from scenes import Camera, Scene, default_camera  # noqa: E402

# The bounds, measured at n = 3, 96x96 (default view): trimesh and the numpy marcher match trace/exact status
# exactly off edges; pyrender (MSAA default) differs on ~195 edge pixels, 1 off edge, depth p50 4e-3
# relative; pyrender without MSAA matches status exactly and depth to 1e-7; numpy march depth p50 1e-4 (eps
# footprints, like the GLSL marcher) and its steps equal the GLSL float32 march's on every pixel. Open3D and
# Mitsuba match trace/exact status exactly (0 mismatched pixels), depth max 6.3e-6 relative to exact
# (float32, as trace), normals equal trace's on every pixel; VTK (single-sampled, 24-bit depth) matches
# status exactly, depth max 2.4e-6 against exact, normals equal; the numba marcher equals the numpy marcher
# bit for bit (status, steps, depth, normal).

# The stronger peers and the package each needs (importorskip'd by name).
KEPT_PEERS = {"peer-open3d": "open3d", "peer-mitsuba": "mitsuba", "peer-numba-march": "numba", "peer-vtk": "vtkmodules"}


@pytest.fixture(scope="module")
def scene():
    return Scene(3, default_camera(96, 96))


@pytest.fixture(scope="module")
def refs(scene, gl_context):
    # The numpy peer mirrors the plain sphere tracer: march from the circumsphere, no over-relaxation,
    # one ray a lane; our defaults add a tighter bound, relaxed steps and packets, so steps differ.
    plain = march.render(scene, bound="sphere", relax=1.0, packet=1)
    return {"trace": trace.render(scene), "exact": exact.render(scene), "march": plain}


def _agree(frame, ref, off_edge_max, p50_max):
    m = metrics.status_mismatch(frame.status, ref.status)
    assert m["off_edge"] <= off_edge_max, m
    both = frame.hit & ref.hit
    assert both.sum() > 0.1 * both.size
    rel = np.abs(frame.depth[both].astype(np.float64) - ref.depth[both]) / ref.depth[both]
    assert np.median(rel) <= p50_max, np.median(rel)
    return m


def _conventions(frame, method):
    assert isinstance(frame, Frame) and frame.method == method
    assert np.all(np.isinf(frame.depth[frame.status == 0]))
    assert np.all(np.isfinite(frame.depth[frame.status == 1]))
    for key in ("setup_s", "setup_parts", "render_s", "readback_s", "total_s", "triangles", "rays",
                "de_evals", "scene_bytes"):
        assert key in frame.stats


def test_available_names_every_peer():
    got = peers.available()
    assert set(got) == set(renderers.PEERS)
    assert got["peer-numpy-march"] is None


def test_trimesh_matches_trace_and_exact(scene, refs):
    pytest.importorskip("trimesh")
    frame = trimesh_ray.render(scene)
    _conventions(frame, "peer-trimesh")
    assert frame.stats["engine"] in ("ray_pyembree", "ray_triangle")
    assert frame.stats["triangles"] == 4 * 4**3
    for ref in ("trace", "exact"):
        m = _agree(frame, refs[ref], off_edge_max=0, p50_max=1e-6)
        assert m["count"] <= 2
    hit = frame.hit
    np.testing.assert_allclose(frame.normal[hit], refs["trace"].normal[hit], atol=1e-6)


def test_trimesh_fallback_engine_agrees(gl_context):
    pytest.importorskip("trimesh")
    pytest.importorskip("rtree")  # ray_triangle's dependency, not installed by default
    small = Scene(2, default_camera(32, 32))
    a = trimesh_ray.render(small, engine="triangle")
    assert a.stats["engine"] == "ray_triangle"
    m = metrics.status_mismatch(a.status, exact.render(small).status)
    assert m["off_edge"] == 0


@pytest.mark.parametrize("multisample,off_edge_max,p50_max", [(True, 5, 1e-2), (False, 0, 1e-5)])
def test_pyrender_matches_trace(scene, refs, multisample, off_edge_max, p50_max):
    pytest.importorskip("pyrender")
    frame = pyrender_raster.render(scene, multisample=multisample)
    _conventions(frame, "peer-pyrender")
    for ref in ("trace", "exact"):
        _agree(frame, refs[ref], off_edge_max, p50_max)
    assert not frame.normal.any() and "not available" in frame.stats["normal"]


def test_pyrender_runs_apart_once_our_context_exists_and_our_frames_stay_intact(scene, refs):
    pytest.importorskip("pyrender")
    before = raster.render(scene)
    frame = pyrender_raster.render(Scene(1, default_camera(16, 16)))
    assert frame.stats["subprocess"] is True  # gl_context exists: pyrender is kept out of this process
    after = raster.render(scene)
    np.testing.assert_array_equal(after.status, before.status)
    assert np.array_equal(after.depth, before.depth) and np.isfinite(after.depth[after.status == 1]).all()
    again = march.render(scene, bound="sphere", relax=1.0, packet=1)  # the settings refs["march"] used
    np.testing.assert_array_equal(again.status, refs["march"].status)


def test_pyrender_subprocess(scene, refs):
    pytest.importorskip("pyrender")
    frame = pyrender_raster.render(scene, subprocess=True, multisample=False)
    assert frame.stats["subprocess"] and frame.stats["subprocess_s"] > 0
    _agree(frame, refs["exact"], off_edge_max=0, p50_max=1e-5)


def test_numpy_march_matches_references_and_glsl_steps(scene, refs):
    frame = numpy_march.render(scene)
    _conventions(frame, "peer-numpy-march")
    for ref in ("trace", "exact"):
        _agree(frame, refs[ref], off_edge_max=0, p50_max=5e-4)
    glsl = refs["march"]
    assert metrics.status_mismatch(frame.status, glsl.status)["count"] <= 5
    diff = np.abs(frame.steps.astype(np.int64) - glsl.steps)
    assert (diff <= 2).mean() >= 0.99, np.percentile(diff, [50, 99, 100])
    hit = frame.hit & glsl.hit
    cos = np.einsum("ij,ij->i", frame.normal[hit], glsl.normal[hit])
    assert (cos > 0.9999).mean() >= 0.99


def test_numpy_march_unresolved_when_steps_run_out(scene):
    frame = numpy_march.render(scene, max_steps=3)
    assert (frame.status == 2).any()
    assert frame.steps.max() <= 3


@pytest.mark.parametrize("call, words", [
    (lambda: trimesh_ray.render("not a scene"), "scene must be a scenes.Scene"),
    (lambda: trimesh_ray.render(Scene(1, default_camera(8, 8)), engine="optix"), "engine must be one of"),
    (lambda: pyrender_raster.render(None), "scene must be a scenes.Scene"),
    (lambda: pyrender_raster.render(Scene(1, default_camera(8, 8)), subprocess="yes"), "subprocess must be True, False or None"),
    (lambda: numpy_march.render(Scene(1, default_camera(8, 8)), eps=0), "eps must be a positive number"),
    (lambda: numpy_march.render(Scene(1, default_camera(8, 8)), eps=float("nan")), "eps must be a positive number"),
    (lambda: numpy_march.render(Scene(1, default_camera(8, 8)), max_steps=0), "max_steps must be a whole number >= 1"),
    (lambda: numpy_march.render(Scene(1, default_camera(8, 8)), max_steps=2.5), "max_steps must be a whole number >= 1"),
])
def test_bad_input_says_what_to_pass(call, words):
    with pytest.raises(ValueError, match=words):
        call()


def test_missing_package_raises_peer_unavailable(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake(name, *args, **kwargs):
        if name.startswith("trimesh"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(peers.PeerUnavailable, match="pip install"):
        trimesh_ray.render(Scene(1, default_camera(8, 8)))


@pytest.mark.parametrize("method, p50_max", [("peer-open3d", 1e-6), ("peer-mitsuba", 1e-6), ("peer-vtk", 1e-5)])
def test_stronger_mesh_peers_match_trace_and_exact_normals_included(scene, refs, method, p50_max):
    pytest.importorskip(KEPT_PEERS[method], exc_type=ImportError)
    frame = renderers.render(method, scene)
    _conventions(frame, method)
    assert frame.stats["threads"] >= 1 and frame.stats["triangles"] == 4 * 4**3
    if method == "peer-vtk":  # EGL headless, in its own process; normals from its colour codes
        assert frame.stats["window"] == "vtkEGLRenderWindow" and frame.stats["ipc_s"] >= 0
    for ref in ("trace", "exact"):
        m = _agree(frame, refs[ref], off_edge_max=0, p50_max=p50_max)
        assert m["count"] == 0, m
    both = frame.hit & refs["trace"].hit
    np.testing.assert_allclose(frame.normal[both], refs["trace"].normal[both], atol=1e-6)


def test_vtk_in_its_own_process_leaves_our_gl_frames_intact(scene, refs):
    pytest.importorskip("vtkmodules")
    before = raster.render(scene)
    renderers.render("peer-vtk", Scene(1, default_camera(16, 16)))
    after = raster.render(scene)
    np.testing.assert_array_equal(after.status, before.status)
    assert np.array_equal(after.depth, before.depth)


def test_numba_march_equals_the_numpy_marcher_bit_for_bit(scene, refs):
    pytest.importorskip("numba")
    frame = renderers.render("peer-numba-march", scene)
    _conventions(frame, "peer-numba-march")
    plain = numpy_march.render(scene)
    for name in ("status", "steps", "depth", "normal"):
        np.testing.assert_array_equal(getattr(frame, name), getattr(plain, name), err_msg=name)
    assert frame.stats["de_evals"] == plain.stats["de_evals"] and frame.stats["threads"] >= 1
    for ref in ("trace", "exact"):
        _agree(frame, refs[ref], off_edge_max=0, p50_max=5e-4)


def test_numba_march_unresolved_when_steps_run_out(scene):
    pytest.importorskip("numba")
    frame = renderers.render("peer-numba-march", scene, max_steps=3)
    assert (frame.status == 2).any() and frame.steps.max() <= 3


@pytest.mark.parametrize("method", sorted(KEPT_PEERS))
def test_a_kept_peer_builds_once_and_draws_what_a_one_shot_render_draws(method, gl_context):
    pytest.importorskip(KEPT_PEERS[method], exc_type=ImportError)
    cameras = [default_camera(40, 32), Camera(eye=(3.0, 2.0, 4.2), target=(0, 0, 0), fov=40, width=40, height=32)]
    with renderers.open(method, 3) as kept:
        frames = [kept.render(camera) for camera in (*cameras, cameras[0])]
    assert [f.stats["setup_ran"] for f in frames] == [True, False, False]
    assert frames[1].stats["setup_s"] == 0 and frames[1].stats["setup_parts"] == {}
    assert not np.array_equal(frames[0].status, frames[1].status)  # the second camera is drawn, not the first again
    for frame, camera in zip(frames, (*cameras, cameras[0])):
        once = renderers.render(method, Scene(3, camera))
        for name in ("status", "depth", "normal", "color"):
            np.testing.assert_array_equal(getattr(frame, name), getattr(once, name), err_msg=name)


def test_mitsuba_compiles_its_kernels_in_setup_and_no_timed_cast_compiles():
    pytest.importorskip("mitsuba")
    with renderers.open("peer-mitsuba", 2) as kept:
        frames = [kept.render(Camera(eye=(3.0, 2.0, 4.0 + 0.1 * k), target=(0, 0, 0), fov=40, width=24, height=16))
                  for k in range(3)]
    assert "jit_s" in frames[0].stats["setup_parts"]  # the first frame compiles in its setup, not in its span
    for frame in frames:
        assert frame.stats["jit"]["kernels"] >= 1 and frame.stats["jit"]["compiled"] == 0, frame.stats["jit"]


def test_numba_clear_caches_makes_the_next_frame_compile_again(monkeypatch):
    numba_march = pytest.importorskip("renderers.peers.numba_march")
    pytest.importorskip("numba")
    camera = default_camera(16, 16)
    with renderers.open("peer-numba-march", 2) as kept:
        kept.render(camera)  # compiled now, if it was not
        compiled = numba_march._kernel
        monkeypatch.setattr(numba_march, "_compile", lambda: compiled)  # "compiling" again takes no seconds here
        assert kept.render(camera).stats["setup_ran"] is False
        numba_march.clear_caches()
        again = kept.render(camera)
    assert again.stats["setup_ran"] is True and "jit_s" in again.stats["setup_parts"]


@pytest.mark.parametrize("method", sorted(KEPT_PEERS))
def test_a_missing_package_says_what_to_install(method, monkeypatch):
    import importlib

    real = importlib.import_module
    module = KEPT_PEERS[method]

    def missing(name, *args, **kwargs):
        if name.split(".")[0] == module:
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", missing)
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name.split(".")[0] == module else
                        importlib.machinery.PathFinder.find_spec(name))
    if method == "peer-numba-march":
        monkeypatch.setattr("renderers.peers.numba_march._kernel", None)
    with pytest.raises(peers.PeerUnavailable, match=r"pip install 'sierpinski-compare\[peers\]'"):
        renderers.render(method, Scene(1, default_camera(8, 8)))
    assert "pip install" in peers.available()[method]


def test_kept_peers_refuse_effects_and_unknown_settings():
    from scenes.effects import Effects

    with pytest.raises(ValueError, match="cannot draw --effects"):
        renderers.open("peer-open3d", 2, Effects())
    with pytest.raises(ValueError, match="no such setting"):
        renderers.open("peer-vtk", 2, threads=2)
