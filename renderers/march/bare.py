"""Ray marching of the bare scene: the folding distance estimator sphere-traced in a GLSL compute shader.

Each pixel marches from where its ray enters the level-0 tetrahedron (its
faces pushed out by twice the largest hit threshold; ``bound="sphere"``: the
circumsphere); it is a hit when the DE drops below ``eps * t`` (``eps`` in
pixel footprints, so the test scales with distance like the pixel does), a
miss when it leaves the bound (or passes ``max_dist``), and UNRESOLVED when it
runs out of steps or its steps vanish in the rounding of ``t``. Rays that miss
the bound take no step at all.

What makes it fast on llvmpipe (issue 9; measured against the plain GLSL
tracer ``peer-glsl-march`` by ``compare.bench.march_speed_probe``):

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
from scenes.sierpinski import CIRCUMRADIUS

from .. import gl
from ..frame import HIT, UNRESOLVED, Frame, Timer, cost
from .budget import min_of_n_steps_per_pass, min_of_n_too_deep, steps_per_pass
from .common import SPHERE_MARGIN, camera_uniforms, set_uniforms

# Rays of a packet side by side and stacked (march.frag's PACKET_SHAPE).
PACKET_SHAPE = {1: (1, 1), 2: (1, 2), 4: (2, 2)}
# Packets per work group of MODE_FIRST, across and down (march.frag's packetBase).
GROUP_SHAPE = (8, 8)
LANES_PER_GROUP = 64  # march.frag's local_size_x
ENTRY_FLOATS = 12  # march.frag's ENTRY: one listed ray's state
_VECTOR_TYPES = {"float32": "vec", "float64": "dvec"}
_MODES = {"first": 0, "list": 1}


def stage_caps(n: int, s: dict) -> list[int]:
    """Steps of each stage, in order, summing to ``max_steps``: as many as the loop budget allows."""
    if s["de"] == "min-of-n":
        longest = min_of_n_steps_per_pass(n)
        if longest < 1:
            raise ValueError(min_of_n_too_deep(n))
    else:
        longest = steps_per_pass(n, s["shape"], s["packet"])
    full, rest = divmod(s["max_steps"], longest)
    return [longest] * full + [rest] * (rest > 0)


def render(scene: Scene, **s) -> Frame:
    """Ray march the bare ``scene`` with march's checked settings ``s`` and return its Frame (with ``steps``).

    The settings are documented in ``renderers.march.SETTINGS``; ``stepping``
    "fixed" steps by ``fixed_step``, the DE only testing each sample for a hit
    (below the hit threshold, or inside): the hit is that sample, unrefined,
    as the seeds' fixed march has it (depth up to a step deep, thin parts
    stepped over), and ``relax`` does not apply. ``de`` "min-of-n" marches the
    minimum of the 4**n level-n tetrahedra's plane bounds (equal values, 4**n
    times the work a call; up to ``budget.min_of_n_max_level()``, where one
    step still fits llvmpipe's loop budget), normals from the nearest
    tetrahedron.
    """
    cam = scene.camera
    caps = stage_caps(scene.n, s)
    setup = Timer()
    with _Pipeline(scene, s, len(caps), setup) as pipeline:
        span = Timer()
        with span("march_s"):  # ray generation and normals happen in the shader, on this clock too
            listed = _march(pipeline, caps)
        with span("readback_s"):
            count = cam.width * cam.height
            # depth, status, steps, normal (xyz): the Frame's arrays. Not zero-filled
            # first (bytearray would be): the copy is the first touch of its pages.
            planes = np.empty(6 * count, dtype=np.float32)
            pipeline.result.read_into(planes, size=planes.nbytes)
    with span("convert_s"):
        shape = (cam.height, cam.width)
        depth = planes[:count].reshape(shape)
        status = planes[count:2 * count].astype(np.uint8).reshape(shape)
        steps = planes[2 * count:3 * count].view(np.int32).reshape(shape)
        normal = planes[3 * count:].reshape(shape + (3,))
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
               # The stepping and DE variants' switches (both 0: the default sphere tracer of the fold).
               "STEPPING_FIXED": int(s["stepping"] == "fixed"), "DE_MIN_OF_N": int(s["de"] == "min-of-n"),
               "N_TETRAHEDRA": 4 ** n}
    return gl.ProgramDescription(compute_shader="march.frag", precision=s["precision"], defines=defines)


def centres_buffer(ctx, n: int):
    """The level-n tetrahedra's centres as std430 vec4s (min_of_n.glsl's Tetrahedra buffer)."""
    centres = np.zeros((4 ** n, 4), dtype=np.float32)
    centres[:, :3] = tetrahedron_centres(n)  # dyadic: exact in float32 up to level 22
    return ctx.buffer(centres.tobytes())


class _Pipeline(gl.Pipeline):
    """Programs, uniforms and buffers, with llvmpipe's JIT forced; each part timed into ``setup``."""

    def build(self, scene: Scene, s: dict, stages: int, setup: Timer) -> None:
        ctx = gl.context()
        cam = scene.camera
        with setup("compile_s"):
            self.programs = {mode: self.own(gl.program(program_description(scene.n, s, mode))) for mode in _MODES}
        with setup("upload_s"):
            uniforms = {
                **camera_uniforms(cam, s),
                # A step factor other than 1 is the user's own stepping: taken as it is, never relaxed.
                "u_relax": s["relax"] if s["step_factor"] == 1 else 1.0,
                "u_radius": CIRCUMRADIUS * SPHERE_MARGIN, "u_fixed_step": s["fixed_step"],
            }
            for program in self.programs.values():
                set_uniforms(program, uniforms)
            count = cam.width * cam.height
            # Lists hold the rays a stage leaves marching: any ray, where a later
            # stage follows; else those of the JIT run's one work group.
            entries = count if stages > 1 else LANES_PER_GROUP * s["packet"]
            self.result = self.own(ctx.buffer(reserve=6 * count * 4))  # planes: depth, status, steps, normal (3)
            self.lists = [self.own(ctx.buffer(reserve=entries * ENTRY_FLOATS * 4)) for _ in range(2)]
            self.count = self.own(ctx.buffer(reserve=4))
            self.centres = self.own(centres_buffer(ctx, scene.n)) if s["de"] == "min-of-n" else None
            ctx.finish()
        self.size, self.packet = cam.size, s["packet"]
        setup.parts["jit_s"] = _first_run(self)


