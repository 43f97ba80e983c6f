"""Ray marching: the folding distance estimator sphere-traced in a GLSL fragment shader.

Each pixel marches from where its ray enters the object's circumsphere; it is
a hit when the DE drops below ``eps * t`` (``eps`` in pixel footprints, so the
test scales with distance like the pixel does), a miss when it leaves the
sphere (or passes ``max_dist``), and UNRESOLVED when it runs out of steps or
its steps vanish in the rounding of ``t``.

Normals are exact face normals, by undoing the folds at the hit point
(``nSierpinski``): one more DE-sized evaluation per hit, where central
differences would cost six and blur across edges once the tetrahedra are
smaller than the difference step.
"""
from __future__ import annotations


import numpy as np

from scenes import Scene, shade
from scenes.de import SHAPES
from scenes.sierpinski import CIRCUMRADIUS

from . import gl
from .frame import HIT, UNRESOLVED, Frame, Timer, cost

DEFAULTS = {
    # 1% of a pixel footprint: depth within ~1e-4 relative, silhouettes within a
    # hundredth of a pixel, and still ~50x above float32 rounding of the DE at n = 10.
    "eps": 0.01,
    "max_steps": 512,
    "step_factor": 1.0,
    "max_dist": 0.0,  # 0: the exit from the circumsphere
    "shape": "planes",
    "precision": "float32",
}
# Slightly larger than the circumsphere so rounding never starts a ray inside the object.
SPHERE_MARGIN = 1.001
# llvmpipe ends every loop of a shader invocation once all its loops together
# have run this often (gallivm's loop limiter; measured: max_steps above
# 65535 / (n + 2) came back cut short, as false misses). A step runs the fold
# loop n times plus the march loop once (and once more to test its condition).
LOOP_BUDGET = 65535
# Iterations each pass keeps back: the normal's fold loop (n) and slack.
LOOP_RESERVE = 16
MAX_STEPS = 10_000_000  # over all passes; beyond this a ray is better given more eps


