"""March of the lit scene (``scenes.effects``): point lights, ground, shadows, AO, glow, orbit trap, mirrors,
copies, all in one dispatch. One compute-shader invocation traces one pixel
(``renderers/glsl/march_lit.comp``, float32) with the scene's DE ``min(repeated tetrahedra, ground square)``
(``renderers/glsl/lit_scene.glsl``, twin of ``scenes.lit_de``); ``renderers.march.render`` hands a scene with
effects here (the bare scene goes to :mod:`.bare`).
"""
from __future__ import annotations

import time

import numpy as np

from scenes import Scene, lighting, shade
from scenes.de import SHAPES
from scenes.effects import (
    AO_RADIUS,
    GROUND_Y,
    LIGHT_POSITIONS,
    MAX_LIGHTS,
    REPEAT_SPACING,
    Effects,
    ground_half,
    penumbra_k,
)
from scenes.lighting import GLOW_RGB, GLOW_WIDTH, SKY, glow_radiance
from scenes.lit_de import BOX_HALF
from scenes.scene import glsl_defines as shade_defines

from .. import gl
from ..frame import HIT, MISS, UNRESOLVED, Frame, Timer, cost
from ..samplers import lens_points
from .budget import LOOP_BUDGET, LOOP_RESERVE
from .common import AO_METHODS, camera_uniforms, set_uniforms

# The float planes march_lit.comp writes, in order (its PLANE_* defines).
PLANES = ("depth", "status", "steps", "normal_x", "normal_y", "normal_z", "radiance_r", "radiance_g",
          "radiance_b", "ground", "shadow", "visibility", "ao", "glow", "shadow_steps", "ao_evals",
          "mirror_steps", "shadow_rays", "mirror_rays", "extra_evals", "refraction_steps", "refraction_rays",
          "lens_steps", "lens_rays")
# Secondary rays start this many hit thresholds off the surface along its
# normal: a hit lies within one threshold of the face, and the plane DE can
# under-estimate by up to 3x near edges (tests/test_de.py), so 8 clears the
# face it leaves while staying a tiny fraction of a pixel footprint.
SHADOW_OFFSET = 8.0
# ao_method="steps": ao = 1 - steps / AO_STEPS_SCALE. A ray meeting an open
# face converges in few steps (the DE is exact there); one threading a crevice
# or grazing past edges keeps meeting small distances and takes many. The
# scale is about 5x the median primary steps of the default view's hits
# (measured 19-20 at n = 4..6, 200-600 px, counted from the eye), so an open
# face keeps ao ~ 0.8 and a crevice taking 5x the usual steps goes black.
AO_STEPS_SCALE = 96.0
# Boxes are this much larger than what they hold, so rounding never starts a ray inside.
BOX_MARGIN = 1e-3
WORKGROUP = (8, 8)  # march_lit.comp's local size
COLOUR_GROUP = 64  # march_lit_colour.comp's local size


def step_caps(s: dict) -> dict:
    """Steps each kind of march may take per ray: ``max_steps`` for all (one setting, one rule)."""
    return {kind: s["max_steps"] for kind in ("primary", "shadow", "reflection")}


def loop_iterations(n: int, s: dict, effects: Effects, max_steps: int | None = None) -> int:
    """Worst-case loop iterations of one invocation (the quantity llvmpipe caps).

    Every loop trip counts, plus one for the test that ends it; the fold loops
    are counted as if not unrolled (n + 1 per DE), so this over-counts where
    the compiler unrolls them.
    """
    m = s["max_steps"] if max_steps is None else max_steps
    fold = n + 1 + (5 if s["shape"] == "exact" else 0)  # sdTetraExact's face loop
    step = fold + 1  # + the march loop's own trip
    lights = effects.lights
    # Surfaces shaded per ray at most: the first, each bounce's, each interface's.
    levels = 1 + effects.reflections + effects.refraction
    per_surface = 2 * (n + 1) + (lights + 1)  # normal, orbit trap, radianceAt's light loop
    if effects.shadows != "off":
        per_surface += (lights + 1) + lights * (m * step + 1)
    if s["ao_method"] == "five-sample" and effects.ao:
        per_surface += 6 + 5 * fold
    per_ray = (m * step + 1 + levels * per_surface + (effects.reflections + effects.refraction) * (m * step + 1)
               + 2 * (levels + 1))
    # With depth of field: the pinhole ray's march and normal, then every lens ray in full (+ the lens loop).
    rays = per_ray if not effects.dof else m * step + 1 + 2 * (n + 1) + effects.lens_samples * (per_ray + 1) + 1
    return rays + LOOP_RESERVE


