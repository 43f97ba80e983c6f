"""Rasterization of the lit scene (``scenes.effects``): lights, hard shadows, SSAO, instanced copies, the orbit
trap and glow (in the colour pass), screen-space reflections and depth of field, kept (:class:`Kept`). Colour
is shaded on the GPU by the GLSL twins of ``scenes.lighting.radiance`` and ``scenes.shade`` at the point along
each pixel's ray, as trace shades, so only the visibility and occlusion inputs differ between the techniques.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene, lighting
from scenes.effects import GROUND_Y, MAX_LIGHTS, REPEAT_SPACING, ground_half, ground_triangles, tile_offsets
from scenes.lit_de import BOX_HALF
from scenes.scene import BACKGROUND, REFLECTIVITY
from scenes.scene import glsl_defines as shade_defines
from scenes.sierpinski import FACE_NORMALS, counts, mesh_bytes

from .. import gl
from ..frame import Frame, Timer, cost
from ..meshes import build_gpu_mesh
from ..samplers import lens_points
from . import common, shadow_maps, ssao
from .common import (
    clip_distances,
    cull_safe,
    depth_quantum,
    face_groups,
    read_plane,
    set_culling,
    set_ray_uniforms,
    view_projection,
)
from .geometry import light_frustum, lit_clip_planes
from .refusals import check_scene

# Face code -> normal: the bare scene's table (0 none, k + 1 face k) plus the ground's up.
GROUND_CODE = len(FACE_NORMALS) + 1
NORMAL_OF_CODE = np.concatenate([common.NORMAL_OF_CODE, [[0.0, 1.0, 0.0]]]).astype(np.float32)


def open(n: int, effects, *, near: float | None, far: float | None, depth_format: str, shadow_map: int,  # noqa: A001
         ssao_samples: int, dof_method: str = "accumulate") -> "Kept":
    """The lit scene's rasterizer kept for level ``n`` and ``effects`` (settings checked by ``renderers.raster``)."""
    return Kept(n, effects, {"near": near, "far": far, "depth_format": depth_format, "shadow_map": shadow_map,
                             "ssao_samples": ssao_samples, "dof_method": dof_method})


