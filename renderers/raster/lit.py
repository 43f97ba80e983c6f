"""Rasterization of the lit scene (``scenes.effects``): lights, hard shadows, SSAO and instanced copies.

The level-n mesh is drawn instanced, one instance per copy of the grid
(``scenes.effects.tile_offsets``), plus the ground square once, with the
scene camera; near and far bracket every copy the camera can see and the
visible part of the ground (``geometry.lit_clip_planes``). Colour is shaded on
the host by ``scenes.lighting.radiance``, as trace shades, so only the
visibility and occlusion inputs differ between the techniques.

Passes, each a draw timed in ``render_parts``:

* ``shadow_map_s``: with hard shadows, one shadow map per light
  (:mod:`.shadow_maps`);
* ``draw_s``: the main pass, which also looks each fragment up in every
  light's map (lit or blocked, with a slope-scaled bias);
* ``ssao_s``: with ``ao``, screen-space ambient occlusion (:mod:`.ssao`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes import Scene, shade
from scenes.effects import MAX_LIGHTS, ground_triangles, tile_offsets
from scenes.lighting import radiance
from scenes.sierpinski import FACE_NORMALS, counts, mesh_bytes

from .. import gl
from ..frame import Frame, Timer, cost
from ..meshes import gpu_mesh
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

# Face code -> normal: the bare scene's table (0 none, k + 1 face k) plus the ground's up.
GROUND_CODE = len(FACE_NORMALS) + 1
NORMAL_OF_CODE = np.concatenate([common.NORMAL_OF_CODE, [[0.0, 1.0, 0.0]]]).astype(np.float32)


def render(scene: Scene, *, near: float | None, far: float | None, depth_format: str, shadow_map: int,
           ssao_samples: int) -> Frame:
    """Rasterize the lit ``scene`` (settings checked by ``renderers.raster``) and return its Frame.

    ``shadow_map`` is the texels per side of each light's shadow map (hard
    shadows), ``ssao_samples`` the hemisphere samples a pixel of the SSAO pass
    (ao). The Frame has depth, normal and status of the first surface (the
    ground too, normal (0, 1, 0)); ``maps["ground"]``, ``maps["shadow"]``
    (hard shadows: a hit that does not see light 0) and ``maps["ao"]`` (ao:
    float32 in [0, 1], 1 on misses); the colour shaded by
    ``scenes.lighting.radiance``.
    """
    effects = scene.effects
    near, far = clip_distances(near, far, lit_clip_planes(scene))
    shadows, ao = effects.shadows == "hard", bool(effects.ao)
    reversed_z = depth_format == "float32"
    setup = Timer()
    with setup("frusta_s"):
        frusta = [light_frustum(scene, k, shadow_map) for k in range(effects.lights)] if shadows else []
    with _Pipeline(scene, near, far, depth_format, frusta, shadow_map, ssao_samples, setup) as pipeline:
        span = Timer()
        if shadows:
            with span("shadow_map_s"):
                shadow_maps.draw(scene, pipeline.shadow_program, pipeline.shadow_vao, frusta, pipeline.shadow_targets,
                                 4 * pipeline.group)
        with span("draw_s"):
            _main_pass(scene, pipeline, reversed_z)
        if ao:
            with span("ssao_s"):
                ssao.draw(scene, pipeline.ssao_vao, pipeline.ao_fbo, pipeline.main.t, pipeline.main.code)
        with span("readback_s"):
            read = _read(scene, pipeline, shadows, ao)
    with span("convert_s"):
        code, depth = read["code"], np.ascontiguousarray(read["t"])
        status = (code != 0).astype(np.uint8)  # HIT is 1, MISS 0
        normal = np.take(NORMAL_OF_CODE, code, axis=0)
        maps = {"ground": code == GROUND_CODE}
        visibility = None
        if shadows:
            visibility = read["visible"][..., : effects.lights] > 127  # 255 lit, 0 blocked
            maps["shadow"] = (status == 1) & ~visibility[..., 0]
        if ao:
            maps["ao"] = np.clip(read["ao"], 0.0, 1.0).astype(np.float32)
    with span("shade_s"):
        value = _radiance(scene, depth, normal, status == 1, maps, visibility)

    return Frame(
        method="raster", color=shade(normal, status, value=value), depth=depth, normal=normal, status=status,
        maps=maps,
        stats=cost(
            setup.parts, span.parts,
            triangles=effects.copies * counts(scene.n)["triangles"] + len(ground_triangles()[1]),
            scene_bytes=pipeline.bytes,
            near=near, far=far, depth_format=depth_format,
            depth_quantum=depth_quantum(near, far, reversed_z), culled=bool(pipeline.cull),
            instances=effects.copies, effects=effects.describe(),
            passes_by_kind={"main": 1, "shadow_map": len(frusta), "ssao": int(ao)},
            shadow_map=shadow_map if shadows else 0,
            shadow_frustum_capped=any(f.capped for f in frusta),
            light_fov_deg=[float(f.camera.fov) for f in frusta],
            ssao_samples=ssao_samples if ao else 0,
        ),
    )


@dataclass
class _MainTargets:
    """The main pass's attachments: face code, ray distance, per-light visibility, depth."""

    code: object
    t: object
    visible: object
    depth: object
    fbo: object


