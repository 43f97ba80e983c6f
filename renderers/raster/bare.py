"""Rasterization of the bare scene: the level-n mesh drawn once, visibility from a depth buffer, kept
(:class:`Kept`, ``renderers.open``): the mesh, its buffers and the program for the level, the attachments for
the image size; a new camera only sets uniforms.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from scenes import Scene
from scenes.scene import BACKGROUND
from scenes.scene import glsl_defines as shade_defines
from scenes.sierpinski import counts, mesh_bytes

from .. import gl
from ..frame import HIT, MISS, Frame, Timer, cost
from ..meshes import build_gpu_mesh, check_fits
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
from .culling import Culler
from .occlusion import Occlusion
from .refusals import check_scene


def open(n: int, *, near: float | None, far: float | None, depth_format: str, supersample: int,  # noqa: A001
         occlusion: bool = False, host_culling: bool = True, small_faces: bool = True) -> "Kept":
    """The bare scene's rasterizer kept for level ``n`` (settings checked by ``renderers.raster``): see :class:`Kept`."""
    return Kept(n, {"near": near, "far": far, "depth_format": depth_format, "supersample": supersample,
                    "occlusion": occlusion, "host_culling": host_culling, "small_faces": small_faces})


class Kept(gl.KeptPipelines):
    """The bare scene rasterized at one level, kept between frames.

    Built at the first frame: the mesh (built, grouped by face direction and
    uploaded; the host's copy is let go), the program, the vertex array and
    llvmpipe's first draw in each culling state (``jit_s``). Built for the
    image size (again when it changes): the colour, distance and depth
    attachments and their framebuffer. A camera after that sets the uniforms
    it changes: the view-projection, the clip planes that hug the object from
    that eye (``near``/``far`` unless given), the ray uniforms and whether
    back faces may be culled.

    ``supersample`` k > 1 draws k x k samples per pixel on a regular grid and
    resolves them: colour is their mean, ``coverage`` their hit fraction,
    status HIT where at least half hit, depth and normal those of the hit
    sample nearest the pixel centre.

    The depth value of each pixel is turned back into the distance ``t`` along its ray. Near and far hug the
    circumsphere of the object (radius sqrt(3) about the origin) so the buffer's resolution is spent where the
    object is; the resulting error is reported in ``stats["depth_quantum"]``. The fragment shader writes the
    pixel's colour too (``scenes/glsl/shade.glsl``, the twin of ``scenes.shade``), with the face code in its
    alpha, so the picture is inside the span (``draw_shade_s``).

    What is drawn: the faces the host culling keeps (``host_culling``,
    :mod:`.culling`), in waves of subtrees nearest first, each wave's
    subtrees that an occlusion query finds hidden left out (``occlusion``,
    :mod:`.occlusion`); either off draws the same frame. The frame's draws
    are kept (:meth:`drawn_faces`).
    """

    def __init__(self, n: int, settings: dict):
        super().__init__("raster", n, None, settings)
        self.reversed_z = settings["depth_format"] == "float32"
        self.last_draws = []

    def _render(self, scene: Scene) -> Frame:
        check_scene(scene, **self.settings)
        k = self.settings["supersample"]
        if k == 1:
            return super()._render(scene)
        cam = scene.camera
        fine = super()._render(Scene(scene.n, replace(cam, width=cam.width * k, height=cam.height * k)))
        return _resolved(fine, scene, k)

    def drawn_faces(self) -> np.ndarray:
        """(M, 3) int32: the faces the last frame handed llvmpipe, in its order (the mesh's vertex indices)."""
        level, rows = self.level, []
        for _, vao, first, count in self.last_draws:
            if vao is level.vao:
                rows.append(level.culler.grouped.reshape(-1, 3)[first:first + count])
            else:
                data = level.kept_ibo.read(size=12 * count, offset=12 * first)
                rows.append(np.frombuffer(data, dtype=np.int32).reshape(-1, 3))
        return np.concatenate(rows) if rows else np.zeros((0, 3), dtype=np.int32)

    def level_pipeline(self, setup: Timer) -> "_Level":
        return _Level(self.n, setup)

    def size_pipeline(self, size: tuple, setup: Timer) -> "_Targets":
        return _Targets(size, self.settings["depth_format"], setup)

    def draw(self, scene: Scene, setup: Timer) -> Frame:
        level, targets, reversed_z = self.level, self.sized, self.reversed_z
        near, far = clip_distances(self.settings["near"], self.settings["far"], clip_planes(scene))
        cam = scene.camera
        vp = view_projection(scene, near, far, reversed_z)
        level.program["u_view_projection"].write(vp.T.astype("f4").tobytes())
        set_ray_uniforms(level.program, scene, near, far, reversed_z)
        cull = cull_safe(cam.eye, cam.basis()[0], near, np.zeros((1, 3)))
        if not level.warm:
            setup.parts["jit_s"] = level.first_draws(targets, reversed_z)
        span = Timer()
        with span("cull_s"):  # faces that cannot make a fragment left out (the same frame): see .culling
            culler = level.culler
            plan = (culler.plan(scene, vp, near, far, cull, self.settings["small_faces"])
                    if self.settings["host_culling"] else culler.whole())
            waves, testable = level.occlusion.schedule(scene, vp, near, far, reversed_z, self.settings["occlusion"])
        with span("draw_shade_s"):  # the fragment shader writes the colour too (shade.glsl); hidden subtrees left out
            draws, drawn = _draw(scene, level, targets, reversed_z, cull, plan, waves, testable)
        self.last_draws = draws
        with span("readback_s"):
            rgba = read_plane(targets.colour, cam.size, np.uint8, components=4)
            t = read_plane(targets.t, cam.size, np.float32)
        with span("convert_s"):
            # The alpha is the face code; the fragment shader wrote the distance along the ray (+inf where nothing was drawn).
            code = rgba[..., 3]
            status = (code != 0).astype(np.uint8)  # HIT is 1, MISS 0
            depth = np.ascontiguousarray(t)
            normal = np.take(NORMAL_OF_CODE, code, axis=0)
            color = gl.rgb_of(rgba)

        return Frame(
            method="raster", color=color, depth=depth, normal=normal, status=status,
            stats=cost(
                setup.parts, span.parts,
                triangles=counts(scene.n)["triangles"], scene_bytes=mesh_bytes(scene.n),
                near=near, far=far, depth_format=self.settings["depth_format"],
                depth_quantum=depth_quantum(near, far, reversed_z), culled=bool(cull), color_part="draw_shade_s",
                drawn_triangles=sum(count for _, _, _, count in draws), occlusion=self.settings["occlusion"],
                subtrees_drawn=int(np.count_nonzero(drawn)), subtrees=len(drawn), occlusion_waves=len(waves),
                host_culling=self.settings["host_culling"], cull_plan=plan[0],
                scene_memory=level.scene_memory(), image_memory=targets.memory(TARGET_PARTS),
            ),
        )


