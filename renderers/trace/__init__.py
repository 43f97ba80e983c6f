"""Ray tracing: the level-n mesh intersected by Intel Embree. :func:`open` gives a renderer you keep
(:mod:`.held`), :func:`render` the one-shot call on top of it; the bare scene is drawn by :mod:`.bare`, a
scene with effects by :mod:`.lit` (every effect paid for in rays: the effects' reference). Rays are cast by
the compiled kernel (:mod:`.kernel`, Embree's C API from C, built at first use by :mod:`.native`), or by
embreex where it cannot be built, through :mod:`.embree`, the one Embree layer; both share :mod:`.common` (the
settings, :data:`SETTINGS`, and the colour rule).
"""
from __future__ import annotations

from scenes import Scene

from ..frame import Frame
from .common import MAX_SAMPLE_RAYS, SETTINGS, check_scene, check_settings, lit_work
from .held import TraceRenderer

__all__ = ["SETTINGS", "EFFECTS", "MAX_SAMPLE_RAYS", "check_settings", "check_scene", "lit_work", "open", "render"]

# How trace draws each effect (see renderers.registry.EFFECT_KINDS). Trace is
# the reference every other technique's effect is measured against.
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading of the primary hit: no extra rays"),
    "lights": ("extra rays", "one more shadow ray per hit per light (with shadows)"),
    "shadows": ("extra rays", "one occlusion ray per hit per light, to the light"),
    "soft-shadows": ("extra rays", "shadow_rays occlusion rays per hit to points on the sphere light (the reference)"),
    "ao": ("extra rays", "ao_rays cosine-weighted hemisphere rays per hit, AO_RADIUS long (the reference)"),
    "glow": ("extra pass", "Embree answers hit or miss, so each missed ray is sphere-traced on the host with the "
                           "float64 DE (march's numpy twin) for its closest approach: DE evaluations per miss "
                           "(glow_steps), no rays"),
    "orbit-trap": ("native", "the hit point folded once on the host (scenes.de.orbit_trap, march's trap twin): "
                             "one fold of n steps a tetrahedron hit, no ray"),
    "reflections": ("extra rays", "one mirror ray per tetrahedron hit per bounce"),
    "refraction": ("extra rays", "one refracted ray per tetrahedron interface a path meets, up to the depth "
                                 "(exact dielectric Fresnel; total internal reflection mirrors), each hit shaded"),
    "dof": ("extra rays", "lens_samples lens rays a pixel (thin lens, samplers.lens_points), each shaded with every "
                          "effect: the frame's work times the samples, plus the pinhole ray for the maps"),
    "repeat": ("mesh copies", "embreex has no instancing: the mesh is copied once per tile"),
}


def open(n: int, effects=None, **settings) -> TraceRenderer:  # noqa: A001 (renderers.open's per-method hook)
    """A trace renderer kept for level ``n`` and ``effects`` (see :mod:`.held`); settings as :func:`render`'s."""
    return TraceRenderer(n, effects, check_settings(**settings))


def render(scene: Scene, **settings) -> Frame:
    """Ray trace ``scene`` and return its Frame: the bare scene, or the lit one where ``scene.effects`` is set.

    Parameters
    ----------
    scene : Scene
    **settings
        See :data:`SETTINGS` (``renderers.settings.Setting``): ``threads``
        casting rays (default: all cores); for the lit scene
        ``ao_rays`` (hemisphere rays per hit), ``shadow_rays`` (rays per hit
        to the sphere light, soft shadows) and ``seed`` (of those rays'
        random numbers); ``cast``, "compiled" (the kernel; embreex where it
        cannot be built, as the frame's ``cast_route`` says) or "embreex".

    The one-shot call: a renderer opened for the scene's level, one frame, closed.
    """
    s = check_settings(**settings)
    check_scene(scene, **s)  # before anything is allocated
    with open(scene.n, scene.effects, **s) as kept:
        return kept.render(scene.camera)