class _Pipeline(gl.Pipeline):
    """Programs, buffers, targets and vertex arrays, with llvmpipe's JIT forced for each pass; parts timed into ``setup``."""

    def build(self, scene: Scene, near: float, far: float, depth_format: str, frusta: list, texels: int,
              samples: int, setup: Timer) -> None:
        ctx = gl.context()
        shadows, ao = bool(frusta), bool(scene.effects.ao)
        reversed_z = depth_format == "float32"
        setup.parts["mesh_build_s"] = gpu_mesh(scene.n)[2]
        with setup("group_s"):
            face_groups(scene.n)
        with setup("compile_s"):
            main_defines = {"MAX_LIGHTS": MAX_LIGHTS, "SHADOWS": int(shadows), **shadow_maps.LOOKUP_DEFINES}
            self.main_program = self.own(gl.program(gl.ProgramDescription(
                vertex_shader="raster_lit.vert", fragment_shader="raster_lit.frag", defines=main_defines)))
            if shadows:
                self.shadow_program = self.own(gl.program(shadow_maps.PROGRAM))
            if ao:
                self.ssao_program = self.own(gl.program(ssao.program_description(len(NORMAL_OF_CODE))))
        with setup("upload_s"):
            self._upload(ctx, scene)
            self.group, self.frusta = len(face_groups(scene.n)) // 4, frusta
            self.tetra_vao, self.ground_vao = self._vertex_arrays(ctx, self.main_program)
            self.main = self._main_targets(ctx, scene.camera.size, depth_format)
            _set_main_uniforms(self.main_program, scene, near, far, reversed_z, frusta)
            if shadows:
                self.shadow_vao = self._vertex_arrays(ctx, self.shadow_program)[0]
                self.shadow_targets = shadow_maps.targets(self.own, frusta, texels)
            if ao:
                self.ssao_vao = self.own(ctx.vertex_array(self.ssao_program, []))
                self.ao = self.own(shadow_maps.float_target(ctx, scene.camera.size))
                self.ao_fbo = self.own(ctx.framebuffer(color_attachments=[self.ao]))
                ssao.set_uniforms(self.ssao_program, scene, samples, NORMAL_OF_CODE)
            ctx.finish()
        self.cull = cull_safe(scene.camera.eye, scene.camera.basis()[0], near, tile_offsets(scene.effects.copies))
        setup.parts["jit_s"] = self._warm(ctx, reversed_z)

    def _upload(self, ctx, scene: Scene) -> None:
        """The mesh (faces grouped by direction), the copies' offsets, the ground and a zero offset."""
        vertices = gpu_mesh(scene.n)[0]
        ground_vertices, ground_faces = ground_triangles(scene.effects.copies)
        offsets = tile_offsets(scene.effects.copies).astype(np.float32)
        self.vbo, self.ibo = self.own(ctx.buffer(vertices)), self.own(ctx.buffer(face_groups(scene.n)))
        self.offsets = self.own(ctx.buffer(offsets))
        self.ground_vbo, self.ground_ibo = self.own(ctx.buffer(ground_vertices)), self.own(ctx.buffer(ground_faces))
        self.zero = self.own(ctx.buffer(np.zeros(3, dtype=np.float32)))
        self.bytes = int(mesh_bytes(scene.n) + ground_vertices.nbytes + ground_faces.nbytes + offsets.nbytes)

    def _vertex_arrays(self, ctx, program) -> tuple:
        """(tetrahedra, ground) vertex arrays of ``program``: the offset is an instance attribute."""
        tetra = ctx.vertex_array(program, [(self.vbo, "3f", "in_position"), (self.offsets, "3f/i", "in_offset")],
                                 index_buffer=self.ibo, index_element_size=4)
        ground = ctx.vertex_array(program, [(self.ground_vbo, "3f", "in_position"), (self.zero, "3f/i", "in_offset")],
                                  index_buffer=self.ground_ibo, index_element_size=4)
        return self.own(tetra), self.own(ground)

    def _main_targets(self, ctx, size, depth_format: str) -> _MainTargets:
        code = self.own(ctx.texture(size, 1, dtype="f1"))
        code.filter = (ctx.NEAREST, ctx.NEAREST)
        t = self.own(shadow_maps.float_target(ctx, size))
        visible = self.own(ctx.texture(size, 4, dtype="f1"))
        depth = self.own(gl.depth_texture(size, depth_format))
        fbo = self.own(ctx.framebuffer(color_attachments=[code, t, visible], depth_attachment=depth))
        return _MainTargets(code, t, visible, depth, fbo)

    def _warm(self, ctx, reversed_z: bool) -> float:
        """First draw of every pass with its own state (llvmpipe compiles per state at first use): seconds."""
        seconds = 0.0
        if self.frusta:
            shadow_maps.use_state(ctx, self.shadow_targets[0].fbo)
            seconds += gl.first_draw(self.shadow_vao)
        _main_state(ctx, self, reversed_z)
        for vao in (self.tetra_vao, self.ground_vao):
            seconds += gl.first_draw(vao)
        gl.clip_control(zero_to_one=False)
        if hasattr(self, "ssao_vao"):
            ssao.use_state(ctx, self.ao_fbo, self.main.t, self.main.code)
            seconds += gl.first_draw(self.ssao_vao)
        return seconds


