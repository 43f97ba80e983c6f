"""Subtrees hidden behind nearer ones, left out of the bare scene's draw (:class:`Occlusion`), the frame unchanged bit
for bit (tests/renderers/test_raster_occlusion.py). Why it pays and what it gains: ``renderers/RASTER_TRACE_SPEED.md``.

The level-L subtrees (L = ``SUBTREE_LEVEL``, each a contiguous run of every face group) are drawn in waves, nearest
first (:meth:`Occlusion.schedule`). Before a wave is drawn, each of its subtrees' bounding tetrahedra, enlarged, is
drawn with colour and depth writes off inside an occlusion query, against the depth buffer the earlier waves left;
every query of the wave is issued before any is read (one wait per wave); a subtree whose query passes no sample is
left out. With the culling off the same waves are drawn whole, in the same order.

Why the frame is the same, bit for bit. The draw keeps a fragment only where it is strictly nearer than the buffer
(GL_LESS, or GL_GREATER reversed-Z), and the buffer only ever comes nearer during a wave. Take a fragment F of a
subtree left out of wave w, at pixel p. F is the draw's interpolation, at p, over a face whose corners llvmpipe
snapped by at most 1/512 pixel per axis, so its depth is that of a point q of the subtree whose projection lies
within sqrt(2)/512 pixel of p (plus the rounding of the interpolation). The enlarged hull holds the ball of radius
``delta`` about q (every face pushed out by ``delta``, :func:`margin`), whose projection holds the disc of
``HULL_MARGIN_PX`` pixels about q's: far wider than both snappings, so the hull's snapped front faces cover p, and
the ray through p enters the hull nearer than q. Its depth there is moved toward the eye by ``DEPTH_OFFSET``
(window units) beyond that, more than the interpolations' rounding, so at p the hull's fragment is nearer than F.
The hull's query passed no sample, so at p the buffer was already at least as near as the hull; so F is not
strictly nearer than the buffer when it comes, and draws nothing. Leaving out fragments that draw nothing changes
no later test, and every fragment that is drawn comes in the same order as with the culling off, so exact depth
ties (the first drawn wins) fall the same way: colour, depth, normal, status and code are the same.

The argument needs the hull wholly in front of the eye and inside the clip volume with its offset: a subtree whose
enlarged hull comes nearer than :func:`near_limit` (the eye inside it, or the near plane cutting it) is always drawn.
The hull reaching past the far plane loses only its back, which lies behind the subtree.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene
from scenes.sierpinski import EDGE_LENGTH, FACE_CORNERS, tetrahedra

from .. import gl

# Subtrees of level 4 (256): their hulls are a few hundred pixels each at 600x600, and 256 queries a frame cost
# ~1 ms; see RASTER_TRACE_SPEED.md for the levels and waves measured.
SUBTREE_LEVEL = 6
# Each wave but the last ends at this fraction of the subtrees, nearest first (their centres' distance).
WAVE_ENDS = (1 / 16, 1 / 4, 1 / 2)
# The hull's silhouette is widened by at least this (pixels): far more than llvmpipe's vertex snapping, 1/512
# pixel per axis, of the hull's corners and of the subtree's faces together.
HULL_MARGIN_PX = 1.0 / 16
# The hull's window depth is moved this far toward the eye: more than the rounding of llvmpipe's depth
# interpolation (float32 plane equations, a few ulps of |gradient| x pixel coordinate) in the hull and in a face.
DEPTH_OFFSET = 2.0**-12
# The hull's nearest corner is kept this far (relative) beyond the near limit.
NEAR_SLACK = 1e-6
HULL_PROGRAM = gl.ProgramDescription(vertex_shader="raster_hull.vert", fragment_shader="raster_hull.frag")


def margin(scene: Scene, far: float) -> float:
    """World distance ``delta`` by which each hull face is pushed out: a ball of that radius anywhere in the clip
    volume projects over a disc of ``HULL_MARGIN_PX`` pixels at least, and lies nearer along any ray through the
    disc (the rays' slant, at most the image corner's, taken into account)."""
    cam = scene.camera
    focal_px = cam.height / (2.0 * cam.tan_half_fov)
    tx, ty = cam.tan_half_fov * cam.width / cam.height, cam.tan_half_fov
    cos_corner = 1.0 / np.sqrt(1.0 + tx * tx + ty * ty)
    return float(HULL_MARGIN_PX * far / (focal_px * cos_corner))


def near_limit(near: float, far: float, reversed_z: bool) -> float:
    """The view depth nearer than which a hull, its depth moved by ``DEPTH_OFFSET``, would leave the clip volume
    (with another ``DEPTH_OFFSET`` to spare)."""
    if reversed_z:  # window depth near (far - z) / ((far - near) z), 1 at near
        return near * far / (near + (1.0 - 2.0 * DEPTH_OFFSET) * (far - near))
    return near * far / (far - 2.0 * DEPTH_OFFSET * (far - near))  # far (z - near) / ((far - near) z), 0 at near


class Occlusion:
    """One level's occlusion test, kept with it (its GL objects owned by the level's pipeline, ``own``): the level-L subtrees' hulls (L = ``SUBTREE_LEVEL``, at most the
    level), the hull program and vertex array, and the buffer of which subtrees a wave's hulls were seen in.

    A wave's hulls are one draw (their faces ordered by wave, nearest first), into a framebuffer of the depth
    attachment alone with depth writes off; the fragment shader runs after the depth test
    (``early_fragment_tests``) and marks its subtree seen in a storage buffer, read back once per wave: an
    occlusion query per subtree, at the cost of one draw and one wait a wave.
    """

    def __init__(self, n: int, own):
        ctx = gl.context()
        self.level = min(SUBTREE_LEVEL, n)
        vertices, corners = tetrahedra(self.level)
        self.corners = vertices[corners]  # (S, 4, 3): subtree s is tetrahedron s of level L, in the mesh's order
        self.centres = self.corners.mean(axis=1)
        self.inradius = EDGE_LENGTH / 2**self.level / (2.0 * np.sqrt(6.0))
        count = len(corners)
        self.faces = (FACE_CORNERS[None] + 4 * np.arange(count)[:, None, None]).astype("i4")
        self.program = own(gl.program(HULL_PROGRAM))
        self.vbo = own(ctx.buffer(reserve=count * 4 * 12))
        self.ibo = own(ctx.buffer(reserve=self.faces.nbytes))
        self.seen = own(ctx.buffer(reserve=count * 4))
        self.vao = own(ctx.vertex_array(self.program, [(self.vbo, "3f", "in_position")], index_buffer=self.ibo,
                                             index_element_size=4))

    def schedule(self, scene: Scene, view_projection: np.ndarray, near: float, far: float, reversed_z: bool,
                 on: bool):
        """The frame's waves (arrays of subtree ids, nearest first) and which subtrees may be tested ((S,) bool);
        uploads the enlarged hulls, their faces in wave order and the uniforms, and clears the seen marks. Not
        ``on``: one wave of every subtree in the mesh's order, none tested (the draw without the test)."""
        if not on:
            return [np.arange(len(self.faces))], np.zeros(len(self.faces), dtype=bool)
        cam = scene.camera
        eye, forward = np.asarray(cam.eye, dtype=np.float64), cam.basis()[0]
        scale = 1.0 + margin(scene, far) / self.inradius
        hulls = self.centres[:, None, :] + (self.corners - self.centres[:, None, :]) * scale
        nearest = ((hulls - eye) @ forward).min(axis=1)
        testable = nearest >= near_limit(near, far, reversed_z) * (1.0 + NEAR_SLACK)
        order = np.argsort(np.linalg.norm(self.centres - eye, axis=1), kind="stable")
        self.vbo.write(hulls.astype("f4").tobytes())
        self.ibo.write(self.faces[order].tobytes())
        self.seen.clear()
        self.program["u_view_projection"].write(view_projection.T.astype("f4").tobytes())
        self.program["u_depth_offset"].value = DEPTH_OFFSET if reversed_z else -2.0 * DEPTH_OFFSET
        ends = sorted({int(np.ceil(f * len(order))) for f in WAVE_ENDS} - {0, len(order)})
        self.starts = [0] + ends
        return np.split(order, ends), testable

    def hidden(self, fbo, size: tuple, wave: int, ids: np.ndarray) -> np.ndarray:
        """Of wave ``wave``'s subtrees ``ids`` (those that may be tested), those whose hull passes no sample
        against ``fbo``'s depth (a framebuffer of the depth attachment alone, depth writes off)."""
        ctx = gl.context()
        fbo.use()
        ctx.viewport = (0, 0, *size)  # moderngl keeps a viewport per framebuffer
        ctx.disable(ctx.CULL_FACE)  # both sides: which side faces the eye needs no winding then
        self.seen.bind_to_storage_buffer(0)
        first = self.starts[wave]
        last = self.starts[wave + 1] if wave + 1 < len(self.starts) else len(self.faces)
        self.vao.render(vertices=12 * (last - first), first=12 * first)
        ctx.finish()  # the one wait of the wave: llvmpipe does not wait for a draw's storage writes on a buffer read
        seen = np.frombuffer(self.seen.read(), dtype=np.uint32)
        return ids[seen[ids] == 0]

    def first_draw(self, fbo) -> float:
        """llvmpipe's first hull draw in the test's state (it compiles per state at first use)."""
        ctx = gl.context()
        fbo.use()
        ctx.disable(ctx.CULL_FACE)
        self.seen.bind_to_storage_buffer(0)
        self.ibo.write(self.faces[:1].tobytes())
        return gl.first_draw(self.vao)