def steps_per_pass(n: int) -> int:
    """March steps one pass can take at level ``n`` without reaching llvmpipe's loop budget."""
    return max(1, (LOOP_BUDGET - LOOP_RESERVE - n) // (n + 2))


def check_settings(**settings) -> dict:
    """Defaults filled in, each setting validated with a message that says what to pass."""
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown march settings {sorted(unknown)}: use {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **{k: v for k, v in settings.items() if v is not None}}
    if not (s["eps"] > 0 and np.isfinite(s["eps"])):
        raise ValueError(f"eps must be a positive number of pixel footprints, got {s['eps']}")
    if isinstance(s["max_steps"], bool) or int(s["max_steps"]) != s["max_steps"] or not 1 <= s["max_steps"] <= MAX_STEPS:
        raise ValueError(f"max_steps must be a whole number from 1 to {MAX_STEPS:,}, got {s['max_steps']}")
    if not (s["step_factor"] > 0 and np.isfinite(s["step_factor"])):
        raise ValueError(f"step_factor must be positive (1 is exact sphere tracing), got {s['step_factor']}")
    if not (s["max_dist"] >= 0 and np.isfinite(s["max_dist"])):
        raise ValueError(f"max_dist must be >= 0 (0: the object's bounding sphere), got {s['max_dist']}")
    if s["shape"] not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {s['shape']!r}")
    if s["precision"] not in gl.PRECISIONS:
        raise ValueError(f"precision must be one of {gl.PRECISIONS}, got {s['precision']!r}")
    s["max_steps"] = int(s["max_steps"])
    return s


def _set(program, name, value):
    if name in program:  # the GLSL compiler drops uniforms it does not use
        program[name].value = value


def render(scene: Scene, **settings) -> Frame:
    """Ray march ``scene`` and return its Frame (with per-pixel ``steps``).

    Parameters
    ----------
    scene : Scene
    eps : float
        Hit threshold in pixel footprints (DE < eps * pixel_angle * t).
    max_steps : int
        DE evaluations allowed per ray before the pixel is UNRESOLVED.
    step_factor : float
        Multiplies each step; 1 is plain sphere tracing.
    max_dist : float
        Give up past this distance; 0 means where the ray leaves the circumsphere.
    shape : {"planes", "exact"}
        Final distance to the folded tetrahedron (see ``scenes.de``).
    precision : {"float32", "float64"}
        GLSL ``float`` or ``double`` for the whole march.
    """
    s = check_settings(**settings)
    cam = scene.camera
    setup = Timer()
    passes = -(-s["max_steps"] // steps_per_pass(scene.n))
    pipeline = _pipeline(scene, s, passes, setup)

    span = Timer()
    with span("march_s"):  # ray generation happens in the shader, on this clock too
        final = _march(scene, pipeline, passes)
    with span("readback_s"):
        shape = (cam.height, cam.width, 4)
        hit_tex, normal_tex, _ = final
        hit = np.frombuffer(hit_tex.read(), dtype=np.float32).reshape(shape)[::-1]
        normal = np.frombuffer(normal_tex.read(), dtype=np.float32).reshape(shape)[::-1, :, :3]
    with span("convert_s"):
        status = np.ascontiguousarray(hit[..., 1].astype(np.uint8))
        steps = np.ascontiguousarray(hit[..., 2].astype(np.int32))
        depth = np.ascontiguousarray(hit[..., 0])
        normal = np.ascontiguousarray(normal)
    for obj in (*pipeline["fbos"], *(t for group in pipeline["targets"] for t in group), pipeline["vao"],
                pipeline["program"]):
        obj.release()

    hits = int((status == HIT).sum())
    return Frame(
        method="march",
        color=shade(normal, status),
        depth=depth,
        normal=normal,
        status=status,
        steps=steps,
        stats=cost(
            setup.parts,
            span.parts,
            rays=cam.width * cam.height,
            de_evals=int(steps.sum()) + hits,  # + one normal evaluation per hit
            scene_bytes=4,  # the level n, one int uniform: the folds are code
            unresolved=int((status == UNRESOLVED).sum()),
            max_steps_used=int(steps.max()),
            passes=passes,
            settings=s,
        ),
    )


def _pipeline(scene: Scene, s: dict, passes: int, setup: Timer) -> dict:
    """Program, uniforms and the pass targets, with llvmpipe's JIT forced; each part timed into ``setup``."""
    ctx = gl.context()
    cam = scene.camera
    with setup("compile_s"):
        program = ctx.program(vertex_shader=gl.glsl("fullscreen.vert"),
                              fragment_shader=gl.glsl("march.frag", s["precision"], with_de=True))
    with setup("upload_s"):
        f, r, u = cam.basis()
        uniforms = {
            "u_eye": tuple(cam.eye), "u_forward": tuple(f), "u_right": tuple(r), "u_up": tuple(u),
            "u_tan_half_fov": cam.tan_half_fov, "u_size": cam.size, "u_n": scene.n,
            "u_shape": SHAPES.index(s["shape"]), "u_max_steps": s["max_steps"],
            "u_pass_steps": steps_per_pass(scene.n), "u_eps": s["eps"] * cam.pixel_angle,
            "u_step_factor": s["step_factor"], "u_max_dist": s["max_dist"],
            "u_radius": CIRCUMRADIUS * SPHERE_MARGIN, "u_prev_hit": 0, "u_prev_normal": 1, "u_prev_resume": 2,
        }
        for name, value in uniforms.items():
            _set(program, name, value)
        # Two sets of (hit, normal, resume) targets: each pass reads the other's.
        targets = [[ctx.texture(cam.size, 4, dtype="f4") for _ in range(3)] for _ in range(min(passes, 2))]
        fbos = [ctx.framebuffer(color_attachments=t) for t in targets]
        vao = ctx.vertex_array(program, [])
        ctx.finish()
    fbos[0].use()
    ctx.disable(ctx.DEPTH_TEST)
    _set(program, "u_first", True)
    setup.parts["jit_s"] = gl.first_draw(vao)
    return {"program": program, "targets": targets, "fbos": fbos, "vao": vao}


def _march(scene: Scene, pipeline: dict, passes: int):
    """Draw every pass and wait; returns the (hit, normal, resume) textures of the last."""
    ctx = gl.context()
    program, targets, fbos = pipeline["program"], pipeline["targets"], pipeline["fbos"]
    for k in range(passes):
        _set(program, "u_first", k == 0)
        if k:
            for unit, texture in enumerate(targets[(k - 1) % 2]):
                texture.use(location=unit)
        fbos[k % 2].use()
        ctx.viewport = (0, 0, scene.camera.width, scene.camera.height)
        pipeline["vao"].render(vertices=3)
    ctx.finish()
    return targets[(passes - 1) % 2]


def evaluate_de(points, n: int, shape: str = "planes", precision: str = "float32") -> tuple[np.ndarray, np.ndarray]:
    """Run the GLSL twin of the DE (and its normal) on points, in a compute shader.

    Returns float64 copies of the GLSL results: distances (N,) and normals (N, 3).
    Lets tests, and users checking their own DE, hold the shader against ``scenes.de``.
    """
    s = check_settings(shape=shape, precision=precision)
    dtype = np.float32 if precision == "float32" else np.float64
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3), dtype=dtype)
    ctx = gl.context()
    program = ctx.compute_shader(gl.glsl("de_eval.comp", precision, with_de=True))
    source = ctx.buffer(points.tobytes())
    result = ctx.buffer(reserve=max(1, len(points)) * 4 * points.itemsize)
    source.bind_to_storage_buffer(0)
    result.bind_to_storage_buffer(1)
    program["u_n"] = int(n)
    program["u_shape"] = SHAPES.index(s["shape"])
    program["u_count"] = len(points)
    program.run((len(points) + 63) // 64)
    values = np.frombuffer(result.read(), dtype=dtype).reshape(-1, 4)[: len(points)].astype(np.float64)
    for obj in (source, result, program):
        obj.release()
    return values[:, 0], values[:, 1:]
