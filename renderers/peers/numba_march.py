"""peer-numba-march: the numpy marcher's rules compiled by numba, parallel over pixels (float64): what a Python
user writes when the numpy marcher is too slow.
"""
from __future__ import annotations

import math

import numpy as np

from scenes import Scene
from scenes.sierpinski import CIRCUMRADIUS

from ..frame import HIT, MISS, UNRESOLVED, Frame, Timer, cost
from ..march.common import SPHERE_MARGIN
from ..settings import Setting
from . import KeptPeer, numpy_march, render_once, require_package, to_frame

# The numpy marcher's eps and max_steps (march's, without a step cap), and the threads numba runs.
SETTINGS = (*numpy_march.SETTINGS,
            Setting("threads", int, None, "numba's threads over the pixels", low=1, high=256, none=True,
                    default_text="numba's default: all cores", cli=False))

_kernel = None  # the compiled march, once per process (clear_caches drops it)


def check_settings(**settings) -> dict:
    """The settings of :func:`render` and :func:`open`, validated against :data:`SETTINGS`."""
    from ..settings import validate

    return validate(SETTINGS, settings, "peer-numba-march")


def clear_caches() -> None:
    """Forget the compiled kernel: the next frame compiles it again (a case's repeats start cold)."""
    global _kernel
    _kernel = None


def _compile():
    """The numba kernel: ``march(eye, directions, n, threshold, max_steps, radius, t, status, steps, normal)``.

    The same sphere tracer as :func:`renderers.peers.numpy_march.sphere_trace` (its start, stop and hit rules:
    enter at the circumsphere, hit when DE < ``eps * pixel_angle * t``, miss past the sphere's exit,
    UNRESOLVED when the steps run out or a step vanishes in t's rounding) and the same DE
    (``scenes.de.distance``, shape "planes": n folds, then the largest face-plane distance), one ray per
    ``numba.prange`` iteration, in float64. Normals undo the folds at the hit point, as ``scenes.de.normal``
    does.
    """
    numba = require_package("peer-numba-march")
    inv_sqrt3 = 1.0 / math.sqrt(3.0)
    pairs = ((0, 1), (0, 2), (1, 2))

    @numba.njit(cache=False)
    def fold(p, n, flips):
        """Fold and scale ``p`` (3,) in place n times, recording each reflection in ``flips`` (3 n,) if given."""
        for i in range(n):
            for k in range(3):
                a, b = pairs[k]
                flip = p[a] + p[b] < 0.0
                if flips.shape[0]:
                    flips[3 * i + k] = flip
                if flip:
                    pa = p[a]
                    p[a] = -p[b]
                    p[b] = -pa
            for c in range(3):
                p[c] = 2.0 * p[c] - 1.0

    @numba.njit(cache=False)
    def planes(p):
        """The level-0 plane bound's largest face value and its face (the first maximum, as scenes.de)."""
        values = (-p[0] - p[1] - p[2], -p[0] + p[1] + p[2], p[0] - p[1] + p[2], p[0] + p[1] - p[2])
        best, face = values[0], 0
        for k in range(1, 4):
            if values[k] > best:
                best, face = values[k], k
        return best, face

    @numba.njit(cache=False)
    def distance(x, y, z, n, scale, p, none):
        p[0], p[1], p[2] = x, y, z
        fold(p, n, none)
        return (planes(p)[0] - 1.0) * inv_sqrt3 * scale

    @numba.njit(cache=False)
    def normal_at(x, y, z, n, out):
        p = np.array((x, y, z))
        flips = np.zeros(3 * n, dtype=np.bool_)
        fold(p, n, flips)
        face = planes(p)[1]
        m = np.array(((-1.0, -1.0, -1.0), (-1.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, -1.0)))[face] * inv_sqrt3
        for i in range(n - 1, -1, -1):
            for k in range(2, -1, -1):
                if flips[3 * i + k]:
                    a, b = pairs[k]
                    ma = m[a]
                    m[a] = -m[b]
                    m[b] = -ma
        out[0], out[1], out[2] = m[0], m[1], m[2]

    @numba.njit(parallel=True, cache=False)
    def march(eye, directions, n, threshold, max_steps, radius, t_out, status_out, steps_out, normal_out):
        scale = 0.5**n
        ee = eye[0] * eye[0] + eye[1] * eye[1] + eye[2] * eye[2]
        for i in numba.prange(directions.shape[0]):
            dx, dy, dz = directions[i, 0], directions[i, 1], directions[i, 2]
            b = dx * eye[0] + dy * eye[1] + dz * eye[2]
            h = b * b - (ee - radius * radius)
            t_out[i] = np.inf
            status_out[i] = MISS
            steps_out[i] = 0
            if h < 0.0:
                continue
            h = math.sqrt(h)
            t, t_end = max(0.0, -b - h), -b + h
            if t_end < 0.0:
                continue
            status_out[i] = UNRESOLVED
            p = np.empty(3)
            none = np.zeros(0, dtype=np.bool_)
            for _ in range(max_steps):
                d = distance(eye[0] + t * dx, eye[1] + t * dy, eye[2] + t * dz, n, scale, p, none)
                steps_out[i] += 1
                if d < threshold * t:
                    status_out[i] = HIT
                    t_out[i] = t
                    normal_at(eye[0] + t * dx, eye[1] + t * dy, eye[2] + t * dz, n, normal_out[i])
                    break
                t_next = t + d
                if t_next > t_end:
                    status_out[i] = MISS
                    break
                if t_next <= t:  # the step vanished in t's rounding: unresolved
                    break
                t = t_next

    return march