class Kept(gl.KeptPipelines):
    """The lit scene rasterized at one level with one set of effects, kept between frames.

    Built at the first frame: the lights' frusta, the mesh (faces grouped by
    direction), the copies' offsets and the ground, the programs of every
    pass, their vertex arrays, the shadow maps' targets and llvmpipe's first
    draw of each pass (``jit_s``). Built for the image size (again when it
    changes): the main pass's, the SSAO's and the colour's attachments. A
    camera sets the uniforms it changes (the view-projection, the clip planes
    that bracket what it sees, unless given, the ray uniforms, the SSAO's and
    the colour pass's camera) and whether back faces may be culled.

    ``shadow_map`` is the texels per side of each light's shadow map (hard
    shadows), ``ssao_samples`` the hemisphere samples a pixel of the SSAO pass
    (ao). The Frame has depth, normal and status of the first surface (the
    ground too, normal (0, 1, 0)); ``maps["ground"]``, ``maps["shadow"]``
    (hard shadows: a hit that does not see light 0) and ``maps["ao"]`` (ao:
    float32 in [0, 1], 1 on misses); the colour shaded as
    ``scenes.lighting.radiance`` then ``scenes.shade`` shade.

    The level-n mesh is drawn instanced, one instance per copy of the grid (``scenes.effects.tile_offsets``),
    plus the ground square once, with the scene camera; near and far bracket every copy the camera can see and
    the visible part of the ground (``geometry.lit_clip_planes``). Colour is shaded by
    ``scenes/glsl/lighting.glsl`` and ``shade.glsl``, in double as the host's rule, at the point along each
    pixel's ray (``camera.glsl``, the twin of ``Camera.directions``).

    Passes, each a draw timed in ``render_parts``:

    * ``shadow_map_s``: with hard shadows, one shadow map per light
      (:mod:`.shadow_maps`);
    * ``draw_s``: the main pass, which also looks each fragment up in every
      light's map (lit or blocked, with a slope-scaled bias);
    * ``ssao_s``: with ``ao``, screen-space ambient occlusion (:mod:`.ssao`);
    * ``shade_s``: the colour, one full-screen pass (``raster_shade.frag``) over
      the main pass's codes, distances and visibility and the SSAO; with the orbit
      trap it folds each surface point once, with glow it sphere-traces each
      missed pixel's ray with the DE (both ``lit_scene.glsl``, march's twins);
    * ``ssr_s``: with reflections, screen-space reflections (``ssr.frag``), an
      approximation: one bounce of what the screen shows;
    * ``lens_views_s``: with depth of field, ``lens_samples`` more main and colour
      passes, each a sheared frustum through one lens point, their colours'
      mean; or ``dof_blur_s`` (``dof_method="blur"``): one pass blurring the
      pinhole view by its circle of confusion (``dof_blur.frag``), an approximation.
    """

    def __init__(self, n: int, effects, settings: dict):
        super().__init__("raster", n, effects, settings)
        self.reversed_z = settings["depth_format"] == "float32"

    def _render(self, scene: Scene) -> Frame:
        check_scene(scene, **self.settings)
        return super()._render(scene)

    def level_pipeline(self, setup: Timer) -> "_Level":
        return _Level(self.n, self.effects, self.settings, setup)

    def size_pipeline(self, size: tuple, setup: Timer) -> "_Targets":
        return _Targets(size, self.settings["depth_format"], bool(self.effects.ao), bool(self.effects.reflections),
                        self.effects.dof and self.settings["dof_method"] == "blur", setup)

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        effects, level, targets, reversed_z = scene.effects, self.level, self.sized, self.reversed_z
        shadows, ao = bool(level.frusta), bool(effects.ao)
        near, far = clip_distances(self.settings["near"], self.settings["far"], lit_clip_planes(scene))
        _set_camera_uniforms(level, scene, near, far, reversed_z)
        cull = cull_safe(scene.camera.eye, scene.camera.basis()[0], near, tile_offsets(effects.copies))
        if not level.warm:
            setup.parts["jit_s"] = level.first_draws(targets, reversed_z, cull)
        span = Timer()
        if shadows:
            with span("shadow_map_s"):
                shadow_maps.draw(scene, level.shadow_program, level.shadow_vao, level.frusta, level.shadow_targets,
                                 4 * level.group)
        with span("draw_s"):
            _main_pass(scene, level, targets, reversed_z, cull)
        if ao:
            with span("ssao_s"):
                ssao.draw(scene, level.ssao_vao, targets.ao_fbo, targets.t, targets.code)
        with span("shade_s"):
            _shade_pass(scene, level, targets)
        if effects.reflections:
            with span("ssr_s"):
                _ssr_pass(scene, level, targets)
        with span("readback_s"):
            read = _read(scene, targets, shadows, ao)
        blur = effects.dof and self.settings["dof_method"] == "blur"
        if effects.dof and blur:  # the pinhole view, blurred by its depth
            with span("dof_blur_s"):
                _full_screen(scene, level.blur_vao, lambda ctx: _blur_state(ctx, targets))
                lens_colour = gl.rgb_of(read_plane(targets.blurred, scene.camera.size, np.uint8, components=4))
        elif effects.dof:  # the pinhole view gave the maps; the lens views give the colour
            with span("lens_views_s"):
                lens_colour = _lens_views(scene, level, targets, reversed_z, (near, far))
        with span("convert_s"):
            code, depth = read["rgba"][..., 3], np.ascontiguousarray(read["t"])
            status = (code != 0).astype(np.uint8)  # HIT is 1, MISS 0
            normal = np.take(NORMAL_OF_CODE, code, axis=0)
            color = gl.rgb_of(read["rgba"]) if not effects.dof else lens_colour
            maps = {"ground": code == GROUND_CODE}
            if shadows:
                maps["shadow"] = (status == 1) & (read["visible"][..., 0] <= 127)  # 255 lit, 0 blocked
            if ao:
                maps["ao"] = np.clip(read["ao"], 0.0, 1.0).astype(np.float32)

        frusta, lens = level.frusta, effects.lens_samples if effects.dof and not blur else 0
        return Frame(
            method="raster", color=color, depth=depth, normal=normal, status=status, maps=maps,
            stats=cost(
                setup.parts, span.parts,
                triangles=effects.copies * counts(scene.n)["triangles"] + len(ground_triangles()[1]),
                scene_bytes=level.bytes,
                near=near, far=far, depth_format=self.settings["depth_format"],
                depth_quantum=depth_quantum(near, far, reversed_z), culled=bool(cull),
                instances=effects.copies, effects=effects.describe(),
                passes_by_kind={"main": 1 + lens, "shadow_map": len(frusta), "ssao": int(ao), "shade": 1 + lens,
                                "ssr": int(bool(effects.reflections)), **({"dof_blur": 1} if blur else {})},
                lens_samples=lens,
                shadow_map=self.settings["shadow_map"] if shadows else 0,
                shadow_frustum_capped=any(f.capped for f in frusta),
                light_fov_deg=[float(f.camera.fov) for f in frusta],
                ssao_samples=self.settings["ssao_samples"] if ao else 0, color_part="shade_s",
                scene_memory=level.scene_memory(), image_memory=self.sized.memory(TARGET_PARTS),
            ),
        )


