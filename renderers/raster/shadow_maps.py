"""The lit scene's shadow maps: per light, the distance from the light to the nearest tetrahedron per texel. The
main pass (``raster_lit.frag``) looks each fragment up in every light's map: lit or blocked, with the
slope-scaled bias below.
"""
from __future__ import annotations

from dataclasses import dataclass

from scenes import Scene

from .. import gl

# Shadow bias, in shadow texels at the receiver's distance (see
# raster_lit.frag): half a texel for the stored centre's interpolation, plus
# the half-diagonal (0.71 texel, rounded up) times the receiver's slope
# tan(theta) to the light; slopes past 20 (cos theta < 0.05, under 5% of the
# light) are capped, so grazing faces may show acne where they are all but
# unlit anyway.
SHADOW_BIAS_TEXELS = 0.5
SHADOW_BIAS_SLOPE = 1.0
SHADOW_MAX_SLOPE = 20.0
# |cos theta| to the light below which a face counts as edge-on (lit, see
# raster_lit.frag): ~100x the cosine's float32 jitter from the fragment's
# interpolated position (1e-7 measured on faces that hold the light's plane).
SHADOW_EDGE_ON_COS = 1e-5
# What the main pass's shadow lookup is compiled with.
LOOKUP_DEFINES = {"SHADOW_BIAS_TEXELS": SHADOW_BIAS_TEXELS, "SHADOW_BIAS_SLOPE": SHADOW_BIAS_SLOPE,
                  "SHADOW_MAX_SLOPE": SHADOW_MAX_SLOPE, "SHADOW_EDGE_ON_COS": SHADOW_EDGE_ON_COS}
PROGRAM = gl.ProgramDescription(vertex_shader="raster_lit.vert", fragment_shader="shadow_map.frag")


@dataclass
class ShadowTarget:
    """One light's float32 distance map with its depth buffer, in one framebuffer."""

    map: object
    depth: object
    fbo: object


def float_target(ctx, size, components: int = 1):
    """A float32 colour attachment read with texelFetch, never filtered."""
    texture = ctx.texture(size, components, dtype="f4")
    texture.filter = (ctx.NEAREST, ctx.NEAREST)
    return texture


def targets(own, frusta: list, texels: int) -> list[ShadowTarget]:
    """A :class:`ShadowTarget` of ``texels`` a side per light frustum, each object passed through ``own``."""
    ctx = gl.context()
    out = []
    for _ in frusta:
        distance = own(float_target(ctx, (texels, texels)))
        depth = own(ctx.depth_renderbuffer((texels, texels)))
        out.append(ShadowTarget(distance, depth, own(ctx.framebuffer(color_attachments=[distance],
                                                                      depth_attachment=depth))))
    return out


def use_state(ctx, fbo) -> None:
    """The shadow pass's GL state on ``fbo``.

    The light is outside every copy's hull (the frustum's near plane lies
    before all their corners), so the nearest surface along each light ray
    is a front face: culling back faces changes no texel.
    """
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = "<"
    ctx.enable(ctx.CULL_FACE)
    ctx.front_face = "ccw"
    ctx.cull_face = "back"


def draw(scene: Scene, program, vao, frusta: list, shadow_targets: list, triangles: int) -> None:
    """One shadow map per light: the tetrahedra only (``triangles`` of them per copy), as seen from the light.

    The ground is left out: every light is above it and every surface on or
    above it, so it can occlude nothing (and, left out, it cannot shadow itself).
    """
    ctx = gl.context()
    for frustum, target in zip(frusta, shadow_targets):
        use_state(ctx, target.fbo)
        size = frustum.camera.width
        ctx.viewport = (0, 0, size, size)
        target.fbo.clear(depth=1.0)
        gl.clear_to_infinity(target.fbo, 0)
        program["u_view_projection"].write(frustum.view_projection.T.astype("f4").tobytes())
        program["u_light"].value = tuple(float(v) for v in frustum.camera.eye)
        vao.render(vertices=3 * triangles, instances=scene.effects.copies)
    ctx.finish()
