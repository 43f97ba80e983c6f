"""What trace's bare and lit paths share: the settings, the scene's refusals, hits to a surface, the colour rule."""
from __future__ import annotations

import numpy as np

from scenes import Scene, shade
from scenes.scene import BACKGROUND, UNRESOLVED_RGB
from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS, VERTICES

from ..meshes import check_fits
from ..settings import Setting, validate
from . import kernel

# Face code -> float32 normal: row 0 no hit, row k + 1 face k (FACE_NORMALS[k] cast).
NORMAL_OF_CODE = np.concatenate([np.zeros((1, 3)), FACE_NORMALS]).astype(np.float32)
MAX_EFFECT_RAYS = 4096  # per hit: AO or soft-shadow rays
# Every level lies inside the level-0 tetrahedron: its four face planes (n, h),
# n . x <= h, widened by HULL_MARGIN (~1000x the float32 rounding of its unit
# coordinates, and of Embree's hit test), so a camera ray the kernel finds
# outside them misses every level and is not cast (kernel.Kernel.primary).
HULL_MARGIN = 1e-4
HULL = np.append(np.column_stack([FACE_NORMALS, (VERTICES @ FACE_NORMALS.T).max(axis=0) + HULL_MARGIN]),
                 (CIRCUMRADIUS + HULL_MARGIN) ** 2)

EARLY_OUTS = ("rows", "rays", "none")
SETTINGS = (
    Setting("threads", int, None, "threads casting rays", low=1, high=256, none=True,
            default_text="all cores", cli=False),
    Setting("ao_rays", int, 64, "trace AO: hemisphere rays per hit", low=1, high=MAX_EFFECT_RAYS, effects=("ao",)),
    Setting("shadow_rays", int, 64, "trace soft shadows: rays per hit to the sphere light", low=1,
            high=MAX_EFFECT_RAYS, effects=("soft-shadows",)),
    Setting("seed", int, 0, "trace soft shadows and AO: seed of the sample rays' random numbers", low=0,
            high=2**32 - 1, effects=("soft-shadows", "ao")),
    Setting("cast", str, "compiled", "how rays are cast: the compiled kernel (embreex where it cannot be built) "
            "or always embreex's loop", choices=("compiled", "embreex"), cli=False),
    Setting("early_outs", str, "rows", "the compiled kernel's camera rays left uncast: outside the hull's image row "
            "by row, missing its sphere or planes ray by ray, or none (the same frame)", choices=EARLY_OUTS, cli=False),
)
# Per-hit sample rays (soft shadows, AO) a frame may ask for: 2**31 is about five
# minutes of casting on two cores (~7 M rays a second); past it a frame is a hang.
MAX_SAMPLE_RAYS = 1 << 31
SAMPLE_RAYS_PER_S = 7e6  # that rate, for the estimate said before a frame starts


def sample_rays(scene: Scene, **settings) -> int:
    """The most per-hit sample rays (AO, soft shadows) ``scene`` casts: every pixel counted as a hit, at every
    surface its rays meet (the first, each reflection's and interface's), through each lens point."""
    s = check_settings(**settings)
    effects = scene.effects
    if effects is None:
        return 0
    per_hit = (s["ao_rays"] if effects.ao else 0) + (s["shadow_rays"] if effects.shadows == "soft" else 0)
    surfaces = 1 + effects.reflections + effects.refraction
    lens = effects.lens_samples if effects.dof else 1
    return scene.camera.width * scene.camera.height * per_hit * surfaces * lens


def lit_work(scene: Scene, **_) -> tuple[int, str, float]:
    """``(rays, "rays", rays a second)`` a lit trace of ``scene`` casts at most (every pixel a hit), at trace's
    default sample rays: each pixel's lens ray (one without depth of field), and at each surface it meets (the
    first, each bounce's, each interface's) its own ray, one a light for hard shadows and its AO and soft-shadow
    sample rays (:func:`sample_rays`)."""
    effects, cam = scene.effects, scene.camera
    hard_shadow_rays = effects.lights if effects.shadows == "hard" else 0
    surfaces = 1 + effects.reflections + effects.refraction
    lens = effects.lens_samples if effects.dof else 1
    pinhole = 1 if effects.dof else 0
    rays = cam.width * cam.height * (pinhole + lens * surfaces * (1 + hard_shadow_rays)) + sample_rays(scene)
    return rays, "rays", SAMPLE_RAYS_PER_S


def check_settings(**settings) -> dict:
    """The settings of ``renderers.trace.render``, validated against :data:`SETTINGS`, defaults filled in."""
    return validate(SETTINGS, settings, "trace")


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
    rays = sample_rays(scene, **s)
    if rays > MAX_SAMPLE_RAYS:
        pixels = scene.camera.width * scene.camera.height
        raise ValueError(f"{pixels:,} pixels x {rays // pixels:,} sample rays a pixel (AO, soft shadows, at each "
                         f"surface and lens point) could cast {rays:,} rays, over {MAX_SAMPLE_RAYS:,} (minutes a "
                         f"frame): lower --ao-rays / --shadow-rays, the lens samples, the depths or the image size")


# The colour's fixed entries (scenes.shade): a miss, then an unresolved pixel.
FIXED_COLOURS = np.concatenate([BACKGROUND, UNRESOLVED_RGB]).astype(np.uint8)
# The bare scene's colour of each face code (row 0: a miss), scenes.shade's own rule on the five normals:
# the kernel writes it with each hit.
RGB_OF_CODE = np.ascontiguousarray(
    shade(NORMAL_OF_CODE.reshape(1, 5, 3), np.array([[0, 1, 1, 1, 1]], np.uint8)).reshape(5, 3), dtype=np.uint8)


def colour(status: np.ndarray, threads: int | None, compiled: bool, *, value: np.ndarray | None = None,
           normal: np.ndarray | None = None) -> np.ndarray:
    """The frame's colour by ``scenes.shade``'s rule, where the kernel did not write it with the hits (the lit
    scene; the bare scene cast through embreex).

    Each hit pixel's linear radiance is clipped to 0..1, scaled by 255 and
    rounded half to even; a miss gets the background. The radiance is the lit
    scene's per-pixel ``value`` (H, W, 3). ``compiled``: on the kernel's threads
    (:func:`.kernel.shade`); otherwise ``scenes.shade`` itself on the host, of
    ``normal`` (and ``value`` where given).
    """
    if compiled:
        return kernel.shade(value, None, status, FIXED_COLOURS, threads)
    return shade(normal, status, value=value)


def surface_hits(found: dict, directions32: np.ndarray) -> dict:
    """Embree's closest hits (``embree.cast``) of float32 rays as ``t``, ``hit``, ``prim`` and ``normal``.

    ``t`` is the float64 distance along the unit ray (+inf on a miss): tfar
    is in units of the float32 direction, whose length is not exactly 1.
    Face 4t + k has normal FACE_NORMALS[k]: ``normal`` is one gather from the
    five-row float32 table (row 0: no hit).
    """
    prim = found["prim"]
    hit = prim >= 0
    length = np.sqrt(np.einsum("ij,ij->i", directions32, directions32, dtype=np.float64))
    t = np.where(hit, found["tfar"] * length, np.inf)
    normal = np.take(NORMAL_OF_CODE, np.where(hit, (prim & 3) + 1, 0), axis=0)
    return {"t": t, "hit": hit, "prim": prim, "normal": normal}