class _Level(gl.Pipeline):
    """Frusta, mesh, programs, vertex arrays and shadow targets of one level and set of effects; parts timed into ``setup``."""

    def build(self, n: int, effects, s: dict, setup: Timer) -> None:
        ctx = gl.context()
        shadows, ao = effects.shadows == "hard", bool(effects.ao)
        with setup("frusta_s"):  # the lights and the copies decide them, not the camera
            scene = Scene(n, effects=effects)
            self.frusta = [light_frustum(scene, k, s["shadow_map"]) for k in range(effects.lights)] if shadows else []
        vertices, faces, setup.parts["mesh_build_s"] = build_gpu_mesh(n)
        with setup("group_s"):
            grouped = face_groups(faces)
        del faces
        with setup("compile_s"):
            main_defines = {"MAX_LIGHTS": MAX_LIGHTS, "SHADOWS": int(shadows), **shadow_maps.LOOKUP_DEFINES}
            self.main_program = self.own(gl.program(gl.ProgramDescription(
                vertex_shader="raster_lit.vert", fragment_shader="raster_lit.frag", defines=main_defines)))
            if shadows:
                self.shadow_program = self.own(gl.program(shadow_maps.PROGRAM))
            if ao:
                self.ssao_program = self.own(gl.program(ssao.program_description(len(NORMAL_OF_CODE))))
            self.shade_program = self.own(gl.program(shade_description(n, effects)))
            if effects.reflections:
                self.ssr_program = self.own(gl.program(ssr_description()))
            if effects.dof and s["dof_method"] == "blur":
                self.blur_program = self.own(gl.program(blur_description(effects)))
        with setup("upload_s"):
            self._upload(ctx, n, effects, vertices, grouped)
            self.group = len(grouped) // 4
            self.tetra_vao, self.ground_vao = self._vertex_arrays(ctx, self.main_program)
            _set_light_uniforms(self.main_program, self.frusta)
            if shadows:
                self.shadow_vao = self._vertex_arrays(ctx, self.shadow_program)[0]
                self.shadow_targets = shadow_maps.targets(self.own, self.frusta, s["shadow_map"])
            if ao:
                self.ssao_vao = self.own(ctx.vertex_array(self.ssao_program, []))
                ssao.set_kernel(self.ssao_program, s["ssao_samples"], NORMAL_OF_CODE)
            self.shade_vao = self.own(ctx.vertex_array(self.shade_program, []))
            _set_shade_constants(self.shade_program)
            if hasattr(self, "blur_program"):
                self.blur_vao = self.own(ctx.vertex_array(self.blur_program, []))
                self.blur_program["u_colour"].value, self.blur_program["u_distance"].value = 0, 1
                self.blur_program["u_lens"].write(lens_points(effects.lens_samples).astype("f4").tobytes())
            if effects.reflections:
                self.ssr_vao = self.own(ctx.vertex_array(self.ssr_program, []))
                self.ssr_program["u_colour"].value, self.ssr_program["u_distance"].value = 0, 1
                self.ssr_program["u_normals"].write(NORMAL_OF_CODE.tobytes())
            ctx.finish()
        self.copies, self.warm = effects.copies, False

    def _upload(self, ctx, n: int, effects, vertices, grouped) -> None:
        """The mesh (faces grouped by direction), the copies' offsets, the ground and a zero offset."""
        ground_vertices, ground_faces = ground_triangles(effects.copies)
        offsets = tile_offsets(effects.copies).astype(np.float32)
        self.vbo, self.ibo = self.own(ctx.buffer(vertices)), self.own(ctx.buffer(grouped))
        self.offsets = self.own(ctx.buffer(offsets))
        self.ground_vbo, self.ground_ibo = self.own(ctx.buffer(ground_vertices)), self.own(ctx.buffer(ground_faces))
        self.zero = self.own(ctx.buffer(np.zeros(3, dtype=np.float32)))
        self.bytes = int(mesh_bytes(n) + ground_vertices.nbytes + ground_faces.nbytes + offsets.nbytes)

    def scene_memory(self) -> dict:
        """The bytes of the level's GL buffers and shadow maps, by part (:meth:`gl.Pipeline.memory`)."""
        parts = self.memory(LEVEL_PARTS)
        shadow_maps_bytes = parts.pop("other textures", 0)  # the shadow targets: the level's only unnamed textures
        return {**parts, **({"shadow maps": shadow_maps_bytes} if shadow_maps_bytes else {})}

    def _vertex_arrays(self, ctx, program) -> tuple:
        """(tetrahedra, ground) vertex arrays of ``program``: the offset is an instance attribute."""
        tetra = ctx.vertex_array(program, [(self.vbo, "3f", "in_position"), (self.offsets, "3f/i", "in_offset")],
                                 index_buffer=self.ibo, index_element_size=4)
        ground = ctx.vertex_array(program, [(self.ground_vbo, "3f", "in_position"), (self.zero, "3f/i", "in_offset")],
                                  index_buffer=self.ground_ibo, index_element_size=4)
        return self.own(tetra), self.own(ground)

    def first_draws(self, targets: "_Targets", reversed_z: bool, cull: bool) -> float:
        """First draw of every pass with its own state (llvmpipe compiles per state at first use): seconds.

        The main pass is drawn in both culling states, so that a camera that
        changes it compiles nothing inside its span."""
        ctx = gl.context()
        seconds = 0.0
        if self.frusta:
            shadow_maps.use_state(ctx, self.shadow_targets[0].fbo)
            seconds += gl.first_draw(self.shadow_vao)
        for state in (not cull, cull):
            _main_state(ctx, self, targets, reversed_z, state)
            for vao in (self.tetra_vao, self.ground_vao):
                seconds += gl.first_draw(vao)
        gl.clip_control(zero_to_one=False)
        if hasattr(self, "ssao_vao"):
            ssao.use_state(ctx, targets.ao_fbo, targets.t, targets.code)
            seconds += gl.first_draw(self.ssao_vao)
        _shade_state(ctx, targets)
        seconds += gl.first_draw(self.shade_vao)
        if hasattr(self, "ssr_vao"):
            _ssr_state(ctx, targets)
            seconds += gl.first_draw(self.ssr_vao)
        if hasattr(self, "blur_vao"):
            _blur_state(ctx, targets)
            seconds += gl.first_draw(self.blur_vao)
        self.warm = True
        return seconds


