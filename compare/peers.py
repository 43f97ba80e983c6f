"""Peers: what a user would pick instead of our renderers, on the same scene.

Each function takes a :class:`scenes.Scene` and returns a
:class:`renderers.frame.Frame` with the usual conventions (depth = distance
along the unit camera ray, +inf on a miss; status 0/1/2) and stats from
:func:`renderers.frame.cost`, so ``compare.metrics`` and ``compare.checks``
read them like our own frames.

``trimesh_trace``  ("peer-trimesh")
    ``trimesh.ray`` on ``scenes.sierpinski.mesh(n)``: the Embree-backed
    ``ray_pyembree.RayMeshIntersector`` when it imports, else the pure-numpy
    ``ray_triangle`` one (``stats["engine"]`` says which). ``intersects_first``
    gives the triangle index only; ``t`` comes from intersecting each ray with
    its hit triangle's plane in float64 (counted in ``readback_s``).
``pyrender_raster``  ("peer-pyrender")
    pyrender's ``OffscreenRenderer`` (PyOpenGL on EGL), depth only. pyrender
    hands back view-axis z (0 where empty), turned into ray distance here.
    pyrender does not return normals: ``normal`` is all zeros (so ``color`` is
    ambient-only) and ``stats["normal"]`` says so.
``numpy_march``  ("peer-numpy-march")
    A plain vectorised float64 numpy sphere tracer of ``scenes.de.distance``
    (shape "planes") with the start, stop and hit rules of ``renderers.march``.

``available()`` says which peers can run here and, for those that cannot, why.

pyrender and our moderngl context
---------------------------------
PyOpenGL picks its platform once, when ``OpenGL`` is first imported: set
``PYOPENGL_PLATFORM=egl`` before that (``pyrender_raster`` does
``os.environ.setdefault`` before importing pyrender; if PyOpenGL is already
loaded with another platform it raises :class:`PeerUnavailable` and you should
pass ``subprocess=True``). Beware that ``import pyrender`` anywhere, even
``pytest.importorskip("pyrender")``, loads PyOpenGL: set the variable before
that (tests/test_peers.py does; without it PyOpenGL chose GLX, measured).
pyrender's EGL context and ours do coexist in one
process, with one catch, measured: pyrender leaves its own context current (or
none), and moderngl does not re-bind its context per call, so a following
``renderers.march.render`` silently read back garbage (NaN status). In-process,
``pyrender_raster`` therefore makes our moderngl context current again when it
is done. ``subprocess=True`` runs pyrender in a fresh spawned interpreter
instead (nothing shared; its start-up is reported apart as
``stats["subprocess_s"]``, not in setup or render).
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from renderers import raster
from renderers.frame import HIT, MISS, UNRESOLVED, Frame, cost
from renderers.march import SPHERE_MARGIN
from scenes import Scene, shade
from scenes import de as _de
from scenes import sierpinski
from scenes.sierpinski import CIRCUMRADIUS

__all__ = ["PeerUnavailable", "available", "trimesh_trace", "pyrender_raster", "numpy_march", "PEERS"]

_PYRENDER_HINT = "pip install 'sierpinski-compare[peers]' (or: pip install pyrender)"
_TRIMESH_HINT = "pip install trimesh"


class PeerUnavailable(RuntimeError):
    """A peer's optional package is missing or cannot start here; the message says what to install."""


def _check_scene(scene) -> Scene:
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a scenes.Scene (e.g. Scene(5, Camera(...))), got {type(scene).__name__}")
    return scene


def _rays(scene: Scene):
    cam = scene.camera
    directions = cam.directions().reshape(-1, 3)
    eye = np.asarray(cam.eye, dtype=np.float64)
    return eye, directions


def _frame(method, scene, depth, normal, status, steps=None, stats=None) -> Frame:
    shape = (scene.camera.height, scene.camera.width)
    depth = np.ascontiguousarray(depth.reshape(shape), dtype=np.float32)
    normal = np.ascontiguousarray(normal.reshape(shape + (3,)), dtype=np.float32)
    status = np.ascontiguousarray(status.reshape(shape), dtype=np.uint8)
    if steps is not None:
        steps = np.ascontiguousarray(steps.reshape(shape), dtype=np.int32)
    return Frame(method=method, color=shade(normal, status), depth=depth, normal=normal,
                 status=status, steps=steps, stats=stats or {})


