"""Ray marching: the folding distance estimator sphere-traced in a GLSL compute shader.

Each pixel marches from where its ray enters the level-0 tetrahedron (its
faces pushed out by twice the largest hit threshold; ``bound="sphere"``: the
circumsphere); it is a hit when the DE drops below ``eps * t`` (``eps`` in
pixel footprints, so the test scales with distance like the pixel does), a
miss when it leaves the bound (or passes ``max_dist``), and UNRESOLVED when it
runs out of steps or its steps vanish in the rounding of ``t``. Rays that miss
the bound take no step at all.

What makes it fast on llvmpipe (issue 9; measured against the plain GLSL
tracer ``peer-glsl-march`` by ``renderers.peers.march_speed_probe``):

* the tetrahedron bound: most rays that enter the circumsphere miss the
  tetrahedron, and the rest start at its face, where the object begins;
* the level, shape and packet size are compiled in (the fold loop has a fixed
  trip count, which the compiler unrolls);
* packets: an invocation marches ``packet`` neighbouring rays at once. llvmpipe
  runs one SIMD vector of invocations at a time and each fold waits for the
  one before, so independent rays keep the CPU busy; ray setup and normals
  are computed for the whole packet at once too;
* over-relaxed steps (``relax``, Keinert et al. 2014) with the fallback that
  keeps them safe;
* results written as planes of one buffer, which become the Frame's arrays
  without conversion.

Normals are exact face normals, by undoing the folds at the hit point
(``nSierpinski``): one more DE-sized evaluation per hit, where central
differences would cost six and blur across edges once the tetrahedra are
smaller than the difference step.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene, shade
from scenes.de import SHAPES, tetrahedron_centres
from scenes.sierpinski import CIRCUMRADIUS, EDGE_LENGTH, check_level

from . import gl
from .frame import HIT, UNRESOLVED, Frame, Timer, cost

DEFAULTS = {
    # 1% of a pixel footprint: depth within ~1e-4 relative, silhouettes within a
    # hundredth of a pixel, and still ~50x above float32 rounding of the DE at n = 10.
    "eps": 0.01,
    "max_steps": 512,
    "step_factor": 1.0,
    "max_dist": 0.0,  # 0: the exit from the bound
    "shape": "planes",
    "precision": "float32",
    "bound": "tetra",
    "relax": 1.2,
    "ao_method": "steps",  # the lit scene's ambient occlusion (AO_METHODS)
    "packet": 4,
    "stepping": "sphere",
    "fixed_step": 0.0,  # world units; set only with stepping="fixed"
    "de": "fold",
}
# How march draws each effect (see renderers.registry.EFFECT_KINDS).
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading at the hit: no extra steps"),
    "lights": ("extra rays", "one more shadow march per hit per light (with shadows)"),
    "shadows": ("extra rays", "a shadow march per hit per light, toward the light"),
    "soft-shadows": ("native", "the same one shadow march, keeping its closest approach min(k h / t)"),
    "ao": ("native", "from the primary march's step count (ao_method='steps'); 'five-sample' adds five DE "
                     "evaluations along the normal"),
    "glow": ("native", "the smallest DE a missing ray met on its way"),
    "orbit-trap": ("native", "colour from the folded point at the hit"),
    "reflections": ("extra rays", "one mirror march per tetrahedron hit per bounce"),
    "repeat": ("native", "the DE moves each point into its own tile (a clamped modulo), capped by the gap to "
                         "the neighbouring tiles, whatever the number of copies"),
}
BOUNDS = ("sphere", "tetra")
# The lit scene's ambient occlusion: from the primary steps, or five DE samples along the normal.
AO_METHODS = ("steps", "five-sample")
# How a step's length is chosen: the DE (sphere tracing) or a fixed length
# (the seeds' "step-amount" march, set against sphere tracing).
STEPPINGS = ("sphere", "fixed")
# The DE marched: the n folds, or the minimum of the 4**n tetrahedra's plane
# bounds (seed 000's "minimum of a million distance estimators"; equal values).
DES = ("fold", "min-of-n")
PACKETS = (1, 2, 4)
# Rays of a packet side by side and stacked (march.frag's PACKET_SHAPE).
PACKET_SHAPE = {1: (1, 1), 2: (1, 2), 4: (2, 2)}
# Packets per work group of MODE_FIRST, across and down (march.frag's packetBase).
GROUP_SHAPE = (8, 8)
LANES_PER_GROUP = 64  # march.frag's local_size_x
ENTRY_FLOATS = 12  # march.frag's ENTRY: one listed ray's state
_VECTOR_TYPES = {"float32": "vec", "float64": "dvec"}
_MODES = {"first": 0, "list": 1}
# Slightly larger than the circumsphere so rounding never starts a ray inside the object.
SPHERE_MARGIN = 1.001
# llvmpipe ends every loop of a shader invocation once all its loops together
# have run this often (gallivm's loop limiter; measured: max_steps above
# 65535 / (n + 2) came back cut short, as false misses). A loop counts its
# trips plus one (the test that ends it), unless the compiler unrolled it, so
# a step costs at most n + 2: the fold loop's n + 1 and the march loop's one
# (the exact shape adds its per-ray loops).
LOOP_BUDGET = 65535
# Iterations each stage keeps back: loading and storing a packet's rays (a few
# small loops per ray) and slack.
LOOP_RESERVE = 64
MAX_STEPS = 10_000_000  # over all passes; beyond this a ray is better given more eps
# The longest stretch a ray can march: a diameter of the (marginal) circumsphere,
# which holds either bound.
LONGEST_MARCH = 2.0 * CIRCUMRADIUS * SPHERE_MARGIN


def steps_per_pass(n: int, shape: str = "planes", packet: int = 4) -> int:
    """March steps one stage can take at level ``n`` without reaching llvmpipe's loop budget."""
    per_step = n + 2 + (6 * packet + 1 if shape == "exact" else 0)
    return max(1, (LOOP_BUDGET - LOOP_RESERVE - (n + 1)) // per_step)  # n + 1: the normals' fold loop


def min_of_n_steps_per_pass(n: int) -> int:
    """March steps one stage can take with ``de="min-of-n"`` at level ``n``; 0 where not even one fits.

    Its DE is one loop over the 4**n tetrahedra (4**n + 1 trips, whatever the
    packet: its rays share each trip), the march loop adds one a step, and the
    hits' normals take one more pass over the tetrahedra.
    """
    tetrahedra = 4 ** check_level(n)
    return max(0, (LOOP_BUDGET - LOOP_RESERVE - (tetrahedra + 1)) // (tetrahedra + 2))


def min_of_n_max_level() -> int:
    """The highest level at which one ``de="min-of-n"`` step fits llvmpipe's loop budget."""
    n = 0
    while min_of_n_steps_per_pass(n + 1) >= 1:
        n += 1
    return n


def fixed_max_steps(fixed_step: float) -> int:
    """Steps a fixed-step ray needs to cross the longest stretch it can march (the default max_steps)."""
    return int(np.ceil(LONGEST_MARCH / fixed_step)) + 1


def stage_caps(n: int, s: dict) -> list[int]:
    """Steps of each stage, in order, summing to ``max_steps``: as many as the loop budget allows."""
    if s["de"] == "min-of-n":
        longest = min_of_n_steps_per_pass(n)
        if longest < 1:
            raise ValueError(_min_of_n_too_deep(n))
    else:
        longest = steps_per_pass(n, s["shape"], s["packet"])
    full, rest = divmod(s["max_steps"], longest)
    return [longest] * full + [rest] * (rest > 0)


def _min_of_n_too_deep(n: int) -> str:
    return (f"de='min-of-n' at n={n} loops over {4 ** n:,} tetrahedra per DE call, so not one march step fits "
            f"llvmpipe's loop budget of {LOOP_BUDGET:,} iterations per shader invocation: use n <= "
            f"{min_of_n_max_level()} or de='fold' (the same distance in n folds)")


def check_scene(scene: Scene, **settings) -> None:
    """Refuse settings this scene rules out, before any work: a min-of-N DE too deep for one step,
    or a variant on the lit scene (``renderers.march_lit`` sphere-traces the fold only)."""
    s = check_settings(**settings)
    variants = {k: s[k] for k in ("stepping", "de") if s[k] != DEFAULTS[k]}
    if variants and getattr(scene, "effects", None) is not None:
        raise ValueError(f"{', '.join(f'{k}={v!r}' for k, v in variants.items())} draws the bare scene only "
                         "(the lit scene's marcher sphere-traces the fold): drop the effects or these settings")
    if s["de"] == "min-of-n" and min_of_n_steps_per_pass(scene.n) < 1:
        raise ValueError(_min_of_n_too_deep(scene.n))
    if getattr(scene, "effects", None) is not None:
        from . import march_lit

        march_lit.check_scene(scene, **s)  # its loop budget, before anything is compiled


def _check_variants(s: dict, given: dict) -> None:
    """Validate stepping, fixed_step and de, and fill in a fixed march's max_steps (in place)."""
    if s["stepping"] not in STEPPINGS:
        raise ValueError(f"stepping must be one of {STEPPINGS} (step by the DE, or by fixed_step), got {s['stepping']!r}")
    if isinstance(s["fixed_step"], bool) or not isinstance(s["fixed_step"], (int, float)) or not np.isfinite(s["fixed_step"]):
        raise ValueError(f"fixed_step must be a number of world units, got {s['fixed_step']!r}")
    if s["stepping"] == "fixed":
        if not s["fixed_step"] > 0:
            raise ValueError(f"stepping='fixed' needs fixed_step > 0, the step length in world units "
                             f"(the object is {EDGE_LENGTH:.2f} across; e.g. fixed_step=0.01), got {s['fixed_step']!r}")
        if s["step_factor"] != 1:
            raise ValueError(f"step_factor scales the DE's step; with stepping='fixed' pass step_factor=1 and "
                             f"scale fixed_step instead, got step_factor={s['step_factor']}")
        if given.get("max_steps") is None:  # enough to cross the bound, so no ray runs out of steps
            s["max_steps"] = fixed_max_steps(s["fixed_step"])
            if s["max_steps"] > MAX_STEPS:
                raise ValueError(f"fixed_step={s['fixed_step']} takes {s['max_steps']:,} steps to cross the "
                                 f"object, more than {MAX_STEPS:,}: pass fixed_step >= {LONGEST_MARCH / MAX_STEPS:.2g}")
    elif s["fixed_step"] != 0:
        raise ValueError(f"fixed_step applies to stepping='fixed' only: pass stepping='fixed' or leave "
                         f"fixed_step out, got fixed_step={s['fixed_step']}")
    if s["de"] not in DES:
        raise ValueError(f"de must be one of {DES} (the n folds, or the minimum over the 4**n tetrahedra), got {s['de']!r}")
    if s["de"] == "min-of-n" and s["shape"] != "planes":
        raise ValueError(f"de='min-of-n' takes each tetrahedron's plane bound: pass shape='planes', got {s['shape']!r}")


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
        raise ValueError(f"max_dist must be >= 0 (0: the object's bound), got {s['max_dist']}")
    if s["shape"] not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {s['shape']!r}")
    if s["precision"] not in gl.PRECISIONS:
        raise ValueError(f"precision must be one of {gl.PRECISIONS}, got {s['precision']!r}")
    if s["bound"] not in BOUNDS:
        raise ValueError(f"bound must be one of {BOUNDS} (what rays start and stop at), got {s['bound']!r}")
    if isinstance(s["relax"], bool) or not (isinstance(s["relax"], (int, float)) and 1 <= s["relax"] < 2):
        raise ValueError(f"relax must be from 1 (plain steps) to below 2 (over-relaxation factor), got {s['relax']!r}")
    if isinstance(s["packet"], bool) or s["packet"] not in PACKETS:
        raise ValueError(f"packet must be one of {PACKETS} (rays one invocation marches at once), got {s['packet']!r}")
    if s["ao_method"] not in AO_METHODS:
        raise ValueError(f"ao_method must be one of {AO_METHODS} (ambient occlusion from the primary march's steps, "
                         f"or five DE samples along the normal), got {s['ao_method']!r}")
    _check_variants(s, settings)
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
        Multiplies each step; 1 is plain sphere tracing (only then is ``relax`` applied).
    max_dist : float
        Give up past this distance; 0 means where the ray leaves the bound.
    shape : {"planes", "exact"}
        Final distance to the folded tetrahedron (see ``scenes.de``).
    precision : {"float32", "float64"}
        GLSL ``float`` or ``double`` for the whole march.
    bound : {"tetra", "sphere"}
        Where rays start and stop: the level-0 tetrahedron or its circumsphere.
    relax : float
        Over-relaxation factor in [1, 2): steps of ``relax`` times the DE, checked.
    packet : {1, 2, 4}
        Neighbouring rays one shader invocation marches at once (the same frame).
    ao_method : {"steps", "five-sample"}
        The lit scene's ambient occlusion (``scene.effects.ao``): from the
        primary march's steps, or five DE samples along the normal. A scene
        with effects is marched by ``renderers.march_lit``.
    stepping : {"sphere", "fixed"}
        "sphere": each step is the DE (sphere tracing). "fixed": each step is
        ``fixed_step``, the DE only testing each sample for a hit (below the
        hit threshold, or inside); the hit is that sample, unrefined, as the
        seeds' fixed march has it (depth up to a step deep, thin parts stepped
        over). ``relax`` does not apply to it.
    fixed_step : float
        World units a fixed step (stepping="fixed" only). There ``max_steps``
        defaults to the steps that cross the bound (:func:`fixed_max_steps`).
    de : {"fold", "min-of-n"}
        "fold": the n folds. "min-of-n": the minimum of the 4**n level-n
        tetrahedra's plane bounds (equal values, 4**n times the work a call;
        up to :func:`min_of_n_max_level`, where one step still fits
        llvmpipe's loop budget), normals from the nearest tetrahedron.
    """
    s = check_settings(**settings)
    check_scene(scene, **s)
    if scene.effects is not None:  # the lit scene has its own marcher; the bare one stays as it is
        from . import march_lit

        return march_lit.render(scene, s)
    cam = scene.camera
    caps = stage_caps(scene.n, s)
    setup = Timer()
    pipeline = _pipeline(scene, s, len(caps), setup)

    span = Timer()
    with span("march_s"):  # ray generation and normals happen in the shader, on this clock too
        listed = _march(pipeline, caps)
    with span("readback_s"):
        count = cam.width * cam.height
        # depth, status, steps, normal (xyz): the Frame's arrays. Not zero-filled
        # first (bytearray would be): the copy is the first touch of its pages.
        planes = np.empty(6 * count, dtype=np.float32)
        pipeline["result"].read_into(planes, size=planes.nbytes)
    with span("convert_s"):
        shape = (cam.height, cam.width)
        depth = planes[:count].reshape(shape)
        status = planes[count:2 * count].astype(np.uint8).reshape(shape)
        steps = planes[2 * count:3 * count].view(np.int32).reshape(shape)
        normal = planes[3 * count:].reshape(shape + (3,))
    for obj in pipeline["release"]:
        obj.release()
    return _frame(scene, s, setup, span, depth, normal, status, steps, caps, listed)


def _frame(scene, s, setup, span, depth, normal, status, steps, caps, listed) -> Frame:
    hits = int((status == HIT).sum())
    stats = cost(
        setup.parts, span.parts, rays=scene.camera.width * scene.camera.height,
        # Every DE evaluation is a full one (all n folds, or all 4**n tetrahedra),
        # failed relaxed steps included, + one normal evaluation per hit.
        de_evals=int(steps.sum()) + hits, de_evals_kind="full" if s["de"] == "fold" else "min-of-n",
        # The fold's scene is the level n (the folds are code); min-of-N's its buffer of centres.
        scene_bytes=4 if s["de"] == "fold" else 16 * 4 ** scene.n,
        unresolved=int((status == UNRESOLVED).sum()), max_steps_used=int(steps.max()),
        # Passes: the stages llvmpipe's loop budget splits a march into; stage_rays:
        # how many rays each stage after the first resumed (none left: no more stages).
        passes=len(caps), stages=1 + len(listed), stage_rays=listed, settings=s,
    )
    return Frame(method="march", color=shade(normal, status), depth=depth, normal=normal, status=status,
                 steps=steps, stats=stats)


def shader_source(n: int, s: dict, mode: str) -> str:
    """The marcher's GLSL: the DE and ``march.frag`` in ``mode`` with level, shape and packet compiled in."""
    return program_description(n, s, mode).sources()["compute_shader"]


def program_description(n: int, s: dict, mode: str) -> gl.ProgramDescription:
    """``march.frag`` in ``mode`` with level, shape, packet and the variants compiled in (it includes the DE)."""
    packet = s["packet"]
    width = "" if packet == 1 else str(packet)
    types = {"realP": f"{_VECTOR_TYPES[s['precision']]}{width}" if packet > 1 else "real",
             "boolP": f"bvec{width}" if packet > 1 else "bool", "intP": f"ivec{width}" if packet > 1 else "int"}
    packet_w, packet_h = PACKET_SHAPE[packet]
    defines = {"MODE": _MODES[mode], "PACKET": packet, "N_LEVEL": n, "SHAPE": SHAPES.index(s["shape"]),
               "BOUND_TETRA": int(s["bound"] == "tetra"), "PACKET_W": packet_w, "PACKET_H": packet_h, **types,
               **_variant_defines(n, s)}
    return gl.ProgramDescription(compute_shader="march.frag", precision=s["precision"], defines=defines)


def _variant_defines(n: int, s: dict) -> dict:
    """The stepping and DE variants' switches (both 0: the default sphere tracer of the fold)."""
    return {"STEPPING_FIXED": int(s["stepping"] == "fixed"), "DE_MIN_OF_N": int(s["de"] == "min-of-n"),
            "N_TETRAHEDRA": 4 ** n}


def _centres_buffer(ctx, n: int):
    """The level-n tetrahedra's centres as std430 vec4s (min_of_n.glsl's Tetrahedra buffer)."""
    centres = np.zeros((4 ** n, 4), dtype=np.float32)
    centres[:, :3] = tetrahedron_centres(n)  # dyadic: exact in float32 up to level 22
    return ctx.buffer(centres.tobytes())


def _pipeline(scene: Scene, s: dict, stages: int, setup: Timer) -> dict:
    """Programs, uniforms and buffers, with llvmpipe's JIT forced; each part timed into ``setup``."""
    ctx = gl.context()
    cam = scene.camera
    with setup("compile_s"):
        programs = {mode: gl.program(program_description(scene.n, s, mode)) for mode in _MODES}
    with setup("upload_s"):
        f, r, u = cam.basis()
        uniforms = {
            "u_eye": tuple(cam.eye), "u_forward": tuple(f), "u_right": tuple(r), "u_up": tuple(u),
            "u_tan_half_fov": cam.tan_half_fov, "u_size": cam.size, "u_max_steps": s["max_steps"],
            "u_eps": s["eps"] * cam.pixel_angle, "u_step_factor": s["step_factor"], "u_max_dist": s["max_dist"],
            # A step factor other than 1 is the user's own stepping: taken as it is, never relaxed.
            "u_relax": s["relax"] if s["step_factor"] == 1 else 1.0,
            "u_radius": CIRCUMRADIUS * SPHERE_MARGIN, "u_fixed_step": s["fixed_step"],
        }
        for program in programs.values():
            for name, value in uniforms.items():
                _set(program, name, value)
        count = cam.width * cam.height
        # Lists hold the rays a stage leaves marching: any ray, where a later
        # stage follows; else those of the JIT run's one work group.
        entries = count if stages > 1 else LANES_PER_GROUP * s["packet"]
        buffers = {"result": ctx.buffer(reserve=6 * count * 4),  # planes: depth, status, steps, normal (3)
                   "lists": [ctx.buffer(reserve=entries * ENTRY_FLOATS * 4) for _ in range(2)],
                   "count": ctx.buffer(reserve=4)}
        if s["de"] == "min-of-n":
            buffers["centres"] = _centres_buffer(ctx, scene.n)
        ctx.finish()
    pipeline = {**programs, **buffers, "size": cam.size, "packet": s["packet"],
                "release": [buffers["result"], *buffers["lists"], buffers["count"], *programs.values(),
                            *([buffers["centres"]] if "centres" in buffers else [])]}
    setup.parts["jit_s"] = _first_run(pipeline)
    return pipeline


def _groups(pipeline: dict, mode: str, listed: int = 0) -> tuple[int, int]:
    """Work groups that cover the image (or the ``listed`` rays) for ``mode`` (march.frag's lane layouts)."""
    width, height = pipeline["size"]
    if mode == "list":
        return max(1, -(-listed // (pipeline["packet"] * LANES_PER_GROUP))), 1
    packet_w, packet_h = PACKET_SHAPE[pipeline["packet"]]
    packets = (-(-width // packet_w), -(-height // packet_h))
    return -(-packets[0] // GROUP_SHAPE[0]), -(-packets[1] // GROUP_SHAPE[1])


def _stage(pipeline: dict, mode: str, cap: int, listed: int, k: int, groups=None) -> int:
    """Run stage ``k`` of ``cap`` steps: "first" on the whole image, "list" on the ``listed``
    rays of list k % 2, listing those left marching in the other; returns how many it listed."""
    counter = pipeline["count"]
    counter.write(bytes(4))
    pipeline["result"].bind_to_storage_buffer(0)
    pipeline["lists"][k % 2].bind_to_storage_buffer(1)
    pipeline["lists"][(k + 1) % 2].bind_to_storage_buffer(2)
    counter.bind_to_storage_buffer(3)
    if "centres" in pipeline:
        pipeline["centres"].bind_to_storage_buffer(4)
    _set(pipeline[mode], "u_cap", cap)
    _set(pipeline[mode], "u_count", listed)
    pipeline[mode].run(*(groups or _groups(pipeline, mode, listed)))
    gl.context().memory_barrier()
    return int(np.frombuffer(counter.read(), dtype=np.uint32)[0])


def _first_run(pipeline: dict) -> float:
    """Run each program on one work group and wait: llvmpipe compiles at first use, so
    ``render_s`` times only the marching. The real run overwrites what these wrote."""
    import time

    start = time.perf_counter()
    _stage(pipeline, "first", 1, 0, 0, groups=(1, 1))
    _stage(pipeline, "list", 1, 0, 1, groups=(1, 1))
    gl.context().finish()
    return time.perf_counter() - start


def _march(pipeline: dict, caps: list[int]) -> list[int]:
    """Every stage, each on the rays the last one left marching; waits for all.

    Returns how many rays each stage after the first resumed.
    """
    listed, counts = 0, []
    for k, cap in enumerate(caps):
        if k and not listed:
            break
        if k:
            counts.append(listed)
        listed = _stage(pipeline, "list" if k else "first", cap, listed, k)
    gl.context().finish()
    return counts


def evaluate_de(points, n: int, shape: str = "planes", precision: str = "float32") -> tuple[np.ndarray, np.ndarray]:
    """Run the GLSL twin of the DE (and its normal) on points, in a compute shader.

    Returns float64 copies of the GLSL results: distances (N,) and normals (N, 3).
    Lets tests, and users checking their own DE, hold the shader against ``scenes.de``.
    """
    s = check_settings(shape=shape, precision=precision)
    dtype = np.float32 if precision == "float32" else np.float64
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3), dtype=dtype)
    ctx = gl.context()
    program = gl.program(gl.ProgramDescription(compute_shader="de_eval.comp", precision=precision))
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


def evaluate_min_of_n(points, n: int, precision: str = "float32") -> tuple[np.ndarray, np.ndarray]:
    """Run the GLSL min-of-N DE (``scenes/glsl/min_of_n.glsl``) and its normal on points.

    Returns float64 copies of the GLSL results: distances (N,) and normals (N, 3),
    to hold against ``scenes.de.nearest_tetrahedron``. Refuses ``n`` past
    :func:`min_of_n_max_level`, as the marcher does.
    """
    s = check_settings(precision=precision, de="min-of-n")
    if min_of_n_steps_per_pass(n) < 1:
        raise ValueError(_min_of_n_too_deep(n))
    dtype = np.float32 if precision == "float32" else np.float64
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3), dtype=dtype)
    ctx = gl.context()
    # One point per invocation: the packet functions with packets of one.
    defines = {"PACKET": 1, "realP": "real", "boolP": "bool", "intP": "int", "N_LEVEL": n, "N_TETRAHEDRA": 4 ** n}
    program = gl.program(gl.ProgramDescription(compute_shader="min_of_n_eval.comp", precision=s["precision"],
                                               defines=defines))
    buffers = [ctx.buffer(points.tobytes()), ctx.buffer(reserve=max(1, len(points)) * 4 * points.itemsize),
               _centres_buffer(ctx, n)]
    for binding, buffer in zip((0, 1, 4), buffers):
        buffer.bind_to_storage_buffer(binding)
    program["u_count"] = len(points)
    program.run((len(points) + 63) // 64)
    values = np.frombuffer(buffers[1].read(), dtype=dtype).reshape(-1, 4)[: len(points)].astype(np.float64)
    for obj in (*buffers, program):
        obj.release()
    return values[:, 0], values[:, 1:]