def _groups(pipeline: _Pipeline, mode: str, listed: int = 0) -> tuple[int, int]:
    """Work groups that cover the image (or the ``listed`` rays) for ``mode`` (march.frag's lane layouts)."""
    width, height = pipeline.size
    if mode == "list":
        return max(1, -(-listed // (pipeline.packet * LANES_PER_GROUP))), 1
    packet_w, packet_h = PACKET_SHAPE[pipeline.packet]
    packets = (-(-width // packet_w), -(-height // packet_h))
    return -(-packets[0] // GROUP_SHAPE[0]), -(-packets[1] // GROUP_SHAPE[1])


def _stage(pipeline: _Pipeline, mode: str, cap: int, listed: int, k: int, groups=None) -> int:
    """Run stage ``k`` of ``cap`` steps: "first" on the whole image, "list" on the ``listed``
    rays of list k % 2, listing those left marching in the other; returns how many it listed."""
    counter = pipeline.count
    counter.write(bytes(4))
    pipeline.result.bind_to_storage_buffer(0)
    pipeline.lists[k % 2].bind_to_storage_buffer(1)
    pipeline.lists[(k + 1) % 2].bind_to_storage_buffer(2)
    counter.bind_to_storage_buffer(3)
    if pipeline.centres is not None:
        pipeline.centres.bind_to_storage_buffer(4)
    program = pipeline.programs[mode]
    set_uniforms(program, {"u_cap": cap, "u_count": listed})
    program.run(*(groups or _groups(pipeline, mode, listed)))
    gl.context().memory_barrier()
    return int(np.frombuffer(counter.read(), dtype=np.uint32)[0])


def _first_run(pipeline: _Pipeline) -> float:
    """Run each program on one work group and wait: llvmpipe compiles at first use, so
    ``render_s`` times only the marching. The real run overwrites what these wrote."""
    import time

    start = time.perf_counter()
    _stage(pipeline, "first", 1, 0, 0, groups=(1, 1))
    _stage(pipeline, "list", 1, 0, 1, groups=(1, 1))
    gl.context().finish()
    return time.perf_counter() - start


def _march(pipeline: _Pipeline, caps: list[int]) -> list[int]:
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