def _compiled():
    global _kernel
    if _kernel is None:
        import warnings

        with warnings.catch_warnings():  # numba finds Open3D's older TBB, says so, and uses another threading layer
            warnings.filterwarnings("ignore", message=".*TBB threading layer.*")
            kernel = _compile()
            _run(kernel, np.zeros(3), np.array([[0.0, 0.0, 1.0]]), 1, 0.1, 1)  # compile for these argument types
        _kernel = kernel
    return _kernel


def _run(kernel, eye, directions, n, threshold, max_steps) -> dict:
    count = len(directions)
    out = {"t": np.empty(count), "status": np.empty(count, dtype=np.uint8), "steps": np.empty(count, dtype=np.int32),
           "normal": np.zeros((count, 3))}
    kernel(eye, directions, int(n), float(threshold), int(max_steps), CIRCUMRADIUS * SPHERE_MARGIN,
           out["t"], out["status"], out["steps"], out["normal"])
    return out


class NumbaMarchRenderer(KeptPeer):
    """The compiled marcher (compiled at the first frame of a process), drawing any camera of level n.

    The kernel is compiled once per process (no on-disk cache: every process pays the compile), at the first
    frame of the first renderer opened: its ``setup_parts["jit_s"]``. A kept renderer holds nothing else: the
    level is an argument of the kernel.
    """

    NAME = "peer-numba-march"

    def build(self, scene: Scene, setup: Timer) -> None:
        with setup("import_s"):
            self.numba = require_package(self.NAME)
        if _kernel is None:
            with setup("jit_s"):
                _compiled()

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        if _kernel is None:  # dropped (clear_caches) since this renderer was built: compiling is setup again
            with setup("jit_s"):
                _compiled()
        s = self.settings
        threads = s["threads"] or self.numba.config.NUMBA_NUM_THREADS
        self.numba.set_num_threads(threads)
        cam = scene.camera
        span = Timer()
        with span("rays_s"):
            eye, directions = np.asarray(cam.eye, dtype=np.float64), cam.directions().reshape(-1, 3)
        with span("march_s"):  # the march and the normals at the hits, in one kernel
            out = _run(_kernel, eye, directions, scene.n, s["eps"] * cam.pixel_angle, s["max_steps"])
        status, steps = out["status"], out["steps"]
        hits = int((status == HIT).sum())
        stats = cost(setup.parts, span.parts, rays=len(directions), de_evals=int(steps.sum()) + hits,
                     scene_bytes=4, unresolved=int((status == UNRESOLVED).sum()), max_steps_used=int(steps.max()),
                     threads=int(threads), threading_layer=self.numba.threading_layer(), precision="float64",
                     numba_version=self.numba.__version__,
                     settings={"eps": float(s["eps"]), "max_steps": int(s["max_steps"]), "shape": "planes",
                               "precision": "float64"})
        return to_frame(self.NAME, scene, out["t"], out["normal"], status, steps=steps, stats=stats)


def open(n: int, effects=None, **settings) -> NumbaMarchRenderer:  # noqa: A001 (renderers.open's per-method hook)
    """A kept ``peer-numba-march`` renderer of level ``n`` (bare scene only)."""
    return NumbaMarchRenderer(n, effects, check_settings(**settings))


def render(scene: Scene, **settings) -> Frame:
    """March ``scene`` with the numba kernel once (compiling it if this process has not) ("peer-numba-march")."""
    return render_once(open, scene, check_settings(**settings))
