"""Reflections: the image against the reference's mirror rays, rays and time by depth, seed 001's ray budget, and
the claims that reflections within reflections are hard to match and that some effects are done as a ray tracer
does them."""
from __future__ import annotations

from renderers import render
from renderers.registry import EFFECTS_REFERENCE
from scenes import Scene, view_camera
from scenes.effects import parse
from scenes.status import HIT

from .... import effects as judge
from .... import tolerances as tol
from ...claims.protocol import DOES_NOT_HOLD, FACTS_SECTION, HOLDS, IN_PART, Measured, number
from ..unit import EXACT_KINDS, Effect, Row, by_depth, cell, claim, exact_methods, image_error_text, one_process
from . import dof

NAME = "reflections"
ROWS = (Row("reflections:2", "reflections:2"),)
DEPTHS = tuple(range(7))


def passes(error: dict, approximation: bool = False) -> bool:
    """An image error against the reference's mirror rays within ``REFLECTION_MEAN_ABS`` and
    ``REFLECTION_ABOVE_8``; an approximation (screen-space reflections) within ``SSR_MEAN_ABS``, ``SSR_ABOVE_8``."""
    if approximation:
        return judge.image_passes(error, tol.SSR_MEAN_ABS, tol.SSR_ABOVE_8)
    return judge.image_passes(error, tol.REFLECTION_MEAN_ABS, tol.REFLECTION_ABOVE_8)


def depths(n: int = 6, size=(600, 600), repeats: int = 3, progress=print) -> list:
    """Rays (steps) and time against the reflection depth, for the techniques that mirror every bounce."""
    return by_depth(lambda depth: f"reflections:{depth}", n, size, repeats, DEPTHS, exact_methods(NAME), progress)


SEED_BUDGET = {"primary": 360_000, "shadow": 180_000, "reflection": 140_000}


def ray_budget(n: int = 6, size=(600, 600), depths=(1, 6)) -> list:
    """Seed 001's scene (object, ground, one light, reflective object) counted by the reference, per reflection
    depth."""
    rows = []
    for depth in depths:
        frame = render(EFFECTS_REFERENCE, Scene(n, view_camera(*size), effects=parse(f"shadows,reflections:{depth}")))
        kinds = {k: frame.stats["rays_by_kind"][k] for k in ("primary", "shadow", "reflection")}
        hits = int((frame.status == HIT).sum())
        tetra = int(((frame.status == HIT) & ~frame.maps["ground"]).sum())
        rows.append({"depth": depth, "size": list(size), "rays": kinds, "total": sum(kinds.values()),
                     "hits": hits, "tetrahedron_hits": tetra, "covered": hits / (size[0] * size[1]),
                     "tetrahedron_covered": tetra / (size[0] * size[1]),
                     "line": budget_line(kinds), "seed_line": budget_line(SEED_BUDGET)})
    return rows


def budget_line(kinds: dict) -> str:
    """Rays by kind the way seed 001 writes them: '360,000 + 180,000 + 140,000 = 680,000'."""
    parts = [kinds["primary"], kinds["shadow"], kinds["reflection"]]
    return " + ".join(f"{v:,}" for v in parts) + f" = {sum(parts):,}"


SEED_REFLECTIONS = ("you can go to a depth of reflections within reflections that is pretty hard to match with any "
                    "other method.")
REFLECTIONS_RULE = ("Holds when neither other technique can draw reflections within reflections; in part when the "
                    "rasterizer cannot but the marcher matches trace's image within the reflections judge's "
                    f"tolerance (mean error at most {tol.REFLECTION_MEAN_ABS:g} of 255, at most "
                    f"{100 * tol.REFLECTION_ABOVE_8:g}% of pixels off by more than 8); does not hold when the "
                    "rasterizer can (its screen-space approximation, one bounce of what the screen shows, does not "
                    "count).")


def reflections_verdict(raster_can: bool, march_matches: bool) -> str:
    """:data:`REFLECTIONS_RULE`."""
    if raster_can:
        return DOES_NOT_HOLD
    return IN_PART if march_matches else HOLDS


def matches(error) -> bool:
    """A matrix cell's error (None where not drawn) whose image passes :func:`passes`."""
    image = (error or {}).get("image") or {}
    return bool(image) and passes(image)


def reflections(record) -> Measured:
    raster = cell(record, "reflections:2", "raster")
    march = cell(record, "reflections:2", "march")
    rows = {(r["method"], r["depth"]): r for r in record["reflections"]}
    by = "; ".join(
        f"depth {d}: trace {rows[('trace', d)]['rays_by_kind']['reflection']:,} rays "
        f"{one_process(rows[('trace', d)]['render_s'])}, march {one_process(rows[('march', d)]['render_s'])}"
        for d in (1, 2, 6) if ("trace", d) in rows and ("march", d) in rows)
    # An approximation (screen-space reflections) sees one bounce of the screen: not reflections within reflections.
    raster_can = raster["kind"] in EXACT_KINDS
    return Measured({"raster_can": raster_can, "march_matches": matches(march.get("error"))},
                    f"raster: {raster['kind']}; march at depth 2 against trace: {image_error_text(march.get('error'))}; "
                    f"{by}")