class _Targets(gl.Pipeline):
    """The main pass's attachments (face code, ray distance, per-light visibility, depth), the SSAO's and the
    colour pass's, for one image size; timed into ``setup``."""

    def build(self, size: tuple, depth_format: str, ao: bool, reflections: bool, dof_blur: bool, setup: Timer) -> None:
        ctx = gl.context()
        with setup("targets_s"):
            self.code = self.own(ctx.texture(size, 1, dtype="f1"))
            self.code.filter = (ctx.NEAREST, ctx.NEAREST)
            self.t = self.own(shadow_maps.float_target(ctx, size))
            self.visible = self.own(ctx.texture(size, 4, dtype="f1"))
            self.visible.filter = (ctx.NEAREST, ctx.NEAREST)
            self.depth = self.own(gl.depth_texture(size, depth_format))
            self.fbo = self.own(ctx.framebuffer(color_attachments=[self.code, self.t, self.visible],
                                                depth_attachment=self.depth))
            if ao:
                self.ao = self.own(shadow_maps.float_target(ctx, size))
                self.ao_fbo = self.own(ctx.framebuffer(color_attachments=[self.ao]))
            self.colour = self.own(ctx.texture(size, 4, dtype="f1"))
            self.colour_fbo = self.own(ctx.framebuffer(color_attachments=[self.colour]))
            if dof_blur:  # the depth blur's output
                self.blurred = self.own(ctx.texture(size, 4, dtype="f1"))
                self.blurred_fbo = self.own(ctx.framebuffer(color_attachments=[self.blurred]))
            if reflections:  # the screen-space reflections' output, read from the colour pass's
                self.reflected = self.own(ctx.texture(size, 4, dtype="f1"))
                self.reflected_fbo = self.own(ctx.framebuffer(color_attachments=[self.reflected]))
        self.size = size