def check_scene(scene: Scene, **s) -> None:
    """Refuse march's checked settings ``s`` that this lit scene's one-dispatch march cannot honour (:func:`check_level`).

    All of it runs in one dispatch, without stages: settings whose worst case reaches llvmpipe's loop budget
    are refused, naming what to lower; a pixel any of whose marches used up its steps is UNRESOLVED.
    """
    check_level(scene.n, scene.effects, s)


def check_level(n: int, effects: Effects, s: dict) -> None:
    """Refuse march's checked settings ``s`` that the one-dispatch march of ``effects`` at level ``n`` cannot honour.

    The ValueError says what to lower. (``renderers.march.check_scene`` has
    refused the bare marcher's stepping and DE variants already.) Nothing
    here depends on the camera.
    """
    if s["precision"] != "float32":
        raise ValueError("the lit scene (effects) marches in float32 only: pass precision='float32'")
    needed = loop_iterations(n, s, effects)
    if needed > LOOP_BUDGET:
        most = 0
        while loop_iterations(n, s, effects, most + 1) <= LOOP_BUDGET:
            most += 1
        hint = f"lower max_steps to at most {most}" if most else "lower n"
        raise ValueError(
            f"march of {effects.describe()} at n = {n} could run {needed:,} loop iterations per pixel, "
            f"over llvmpipe's {LOOP_BUDGET:,} (it would cut marches short): {hint}, or lower reflections, "
            f"lights or n")


def _defines(n: int, s: dict, effects: Effects) -> dict:
    """The compile-time constants of march_lit.comp and lit_scene.glsl (each a GLSL literal)."""
    def real(value):
        return repr(float(value))

    tiles_half = (effects.side - 1) / 2.0 * REPEAT_SPACING + BOX_HALF
    defines = {
        "N_LEVEL": n, "SHAPE": SHAPES.index(s["shape"]), "LIT_SIDE": effects.side, "LIT_SPACING": real(REPEAT_SPACING),
        "LIT_BOX_HALF": real(BOX_HALF), "LIT_GROUND_Y": real(GROUND_Y), "LIT_GROUND_HALF": real(ground_half(effects.copies)),
        "LIT_TOP": real(BOX_HALF), "LIT_TILES_HALF": real(tiles_half), "LIT_MARGIN": real(BOX_MARGIN),
        "LIGHTS": effects.lights, "SHADOWS": ("off", "hard", "soft").index(effects.shadows),
        "PENUMBRA_K": real(penumbra_k()), "SHADOW_OFFSET": real(SHADOW_OFFSET),
        "AO_METHOD": (1 + AO_METHODS.index(s["ao_method"])) if effects.ao else 0,
        "AO_RADIUS": real(AO_RADIUS), "AO_STEPS_SCALE": real(AO_STEPS_SCALE),
        "ORBIT_TRAP": int(effects.orbit_trap),
        "REFLECTIONS": effects.reflections, "REFRACTION": effects.refraction, "IOR": real(effects.ior),
        "DOF": int(effects.dof), "DOF_SAMPLES": effects.lens_samples, "DOF_APERTURE": real(effects.aperture),
        "DOF_FOCUS": real(effects.focus),
    }
    # Planes of the result buffer; the normal and radiance take three each.
    index = {name: k for k, name in enumerate(PLANES)}
    for name in ("depth", "status", "steps", "ground", "shadow", "visibility", "ao", "glow", "shadow_steps",
                 "ao_evals", "mirror_steps", "shadow_rays", "mirror_rays", "extra_evals", "refraction_steps",
                 "refraction_rays", "lens_steps", "lens_rays"):
        defines[f"PLANE_{name.upper()}"] = index[name]
    defines["PLANE_NORMAL"], defines["PLANE_RADIANCE"] = index["normal_x"], index["radiance_r"]
    return defines


