"""peer-vtk: VTK's offscreen ``vtkRenderWindow`` (EGL), kept for a level (:class:`VtkRenderer`), in a child
process of its own (:func:`serve`).
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import time

import numpy as np

from scenes import Scene
from scenes.sierpinski import FACE_NORMALS

from ..frame import HIT, MISS, Frame, Timer, cost
from . import KeptPeer, PeerUnavailable, install_hint, render_once, to_frame

SETTINGS = ()
CODE_STEP = 50  # red channel of face k's colour: (k + 1) * CODE_STEP, far apart in 8 bits


def check_settings(**settings) -> dict:
    """``peer-vtk`` takes no settings; anything passed is refused, naming none."""
    from ..settings import validate

    return validate(SETTINGS, settings, "peer-vtk")


class _Pipeline:
    """The child's side: VTK's mesh, mapper, renderer and window for level n.

    The level's mesh becomes a ``vtkPolyData`` once; each frame sets VTK's camera (position, focal point, up,
    vertical view angle and raster's near/far clipping range), renders, and reads back the depth buffer and
    the colour buffer. Single-sampled (``SetMultiSamples(0)``: samples at pixel centres, as ours), lighting
    off, each triangle coloured by the code of its face normal (face k of every tetrahedron shares
    ``FACE_NORMALS[k]``), so one colour readback gives the normal buffer, as our raster's face groups do.
    Depth: VTK's window depth through its clipping range back to view-axis z, then to ray distance (24-bit
    depth, as the window asks for it).
    """

    def __init__(self, n: int):
        from vtkmodules.util import numpy_support

        from ..meshes import gpu_mesh

        self.n = n
        self.np_vtk = numpy_support
        setup = Timer()
        with setup("import_s"):
            import vtk

            self.vtk = vtk
        with setup("mesh_build_s"):
            vertices, faces, _ = gpu_mesh(n)
        with setup("polydata_s"):
            points = vtk.vtkPoints()
            points.SetData(numpy_support.numpy_to_vtk(vertices, deep=True))
            cells = vtk.vtkCellArray()
            offsets = np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64)
            cells.SetData(numpy_support.numpy_to_vtkIdTypeArray(offsets, deep=True),
                          numpy_support.numpy_to_vtkIdTypeArray(faces.astype(np.int64).ravel(), deep=True))
            polydata = vtk.vtkPolyData()
            polydata.SetPoints(points)
            polydata.SetPolys(cells)
            codes = np.zeros((len(faces), 3), dtype=np.uint8)
            codes[:, 0] = (np.arange(len(faces)) % 4 + 1) * CODE_STEP
            colours = numpy_support.numpy_to_vtk(codes, deep=True, array_type=vtk.VTK_UNSIGNED_CHAR)
            polydata.GetCellData().SetScalars(colours)
            mapper = vtk.vtkPolyDataMapper()
            mapper.SetInputData(polydata)
            mapper.SetScalarModeToUseCellData()
            mapper.SetColorModeToDirectScalars()
            actor = vtk.vtkActor()
            actor.SetMapper(mapper)
            actor.GetProperty().LightingOff()
        with setup("window_s"):
            self.renderer = vtk.vtkRenderer()
            self.renderer.AddActor(actor)
            self.renderer.SetBackground(0, 0, 0)
            self.window = vtk.vtkRenderWindow()
            self.window.SetOffScreenRendering(1)
            self.window.SetMultiSamples(0)
            self.window.AddRenderer(self.renderer)
        self.size = None
        self.setup_parts = setup.parts
        self.triangles = len(faces)
        self.scene_bytes = int(vertices.nbytes + faces.nbytes)
        self.window_class = type(self.window).__name__

    def frame(self, scene: Scene) -> dict:
        from ..raster import clip_planes

        cam = scene.camera
        setup = Timer()
        if self.size != cam.size:  # a new image size: the window's buffers again, and a first render
            with setup("first_render_s" if self.size is None else "resize_s"):
                self.window.SetSize(*cam.size)
                self._look(scene, clip_planes(scene))
                self.window.Render()
            self.size = cam.size
        span = Timer()
        with span("draw_s"):
            self._look(scene, clip_planes(scene))
            self.window.Render()
        with span("readback_s"):
            w, h = cam.size
            z, rgb = self.vtk.vtkFloatArray(), self.vtk.vtkUnsignedCharArray()
            self.window.GetZbufferData(0, 0, w - 1, h - 1, z)
            self.window.GetPixelData(0, 0, w - 1, h - 1, 1, rgb, 0)
        with span("convert_s"):  # rows from the top; window depth to view z to ray distance; colour code to normal
            window_z = self.np_vtk.vtk_to_numpy(z).reshape(h, w)[::-1].astype(np.float64)
            code = np.rint(self.np_vtk.vtk_to_numpy(rgb).reshape(h, w, 3)[::-1, :, 0] / CODE_STEP).astype(np.int64)
            near, far = self.renderer.GetActiveCamera().GetClippingRange()
            hit = (window_z < 1.0) & (code >= 1)
            view_z = 2 * near * far / ((far + near) - (2 * window_z - 1) * (far - near))
            depth = np.where(hit, view_z / cam.axis_cosines(), np.inf)
            normal = np.zeros((h, w, 3))
            normal[hit] = FACE_NORMALS[np.clip(code[hit], 1, 4) - 1]
            status = np.where(hit, HIT, MISS)
        return {"depth": depth, "normal": normal, "status": status, "setup_parts": setup.parts,
                "render_parts": span.parts, "near": near, "far": far}

    def _look(self, scene: Scene, planes) -> None:
        cam, camera = scene.camera, self.renderer.GetActiveCamera()
        camera.SetPosition(*cam.eye)
        camera.SetFocalPoint(*cam.target)
        camera.SetViewUp(0.0, 1.0, 0.0)
        camera.SetViewAngle(cam.fov)  # vertical, as ours
        camera.SetClippingRange(*planes)


def serve() -> None:
    """The child: pickled requests on stdin (("build", n), ("frame", scene), None), answers on stdout."""
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # no X attempt first
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything VTK prints goes to stderr, never into the answers
    requests = sys.stdin.buffer
    pipeline = None
    while True:
        try:
            request = pickle.load(requests)
        except EOFError:
            return
        if request is None:
            return
        try:
            if request[0] == "build":
                pipeline = _Pipeline(request[1])
                answer = {"setup_parts": pipeline.setup_parts, "triangles": pipeline.triangles,
                          "scene_bytes": pipeline.scene_bytes, "window": pipeline.window_class}
            else:
                answer = pipeline.frame(request[1])
        except Exception as error:  # noqa: BLE001  handed back to the parent with its first line
            answer = PeerUnavailable(f"VTK failed in its process: {type(error).__name__}: {error}")
        pickle.dump(answer, answers)
        answers.flush()


class VtkRenderer(KeptPeer):
    """A child process holding the level's VTK pipeline; each frame sends the scene and reads the arrays back.

    Why a child process: constructing a ``vtkRenderWindow`` (the EGL one) terminates and re-initialises the
    process's EGL display, which destroys every other EGL context on it (our moderngl context's
    ``eglMakeCurrent`` then fails with EGL_BAD_CONTEXT and raster draws nothing). So VTK runs in a child that
    this renderer starts at its first frame (``setup_parts["child_start_s"]``: the interpreter and ``import
    vtk``) and keeps; the span (``render_s``) is measured in the child, camera to host arrays, and the
    pickling of the arrays back is ``stats["ipc_s"]``, outside the span, inside the call.
    """

    NAME = "peer-vtk"

    def build(self, scene: Scene, setup: Timer) -> None:
        import importlib.util

        if importlib.util.find_spec("vtkmodules") is None:
            raise PeerUnavailable(f"peer-vtk needs vtk: {install_hint(self.NAME)}")
        start = time.perf_counter()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self.child = subprocess.Popen([sys.executable, "-c", "from renderers.peers.vtk_raster import serve; serve()"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        built = self._ask(("build", self.n))
        # The interpreter's start and imports: what the wait took beyond the child's own timed parts.
        setup.parts["child_start_s"] = time.perf_counter() - start - sum(built["setup_parts"].values())
        setup.parts.update(built["setup_parts"])
        self.triangles, self.scene_bytes, self.window = built["triangles"], built["scene_bytes"], built["window"]

    def _ask(self, request):
        try:
            pickle.dump(request, self.child.stdin)
            self.child.stdin.flush()
            answer = pickle.load(self.child.stdout)
        except (BrokenPipeError, EOFError):
            code = self.child.wait(5)
            raise PeerUnavailable(f"VTK's process ended (exit code {code}): see its stderr above") from None
        if isinstance(answer, BaseException):
            raise answer
        return answer

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        start = time.perf_counter()
        out = self._ask(("frame", scene))
        wall = time.perf_counter() - start
        setup.parts.update(out["setup_parts"])
        parts = out["render_parts"]
        stats = cost(setup.parts, parts, triangles=self.triangles, rays=0, scene_bytes=self.scene_bytes,
                     near=out["near"], far=out["far"], multisample=False, window=self.window,
                     ipc_s=max(0.0, wall - sum(parts.values()) - sum(out["setup_parts"].values())),
                     threads=int(os.environ.get("LP_NUM_THREADS") or os.cpu_count()),  # llvmpipe's
                     depth_format="the window's 24-bit depth buffer", vtk_version=_vtk_version(),
                     normal="FACE_NORMALS of each triangle's colour code (lighting off, direct scalars)")
        return to_frame(self.NAME, scene, out["depth"], out["normal"], out["status"], stats=stats)

    def _release(self) -> None:
        child = getattr(self, "child", None)
        if child is not None and child.poll() is None:
            try:
                pickle.dump(None, child.stdin)
                child.stdin.close()
                child.wait(5)
            except (BrokenPipeError, OSError, subprocess.TimeoutExpired):
                child.kill()
                child.wait()


def _vtk_version() -> str | None:
    from importlib import metadata

    try:
        return metadata.version("vtk")
    except metadata.PackageNotFoundError:
        return None


def open(n: int, effects=None, **settings) -> VtkRenderer:  # noqa: A001 (renderers.open's per-method hook)
    """A kept ``peer-vtk`` renderer of level ``n`` (bare scene only); its VTK runs in a child process."""
    return VtkRenderer(n, effects, check_settings(**settings))


def render(scene: Scene, **settings) -> Frame:
    """Rasterise ``scene`` with VTK once (its child process and setup included) and return its Frame ("peer-vtk")."""
    return render_once(open, scene, check_settings(**settings))