class _Level(gl.Pipeline):
    """The level's mesh on the GPU (faces grouped by direction) and the host's copy the culling reads, the
    program, the vertex arrays (the whole mesh; the faces left by culling); timed into ``setup``."""

    def build(self, n: int, setup: Timer) -> None:
        ctx = gl.context()
        check_fits(n, extra_bytes_per_triangle=HELD_BYTES_PER_TRIANGLE)
        vertices, faces, setup.parts["mesh_build_s"] = build_gpu_mesh(n)
        with setup("group_s"):
            grouped = face_groups(faces)
        del faces
        with setup("cull_setup_s"):
            self.culler = Culler(n, vertices, grouped.reshape(4, -1, 3))
        with setup("compile_s"):
            self.program = self.own(gl.program(PROGRAM))
            self.occlusion = Occlusion(n, self.own)
        with setup("upload_s"):
            self.vbo = self.own(ctx.buffer(vertices))
            self.ibo = self.own(ctx.buffer(grouped))
            self.vao = self.own(ctx.vertex_array(self.program, [(self.vbo, "3f", "in_position")], index_buffer=self.ibo,
                                                 index_element_size=4))
            self.kept_ibo = self.own(ctx.buffer(reserve=grouped.nbytes))
            self.kept_vao = self.own(ctx.vertex_array(self.program, [(self.vbo, "3f", "in_position")],
                                                      index_buffer=self.kept_ibo, index_element_size=4))
            ctx.finish()
        self.group, self.warm = len(grouped) // 4, False

    def scene_memory(self) -> dict:
        """The bytes the level holds, by part: its GL buffers (:meth:`gl.Pipeline.memory`) and the culling's host arrays."""
        return {**self.memory(LEVEL_PARTS), "culling host arrays": self.culler.host_bytes()}

    def draws(self, plan, subtrees: np.ndarray, first: int) -> list:
        """Group by group, the draws of ``plan`` (:meth:`Culler.plan`) in the subtrees ``subtrees`` marks: (group,
        vertex array, first face, faces); copied faces are uploaded into the kept index buffer from face ``first``."""
        out = []
        for k in range(4):
            kind, part = self.culler.select(plan, subtrees, k)
            if kind == "runs":
                out += [(k, self.vao, k * self.group + a, count) for a, count in part]
            elif len(part):
                self.kept_ibo.write(part, offset=12 * first)
                out.append((k, self.kept_vao, first, len(part)))
                first += len(part)
        return out

    def first_draws(self, targets, reversed_z: bool) -> float:
        """llvmpipe's first draw with this program in each culling state, and the occlusion test's (it compiles per
        state at first use)."""
        ctx = gl.context()
        targets.fbo.use()
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = ">" if reversed_z else "<"
        gl.clip_control(zero_to_one=reversed_z)
        seconds = 0.0
        for cull in (True, False):
            targets.fbo.use()
            set_culling(ctx, cull)
            seconds += gl.first_draw(self.vao)
        seconds += self.occlusion.first_draw(targets.depth_fbo)
        gl.clip_control(zero_to_one=False)
        self.warm = True
        return seconds


