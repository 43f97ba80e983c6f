"""More point lights: each technique's rays, steps or passes and time against the number of lights."""
from __future__ import annotations

from renderers import OURS
from scenes import Scene, view_camera
from scenes.effects import parse

from ...claims.protocol import DOES_NOT_HOLD, FACTS_SECTION, HOLDS, Measured
from ..unit import Effect, claim, one_process, timed

NAME = "lights"
LIGHTS = (1, 2, 4)


def table(n: int = 6, size=(600, 600), repeats: int = 3, progress=print) -> list:
    """Rays (or steps, passes) and time against the number of lights, each with hard shadows."""
    rows = []
    for count in LIGHTS:
        scene = Scene(n, view_camera(*size), effects=parse(f"lights:{count},shadows"))
        for method in OURS:
            progress(f"effects: lights:{count} by {method} ...")
            frame, render_s, _ = timed(method, scene, {}, repeats)
            rows.append({"lights": count, "method": method, "render_s": render_s,
                         **{k: frame.stats.get(k) for k in ("rays_by_kind", "steps_by_kind", "passes_by_kind")
                            if frame.stats.get(k)}})
    return rows


SEED_LIGHTS = "If we add another light source that number doubles to 360,000 and so on."
LIGHTS_RULE = ("Holds when trace's shadow rays at 2 and 4 lights are exactly 2x and 4x those at 1 light; does not "
               "hold otherwise (no partial verdict: the count either doubles or it does not).")


def lights_verdict(proportional: bool) -> str:
    """:data:`LIGHTS_RULE`."""
    return HOLDS if proportional else DOES_NOT_HOLD


def lights(record) -> Measured:
    rows = {(r["method"], r["lights"]): r for r in record["lights"]}
    shadow = {k: rows[("trace", k)]["rays_by_kind"]["shadow"] for k in (1, 2, 4)}
    times = ", ".join(f"{k} lights {one_process(rows[('trace', k)]['render_s'])}" for k in (1, 2, 4))
    march = ", ".join(f"{k}: {one_process(rows[('march', k)]['render_s'])}" for k in (1, 2, 4) if ("march", k) in rows)
    raster = ", ".join(f"{k}: {(rows[('raster', k)].get('passes_by_kind') or {}).get('shadow_map', '?')} shadow maps"
                       for k in (1, 2, 4) if ("raster", k) in rows)
    return Measured({"shadow_rays": shadow,
                     "proportional": shadow[2] == 2 * shadow[1] and shadow[4] == 4 * shadow[1]},
                    f"trace shadow rays {shadow[1]:,} / {shadow[2]:,} / {shadow[4]:,} for 1 / 2 / 4 lights "
                    f"({times}); march {march}; raster {raster}")


LIGHTS_CLAIM = claim("lights", "001", SEED_LIGHTS, LIGHTS_RULE, lights, lambda d: lights_verdict(d["proportional"]),
                     outcomes=(HOLDS, DOES_NOT_HOLD), section=FACTS_SECTION)

UNIT = Effect(NAME, claims=(LIGHTS_CLAIM,))
