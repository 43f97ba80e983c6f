"""peer-pyrender: pyrender's ``OffscreenRenderer`` (PyOpenGL on EGL), depth only. pyrender hands back view-axis z
(0 where empty), turned into ray distance here; it does not return normals, so ``normal`` is all zeros
(``color`` is ambient-only) and ``stats["normal"]`` says so.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from scenes import Scene, sierpinski

from .. import raster
from ..frame import HIT, MISS, Frame, Timer, cost
from ..settings import Setting, validate
from . import PYRENDER_HINT, PeerUnavailable, require_scene, to_frame

SETTINGS = (
    Setting("subprocess", bool, None, "render in a freshly spawned interpreter", none=True,
            default_text="decided at render time"),
    Setting("multisample", bool, True, "pyrender's 4x MSAA buffer (False: samples at the pixel centre)"),
)


def check_settings(**settings) -> dict:
    """The settings of :func:`render`, validated against :data:`SETTINGS`."""
    return validate(SETTINGS, settings, "peer-pyrender")


def _our_context_exists() -> bool:
    from .. import gl

    return bool(gl.context.cache_info().currsize)


def camera_pose(scene: Scene) -> np.ndarray:
    """4x4 camera-to-world pose for pyrender/OpenGL cameras (which look down their -Z): columns r, u, -f, eye."""
    f, r, u = scene.camera.basis()
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = r, u, -f, scene.camera.eye
    return pose


def _pyrender_arrays(scene: Scene, multisample: bool = True) -> dict:
    """The pyrender work itself (runs in this process or a spawned one): arrays + timings."""
    import sys

    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    if "OpenGL.platform" in sys.modules:  # PyOpenGL's platform is fixed once loaded
        platform = type(sys.modules["OpenGL.platform"].PLATFORM).__name__
        if "EGL" not in platform:
            raise PeerUnavailable(
                f"PyOpenGL is already loaded with platform {platform} (PYOPENGL_PLATFORM="
                f"{os.environ['PYOPENGL_PLATFORM']!r}); pyrender needs EGL headless: "
                "call render(scene, subprocess=True)")
    try:
        import pyrender
    except ImportError as exc:
        raise PeerUnavailable(f"peer-pyrender needs pyrender and PyOpenGL ({exc}): {PYRENDER_HINT}") from None

    cam = scene.camera
    t0 = time.perf_counter()
    mesh = sierpinski.mesh(scene.n)
    mesh_build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    pmesh = pyrender.Mesh.from_trimesh(mesh, smooth=False)
    near, far = raster.clip_planes(scene)  # the same near/far as our raster
    pscene = pyrender.Scene()
    node = pscene.add(pmesh)
    pscene.add(pyrender.PerspectiveCamera(yfov=math.radians(cam.fov), aspectRatio=cam.width / cam.height,
                                          znear=near, zfar=far), pose=camera_pose(scene))
    pyrender_mesh_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        renderer = pyrender.OffscreenRenderer(cam.width, cam.height)
    except Exception as exc:  # PyOpenGL/EGL raise assorted types
        raise PeerUnavailable(f"pyrender could not open an EGL context ({type(exc).__name__}: {exc}); "
                              "install Mesa's EGL (apt-get install libegl1 libegl-mesa0) and PyOpenGL>=3.1") from None
    renderer_s = time.perf_counter() - t0
    try:
        # The first render uploads the mesh and compiles shaders: setup, not render.
        t0 = time.perf_counter()
        flags = pyrender.RenderFlags.DEPTH_ONLY
        seg = None
        if not multisample:  # pyrender disables GL_MULTISAMPLE only for SEG renders
            flags |= pyrender.RenderFlags.SEG
            seg = {node: (255, 255, 255)}
        renderer.render(pscene, flags=flags, seg_node_map=seg)
        first_render_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        z = renderer.render(pscene, flags=flags, seg_node_map=seg)
        if isinstance(z, tuple):  # SEG renders return (colour, depth)
            z = z[1]
        render_s = time.perf_counter() - t0
    finally:
        renderer.delete()
    return {"z": np.asarray(z, dtype=np.float32), "near": near, "far": far,
            "setup_parts": {"mesh_build_s": mesh_build_s, "pyrender_mesh_s": pyrender_mesh_s,
                            "renderer_s": renderer_s, "first_render_s": first_render_s},
            "render_s": render_s, "triangles": int(len(mesh.faces)),
            "scene_bytes": int(mesh.vertices.nbytes + mesh.faces.nbytes),
            "pyrender_version": getattr(pyrender, "__version__", None)}


def child_main() -> None:
    """Entry point of ``pyrender_raster(subprocess=True)``: pickled (scene, multisample) in, arrays out."""
    import pickle
    import sys

    scene, multisample = pickle.loads(sys.stdin.buffer.read())
    try:
        out = _pyrender_arrays(scene, multisample)
    except PeerUnavailable as exc:
        out = exc
    sys.stdout.buffer.write(pickle.dumps(out))


def _restore_moderngl() -> None:
    from renderers import gl

    if gl.context.cache_info().currsize:  # only if ours exists; never create one
        gl.context().__enter__()  # make it current again (moderngl does not re-bind per call)


def render(scene: Scene, **settings) -> Frame:
    """Rasterise ``scene`` with pyrender (depth only) and return its Frame ("peer-pyrender").

    pyrender and our moderngl context: PyOpenGL picks its platform once, when ``OpenGL`` is first imported, so
    ``PYOPENGL_PLATFORM=egl`` must be set before that (this does ``os.environ.setdefault`` before importing
    pyrender; if PyOpenGL is already loaded with another platform it raises :class:`PeerUnavailable` and you
    should pass ``subprocess=True``). ``import pyrender`` anywhere, even ``pytest.importorskip("pyrender")``,
    loads PyOpenGL: set the variable before that (tests/test_peers.py does; without it PyOpenGL chooses GLX).
    pyrender's EGL context and ours coexist in one process, with one catch: pyrender leaves its own context
    current (or none), and moderngl does not re-bind its context per call, so a following
    ``renderers.march.render`` would silently read back garbage (NaN status). In-process, this therefore makes
    our moderngl context current again when it is done. ``subprocess=True`` runs pyrender in a fresh spawned
    interpreter instead (nothing shared; its start-up is reported apart as ``stats["subprocess_s"]``, not in
    setup or render).

    Parameters
    ----------
    scene : Scene
        The eye must be outside the circumsphere's near floor like raster's.
    **settings
        ``multisample`` and ``subprocess`` (:data:`SETTINGS`):
    multisample : bool
        pyrender's default (True) draws into a 4x MSAA buffer whose depth is
        resolved from off-centre samples, so silhouettes and depth are those
        of points up to ~0.4 px from the pixel centre (measured: depth p50
        ~4e-3 relative at 96x96). False adds ``RenderFlags.SEG``, the one
        path where pyrender disables GL_MULTISAMPLE: samples at the pixel
        centre, as our convention has it.
    subprocess : bool or None
        Run pyrender in a freshly spawned interpreter (safe whatever this
        process has done with OpenGL), or in this process (then our moderngl
        context is made current again). None (default): a spawned interpreter
        once our GL context exists in this process, since pyrender drawing
        beside it left our raster's later frames with NaN depth (measured).

    Setup is mesh build, pyrender Mesh + Scene, OffscreenRenderer creation
    and a first (warm-up) render that uploads the mesh and compiles shaders;
    the span (``render_s``) is one more ``render(flags=DEPTH_ONLY)``
    (``draw_s``: pyrender draws and reads the depth back in one call) and
    the conversion of its view-axis z to ray distance (``convert_s``).
    ``normal`` is all zeros: pyrender returns no normal buffer, so it does
    less work than ours (stated beside every ratio).
    """
    require_scene(scene)
    s = check_settings(**settings)
    subprocess, multisample = s["subprocess"], s["multisample"]
    if subprocess is None:
        # Measured: after pyrender draws in this process, our raster's later frames come back with NaN
        # depth (status intact), though our context is current again. So once our GL context exists,
        # pyrender runs in a spawned interpreter (its start-up reported apart, not in setup or render).
        subprocess = _our_context_exists()
    subprocess_s = 0.0
    if subprocess:
        import pickle
        import subprocess as _subprocess
        import sys

        t0 = time.perf_counter()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        env.setdefault("PYOPENGL_PLATFORM", "egl")
        done = _subprocess.run([sys.executable, "-c", "import renderers.peers.pyrender_raster as p; p.child_main()"],
                               input=pickle.dumps((scene, multisample)), capture_output=True, env=env)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            lines = done.stderr.decode(errors="replace").strip().splitlines() or ["no output"]
            raise PeerUnavailable(f"pyrender subprocess failed: {lines[-1]}")
        out = pickle.loads(done.stdout)
        if isinstance(out, BaseException):
            raise out
        subprocess_s = wall - sum(out["setup_parts"].values()) - out["render_s"]
    else:
        try:
            out = _pyrender_arrays(scene, multisample)
        finally:
            _restore_moderngl()

    span = Timer()
    span.parts["draw_s"] = out["render_s"]
    with span("convert_s"):
        z = out["z"].astype(np.float64).reshape(-1)
        hit = z > 0
        depth = np.where(hit, z / scene.camera.axis_cosines().reshape(-1), np.inf)
        status = np.where(hit, HIT, MISS)
        normal = np.zeros((len(z), 3))
    stats = cost(out["setup_parts"], span.parts,
                 triangles=out["triangles"], rays=0, scene_bytes=out["scene_bytes"],
                 near=out["near"], far=out["far"], multisample=multisample,
                 depth_format="GL_DEPTH_COMPONENT24 (as pyrender requests it)", subprocess=subprocess, subprocess_s=subprocess_s,
                 normal="not available: pyrender returns colour and depth only; normal is zeros",
                 pyrender_version=out["pyrender_version"])
    return to_frame("peer-pyrender", scene, depth, normal, status, stats=stats)

