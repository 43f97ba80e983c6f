"""What raster refuses before it draws a scene (every frame: the clip planes depend on the camera)."""
from __future__ import annotations

from scenes import Scene
from scenes.sierpinski import counts

from .common import check_settings, clip_distances, clip_planes
from .geometry import lit_clip_planes

# Instanced copies escape the mesh's memory bound (one mesh, drawn many times),
# so their triangles are bounded by time instead: llvmpipe sets up ~14 M
# triangles a second on one thread (4,096 copies of level 6, 67 M, took 4.9 s).
MAX_DRAWN_TRIANGLES = 1 << 28
# That cap drawn in about 20 s on llvmpipe: the rate a lit frame's time is estimated at before it starts.
TRIANGLES_PER_S = MAX_DRAWN_TRIANGLES / 20.0


def lit_work(scene: Scene, dof_method: str = "accumulate", **_) -> tuple[int, str, float]:
    """``(triangles, "triangles", triangles a second)`` a lit raster of ``scene`` draws: a main and a colour pass
    per lens view (one view with the blurred depth of field), a shadow map a light."""
    effects = scene.effects
    lens = effects.lens_samples if effects.dof else 1
    views = 2 * lens if effects.dof and dof_method == "accumulate" else 1
    shadow_maps = effects.lights if effects.shadows != "off" else 0
    return counts(scene.n)["triangles"] * effects.copies * (views + shadow_maps), "triangles", TRIANGLES_PER_S


def check_scene(scene: Scene, **settings) -> None:
    """Refuse, before any work, settings this scene rules out.

    Clip distances that leave no room for this scene (near must stay below
    far); with effects, supersampling (drawn for the bare scene only) and
    more instanced triangles than a frame should take.
    """
    s = check_settings(**settings)
    if scene.effects is None:
        clip_distances(s["near"], s["far"], clip_planes(scene))
        return
    if s["supersample"] != 1:
        raise ValueError("supersample is drawn for the bare scene only: leave it at 1 with effects")
    drawn = scene.effects.copies * counts(scene.n)["triangles"]
    if drawn > MAX_DRAWN_TRIANGLES:
        raise ValueError(f"{scene.effects.copies:,} instanced copies of level {scene.n} draw {drawn:,} triangles, "
                         f"over {MAX_DRAWN_TRIANGLES:,} (about 20 s a frame on llvmpipe): use fewer copies or a "
                         f"smaller n, or --method march, whose copies cost no triangles")
    accumulated = scene.effects.dof and s["dof_method"] == "accumulate"
    if accumulated and scene.effects.reflections:
        raise ValueError("raster's depth of field accumulates lens views without screen-space reflections (they read "
                         "the pinhole camera): drop reflections, pass --dof-method blur, or --method trace or march")
    if accumulated and scene.effects.ao:
        raise ValueError("raster's depth of field accumulates lens views without SSAO (it reads the pinhole camera): "
                         "drop ao, pass --dof-method blur, or --method trace or march")
    clip_distances(s["near"], s["far"], lit_clip_planes(scene))
