"""Rasterization: the level-n mesh drawn with moderngl on a headless EGL context, visibility from a depth buffer
whose value at each pixel is turned back into the distance ``t`` along its ray. :func:`render` draws the bare
scene with :mod:`.bare` and a scene with effects with :mod:`.lit` (lights, hard shadows through
:mod:`.shadow_maps`, SSAO through :mod:`.ssao`, instanced copies); what both share is in :mod:`.common`, the
settings (:data:`SETTINGS`) among it.
"""
from __future__ import annotations

from scenes import Scene

from ..frame import Frame
from . import bare, lit
from .common import SETTINGS, check_settings, clip_planes, view_projection
from .refusals import MAX_DRAWN_TRIANGLES, check_scene, lit_work

__all__ = ["SETTINGS", "EFFECTS", "MAX_DRAWN_TRIANGLES", "check_settings", "check_scene", "lit_work", "open",
           "render", "clip_planes", "view_projection"]

# How raster draws each effect (see renderers.registry.EFFECT_KINDS).
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading of the drawn surface: one full-screen colour pass"),
    "lights": ("extra pass", "one more shadow map per light (with shadows)"),
    "shadows": ("extra pass", "a shadow map per light: the tetrahedra drawn once more from the light "
                              "(the ground, under every light and surface, occludes nothing)"),
    "soft-shadows": ("not built", "a shadow map answers lit or not per texel; filtered maps (PCF, PCSS: a few "
                                  "more taps of the map per pixel, no extra pass) are the rasterizer's way, an "
                                  "approximation of the sphere light's visibility"),
    "ao": ("approximation", "screen-space AO from the depth buffer: one extra full-screen pass, blind to "
                            "what the screen does not show"),
    "glow": ("extra pass", "a mesh has no distance field, so the colour pass sphere-traces each missed pixel's ray "
                           "with the DE (lit_scene.glsl, march's twin) for its closest approach: DE steps per miss"),
    "orbit-trap": ("native", "the colour pass folds each pixel's surface point once (lit_scene.glsl's trapAlbedo, "
                             "march's trap): n fold steps a tetrahedron pixel, no extra pass"),
    "reflections": ("approximation", "screen-space reflections: one full-screen pass after the colour pass steps each "
                                     "tetrahedron pixel's mirror ray across the distance buffer (up to SSR_STEPS), "
                                     "one bounce whatever the depth (the screen holds first surfaces), blind to what "
                                     "is off screen or hidden (the sky instead)"),
    "refraction": ("not built", "a rasterizer draws the first surface only; screen-space refraction (offsetting the "
                                "lookup of the opaque scene behind by the refracted direction) is the usual "
                                "approximation, one extra pass, blind to what the screen does not show and to the "
                                "second and later interfaces (the tetrahedron's other leaves)"),
    "dof": ("extra pass", "the accumulation of lens_samples views, each a sheared frustum through one lens point with "
                          "the focus plane fixed (Camera.lens_rays): a main and a colour pass per lens point, the "
                          "mean of their 8-bit colours (not with ao); dof_method='blur': a post-process blur of the "
                          "pinhole view by depth, one full-screen pass, an approximation"),
    "repeat": ("native", "instanced draw: one mesh, one offset per copy"),
}


def open(n: int, effects=None, **settings):  # noqa: A001 (renderers.open's hook)
    """A rasterizer kept for level ``n`` (and ``effects``): :class:`.bare.Kept` or :class:`.lit.Kept`.

    What the level costs (the mesh and its grouped index buffer, the vertex
    arrays, the compiled programs, llvmpipe's first draws, the shadow maps'
    targets and the lights' frusta) is built at its first frame, the
    attachments for an image size at the first frame of that size; a new
    camera sets uniforms (and the clip planes and culling it decides). Each
    frame is checked by :func:`check_scene` first (the clip planes depend on
    the camera). ``close()`` releases every GL object.
    """
    s = check_settings(**settings)
    if effects is None:
        return bare.open(n, near=s["near"], far=s["far"], depth_format=s["depth_format"], supersample=s["supersample"],
                         occlusion=s["occlusion"], host_culling=s["host_culling"], small_faces=s["small_faces"])
    return lit.open(n, effects, near=s["near"], far=s["far"], depth_format=s["depth_format"],
                    shadow_map=s["shadow_map"], ssao_samples=s["ssao_samples"], dof_method=s["dof_method"])


def render(scene: Scene, **settings) -> Frame:
    """Rasterize ``scene`` and return its Frame: the bare scene, or the lit one where ``scene.effects`` is set.

    The one-shot call: a renderer opened for the scene's level (:func:`open`),
    drawing its camera once, then closed.

    Parameters
    ----------
    scene : Scene
    **settings
        See :data:`SETTINGS` (``renderers.settings.Setting``): ``near`` and
        ``far`` (clip distances; by default they bracket what is drawn),
        ``depth_format`` ("float32", drawn reversed-Z where it is finest, or
        "unorm24" the classic way), ``supersample`` (k x k samples a pixel,
        the bare scene only), and for the lit scene ``shadow_map`` (texels per
        side) and ``ssao_samples``.
    """
    with open(scene.n, scene.effects, **settings) as kept:
        return kept.render(scene.camera)