def _set_main_uniforms(program, scene: Scene, near: float, far: float, reversed_z: bool, frusta: list) -> None:
    program["u_view_projection"].write(view_projection(scene, near, far, reversed_z).T.astype("f4").tobytes())
    set_ray_uniforms(program, scene, near, far, reversed_z)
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


def _main_state(ctx, pipeline: _Pipeline, reversed_z: bool) -> None:
    pipeline.main.fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = ">" if reversed_z else "<"
    gl.clip_control(zero_to_one=reversed_z)
    set_culling(ctx, pipeline.cull)
    for k, target in enumerate(getattr(pipeline, "shadow_targets", [])):
        target.map.use(location=k)


def _main_pass(scene: Scene, pipeline: _Pipeline, reversed_z: bool) -> None:
    """The copies, four instanced draws by face direction, then the ground once (unculled: seen from either side)."""
    ctx = gl.context()
    cam = scene.camera
    program = pipeline.main_program
    _main_state(ctx, pipeline, reversed_z)
    ctx.viewport = (0, 0, cam.width, cam.height)
    pipeline.main.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if reversed_z else 1.0)
    gl.clear_to_infinity(pipeline.main.fbo, 1)
    group = pipeline.group
    for k in range(len(FACE_NORMALS)):
        program["u_face_code"].value = (k + 1) / 255.0
        _set_normal(program, FACE_NORMALS[k])
        pipeline.tetra_vao.render(vertices=3 * group, first=3 * group * k, instances=scene.effects.copies)
    program["u_face_code"].value = GROUND_CODE / 255.0
    _set_normal(program, NORMAL_OF_CODE[GROUND_CODE])
    ctx.disable(ctx.CULL_FACE)
    pipeline.ground_vao.render()
    ctx.finish()
    gl.clip_control(zero_to_one=False)


def _set_normal(program, normal) -> None:
    # Only the shadow lookup reads the normal: without shadows the compiler drops it.
    if "u_normal" in program:
        program["u_normal"].value = tuple(float(v) for v in normal)


def _read(scene: Scene, pipeline: _Pipeline, shadows: bool, ao: bool) -> dict:
    """Face code, ray distance, and (where drawn) per-light visibility and ao, each (H, W[, C]) rows from the top."""
    size = scene.camera.size
    out = {"code": read_plane(pipeline.main.code, size, np.uint8), "t": read_plane(pipeline.main.t, size, np.float32)}
    if shadows:
        out["visible"] = read_plane(pipeline.main.visible, size, np.uint8, components=4)
    if ao:
        out["ao"] = read_plane(pipeline.ao, size, np.float32)
    return out


def _radiance(scene: Scene, depth, normal, hit, maps: dict, visibility) -> np.ndarray:
    """(H, W, 3) linear radiance of the hit pixels (0 elsewhere) at eye + direction * depth."""
    cam = scene.camera
    points = np.asarray(cam.eye) + cam.directions()[hit] * depth[hit, None].astype(np.float64)
    value = np.zeros(depth.shape + (3,))
    value[hit] = radiance(points, normal[hit], maps["ground"][hit], scene.effects,
                          visibility=None if visibility is None else visibility[hit].astype(np.float64),
                          ao=maps["ao"][hit] if "ao" in maps else None)
    return value
