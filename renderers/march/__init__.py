"""Ray marching: the folding distance estimator sphere-traced in GLSL compute shaders. :func:`render` marches the
bare scene with :mod:`.bare` (staged, packeted, bounded: the fast marcher) and a scene with effects with
:mod:`.lit` (every effect in one dispatch); both share :mod:`.common` (the settings, :data:`SETTINGS`, among
it) and :mod:`.budget` (llvmpipe's loop budget); :mod:`.twins` runs the DE's GLSL twins on points.
"""
from __future__ import annotations

from scenes import Scene

from ..frame import Frame
from . import bare, lit
from .bare import GROUP_SHAPE, PACKET_SHAPE
from .budget import min_of_n_max_level, min_of_n_steps_per_pass, min_of_n_too_deep
from .common import DEFAULTS, LONGEST_MARCH, SETTINGS, check_lit_variants, check_settings, fixed_max_steps
from .twins import evaluate_colour, evaluate_de, evaluate_min_of_n, evaluate_scene_de

__all__ = ["SETTINGS", "DEFAULTS", "EFFECTS", "check_settings", "check_scene", "open", "render", "evaluate_de",
           "evaluate_min_of_n", "evaluate_scene_de", "evaluate_colour", "fixed_max_steps", "min_of_n_max_level", "LONGEST_MARCH",
           "PACKET_SHAPE", "GROUP_SHAPE"]

# How march draws each effect (see renderers.registry.EFFECT_KINDS).
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading at the hit: no extra steps"),
    "lights": ("extra rays", "one more shadow march per hit per light (with shadows)"),
    "shadows": ("extra rays", "a shadow march per hit per light, toward the light"),
    "soft-shadows": ("native", "the same one shadow march, keeping its closest approach min(k h / t)"),
    "ao": ("native", "from the primary march's step count (ao_method='steps'); 'five-sample' adds five DE "
                     "evaluations along the normal"),
    "glow": ("native", "the smallest DE a missing ray met on its way"),
    "orbit-trap": ("native", "colour from the folded point at the hit"),
    "reflections": ("extra rays", "one mirror march per tetrahedron hit per bounce"),
    "refraction": ("extra rays", "one refracted march per interface, up to the depth; inside the solid on the negated "
                                 "DE (inside a level-n leaf it is minus the distance to the leaf's faces, a bound)"),
    "dof": ("extra rays", "lens_samples thin-lens marches a pixel in the same dispatch, each shaded with every "
                          "effect (a cone-traced single march was not built: it blurs by the cone's footprint, "
                          "not by what each lens point sees), plus the pinhole march for the maps"),
    "repeat": ("native", "the DE moves each point into its own tile (a clamped modulo), capped by the gap to "
                         "the neighbouring tiles, whatever the number of copies"),
}


def check_scene(scene: Scene, **settings) -> None:
    """Refuse settings this scene rules out, before any work.

    A min-of-N DE too deep for one step; on the lit scene, the bare
    marcher's variants (stepping, de) and anything its one-dispatch march
    cannot honour (:func:`.lit.check_scene`: its loop budget, float32 only).
    """
    _check_level(scene.n, scene.effects, check_settings(**settings))


def open(n: int, effects=None, **settings):  # noqa: A001 (renderers.open's hook)
    """A marcher kept for level ``n`` (and ``effects``): :class:`.bare.Kept` or :class:`.lit.Kept`.

    What the level costs (compiled programs, min-of-N's centres, llvmpipe's
    first runs) is built at its first frame, the buffers for an image size at
    the first frame of that size; a new camera sets uniforms only. Refuses
    here, before any work, what :func:`check_scene` refuses (none of it
    depends on the camera). ``close()`` releases every GL object.
    """
    s = check_settings(**settings)
    _check_level(n, effects, s)
    if effects is None:
        return bare.open(n, s)
    return lit.open(n, effects, s)


def _check_level(n: int, effects, s: dict) -> None:
    if effects is not None:
        check_lit_variants(s)
        lit.check_level(n, effects, s)
    elif s["de"] == "min-of-n" and min_of_n_steps_per_pass(n) < 1:
        raise ValueError(min_of_n_too_deep(n))


def render(scene: Scene, **settings) -> Frame:
    """Ray march ``scene`` and return its Frame (with per-pixel ``steps``): the one-shot call (open, draw, close).

    Parameters
    ----------
    scene : Scene
        Bare, or lit (``scene.effects``).
    **settings
        See :data:`SETTINGS` (``renderers.settings.Setting``): the hit
        threshold ``eps`` (pixel footprints), ``max_steps``, ``step_factor``,
        ``max_dist``, ``shape``, ``precision``, ``bound``, ``relax``,
        ``packet``, ``stepping``/``fixed_step`` and ``de`` (the bare scene's
        variants), and ``ao_method`` (the lit scene's AO).
    """
    with open(scene.n, scene.effects, **settings) as kept:
        return kept.render(scene.camera)