def description(name: str, n: int, s: dict, effects: Effects) -> gl.ProgramDescription:
    """``renderers/glsl/<name>`` (which includes the DEs and the lighting) with this scene's constants and the lighting's."""
    return gl.ProgramDescription(compute_shader=name, precision="float32",
                                 defines={**_defines(n, s, effects), **lighting.glsl_defines()})


def colour_description(n: int, s: dict, effects: Effects) -> gl.ProgramDescription:
    """The colour pass (``march_lit_colour.comp``): the planes' layout, the colour rule's constants and the glow's,
    in double as the host's rule (apart from :func:`description`, whose source stays float32 for the browser)."""
    def dvec3(values):
        return "dvec3(" + ", ".join(f"{float(v)!r}LF" for v in values) + ")"

    glow = {"GLOW": int(effects.glow and not effects.dof), "GLOW_SKY": dvec3(SKY), "GLOW_RGB": dvec3(GLOW_RGB),
            "GLOW_WIDTH": repr(float(GLOW_WIDTH))}
    return gl.ProgramDescription(compute_shader="march_lit_colour.comp",
                                 defines={**_defines(n, s, effects), **shade_defines(), **glow})


def shader_source(n: int, s: dict, effects: Effects) -> str:
    """The lit marcher's GLSL with level, shape and the effects compiled in."""
    if len(LIGHT_POSITIONS) != MAX_LIGHTS:
        raise AssertionError("march_lit.comp's visibility array is written for MAX_LIGHTS lights")
    return description("march_lit.comp", n, s, effects).sources()["compute_shader"]


def open(n: int, effects: Effects, s: dict) -> "Kept":  # noqa: A001 (the package's open, as renderers.open)
    """The lit scene's marcher kept for level ``n`` and ``effects`` with march's checked settings ``s``."""
    return Kept(n, effects, s)


