"""What trace's bare and lit paths share: the settings and the conversion of Embree's hits to a surface."""
from __future__ import annotations

import numpy as np

from scenes.sierpinski import FACE_NORMALS

from ..settings import Setting, validate

# Face code -> float32 normal: row 0 no hit, row k + 1 face k (FACE_NORMALS[k] cast).
NORMAL_OF_CODE = np.concatenate([np.zeros((1, 3)), FACE_NORMALS]).astype(np.float32)
MAX_EFFECT_RAYS = 4096  # per hit: AO or soft-shadow rays

SETTINGS = (
    Setting("threads", int, None, "threads casting chunks of rays", low=1, high=256, none=True,
            default_text="all cores", cli=False),
    Setting("ao_rays", int, 64, "trace AO: hemisphere rays per hit", low=1, high=MAX_EFFECT_RAYS, effects=("ao",)),
    Setting("shadow_rays", int, 64, "trace soft shadows: rays per hit to the sphere light", low=1,
            high=MAX_EFFECT_RAYS, effects=("soft-shadows",)),
    Setting("seed", int, 0, "trace soft shadows and AO: seed of the sample rays' random numbers", low=0,
            high=2**32 - 1, effects=("soft-shadows", "ao")),
)


def check_settings(**settings) -> dict:
    """The settings of ``renderers.trace.render``, validated against :data:`SETTINGS`, defaults filled in."""
    return validate(SETTINGS, settings, "trace")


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
