"""peer-glsl-march: the plain, textbook GLSL sphere tracer of the same DE, what a user would write first and what
``renderers.march`` is measured against. It runs in one pass, so ``max_steps`` must keep a ray's loops under
llvmpipe's budget (``renderers.march.budget.LOOP_BUDGET``); :func:`check_scene` refuses more.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from scenes import Scene
from scenes.sierpinski import CIRCUMRADIUS

from .. import gl
from ..frame import HIT, UNRESOLVED, Frame, Timer, cost
from ..march.budget import LOOP_BUDGET
from ..march.common import SETTINGS as MARCH_SETTINGS
from ..march.common import SPHERE_MARGIN, set_uniforms
from ..settings import find, validate
from . import require_scene, to_frame

# Central-difference step in hit thresholds (eps footprints): small enough to
# stay on one face of a level-10 leaf (1/3 pixel here), large enough that the
# six float32 DE samples differ by far more than their rounding.
NORMAL_STEP = 10.0


# march's eps and max_steps, meaning the same here; one pass, so max_steps stays under the loop budget.
SETTINGS = (find(MARCH_SETTINGS, "eps"), replace(find(MARCH_SETTINGS, "max_steps"), high=LOOP_BUDGET - 1))


def check_settings(**settings) -> dict:
    """The settings of :func:`render`, validated against :data:`SETTINGS`."""
    return validate(SETTINGS, settings, "peer-glsl-march")


def loop_iterations(n: int, max_steps: int) -> int:
    """Loop iterations one invocation may run: each step folds ``n`` times (+2 for
    the march loop and its test), the normal six DE samples more."""
    return max_steps * (n + 2) + 6 * n + 1


def check_scene(scene: Scene, **settings) -> None:
    """Refuse a ``max_steps`` whose single pass would reach llvmpipe's loop budget at this level."""
    if loop_iterations(scene.n, check_settings(**settings)["max_steps"]) >= LOOP_BUDGET:
        most = (LOOP_BUDGET - 1 - 6 * scene.n - 1) // (scene.n + 2)
        raise ValueError(f"peer-glsl-march marches in one pass: at n = {scene.n} max_steps may be at most {most} "
                         f"(llvmpipe cuts loops after {LOOP_BUDGET} iterations); use method 'march' for more")


def render(scene: Scene, **settings) -> Frame:
    """Sphere trace ``scene`` with the textbook GLSL marcher and return its Frame ("peer-glsl-march").

    ``render_s`` spans what ``renderers.march``'s does: the draw (rays are
    made in the shader), the readback and the conversion to host arrays.

    A full-screen fragment shader (``renderers/glsl/plain_march.frag``) marches ``sdSierpinski`` (shape
    "planes") from the eye at t = 0, in one fixed loop of ``max_steps``, with the same hit rule (DE < ``eps *
    pixel_angle * t``) and the same ``eps`` default as ours. A ray is a miss once ``t`` passes ``|eye| +
    sqrt(3)`` (no surface lies farther), UNRESOLVED when its steps run out. Normals are central differences of
    six DE samples, ``NORMAL_STEP`` hit thresholds apart. The level is a uniform, as a user would pass it
    (ours compiles it in, one of the techniques measured against this peer).
    """
    require_scene(scene)
    s = check_settings(**settings)
    check_scene(scene, **s)
    cam = scene.camera
    setup = Timer()
    with _Pipeline(scene, s, setup) as pipeline:
        span = Timer()
        with span("march_s"):
            pipeline.fbo.use()
            gl.context().viewport = (0, 0, cam.width, cam.height)
            pipeline.vao.render(vertices=3)
            gl.context().finish()
        with span("readback_s"):
            shape = (cam.height, cam.width, 4)
            hit = np.frombuffer(pipeline.targets[0].read(), dtype=np.float32).reshape(shape)[::-1]
            normal = np.frombuffer(pipeline.targets[1].read(), dtype=np.float32).reshape(shape)[::-1, :, :3]
    with span("convert_s"):  # contiguous here, so to_frame's copies are no-ops off the clock
        status = hit[..., 1].astype(np.uint8)
        steps = hit[..., 2].astype(np.int32)
        depth = np.ascontiguousarray(hit[..., 0])
        normal = np.ascontiguousarray(normal)

    hits = int((status == HIT).sum())
    stats = cost(setup.parts, span.parts, rays=cam.width * cam.height,
                 de_evals=int(steps.sum()) + 6 * hits,  # + six full DE samples per hit normal
                 scene_bytes=4, unresolved=int((status == UNRESOLVED).sum()),
                 max_steps_used=int(steps.max()), passes=1, start="eye",
                 settings={**s, "shape": "planes", "precision": "float32"})
    return to_frame("peer-glsl-march", scene, depth, normal, status, steps=steps, stats=stats)


class _Pipeline(gl.Pipeline):
    """Program, uniforms, targets and the first (JIT-forcing) draw, each timed into ``setup``."""

    def build(self, scene: Scene, s: dict, setup: Timer) -> None:
        ctx = gl.context()
        cam = scene.camera
        with setup("compile_s"):
            program = self.own(gl.program(gl.ProgramDescription(vertex_shader="fullscreen.vert",
                                                                 fragment_shader="plain_march.frag")))
        with setup("upload_s"):
            f, r, u = cam.basis()
            threshold = s["eps"] * cam.pixel_angle
            far = float(np.linalg.norm(cam.eye)) + CIRCUMRADIUS * SPHERE_MARGIN
            set_uniforms(program, {"u_eye": tuple(cam.eye), "u_forward": tuple(f), "u_right": tuple(r),
                                   "u_up": tuple(u), "u_tan_half_fov": cam.tan_half_fov, "u_size": cam.size,
                                   "u_n": scene.n, "u_max_steps": s["max_steps"], "u_eps": threshold, "u_far": far,
                                   "u_normal_h": NORMAL_STEP * threshold})
            self.targets = [self.own(ctx.texture(cam.size, 4, dtype="f4")) for _ in range(2)]
            self.fbo = self.own(ctx.framebuffer(color_attachments=self.targets))
            self.vao = self.own(ctx.vertex_array(program, []))
            ctx.finish()
        self.fbo.use()
        ctx.disable(ctx.DEPTH_TEST)
        setup.parts["jit_s"] = gl.first_draw(self.vao)