class _Targets(gl.Pipeline):
    """The colour (RGBA8: colour and face code), distance and depth attachments of one image size; timed into ``setup``."""

    def build(self, size: tuple, depth_format: str, setup: Timer) -> None:
        ctx = gl.context()
        with setup("targets_s"):
            self.colour = self.own(ctx.texture(size, 4, dtype="f1"))
            self.t = self.own(ctx.texture(size, 1, dtype="f4"))
            self.depth = self.own(gl.depth_texture(size, depth_format))
            self.fbo = self.own(ctx.framebuffer(color_attachments=[self.colour, self.t], depth_attachment=self.depth))
            # The occlusion test's target: the same attachments, none written (llvmpipe runs no fragment shader
            # into a framebuffer with no colour attachment, side effects or not).
            self.depth_fbo = self.own(ctx.framebuffer(color_attachments=[self.colour, self.t],
                                                      depth_attachment=self.depth))
            self.depth_fbo.color_mask = ((False,) * 4, (False,) * 4)
            self.depth_fbo.depth_mask = False
        self.size = size


# What each of a level's and an image size's GL objects is, as the frame's scene_memory / image_memory name it.
LEVEL_PARTS = {"vbo": "vertex buffer", "ibo": "index buffer", "kept_ibo": "culled index buffer"}
TARGET_PARTS = {"colour": "colour texture", "t": "distance texture", "depth": "depth texture"}
# Bytes a triangle costs a kept level beyond the mesh: the host's grouped copy the culling copies from
# (12), its share of the tetrahedra's float32 centres (3) and the index buffer of the faces left (12).
HELD_BYTES_PER_TRIANGLE = 27
PROGRAM = gl.ProgramDescription(vertex_shader="raster.vert", fragment_shader="raster.frag", defines=shade_defines())
# The clear: the background's colour with code 0 (no surface).
CLEAR = tuple(float(v) / 255.0 for v in BACKGROUND) + (0.0,)


def _draw(scene: Scene, level: _Level, targets: _Targets, reversed_z: bool, cull: bool, plan, waves: list,
          testable: np.ndarray) -> tuple:
    """The waves of subtrees, each wave's four face groups with their face code and normal, into the cleared
    framebuffer, each wave's ``testable`` subtrees found hidden left out (:mod:`.occlusion`); waits for them.

    Returns the draws, (group, vertex array, first face, faces) in order, and the (S,) bool of subtrees drawn.
    """
    ctx = gl.context()
    cam = scene.camera
    targets.fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = ">" if reversed_z else "<"
    gl.clip_control(zero_to_one=reversed_z)
    ctx.viewport = (0, 0, cam.width, cam.height)
    targets.fbo.clear(*CLEAR, depth=0.0 if reversed_z else 1.0)
    gl.clear_to_infinity(targets.fbo, 1)
    program = level.program
    drawn = np.zeros(len(testable), dtype=bool)
    draws, copied = [], 0
    for w, ids in enumerate(waves):
        drawn[ids] = True
        tested = ids[testable[ids]] if w else ids[:0]
        if len(tested):  # the earlier waves' depth is what hides a subtree
            drawn[level.occlusion.hidden(targets.depth_fbo, cam.size, w, tested)] = False
        wave = np.zeros_like(drawn)
        wave[ids] = drawn[ids]
        part = level.draws(plan, wave, copied)
        copied += sum(count for _, vao, _, count in part if vao is level.kept_vao)
        targets.fbo.use()
        set_culling(ctx, cull)
        for k in range(4):
            program["u_code"].value = k + 1
            program["u_normal"].value = tuple(float(v) for v in NORMAL_OF_CODE[k + 1])
            for _, vao, first, count in (d for d in part if d[0] == k):
                vao.render(vertices=3 * count, first=3 * first)
        draws += part
    ctx.finish()
    gl.clip_control(zero_to_one=False)
    return draws, drawn


def _resolved(fine: Frame, scene: Scene, k: int) -> Frame:
    """The frame drawn at k times the size (``fine``), each pixel resolved from its k x k samples."""
    cam = scene.camera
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