# What each GL object of a level and of an image size is, as the frame's scene_memory / image_memory name it.
LEVEL_PARTS = {"vbo": "vertex buffer", "ibo": "index buffer", "offsets": "copies' offsets buffer",
               "ground_vbo": "ground vertex buffer", "ground_ibo": "ground index buffer", "zero": "zero offset buffer"}
TARGET_PARTS = {"code": "face code texture", "t": "distance texture", "visible": "visibility texture",
                "depth": "depth texture", "ao": "AO texture", "colour": "colour texture",
                "blurred": "blurred colour texture", "reflected": "reflected colour texture"}


def shade_description(n: int, effects) -> gl.ProgramDescription:
    """The colour pass: ``raster_shade.frag`` with the lighting's constants in double, the colour rule's and the effects'."""
    defines = {**lighting.glsl_defines(precision="float64"), **shade_defines(), "LIGHTS": effects.lights,
               "SHADOWS": int(effects.shadows == "hard"), "AO": int(bool(effects.ao)), "GROUND_CODE": GROUND_CODE,
               "NORMAL_CODES": len(NORMAL_OF_CODE), "ORBIT_TRAP": int(effects.orbit_trap), "GLOW": int(effects.glow),
               "DOF": int(effects.dof)}
    if effects.orbit_trap or effects.glow:  # lit_scene.glsl's level and grid: the trap folds the point in its own tile
        defines.update({"N_LEVEL": n, "SHAPE": 0, "LIT_SIDE": effects.side, "LIT_SPACING": repr(REPEAT_SPACING),
                        "LIT_BOX_HALF": repr(BOX_HALF), "LIT_GROUND_Y": repr(GROUND_Y),
                        "LIT_GROUND_HALF": repr(ground_half(effects.copies))})
    return gl.ProgramDescription(vertex_shader="fullscreen.vert", fragment_shader="raster_shade.frag",
                                 precision="float64", defines=defines)


def _set_camera_uniforms(level: _Level, scene: Scene, near: float, far: float, reversed_z: bool,
                         lens=None) -> None:
    """What a camera changes: the main pass's projection and ray uniforms, the SSAO's and the colour pass's camera
    (``lens``, ``(origin, shift)``: one lens view's, ``common.view_projection``)."""
    program = level.main_program
    program["u_view_projection"].write(view_projection(scene, near, far, reversed_z, lens).T.astype("f4").tobytes())
    shift = (0.0, 0.0) if lens is None else lens[1]
    set_ray_uniforms(program, scene, near, far, reversed_z, shift)
    if hasattr(level, "ssao_program"):
        ssao.set_camera(level.ssao_program, scene)
    if hasattr(level, "ssr_program"):  # the same camera uniforms as the SSAO's
        ssao.set_camera(level.ssr_program, scene)
    if hasattr(level, "blur_program"):
        cam = scene.camera
        level.blur_program["u_tan"].value = (cam.tan_half_fov * cam.width / cam.height, cam.tan_half_fov)
    cam = scene.camera
    f, r, u = cam.basis()
    shade = level.shade_program
    eye = cam.eye if lens is None else lens[0]
    for name, value in (("u_eye", eye), ("u_forward", f), ("u_right", r), ("u_up", u)):
        shade[name].write(np.asarray(value, dtype=np.float64).tobytes())
    if "u_lens_shift" in shade:
        shade["u_lens_shift"].write(np.asarray(shift, dtype=np.float64).tobytes())
    shade["u_tan_half_fov"].write(np.float64(cam.tan_half_fov).tobytes())
    shade["u_size"].value = cam.size


# A lens view's clip planes: the pinhole's, widened by this factor each way, as its frustum is sheared off the
# pinhole's by at most the aperture (the planes only bound depth; reversed-Z float32 keeps its precision).
LENS_CLIP_MARGIN = 1.25


