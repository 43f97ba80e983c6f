"""Hard shadows: the shadow mask against the reference's, and raster's shadow map against its resolution."""
from __future__ import annotations

from renderers import OURS, render
from renderers.registry import EFFECTS_REFERENCE, declaration
from scenes import Scene, view_camera
from scenes.effects import parse

from .... import effects as judge
from ..unit import Effect, Row

NAME = "shadows"
ROWS = (Row("shadows", "shadows"),)


def measure(frame, reference) -> dict:
    """The shadow mask's agreement (``compare.effects.shadow_agreement``, ``SHADOW_EDGE_PX``) with its verdict,
    where both frames have one."""
    if "shadow" not in frame.maps or "shadow" not in reference.maps:
        return {}
    agreement = judge.shadow_agreement(frame, reference)
    agreement.pop("masks")
    return {"shadow": agreement | {"passes": passes(agreement)}}


def passes(agreement: dict) -> bool:
    """The shadow rule (``SHADOW_UNEXPLAINED_FRACTION``): ``compare.effects.shadow_passes``."""
    return judge.shadow_passes(agreement)


def text(error: dict) -> str | None:
    if "shadow" not in error:
        return None
    s = error["shadow"]
    return (f"shadow mask {100 * s['mismatch_fraction']:.2f}% differ, {100 * s['unexplained_fraction']:.3f}% "
            f"unexplained ({'passes' if s['passes'] else 'FAILS'})")


SHADOW_MAPS = (256, 512, 1024, 2048, 4096)
# The technique that draws hard shadows through a shadow map: the one that declares its resolution.
SHADOW_MAPPED = next(m for m in OURS if any(s.name == "shadow_map" for s in declaration(m)))


def shadow_map_error(n: int = 6, size=(600, 600), texels=SHADOW_MAPS, progress=print) -> list:
    """The shadow-mapped technique's hard-shadow mask against the reference's as its map grows: mismatch,
    unexplained, render time."""
    scene = Scene(n, view_camera(*size), effects=parse("shadows"))
    reference = render(EFFECTS_REFERENCE, scene)
    rows = []
    for count in texels:
        progress(f"effects: {SHADOW_MAPPED} shadow map {count} ...")
        frame = render(SHADOW_MAPPED, scene, shadow_map=count)
        agreement = judge.shadow_agreement(frame, reference)
        rows.append({"shadow_map": count, "render_s": frame.stats["render_s"],
                     **{k: agreement[k] for k in ("judged", "mismatch", "mismatch_fraction", "unexplained",
                                                  "unexplained_fraction", "edge_px")}})
    return rows


UNIT = Effect(NAME, ROWS, measure, text)
