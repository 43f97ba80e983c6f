"""Ray marching of the bare scene: the folding distance estimator sphere-traced in a GLSL compute shader
(``renderers/glsl/march.frag``), staged, packeted and bounded, and kept (:class:`Kept`, ``renderers.open``):
its programs for the level, its buffers for the image size; a new camera only sets uniforms. What makes it
fast, each technique with what removing it costs: ``renderers/MARCH_SPEED.md``.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene
from scenes.scene import BACKGROUND
from scenes.scene import glsl_defines as shade_defines
from scenes.de import SHAPES, tetrahedron_centres
from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS

from .. import gl
from ..frame import HIT, MISS, UNRESOLVED, Frame, Timer, cost
from .budget import min_of_n_steps_per_pass, min_of_n_too_deep, steps_per_pass
from .common import SPHERE_MARGIN, camera_uniforms, set_uniforms

# Rays of a packet side by side and stacked (march.frag's PACKET_SHAPE).
PACKET_SHAPE = {1: (1, 1), 2: (1, 2), 4: (2, 2)}
# Packets per work group of MODE_FIRST, across and down (march.frag's packetBase).
GROUP_SHAPE = (8, 8)
LANES_PER_GROUP = 64  # march.frag's local_size_x
# llvmpipe runs a compute shader's invocations 8 to a 256-bit vector, consecutive in
# gl_LocalInvocationIndex; packetBase makes each vector this block of packets, across and
# down, so a vector's rays are one block of the image and march as long as its slowest.
LANE_PACKETS = (4, 2)


def lane_block(packet: int) -> tuple[int, int]:
    """Pixels (across, down) one SIMD vector of the first stage marches in lock step with ``packet`` rays a lane."""
    packet_w, packet_h = PACKET_SHAPE[packet]
    return LANE_PACKETS[0] * packet_w, LANE_PACKETS[1] * packet_h
ENTRY_FLOATS = 12  # march.frag's ENTRY: one listed ray's state
_VECTOR_TYPES = {"float32": "vec", "float64": "dvec"}
_MODES = {"first": 0, "list": 1}


def stage_caps(n: int, s: dict) -> list[int]:
    """Steps of each stage, in order, summing to ``max_steps``: a first of ``first_stage`` (0: as many as
    the loop budget allows), then as many as the loop budget allows."""
    if s["de"] == "min-of-n":
        longest = min_of_n_steps_per_pass(n)
        if longest < 1:
            raise ValueError(min_of_n_too_deep(n))
    else:
        longest = steps_per_pass(n, s["shape"], s["packet"])
    # A fixed march's rays all take many steps: listing them early would only add the list's cost.
    first = longest if s["stepping"] == "fixed" else min(s["first_stage"] or longest, longest)
    first = min(first, s["max_steps"])
    full, rest = divmod(s["max_steps"] - first, longest)
    return [first] + [longest] * full + [rest] * (rest > 0)


def open(n: int, s: dict) -> "Kept":  # noqa: A001 (the package's open, as renderers.open)
    """The bare scene's marcher kept for level ``n`` with march's checked settings ``s`` (see :class:`Kept`)."""
    return Kept(n, s)


class Kept(gl.KeptPipelines):
    """The bare scene marched at one level with one set of settings, kept between frames.

    Built at the first frame: the compiled programs (one per mode, the level,
    shape, packet and variants compiled in), min-of-N's buffer of centres and
    llvmpipe's first run of each (``jit_s``). Built for the image size (again
    when it changes): the result planes, the two ray lists and their counter.
    A camera after that sets the camera's uniforms only.

    The settings are documented in ``renderers.march.SETTINGS``; ``stepping``
    "fixed" steps by ``fixed_step``, the DE only testing each sample for a hit
    (below the hit threshold, or inside): the hit is that sample, unrefined,
    as the seeds' fixed march has it (depth up to a step deep, thin parts
    stepped over), and ``relax`` does not apply. ``de`` "min-of-n" marches the
    minimum of the 4**n level-n tetrahedra's plane bounds (equal values, 4**n
    times the work a call; up to ``budget.min_of_n_max_level()``, where one
    step still fits llvmpipe's loop budget), normals from the nearest
    tetrahedron.

    Each pixel marches from where its ray enters the level-0 tetrahedron (its faces pushed out by twice the
    largest hit threshold; ``bound="sphere"``: the circumsphere); it is a hit when the DE drops below ``eps *
    t`` (``eps`` in pixel footprints, so the test scales with distance like the pixel does), a miss when it
    leaves the bound (or passes ``max_dist``), and UNRESOLVED when it runs out of steps or its steps vanish in
    the rounding of ``t``. Rays that miss the bound take no step at all.

    Normals are exact face normals, by undoing the folds at the hit point (``nSierpinski``): one more DE-sized
    evaluation per hit, where central differences would cost six and blur across edges once the tetrahedra are
    smaller than the difference step. The shader writes which face (a code), the host takes the normal from
    the face table. The colour is made in the march shader too, by ``scenes/glsl/shade.glsl`` (the twin of
    ``scenes.shade``), so the picture is inside the span (``march_shade_s``).
    """

    def __init__(self, n: int, s: dict):
        super().__init__("march", n, None, s)
        self.caps = stage_caps(n, s)

    def level_pipeline(self, setup: Timer) -> "_Programs":
        return _Programs(self.n, self.settings, setup)

    def size_pipeline(self, size: tuple, setup: Timer) -> "_Buffers":
        return _Buffers(size, self.settings["packet"], len(self.caps), setup)

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        cam = scene.camera
        programs, buffers = self.level, self.sized
        for program in programs.programs.values():
            set_uniforms(program, camera_uniforms(cam, self.settings))
        if not programs.warm:  # llvmpipe compiles at first use: once a level, whatever the size
            setup.parts["jit_s"] = _first_run(programs, buffers)
        span = Timer()
        # Ray generation, normals and the colour (shade.glsl) happen in the shader, on this clock too.
        with span("march_shade_s"):
            listed = _march(programs, buffers, self.caps)
        with span("readback_s"):
            count = cam.width * cam.height
            # depth, steps, colour and code: the Frame's arrays. Not zero-filled
            # first (bytearray would be): the copy is the first touch of its pages.
            planes = np.empty(len(PLANES) * count, dtype=np.float32)
            buffers.result.read_into(planes, size=planes.nbytes)
        with span("convert_s"):
            shape = (cam.height, cam.width)
            depth = planes[:count].reshape(shape)
            steps = planes[count:2 * count].view(np.int32).reshape(shape)
            rgba = planes[2 * count:].view(np.uint8).reshape(shape + (4,))
            code = rgba[..., 3]
            status = code & STATUS_BITS
            normal = np.take(NORMAL_OF_CODE, code, axis=0)
            color = gl.rgb_of(rgba)
        frame = _frame(scene, self.settings, setup, span, color, depth, normal, status, steps, self.caps, listed)
        frame.stats["scene_memory"] = programs.scene_memory()
        image = buffers.memory(BUFFER_PARTS)
        image["ray lists (two)"] = image.pop("other buffers", 0)  # the size's only unnamed buffers
        frame.stats["image_memory"] = {**image, "misses (host)": int(buffers.misses.nbytes)}
        return frame


# The result planes march.frag writes, in order (its PLANE_* constants): float
# depth, int steps, and the colour as RGBA8 whose alpha is the pixel's code:
# status in the low two bits, the hit's face k (normal FACE_NORMALS[k]) above.
PLANES = ("depth", "steps", "colour_code")
STATUS_BITS = 3
NORMAL_OF_CODE = np.zeros((256, 3), dtype=np.float32)
NORMAL_OF_CODE[HIT + 4 * np.arange(4)] = FACE_NORMALS


def _frame(scene, s, setup, span, color, depth, normal, status, steps, caps, listed) -> Frame:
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
        color_part="march_shade_s",
    )
    return Frame(method="march", color=color, depth=depth, normal=normal, status=status, steps=steps, stats=stats)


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
               # The stepping and DE variants' switches (both 0: the default sphere tracer of the fold).
               "STEPPING_FIXED": int(s["stepping"] == "fixed"), "DE_MIN_OF_N": int(s["de"] == "min-of-n"),
               "N_TETRAHEDRA": 4 ** n, **shade_defines()}
    return gl.ProgramDescription(compute_shader="march.frag", precision=s["precision"], defines=defines)


def centres_buffer(ctx, n: int):
    """The level-n tetrahedra's centres as std430 vec4s (min_of_n.glsl's Tetrahedra buffer)."""
    centres = np.zeros((4 ** n, 4), dtype=np.float32)
    centres[:, :3] = tetrahedron_centres(n)  # dyadic: exact in float32 up to level 22
    return ctx.buffer(centres.tobytes())


class _Programs(gl.Pipeline):
    """The level's programs (and min-of-N's centres), their fixed uniforms set; timed into ``setup``."""

    def build(self, n: int, s: dict, setup: Timer) -> None:
        with setup("compile_s"):
            self.programs = {mode: self.own(gl.program(program_description(n, s, mode))) for mode in _MODES}
        with setup("upload_s"):
            fixed = {
                # A step factor other than 1 is the user's own stepping: taken as it is, never relaxed.
                "u_relax": s["relax"] if s["step_factor"] == 1 else 1.0,
                "u_radius": CIRCUMRADIUS * SPHERE_MARGIN, "u_fixed_step": s["fixed_step"],
            }
            for program in self.programs.values():
                set_uniforms(program, fixed)
            self.centres = self.own(centres_buffer(gl.context(), n)) if s["de"] == "min-of-n" else None
        self.packet, self.warm = s["packet"], False

    def scene_memory(self) -> dict:
        """The bytes the scene holds: the programs' uniforms (the level n is compiled in), min-of-N's centres."""
        uniforms = sum(gl.uniform_bytes(program) for program in self.programs.values())
        return {"uniforms (camera and march constants, every program)": uniforms,
                **self.memory({"centres": "centres buffer (min-of-n)"})}


# What each buffer of an image size is, as the frame's image_memory names it.
BUFFER_PARTS = {"result": "result planes", "count": "ray list counter"}


class _Buffers(gl.Pipeline):
    """The result planes and the stages' ray lists for one image size; timed into ``setup``."""

    def build(self, size: tuple, packet: int, stages: int, setup: Timer) -> None:
        ctx = gl.context()
        with setup("buffers_s"):
            count = size[0] * size[1]
            # Lists hold the rays a stage leaves marching: any ray, where a later
            # stage follows; else those of the JIT run's one work group.
            entries = count if stages > 1 else LANES_PER_GROUP * packet
            self.result = self.own(ctx.buffer(reserve=len(PLANES) * count * 4))
            # What a ray that misses the bound leaves (it stores nothing): depth +inf, no steps, the
            # background with code MISS; written over the planes before each march.
            self.misses = np.empty(len(PLANES) * count, dtype=np.float32)
            self.misses[:count] = np.inf
            self.misses[count:2 * count] = 0.0
            self.misses.view(np.uint32)[2 * count:] = int.from_bytes(bytes([*BACKGROUND, MISS]), "little")
            self.lists = [self.own(ctx.buffer(reserve=entries * ENTRY_FLOATS * 4)) for _ in range(2)]
            self.count = self.own(ctx.buffer(reserve=4))
            ctx.finish()
        self.size = size