def _lens_views(scene: Scene, level: _Level, targets: "_Targets", reversed_z: bool, planes: tuple) -> np.ndarray:
    """The thin lens's colour: the mean of ``lens_samples`` views, each a sheared frustum from one lens point
    (``Camera.lens_rays``) with the plane in focus fixed, drawn (main and colour pass) and read back."""
    effects, cam = scene.effects, scene.camera
    f, r, u = cam.basis()
    near, far = planes[0] / LENS_CLIP_MARGIN, planes[1] * LENS_CLIP_MARGIN
    total = np.zeros((cam.height, cam.width, 3))
    for point in lens_points(effects.lens_samples):
        origin = np.asarray(cam.eye) + effects.aperture * (point[0] * r + point[1] * u)
        shift = (effects.aperture * point[0] / effects.focus, effects.aperture * point[1] / effects.focus)
        _set_camera_uniforms(level, scene, near, far, reversed_z, lens=(origin, shift))
        cull = cull_safe(origin, f, near, tile_offsets(effects.copies))
        _main_pass(scene, level, targets, reversed_z, cull)
        _shade_pass(scene, level, targets)
        total += gl.rgb_of(read_plane(targets.colour, cam.size, np.uint8, components=4))
    # Each view is quantised to 8 bits before the mean: within half a level of the mean radiance's colour.
    return np.round(total / effects.lens_samples).astype(np.uint8)


# Screen-space reflections: steps a mirror ray may take (each 1.5 pixel footprints at its distance; a ray across
# a 600-pixel frame takes ~400).
SSR_STEPS = 512


def ssr_description() -> gl.ProgramDescription:
    """The screen-space reflections: ``ssr.frag`` over a full-screen triangle, with the mirror's constants."""
    defines = {"NORMAL_CODES": len(NORMAL_OF_CODE), "GROUND_CODE": GROUND_CODE,
               "REFLECTIVITY": repr(float(REFLECTIVITY)), "SSR_STEPS": SSR_STEPS,
               "SKY_RGB": "vec3(" + ", ".join(repr(float(v)) for v in BACKGROUND / 255.0) + ")"}
    return gl.ProgramDescription(vertex_shader="fullscreen.vert", fragment_shader="ssr.frag", defines=defines)


def blur_description(effects) -> gl.ProgramDescription:
    """The depth blur (``dof_blur.frag``) with the lens's constants."""
    defines = {"DOF_SAMPLES": effects.lens_samples, "DOF_APERTURE": repr(float(effects.aperture)),
               "DOF_FOCUS": repr(float(effects.focus))}
    return gl.ProgramDescription(vertex_shader="fullscreen.vert", fragment_shader="dof_blur.frag", defines=defines)


def _over_colour_state(ctx, targets: "_Targets", fbo) -> None:
    """Into ``fbo``, no depth test nor culling, reading the colour pass's image (unit 0) and the distances (1):
    the state of the passes after the colour pass (the depth blur, the screen-space reflections)."""
    fbo.use()
    ctx.disable(ctx.DEPTH_TEST)
    ctx.disable(ctx.CULL_FACE)
    targets.colour.use(location=0)
    targets.t.use(location=1)


def _blur_state(ctx, targets: "_Targets") -> None:
    _over_colour_state(ctx, targets, targets.blurred_fbo)


def _ssr_state(ctx, targets: "_Targets") -> None:
    _over_colour_state(ctx, targets, targets.reflected_fbo)


def _ssr_pass(scene: Scene, level: _Level, targets: "_Targets") -> None:
    """The screen-space reflections over the colour pass's image, one full-screen triangle; waits for it."""
    _full_screen(scene, level.ssr_vao, lambda ctx: _ssr_state(ctx, targets))


def _set_light_uniforms(program, frusta: list) -> None:
    """The main pass's shadow lookup: each light's map, frustum and position (none without shadows)."""
    if not frusta:
        return
    lights = len(frusta)
    pad = MAX_LIGHTS - lights  # unused slots repeat light 0: never read (k < u_lights)
    program["u_lights"].value = lights
    program["u_shadow_maps"].write(np.array(list(range(lights)) + [0] * pad, dtype="i4").tobytes())
    matrices = [f.view_projection.T for f in frusta] + [frusta[0].view_projection.T] * pad
    program["u_light_view_projection"].write(np.array(matrices, dtype="f4").tobytes())
    positions = [f.camera.eye for f in frusta] + [frusta[0].camera.eye] * pad
    program["u_light_positions"].write(np.array(positions, dtype="f4").tobytes())
    program["u_texel_angle"].write(np.array([f.texel_angle for f in frusta] + [0.0] * pad, dtype="f4").tobytes())


