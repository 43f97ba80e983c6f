"""raster against its floor on the same work: our kept raster frame and the trivial pipeline drawing exactly the
triangles that frame drew, alternating on one scene (:func:`measure`). Reported by ``python -m compare bench``,
never asserted.
"""
from __future__ import annotations

import numpy as np

from renderers import gl
from scenes import Scene, default_camera

from ...stats import spread
from . import floors


class TrivialDraw(gl.Pipeline):
    """The trivial pipeline (``glsl/trivial.vert`` and ``.frag``: a constant colour, no normal, no distance) holding
    one frame's triangles in one index buffer, drawn as that frame drew them: the same view-projection, reversed-Z
    into a float32 depth buffer where it was (``depth_format``), back faces culled where they were."""

    def build(self, n: int, faces: np.ndarray, scene: Scene, stats: dict) -> None:
        from renderers.meshes import gpu_mesh
        from renderers.raster import view_projection

        ctx = gl.context()
        cam = scene.camera
        vertices = gpu_mesh(n)[0]
        self.reversed_z = stats["depth_format"] == "float32"
        self.culled, self.size, self.count = bool(stats["culled"]), cam.size, len(faces)
        self.program = self.own(ctx.program(vertex_shader=floors._source("trivial.vert"),
                                            fragment_shader=floors._source("trivial.frag")))
        vp = view_projection(scene, stats["near"], stats["far"], self.reversed_z)
        self.program["u_view_projection"].write(vp.T.astype("f4").tobytes())
        self.vbo = self.own(ctx.buffer(vertices))
        self.ibo = self.own(ctx.buffer(np.ascontiguousarray(faces, dtype=np.int32)))
        self.vao = self.own(ctx.vertex_array(self.program, [(self.vbo, "3f", "in_position")], index_buffer=self.ibo,
                                             index_element_size=4))
        self.colour = self.own(ctx.texture(cam.size, 4))
        self.depth = self.own(gl.depth_texture(cam.size, stats["depth_format"]))
        self.fbo = self.own(ctx.framebuffer(color_attachments=[self.colour], depth_attachment=self.depth))

    def frame(self) -> float:
        """Seconds to clear, draw the triangles and wait for them."""
        import time

        from renderers.raster.common import set_culling

        ctx = gl.context()
        start = time.perf_counter()
        self.fbo.use()
        ctx.viewport = (0, 0, *self.size)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = ">" if self.reversed_z else "<"
        set_culling(ctx, self.culled)
        gl.clip_control(zero_to_one=self.reversed_z)
        self.fbo.clear(depth=0.0 if self.reversed_z else 1.0)
        if self.count:
            self.vao.render(vertices=3 * self.count)
        ctx.finish()
        gl.clip_control(zero_to_one=False)
        return time.perf_counter() - start


def measure(n: int, size=(600, 600), repeats: int = 7, settings: dict | None = None) -> dict:
    """Ours and the floor at level ``n`` on the default camera: ms (median, min, max) of each, the fraction of the
    floor and its per-round values.

    Ours is a kept raster renderer's frame (``renderers.open("raster", n)``, a held level: no setup), its span
    (``render_s``: host culling, draw with the colour, readback, conversion). The floor is the trivial pipeline
    (:class:`TrivialDraw`) drawing the triangles our frame handed llvmpipe (``Kept.drawn_faces``, in our order),
    into a cleared colour and depth buffer, waited for, nothing read back. After one warm-up frame each, a frame of
    each per round, so a slow moment of a shared machine lands on both; ``fraction_of_floor`` is the floor's median
    over ours.
    """
    import renderers

    camera = default_camera(*size)
    scene = Scene(n, camera)
    rounds = {"floor": [], "render": []}
    with renderers.open("raster", n, **(settings or {})) as kept:
        frame = kept.render(camera)  # builds the level
        with TrivialDraw(n, kept.drawn_faces(), scene, frame.stats) as floor:
            floor.frame()  # llvmpipe compiles the trivial pipeline at its first draw
            for _ in range(repeats):
                rounds["floor"].append(floor.frame())
                frame = kept.render(camera)
                rounds["render"].append(frame.stats["render_s"])
    ms = {name: spread([1e3 * s for s in seconds]) for name, seconds in rounds.items()}
    per_round = [f / r for f, r in zip(rounds["floor"], rounds["render"])]
    return {"n": n, "size": list(size), "repeats": repeats, "settings": dict(settings or {}),
            "floor_ms": ms["floor"], "render_ms": ms["render"],
            "fraction_of_floor": ms["floor"]["median"] / ms["render"]["median"],
            "round_fractions": spread(per_round), "round_fraction_values": per_round,
            "triangles_drawn": int(frame.stats["drawn_triangles"]), "triangles_total": int(frame.stats["triangles"]),
            "culled": bool(frame.stats["culled"]), "render_parts": frame.stats["render_parts"]}