# --------------------------------------------------------------------------
# Availability
# --------------------------------------------------------------------------

def available() -> dict:
    """``{method: None or reason}``: None where the peer can run, else why not and what to install."""
    out = {}
    try:
        import trimesh  # noqa: F401
        out["peer-trimesh"] = None
    except ImportError as exc:
        out["peer-trimesh"] = f"trimesh is not installed ({exc}); {_TRIMESH_HINT}"
    try:
        import importlib.util

        missing = [name for name in ("pyrender", "OpenGL", "trimesh") if importlib.util.find_spec(name) is None]
        out["peer-pyrender"] = (f"{', '.join(missing)} not installed; {_PYRENDER_HINT}" if missing else None)
    except (ImportError, ValueError) as exc:  # pragma: no cover - broken installs
        out["peer-pyrender"] = f"pyrender cannot be found ({exc}); {_PYRENDER_HINT}"
    out["peer-numpy-march"] = None  # numpy only
    return out


# --------------------------------------------------------------------------
# 1. trimesh.ray
# --------------------------------------------------------------------------

def trimesh_trace(scene: Scene, engine: str = "auto") -> Frame:
    """Ray cast ``scene`` with ``trimesh.ray`` and return its Frame ("peer-trimesh").

    Parameters
    ----------
    scene : Scene
    engine : {"auto", "embree", "triangle"}
        "auto": ``trimesh.ray.ray_pyembree`` if it imports (needs embreex), else
        ``trimesh.ray.ray_triangle`` (pure numpy, far slower at large n).

    Setup is ``mesh_build_s`` (``scenes.sierpinski.mesh``), ``intersector_s``
    (making the intersector) and ``accel_build_s`` (a one-ray query that forces
    trimesh's lazily built structures). ``render_s`` is ``intersects_first``;
    ``readback_s`` turns triangle indices into ``t`` (ray/plane, float64),
    normals and status.
    """
    _check_scene(scene)
    if engine not in ("auto", "embree", "triangle"):
        raise ValueError(f"engine must be 'auto', 'embree' or 'triangle', got {engine!r}")
    try:
        import trimesh  # noqa: F401
    except ImportError as exc:
        raise PeerUnavailable(f"peer-trimesh needs trimesh ({exc}): {_TRIMESH_HINT}") from None
    intersector_cls, name = None, None
    if engine in ("auto", "embree"):
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector as intersector_cls
            name = "ray_pyembree"
        except ImportError as exc:
            if engine == "embree":
                raise PeerUnavailable(f"trimesh's Embree intersector needs embreex ({exc}): pip install embreex") from None
    if intersector_cls is None:
        import importlib.util

        if importlib.util.find_spec("rtree") is None:  # ray_triangle's triangle tree
            raise PeerUnavailable("trimesh's ray_triangle intersector needs rtree: pip install rtree "
                                  "(or pip install embreex for the Embree one)")
        from trimesh.ray.ray_triangle import RayMeshIntersector as intersector_cls
        name = "ray_triangle"

    t0 = time.perf_counter()
    mesh = sierpinski.mesh(scene.n)
    mesh_build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    intersector = intersector_cls(mesh)
    intersector_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    intersector.intersects_first(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]))  # builds the BVH/tree
    accel_build_s = time.perf_counter() - t0

    eye, directions = _rays(scene)
    origins = np.broadcast_to(eye, directions.shape)
    t0 = time.perf_counter()
    tri = np.asarray(intersector.intersects_first(origins, directions))
    render_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    hit = tri >= 0
    idx = tri[hit]
    v0 = mesh.vertices[mesh.faces[idx, 0]]
    plane_n = sierpinski.face_normals(idx)
    d = directions[hit]
    t = np.einsum("ij,ij->i", v0 - eye, plane_n) / np.einsum("ij,ij->i", d, plane_n)
    depth = np.full(len(tri), np.inf)
    depth[hit] = t
    normal = np.zeros((len(tri), 3))
    normal[hit] = plane_n
    status = np.where(hit, HIT, MISS)
    frame_args = (depth, normal, status)
    readback_s = time.perf_counter() - t0

    faces = mesh.faces
    stats = cost(
        {"mesh_build_s": mesh_build_s, "intersector_s": intersector_s, "accel_build_s": accel_build_s},
        render_s, readback_s,
        triangles=len(faces), rays=len(directions),
        scene_bytes=int(mesh.vertices.nbytes + faces.nbytes),  # trimesh's float64/int64 arrays; BVH not counted
        engine=name,
        trimesh_version=trimesh.__version__,
    )
    return _frame("peer-trimesh", scene, *frame_args, stats=stats)