def _set_shade_constants(program) -> None:
    """The colour pass's texture units and code -> normal table (the host's float32 table, in double)."""
    for unit, name in enumerate(("u_code", "u_distance", "u_visible", "u_ao")):
        if name in program:
            program[name].value = unit
    program["u_normals"].write(NORMAL_OF_CODE.astype(np.float64).tobytes())


def _main_state(ctx, level: _Level, targets: "_Targets", reversed_z: bool, cull: bool) -> None:
    targets.fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = ">" if reversed_z else "<"
    gl.clip_control(zero_to_one=reversed_z)
    set_culling(ctx, cull)
    for k, target in enumerate(getattr(level, "shadow_targets", [])):
        target.map.use(location=k)


def _main_pass(scene: Scene, level: _Level, targets: "_Targets", reversed_z: bool, cull: bool) -> None:
    """The copies, four instanced draws by face direction, then the ground once (unculled: seen from either side)."""
    ctx = gl.context()
    cam = scene.camera
    program = level.main_program
    _main_state(ctx, level, targets, reversed_z, cull)
    ctx.viewport = (0, 0, cam.width, cam.height)
    targets.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if reversed_z else 1.0)
    gl.clear_to_infinity(targets.fbo, 1)
    group = level.group
    for k in range(len(FACE_NORMALS)):
        program["u_face_code"].value = (k + 1) / 255.0
        _set_normal(program, FACE_NORMALS[k])
        level.tetra_vao.render(vertices=3 * group, first=3 * group * k, instances=scene.effects.copies)
    program["u_face_code"].value = GROUND_CODE / 255.0
    _set_normal(program, NORMAL_OF_CODE[GROUND_CODE])
    ctx.disable(ctx.CULL_FACE)
    level.ground_vao.render()
    ctx.finish()
    gl.clip_control(zero_to_one=False)


def _set_normal(program, normal) -> None:
    # Only the shadow lookup reads the normal: without shadows the compiler drops it.
    if "u_normal" in program:
        program["u_normal"].value = tuple(float(v) for v in normal)


def _shade_state(ctx, targets: "_Targets") -> None:
    """Into the colour target, no depth test nor culling, reading the main pass's (and the SSAO's) textures."""
    targets.colour_fbo.use()
    ctx.disable(ctx.DEPTH_TEST)
    ctx.disable(ctx.CULL_FACE)
    for unit, texture in enumerate((targets.code, targets.t, targets.visible, getattr(targets, "ao", None))):
        if texture is not None:
            texture.use(location=unit)


def _shade_pass(scene: Scene, level: _Level, targets: "_Targets") -> None:
    """The colour of every pixel, one full-screen triangle; waits for it."""
    _full_screen(scene, level.shade_vao, lambda ctx: _shade_state(ctx, targets))


def _full_screen(scene: Scene, vao, use_state) -> None:
    """One full-screen triangle of ``vao`` in the state ``use_state(ctx)`` sets, over the image; waits for it."""
    ctx = gl.context()
    use_state(ctx)
    ctx.viewport = (0, 0, scene.camera.width, scene.camera.height)
    vao.render(vertices=3)
    ctx.finish()


def _read(scene: Scene, targets: "_Targets", shadows: bool, ao: bool) -> dict:
    """Colour with face code, ray distance, and (where drawn) per-light visibility and ao, each (H, W[, C]) rows from the top."""
    size = scene.camera.size
    colour = getattr(targets, "reflected", targets.colour)  # after the screen-space reflections where drawn
    out = {"rgba": read_plane(colour, size, np.uint8, components=4), "t": read_plane(targets.t, size, np.float32)}
    if shadows:
        out["visible"] = read_plane(targets.visible, size, np.uint8, components=4)
    if ao:
        out["ao"] = read_plane(targets.ao, size, np.float32)
    return out