REFLECTIONS = claim("reflections", "001", SEED_REFLECTIONS, REFLECTIONS_RULE, reflections,
                    lambda d: reflections_verdict(d["raster_can"], d["march_matches"]))


SEED_LIKE_TRACING = ("For a lot of effects, like reflections, hard shadows, depth of field. They're essentially identical "
                     "to how you do them with ray tracing")
LIKE_TRACING_RULE = ("Judged on the three effects the seed names, march against trace: its hard-shadow mask passes "
                     "the shadow check against trace's (every mismatch within march's shadow resolution of trace's "
                     "boundary, up to SHADOW_UNEXPLAINED_FRACTION), its reflections match trace's image (as in the "
                     "reflections rule) and its depth of field matches trace's at the same lens points over the whole "
                     "image (DOF_MEAN_ABS, DOF_ABOVE_8). Holds when all three do; in part when one or two do; else "
                     "does not hold.")


def like_tracing_verdict(shadows_pass: bool, reflections_match: bool, dof_match: bool) -> str:
    """:data:`LIKE_TRACING_RULE`."""
    passed = int(shadows_pass) + int(reflections_match) + int(dof_match)
    return HOLDS if passed == 3 else IN_PART if passed else DOES_NOT_HOLD


def like_tracing(record) -> Measured:
    shadow = (cell(record, "shadows", "march").get("error") or {}).get("shadow") or {}
    march = cell(record, "reflections:2", "march")
    lens = cell(record, dof.label(record), "march")
    whole = (lens.get("error") or {}).get("whole_image") or {}
    return Measured({"shadows_pass": bool(shadow.get("passes")), "reflections_match": matches(march.get("error")),
                     "dof_match": dof.matches(lens.get("error"))},
                    f"shadow masks: {100 * shadow.get('mismatch_fraction', float('nan')):.2f}% of "
                    f"{shadow.get('judged', 0):,} pixels differ, {100 * shadow.get('unexplained_fraction', float('nan')):.3f}% "
                    f"unexplained; reflections: {image_error_text(march.get('error'))}; depth of field ({lens['effect']}): "
                    f"whole image mean |error| {whole.get('mean_abs', float('nan')):.2f}/255, "
                    f"{100 * whole.get('above_8_fraction', float('nan')):.2f}% of pixels off by more than 8")


LIKE_TRACING = claim("like_tracing", "000", SEED_LIKE_TRACING, LIKE_TRACING_RULE, like_tracing,
                     lambda d: like_tracing_verdict(d["shadows_pass"], d["reflections_match"], d["dof_match"]))


SEED_BUDGET_001 = ("Given that about half of the picture is sky, we need to cast an additional 180,000 or so rays [...] "
                   "another 140,000 rays for this scenario bringing our total to 680,000 rays")
BUDGET_RULE = ("Holds when the seed's counting rules hold (one primary ray a pixel, one shadow ray a hit per light, "
               "one reflection ray a reflective hit per bounce), its premise holds here (sky 40..60% of the frame) and "
               "the total is within 10% of 680,000; in part when only the rules hold; does not hold otherwise.")
SEED_TOTAL = 680_000


def budget_verdict(rules_hold: bool, total: int, seed_total: int, sky: float) -> str:
    """:data:`BUDGET_RULE`."""
    if not rules_hold:
        return DOES_NOT_HOLD
    return HOLDS if 0.4 <= sky <= 0.6 and abs(total - seed_total) <= 0.1 * seed_total else IN_PART


def budget(record) -> Measured:
    rows = record["ray_budget"]
    one = next(r for r in rows if r["depth"] == 1)
    w, h = one["size"]
    rules = (one["rays"]["primary"] == w * h and one["rays"]["reflection"] == one["tetrahedron_hits"]
             and one["rays"]["shadow"] >= one["hits"])
    lines = "; ".join(f"depth {r['depth']}: {r['line']}" for r in rows)
    return Measured({"rules_hold": rules, "total": one["total"], "sky": 1 - one["covered"]},
                    f"{lines} (seed: {one['seed_line']}); {100 * one['covered']:.0f}% of the frame is object or "
                    f"ground (the seed assumes half), the tetrahedron {100 * one['tetrahedron_covered']:.0f}%; shadow "
                    f"rays beyond the hits test the points mirror rays reach")


RAY_BUDGET = claim("ray_budget", "001", SEED_BUDGET_001, BUDGET_RULE, budget,
                   lambda d: budget_verdict(d["rules_hold"], d["total"], SEED_TOTAL, number(d["sky"])),
                   section=FACTS_SECTION)

UNIT = Effect(NAME, ROWS, claims=(RAY_BUDGET, REFLECTIONS, LIKE_TRACING))