# --------------------------------------------------------------------------
# 2. pyrender
# --------------------------------------------------------------------------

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
                "call pyrender_raster(scene, subprocess=True)")
    try:
        import pyrender
    except ImportError as exc:
        raise PeerUnavailable(f"peer-pyrender needs pyrender and PyOpenGL ({exc}): {_PYRENDER_HINT}") from None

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


def _child() -> None:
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


def pyrender_raster(scene: Scene, subprocess: bool = False, multisample: bool = True) -> Frame:
    """Rasterise ``scene`` with pyrender (depth only) and return its Frame ("peer-pyrender").

    Parameters
    ----------
    scene : Scene
        The eye must be outside the circumsphere's near floor like raster's.
    multisample : bool
        pyrender's default (True) draws into a 4x MSAA buffer whose depth is
        resolved from off-centre samples, so silhouettes and depth are those
        of points up to ~0.4 px from the pixel centre (measured: depth p50
        ~4e-3 relative at 96x96). False adds ``RenderFlags.SEG``, the one
        path where pyrender disables GL_MULTISAMPLE: samples at the pixel
        centre, as our convention has it.
    subprocess : bool
        Run pyrender in a freshly spawned interpreter (safe whatever this
        process has done with OpenGL); default: in this process, then make our
        moderngl context current again.

    Setup is mesh build, pyrender Mesh + Scene, OffscreenRenderer creation
    and a first (warm-up) render that uploads the mesh and compiles shaders;
    ``render_s`` is one more ``render(flags=DEPTH_ONLY)``; ``readback_s`` is
    the conversion of pyrender's view-axis z to ray distance ``t = z / (d . f)``.
    ``normal`` is all zeros: pyrender returns no normal buffer.
    """
    _check_scene(scene)
    if not isinstance(subprocess, bool):
        raise ValueError(f"subprocess must be True or False, got {subprocess!r}")
    if not isinstance(multisample, bool):
        raise ValueError(f"multisample must be True or False, got {multisample!r}")
    subprocess_s = 0.0
    if subprocess:
        import pickle
        import subprocess as _subprocess
        import sys

        t0 = time.perf_counter()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        env.setdefault("PYOPENGL_PLATFORM", "egl")
        done = _subprocess.run([sys.executable, "-c", "import compare.peers as p; p._child()"],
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

    t0 = time.perf_counter()
    z = out["z"].astype(np.float64).reshape(-1)
    f = scene.camera.basis()[0]
    _, directions = _rays(scene)
    hit = z > 0
    depth = np.where(hit, z / (directions @ f), np.inf)
    status = np.where(hit, HIT, MISS)
    normal = np.zeros((len(z), 3))
    readback_s = time.perf_counter() - t0
    stats = cost(out["setup_parts"], out["render_s"], readback_s,
                 triangles=out["triangles"], rays=0, scene_bytes=out["scene_bytes"],
                 near=out["near"], far=out["far"], multisample=multisample,
                 depth_format="GL_DEPTH_COMPONENT24 (as pyrender requests it)", subprocess=subprocess, subprocess_s=subprocess_s,
                 normal="not available: pyrender returns colour and depth only; normal is zeros",
                 pyrender_version=out["pyrender_version"])
    return _frame("peer-pyrender", scene, depth, normal, status, stats=stats)


# --------------------------------------------------------------------------
# 3. numpy sphere tracer
# --------------------------------------------------------------------------

def sphere_trace(eye, directions, n: int, threshold: float, max_steps: int, shape: str = "planes",
                 record: bool = False) -> dict:
    """Float64 numpy sphere tracing of ``scenes.de.distance`` with ``renderers.march``'s rules.

    Each ray starts where it enters the circumsphere (radius sqrt(3) x
    ``SPHERE_MARGIN``); it is a hit when DE < ``threshold * t``, a miss when
    the next step passes the sphere's exit, UNRESOLVED when ``max_steps`` run
    out or a step vanishes in ``t``'s rounding. Each iteration evaluates the
    DE on the still-active rays only.

    Returns ``t`` (+inf where not hit), ``status``, ``steps`` (DE evaluations
    per ray) and, with ``record``, ``d``: every DE value, (rays, max_steps),
    nan after a ray's last step.
    """
    count = len(directions)
    radius = CIRCUMRADIUS * SPHERE_MARGIN
    b = directions @ eye
    h = b * b - (eye @ eye - radius * radius)
    inside = h >= 0
    h = np.sqrt(np.where(inside, h, 0.0))
    t = np.maximum(0.0, -b - h)
    t_end = -b + h
    active = np.nonzero(inside & (t_end >= 0))[0]
    status = np.full(count, MISS, dtype=np.uint8)
    status[active] = UNRESOLVED  # until decided
    steps = np.zeros(count, dtype=np.int32)
    d_record = np.full((count, max_steps), np.nan) if record else None
    for k in range(max_steps):
        if not len(active):
            break
        ta = t[active]
        d = _de.distance(eye + ta[:, None] * directions[active], n, shape)
        if record:
            d_record[active, k] = d
        steps[active] += 1
        hit = d < threshold * ta
        t_next = ta + d
        miss = ~hit & (t_next > t_end[active])
        lost = ~hit & ~miss & (t_next <= ta)  # the step vanished in t's rounding: unresolved
        status[active[hit]] = HIT
        status[active[miss]] = MISS
        go = ~(hit | miss | lost)
        t[active[go]] = t_next[go]
        active = active[go]
    out = {"t": np.where(status == HIT, t, np.inf), "status": status, "steps": steps}
    if record:
        out["d"] = d_record
    return out


def numpy_march(scene: Scene, eps: float = 0.01, max_steps: int = 512) -> Frame:
    """Sphere trace ``scene`` in float64 numpy and return its Frame ("peer-numpy-march").

    :func:`sphere_trace` on the camera rays with threshold
    ``eps * pixel_angle`` (shape "planes", step factor 1, as the GLSL marcher's
    defaults). Normals from ``scenes.de.normal`` at the hit points; ``steps``
    counts DE evaluations per pixel, as the GLSL marcher does.
    """
    _check_scene(scene)
    if isinstance(eps, bool) or not (isinstance(eps, (int, float, np.floating, np.integer))
                                     and eps > 0 and np.isfinite(eps)):
        raise ValueError(f"eps must be a positive number of pixel footprints (e.g. 0.01), got {eps!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer (e.g. 512), got {max_steps!r}")
    cam = scene.camera
    t0 = time.perf_counter()
    eye, directions = _rays(scene)
    count = len(directions)
    setup_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    traced = sphere_trace(eye, directions, scene.n, float(eps) * cam.pixel_angle, int(max_steps))
    t, status, steps = traced["t"], traced["status"], traced["steps"]
    hits = np.nonzero(status == HIT)[0]
    normal = np.zeros((count, 3))
    normal[hits] = _de.normal(eye + t[hits, None] * directions[hits], scene.n)
    render_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    depth = t  # +inf wherever the ray did not hit
    readback_s = time.perf_counter() - t0
    stats = cost({"rays_s": setup_s}, render_s, readback_s, rays=count,
                 de_evals=int(steps.sum()) + len(hits), scene_bytes=4,
                 unresolved=int((status == UNRESOLVED).sum()), max_steps_used=int(steps.max()),
                 settings={"eps": float(eps), "max_steps": int(max_steps), "shape": "planes",
                           "precision": "float64"})
    return _frame("peer-numpy-march", scene, depth, normal, status, steps=steps, stats=stats)


PEERS = {"peer-trimesh": trimesh_trace, "peer-pyrender": pyrender_raster, "peer-numpy-march": numpy_march}
