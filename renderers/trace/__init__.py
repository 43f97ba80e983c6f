"""Ray tracing: the level-n mesh intersected by Intel Embree (embreex).

:func:`render` traces the bare scene with :mod:`.bare` (a camera ray per
pixel) and a scene with effects with :mod:`.lit` (every effect paid for in
rays: the reference the other techniques' effects are measured against).
Both cast through :mod:`.embree`, the one Embree layer, and share
:mod:`.common` (the settings, :data:`SETTINGS`, among it).
"""
from __future__ import annotations

from scenes import Scene

from ..frame import Frame
from ..meshes import NO_FOLD_ORBIT, check_fits
from . import bare, lit
from .common import SETTINGS, check_settings

__all__ = ["SETTINGS", "EFFECTS", "check_settings", "check_scene", "render"]

# How trace draws each effect (see renderers.registry.EFFECT_KINDS). Trace is
# the reference every other technique's effect is measured against.
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading of the primary hit: no extra rays"),
    "lights": ("extra rays", "one more shadow ray per hit per light (with shadows)"),
    "shadows": ("extra rays", "one occlusion ray per hit per light, to the light"),
    "soft-shadows": ("extra rays", "shadow_rays occlusion rays per hit to points on the sphere light (the reference)"),
    "ao": ("extra rays", "ao_rays cosine-weighted hemisphere rays per hit, AO_RADIUS long (the reference)"),
    "glow": ("not possible", "Embree answers hit or miss, not how close a missing ray came; an equivalent needs "
                             "the distance to the nearest of 4**n triangles along every ray"),
    "orbit-trap": ("not possible", NO_FOLD_ORBIT),
    "reflections": ("extra rays", "one mirror ray per tetrahedron hit per bounce"),
    "repeat": ("mesh copies", "embreex has no instancing: the mesh is copied once per tile"),
}
# Per-hit sample rays (soft shadows, AO) a frame may ask for: 2**31 is about five
# minutes of casting on two cores (~7 M rays a second); past it a frame is a hang.
MAX_SAMPLE_RAYS = 1 << 31


def check_scene(scene: Scene, **settings) -> None:
    """Refuse, before any work, a lit scene trace cannot draw here.

    A grid of copies whose copied mesh would not fit in memory (trace copies
    the mesh per tile), or more per-hit sample rays than a frame should take
    (every pixel counted as a hit).
    """
    s = check_settings(**settings)
    effects = scene.effects
    if effects is None:
        return
    if effects.copies > 1:
        check_fits(scene.n, copies=effects.copies)
    per_hit = (s["ao_rays"] if effects.ao else 0) + (s["shadow_rays"] if effects.shadows == "soft" else 0)
    pixels = scene.camera.width * scene.camera.height
    if pixels * per_hit > MAX_SAMPLE_RAYS:
        raise ValueError(f"{pixels:,} pixels x {per_hit:,} sample rays a hit (AO, soft shadows) could cast "
                         f"{pixels * per_hit:,} rays, over {MAX_SAMPLE_RAYS:,} (minutes a frame): lower "
                         f"--ao-rays / --shadow-rays or the image size")


def render(scene: Scene, **settings) -> Frame:
    """Ray trace ``scene`` and return its Frame: the bare scene, or the lit one where ``scene.effects`` is set.

    Parameters
    ----------
    scene : Scene
    **settings
        See :data:`SETTINGS` (``renderers.settings.Setting``): ``threads``
        casting chunks of rays (default: all cores); for the lit scene
        ``ao_rays`` (hemisphere rays per hit), ``shadow_rays`` (rays per hit
        to the sphere light, soft shadows) and ``seed`` (of those rays'
        random numbers).
    """
    s = check_settings(**settings)
    check_scene(scene, **s)  # before anything is allocated
    if scene.effects is None:
        return bare.render(scene, threads=s["threads"])
    return lit.render(scene, **s)