class Kept(gl.KeptPipelines):
    """The lit scene marched at one level with one set of effects and settings, kept between frames.

    Built at the first frame: the marcher (``march_lit.comp`` with the level,
    shape and effects compiled in), the colour pass (``march_lit_colour.comp``)
    and llvmpipe's first run of each (``jit_s``); for the image size (again
    when it changes): the result planes and the colour plane. A camera after
    that sets the marcher's camera uniforms only.

    ``packet``, ``relax`` and ``bound`` are the bare marcher's speed-ups and do
    not apply: every ray here takes plain steps (times ``step_factor``) and
    starts at the eye. ``ao_method`` picks the ambient occlusion (step 4 below).

    1. the primary ray marches from the eye (every ray takes at least one step,
       so a miss always has a glow) until DE < eps * pixel_angle * t (march's
       hit rule) or it leaves the scene's box; the normal is the exact face normal
       (``nSierpinski``) on a tetrahedron and (0, 1, 0) on the ground;
    2. shading is ``radianceAt`` of ``scenes/glsl/lighting.glsl``; a colour pass
       of its own (``march_lit_colour.comp``, ``shade_s``) turns the radiance into
       colour with ``scenes/glsl/shade.glsl``, the twin of ``scenes.shade``, on the
       GPU (apart from the marcher, which stays float32 for the browser's copy);
    3. shadows: one march per hit per light, from the hit pushed off along the
       normal toward the light, blocked where the DE falls below the hit
       threshold. It tests the tetrahedra only: every light lies above the
       tetrahedra and the ground is the lowest thing there is, so the ground
       never stands between a point and a light. Soft shadows keep, for light 0,
       Quilez's penumbra ``min clamp(k h / s)`` with ``k = penumbra_k()``;
    4. ambient occlusion: ``ao_method="steps"`` from the primary ray's step
       count, free; ``"five-sample"``: five DE samples along the normal;
    5. glow: the smallest tetrahedron DE a missing ray met (``maps["glow"]``,
       world units; 0 where the ray hit or is unresolved), drawn as
       ``GLOW_RGB * exp(-glow / GLOW_WIDTH)`` added to the background;
    6. orbit trap: the albedo ``trapAlbedo`` (``lit_scene.glsl``, the twin of
       ``scenes.lighting.trap_albedo``) of the folded point replaces ``ALBEDO``;
    7. reflections: from tetrahedron hits a mirror march, shaded like a primary
       hit (shadows on, no AO of its own), mixed back with ``mixReflection``;
    8. repetition: the DE folds space into the own tile with a safe cap (see
       ``scenes.lit_de``).
    """

    def __init__(self, n: int, effects: Effects, s: dict):
        super().__init__("march", n, effects, s)

    def level_pipeline(self, setup: Timer) -> "_Programs":
        return _Programs(self.n, self.settings, self.effects, setup)

    def size_pipeline(self, size: tuple, setup: Timer) -> "_Buffers":
        return _Buffers(size, setup)

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        effects, cam = scene.effects, scene.camera
        programs, buffers = self.level, self.sized
        count = cam.width * cam.height
        set_uniforms(programs.march, camera_uniforms(cam, self.settings))
        set_uniforms(programs.colour, {"u_count": count})
        buffers.result.bind_to_storage_buffer(0)
        buffers.colour.bind_to_storage_buffer(1)
        if not programs.warm:
            setup.parts["jit_s"] = programs.first_run()
        span = Timer()
        with span("march_s"):
            programs.march.run(*_groups(cam.size))
            gl.context().finish()
        with span("shade_s"):  # the colour, on the GPU: scenes/glsl/shade.glsl's rule, and the glow
            programs.colour.run(-(-count // COLOUR_GROUP))
            gl.context().finish()
        with span("readback_s"):
            planes = np.empty(len(PLANES) * count, dtype=np.float32)
            buffers.result.read_into(planes, size=planes.nbytes)
            rgba = np.empty((cam.height, cam.width, 4), dtype=np.uint8)
            buffers.colour.read_into(rgba, size=rgba.nbytes)
        with span("convert_s"):
            maps_in = {name: planes[k * count:(k + 1) * count].reshape(cam.height, cam.width)
                       for k, name in enumerate(PLANES)}
            frame_parts = _arrays(maps_in, effects)
            color = gl.rgb_of(rgba)
        frame = _frame(scene, self.settings, setup, span, color, frame_parts, maps_in)
        frame.stats["scene_memory"] = programs.scene_memory()
        frame.stats["image_memory"] = buffers.memory({"result": "result planes", "colour": "colour plane"})
        return frame


def _arrays(planes: dict, effects: Effects) -> dict:
    """The Frame's arrays and maps from the result planes."""
    status = planes["status"].astype(np.uint8)
    hit = status == HIT
    normal = np.stack([planes["normal_x"], planes["normal_y"], planes["normal_z"]], axis=-1)
    maps = {"ground": (planes["ground"] > 0) & hit}
    # With depth of field the pinhole ray is marched for the maps but not shaded: no shadow, visibility nor AO map.
    if effects.shadows != "off" and not effects.dof:
        maps["shadow"] = (planes["shadow"] > 0) & hit
    if effects.shadows == "soft" and not effects.dof:
        maps["visibility"] = np.where(hit, planes["visibility"], np.float32(1.0)).astype(np.float32)
    if effects.ao and not effects.dof:
        maps["ao"] = np.ascontiguousarray(planes["ao"], dtype=np.float32)
    if effects.glow and not effects.dof:
        maps["glow"] = np.ascontiguousarray(planes["glow"], dtype=np.float32)
    return {"status": status, "depth": np.ascontiguousarray(planes["depth"]), "normal": normal,
            "steps": planes["steps"].astype(np.int32), "maps": maps}


def host_color(planes: dict, effects: Effects) -> np.ndarray:
    """The colour rule on the host (the numpy twin of the colour pass): ``scenes.shade`` of the radiance planes,
    misses with glow ``SKY + GLOW_RGB * exp(-glow / GLOW_WIDTH)``, quantised as ``shade`` does.

    ``planes`` are the result planes by name, as ``Kept.draw`` reads them.
    """
    parts = _arrays(planes, effects)
    radiance = np.stack([planes["radiance_r"], planes["radiance_g"], planes["radiance_b"]], axis=-1)
    status = parts["status"]
    if effects.dof:  # out of focus a pixel whose pinhole ray misses can show the object: the lens rays' mean
        status = np.where(status == MISS, HIT, status)
    color = shade(parts["normal"], status, value=radiance.astype(np.float64))
    if effects.glow and not effects.dof:
        miss = parts["status"] == MISS
        value = glow_radiance(planes["glow"][miss])
        color[miss] = np.round(np.clip(value, 0.0, 1.0) * 255.0).astype(np.uint8)
    return color


def _frame(scene, s, setup, span, color, parts, planes) -> Frame:
    hit = parts["status"] == HIT
    effects = scene.effects

    def total(name):
        return int(planes[name].astype(np.float64).sum())

    # Counted as the ray-budget seed counts rays: one shadow ray per hit per
    # light, one mirror ray per tetrahedron hit per bounce; every pixel's primary.
    rays_by_kind = {"primary": scene.camera.width * scene.camera.height,
                    "shadow": total("shadow_rays"), "reflection": total("mirror_rays"),
                    "refraction": total("refraction_rays"), "lens": total("lens_rays")}
    steps_by_kind = {"primary": int(parts["steps"].sum(dtype=np.int64)), "shadow": total("shadow_steps"),
                     "ao": total("ao_evals"), "reflection": total("mirror_steps"),
                     "refraction": total("refraction_steps"), "lens": total("lens_steps")}
    stats = cost(
        setup.parts, span.parts, rays=sum(rays_by_kind.values()), rays_by_kind=rays_by_kind,
        steps_by_kind=steps_by_kind,
        # Every step is one full scene DE; + a fold-sized evaluation per normal and orbit trap.
        de_evals=sum(steps_by_kind.values()) + total("extra_evals"), de_evals_kind="full", scene_bytes=4,
        unresolved=int((parts["status"] == UNRESOLVED).sum()), max_steps_used=int(parts["steps"].max()),
        passes=1, stages=1, step_caps=step_caps(s), loop_iterations_worst=loop_iterations(scene.n, s, effects),
        effects=effects.describe(), settings=s, hits=int(hit.sum()), color_part="shade_s",
    )
    return Frame(method="march", color=color, depth=parts["depth"], normal=parts["normal"], status=parts["status"],
                 steps=parts["steps"], stats=stats, maps=parts["maps"])


def _groups(size) -> tuple[int, int]:
    return -(-size[0] // WORKGROUP[0]), -(-size[1] // WORKGROUP[1])


class _Programs(gl.Pipeline):
    """The marcher and the colour pass of one level and set of effects; timed into ``setup``."""

    def build(self, n: int, s: dict, effects: Effects, setup: Timer) -> None:
        with setup("compile_s"):
            self.march = self.own(gl.program(description("march_lit.comp", n, s, effects)))
            self.colour = self.own(gl.program(colour_description(n, s, effects)))
        if effects.dof:  # the lens points are the effect's, not the camera's: set once
            self.march["u_lens"].write(lens_points(effects.lens_samples).astype("f4").tobytes())
        self.warm = False

    def scene_memory(self) -> dict:
        """The bytes the scene holds: the programs' uniforms (the level n and the effects are compiled in)."""
        return {"uniforms (camera, effects and march constants, every program)":
                gl.uniform_bytes(self.march) + gl.uniform_bytes(self.colour)}

    def first_run(self) -> float:
        """Run each program on one work group and wait (llvmpipe compiles at first use); the real run overwrites it."""
        start = time.perf_counter()
        self.march.run(1, 1)
        self.colour.run(1)
        gl.context().finish()
        self.warm = True
        return time.perf_counter() - start


class _Buffers(gl.Pipeline):
    """The result planes and the colour plane of one image size; timed into ``setup``."""

    def build(self, size: tuple, setup: Timer) -> None:
        ctx = gl.context()
        with setup("buffers_s"):
            count = size[0] * size[1]
            self.result = self.own(ctx.buffer(reserve=len(PLANES) * count * 4))
            self.colour = self.own(ctx.buffer(reserve=count * 4))
            ctx.finish()
        self.size = size