def _groups(programs: _Programs, buffers: _Buffers, mode: str, listed: int = 0) -> tuple[int, int]:
    """Work groups that cover the image (or the ``listed`` rays) for ``mode`` (march.frag's lane layouts)."""
    width, height = buffers.size
    if mode == "list":
        return max(1, -(-listed // (programs.packet * LANES_PER_GROUP))), 1
    packet_w, packet_h = PACKET_SHAPE[programs.packet]
    packets = (-(-width // packet_w), -(-height // packet_h))
    return -(-packets[0] // GROUP_SHAPE[0]), -(-packets[1] // GROUP_SHAPE[1])


def _stage(programs: _Programs, buffers: _Buffers, mode: str, cap: int, listed: int, k: int, groups=None) -> int:
    """Run stage ``k`` of ``cap`` steps: "first" on the whole image, "list" on the ``listed``
    rays of list k % 2, listing those left marching in the other; returns how many it listed."""
    counter = buffers.count
    counter.write(bytes(4))
    buffers.result.bind_to_storage_buffer(0)
    buffers.lists[k % 2].bind_to_storage_buffer(1)
    buffers.lists[(k + 1) % 2].bind_to_storage_buffer(2)
    counter.bind_to_storage_buffer(3)
    if programs.centres is not None:
        programs.centres.bind_to_storage_buffer(4)
    program = programs.programs[mode]
    set_uniforms(program, {"u_cap": cap, "u_count": listed})
    program.run(*(groups or _groups(programs, buffers, mode, listed)))
    gl.context().memory_barrier()
    return int(np.frombuffer(counter.read(), dtype=np.uint32)[0])


def _first_run(programs: _Programs, buffers: _Buffers) -> float:
    """Run each program on one work group and wait: llvmpipe compiles at first use, so
    ``render_s`` times only the marching. The real run overwrites what these wrote."""
    import time

    start = time.perf_counter()
    _stage(programs, buffers, "first", 1, 0, 0, groups=(1, 1))
    _stage(programs, buffers, "list", 1, 0, 1, groups=(1, 1))
    gl.context().finish()
    programs.warm = True
    return time.perf_counter() - start


def _march(programs: _Programs, buffers: _Buffers, caps: list[int]) -> list[int]:
    """Every stage, each on the rays the last one left marching; waits for all.

    Returns how many rays each stage after the first resumed.
    """
    buffers.result.write(buffers.misses)
    listed, counts = 0, []
    for k, cap in enumerate(caps):
        if k and not listed:
            break
        if k:
            counts.append(listed)
        listed = _stage(programs, buffers, "list" if k else "first", cap, listed, k)
    gl.context().finish()
    return counts
