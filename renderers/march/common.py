"""What march's bare and lit paths (and the DE twins) share: the settings, their cross rules, uniforms, point runs."""
from __future__ import annotations

import functools

import numpy as np

from scenes.de import SHAPES
from scenes.sierpinski import CIRCUMRADIUS, EDGE_LENGTH

from .. import gl
from ..settings import Setting, defaults, validate
from .budget import min_of_n_max_level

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
MAX_STEPS = 10_000_000  # over all passes; beyond this a ray is better given more eps
# Slightly larger than the circumsphere so rounding never starts a ray inside the object.
SPHERE_MARGIN = 1.001
# The longest stretch a ray can march: a diameter of the (marginal) circumsphere,
# which holds either bound.
LONGEST_MARCH = 2.0 * CIRCUMRADIUS * SPHERE_MARGIN

# Every march setting takes None for its default (the command line passes unset flags as None).
_Setting = functools.partial(Setting, none=True)
SETTINGS = (
    # 1% of a pixel footprint: depth within ~1e-4 relative, silhouettes within a
    # hundredth of a pixel, and still ~50x above float32 rounding of the DE at n = 10.
    # Past 1000 footprints every ray hits at its first step.
    _Setting("eps", float, 0.01, "hit threshold in pixel footprints (DE < eps * pixel angle * t)", low=0.0,
             low_open=True, high=1e3),
    _Setting("max_steps", int, 512, "DE evaluations a ray may take before it is unresolved", low=1, high=MAX_STEPS),
    # Past 100 a step jumps across the whole object.
    _Setting("step_factor", float, 1.0, "multiplies each step (1 is plain sphere tracing, the only one relaxed)",
             low=0.0, low_open=True, high=100.0),
    _Setting("max_dist", float, 0.0, "give up past this distance (0: where the ray leaves the bound)", low=0.0,
             cli=False),
    _Setting("shape", str, "planes", "final distance to the folded tetrahedron", choices=SHAPES),
    _Setting("precision", str, "float32", "GLSL float or double for the whole march", choices=gl.PRECISIONS),
    _Setting("bound", str, "tetra", "where rays start and stop: the level-0 tetrahedron or its circumsphere",
             choices=BOUNDS, cli=False),
    _Setting("relax", float, 1.2, "over-relaxation factor of sphere tracing's steps, checked", low=1.0, high=2.0,
             high_open=True, cli=False),
    _Setting("ao_method", str, "steps", "march AO: from the primary march's step count, or five DE samples along "
             "the normal", choices=AO_METHODS, effects=("ao",)),
    _Setting("packet", int, 4, "neighbouring rays one shader invocation marches at once (the same frame)",
             choices=PACKETS, cli=False),
    # A first stage this short ends with ~3% of rays (n = 20) still marching; they go on listed densely,
    # so an 8x4-pixel SIMD vector does not wait for its slowest ray while its other lanes sit idle.
    _Setting("first_stage", int, 32, "steps of the first stage before the rays still marching are listed and "
             "marched densely (0: as many as llvmpipe's loop budget allows; the same frame)", low=0,
             high=MAX_STEPS, cli=False),
    _Setting("stepping", str, "sphere", "step by the DE (sphere tracing) or by --fixed-step, the DE only testing "
             "each sample for a hit (the seeds' fixed march)", choices=STEPPINGS),
    _Setting("fixed_step", float, 0.0, f"with --stepping fixed: world units a step (the object is {EDGE_LENGTH:.2f} "
             "across; e.g. 0.01); --max-steps then defaults to enough steps to cross it", low=0.0),
    _Setting("de", str, "fold", "distance estimator: the n folds, or the minimum over the 4**n tetrahedra's plane "
             f"bounds (the same distance, 4**n work a call; n <= {min_of_n_max_level()})", choices=DES),
)
DEFAULTS = defaults(SETTINGS)


def fixed_max_steps(fixed_step: float) -> int:
    """Steps a fixed-step ray needs to cross the longest stretch it can march (the default max_steps)."""
    return int(np.ceil(LONGEST_MARCH / fixed_step)) + 1


def check_settings(**settings) -> dict:
    """Defaults filled in, each setting validated against :data:`SETTINGS`, then the rules that tie them."""
    s = validate(SETTINGS, settings, "march")
    _check_variants(s, settings)
    return s


def _check_variants(s: dict, given: dict) -> None:
    """The stepping and DE variants' rules, and a fixed march's default max_steps (in place)."""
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
    if s["de"] == "min-of-n" and s["shape"] != "planes":
        raise ValueError(f"de='min-of-n' takes each tetrahedron's plane bound: pass shape='planes', got {s['shape']!r}")


def check_lit_variants(s: dict) -> None:
    """Refuse the bare marcher's variants (stepping, de) on the lit scene, whose marcher sphere-traces the fold."""
    variants = {k: s[k] for k in ("stepping", "de") if s[k] != DEFAULTS[k]}
    if variants:
        raise ValueError(f"{', '.join(f'{k}={v!r}' for k, v in variants.items())} draws the bare scene only "
                         "(the lit scene's marcher sphere-traces the fold): drop the effects or these settings")


def camera_uniforms(camera, s: dict) -> dict:
    """The uniforms both marchers take from the camera and the settings (the hit threshold in radians)."""
    f, r, u = camera.basis()
    return {"u_eye": tuple(camera.eye), "u_forward": tuple(f), "u_right": tuple(r), "u_up": tuple(u),
            "u_tan_half_fov": camera.tan_half_fov, "u_size": camera.size, "u_max_steps": s["max_steps"],
            "u_eps": s["eps"] * camera.pixel_angle, "u_step_factor": s["step_factor"], "u_max_dist": s["max_dist"]}


def set_uniforms(program, uniforms: dict) -> None:
    """Set each uniform the program has: the GLSL compiler drops uniforms it does not use."""
    for name, value in uniforms.items():
        if name in program:
            program[name].value = value


def run_on_points(description: gl.ProgramDescription, points, dtype, floats: int, uniforms: dict | None = None,
                  extra=(), columns: int = 3) -> np.ndarray:
    """Run a one-point-per-invocation compute shader (64 a group) and read its ``floats`` results per point.

    ``points`` (N, ``columns``) go to binding 0 as ``dtype``, results come
    from binding 1; ``extra`` are ``(binding, buffer)`` pairs the caller made
    (released here too). Returns the results as float64, (N, floats).
    """
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, columns), dtype=dtype)
    with _PointRun(description, points, floats, extra) as run:
        set_uniforms(run.program, {"u_count": len(points), **(uniforms or {})})
        run.program.run((len(points) + 63) // 64)
        values = np.frombuffer(run.result.read(), dtype=dtype).reshape(-1, floats)[: len(points)]
    return values.astype(np.float64)


class _PointRun(gl.Pipeline):
    """The program, the point and result buffers (and the caller's ``extra``), bound."""

    def build(self, description, points, floats: int, extra) -> None:
        for _, buffer in extra:  # made by the caller: released with the rest whatever happens
            self.own(buffer)
        ctx = gl.context()
        self.program = self.own(gl.program(description))
        source = self.own(ctx.buffer(points.tobytes()))
        self.result = self.own(ctx.buffer(reserve=max(1, len(points)) * floats * points.itemsize))
        source.bind_to_storage_buffer(0)
        self.result.bind_to_storage_buffer(1)
        for binding, buffer in extra:
            buffer.bind_to_storage_buffer(binding)
