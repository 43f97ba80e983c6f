"""Rasterization of the bare scene: the level-n mesh drawn once, visibility from a depth buffer.

The depth value of each pixel is turned back into the distance ``t`` along
its ray. Near and far hug the circumsphere of the object (radius sqrt(3)
about the origin) so the buffer's resolution is spent where the object is;
the resulting error is reported in ``stats["depth_quantum"]``.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from scenes import Scene, shade
from scenes.sierpinski import counts, mesh_bytes

from .. import gl
from ..frame import HIT, MISS, Frame, Timer, cost
from ..meshes import gpu_mesh
from .common import (
    NORMAL_OF_CODE,
    clip_distances,
    clip_planes,
    cull_safe,
    depth_quantum,
    face_groups,
    read_plane,
    set_culling,
    set_ray_uniforms,
    view_projection,
)


def render(scene: Scene, *, near: float | None, far: float | None, depth_format: str, supersample: int) -> Frame:
    """Rasterize the bare ``scene`` (settings checked by ``renderers.raster``) and return its Frame.

    ``supersample`` k > 1 draws k x k samples per pixel on a regular grid and
    resolves them: colour is their mean, ``coverage`` their hit fraction,
    status HIT where at least half hit, depth and normal those of the hit
    sample nearest the pixel centre.
    """
    if supersample > 1:
        return _supersampled(scene, supersample, near=near, far=far, depth_format=depth_format)
    near, far = clip_distances(near, far, clip_planes(scene))
    reversed_z = depth_format == "float32"
    setup = Timer()
    with _Pipeline(scene, near, far, depth_format, setup) as pipeline:
        span = Timer()
        with span("draw_s"):
            _draw(scene, pipeline, reversed_z)
        with span("readback_s"):
            code = read_plane(pipeline.face_tex, scene.camera.size, np.uint8)
            t = read_plane(pipeline.t_tex, scene.camera.size, np.float32)
        with span("convert_s"):
            # The fragment shader wrote the distance along the ray (+inf where nothing was drawn).
            status = (code != 0).astype(np.uint8)  # HIT is 1, MISS 0
            depth = np.ascontiguousarray(t)
            normal = np.take(NORMAL_OF_CODE, code, axis=0)

    return Frame(
        method="raster",
        color=shade(normal, status),
        depth=depth,
        normal=normal,
        status=status,
        stats=cost(
            setup.parts,
            span.parts,
            triangles=counts(scene.n)["triangles"],
            scene_bytes=mesh_bytes(scene.n),
            near=near,
            far=far,
            depth_format=depth_format,
            depth_quantum=depth_quantum(near, far, reversed_z),
            culled=bool(pipeline.cull),
        ),
    )


class _Pipeline(gl.Pipeline):
    """Mesh, program, buffers and framebuffer, with llvmpipe's JIT forced; each part timed into ``setup``."""

    def build(self, scene: Scene, near: float, far: float, depth_format: str, setup: Timer) -> None:
        ctx = gl.context()
        cam = scene.camera
        vertices, faces, mesh_build_s = gpu_mesh(scene.n)
        setup.parts["mesh_build_s"] = mesh_build_s
        with setup("group_s"):
            grouped = face_groups(scene.n)
        with setup("compile_s"):
            self.program = self.own(gl.program(gl.ProgramDescription(vertex_shader="raster.vert",
                                                                      fragment_shader="raster.frag")))
        reversed_z = depth_format == "float32"
        with setup("upload_s"):
            vbo = self.own(ctx.buffer(vertices))
            ibo = self.own(ctx.buffer(grouped))
            self.vao = self.own(ctx.vertex_array(self.program, [(vbo, "3f", "in_position")], index_buffer=ibo,
                                                 index_element_size=4))
            self.face_tex = self.own(ctx.texture(cam.size, 1, dtype="f1"))
            self.t_tex = self.own(ctx.texture(cam.size, 1, dtype="f4"))
            depth_tex = self.own(gl.depth_texture(cam.size, depth_format))
            self.fbo = self.own(ctx.framebuffer(color_attachments=[self.face_tex, self.t_tex],
                                                depth_attachment=depth_tex))
            self.program["u_view_projection"].write(
                view_projection(scene, near, far, reversed_z).T.astype("f4").tobytes())
            set_ray_uniforms(self.program, scene, near, far, reversed_z)
            ctx.finish()
        self.group = len(grouped) // 4
        self.fbo.use()
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = ">" if reversed_z else "<"
        self.cull = cull_safe(cam.eye, cam.basis()[0], near, np.zeros((1, 3)))
        set_culling(ctx, self.cull)
        gl.clip_control(zero_to_one=reversed_z)
        setup.parts["jit_s"] = gl.first_draw(self.vao)
        gl.clip_control(zero_to_one=False)


def _draw(scene: Scene, pipeline: _Pipeline, reversed_z: bool) -> None:
    """The four face groups, each with its face code, into the cleared framebuffer; waits for them."""
    ctx = gl.context()
    cam = scene.camera
    gl.clip_control(zero_to_one=reversed_z)
    ctx.viewport = (0, 0, cam.width, cam.height)
    pipeline.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if reversed_z else 1.0)
    gl.clear_to_infinity(pipeline.fbo, 1)
    group = pipeline.group
    code = pipeline.program["u_face_code"]
    for k in range(4):
        code.value = (k + 1) / 255.0
        pipeline.vao.render(vertices=3 * group, first=3 * group * k)
    ctx.finish()
    gl.clip_control(zero_to_one=False)


def _supersampled(scene: Scene, k: int, **settings) -> Frame:
    """The frame drawn at k times the size, each pixel resolved from its k x k samples."""
    cam = scene.camera
    fine = render(Scene(scene.n, replace(cam, width=cam.width * k, height=cam.height * k)), supersample=1, **settings)
    h, w = cam.height, cam.width
    start = time.perf_counter()

    def blocks(a):
        return a.reshape(h, k, w, k, *a.shape[2:]).swapaxes(1, 2).reshape(h, w, k * k, *a.shape[2:])

    hit = blocks(fine.status == HIT)
    coverage = hit.mean(axis=2)
    # Sub-samples ordered by distance from the pixel centre; take the nearest hit.
    offsets = (np.arange(k) + 0.5) / k - 0.5
    rank = np.argsort((offsets[:, None] ** 2 + offsets[None, :] ** 2).ravel(), kind="stable")
    first = np.argmax(hit[:, :, rank], axis=2)
    pick = rank[first][..., None]
    status = np.where(coverage >= 0.5, HIT, MISS).astype(np.uint8)
    depth = np.take_along_axis(blocks(fine.depth), pick, axis=2)[..., 0]
    normal = np.take_along_axis(blocks(fine.normal), pick[..., None], axis=2)[:, :, 0]
    depth = np.where(status == HIT, depth, np.inf).astype(np.float32)
    normal = np.where(status[..., None] == HIT, normal, 0.0).astype(np.float32)
    color = np.round(blocks(fine.color).astype(np.float64).mean(axis=2)).astype(np.uint8)
    resolve_s = time.perf_counter() - start
    stats = dict(fine.stats, supersample=k)
    stats["render_parts"] = {**fine.stats["render_parts"], "resolve_s": resolve_s}  # the resolve is on the clock too
    stats["render_s"] += resolve_s
    stats["total_s"] += resolve_s
    return Frame(method="raster", color=color, depth=depth, normal=normal, status=status,
                 coverage=coverage.astype(np.float32), stats=stats)
