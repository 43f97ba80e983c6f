"""The seeds' claims about effects, judged from one ``python -m compare effects`` record.

Each claim is a function of the record returning the seed's words, the rule
(the docstring of its ``..._verdict`` function, which decides), the verdict
and the figure. Times are medians of the record's repeats with min/max; a
time "within noise" is one whose difference is inside the two spreads.
"""
from __future__ import annotations

import inspect

SEED_LAMBERT = ("This is super simple to implement and it makes things look way better with only a marginal "
                "increase in processing time because we don't actually have to cast any new rays. / [inverse-square] "
                "it didn't add any more rays so it didn't affect compute time too much.")
SEED_LIGHTS = "If we add another light source that number doubles to 360,000 and so on."
SEED_REFLECTIONS = ("you can go to a depth of reflections within reflections that is pretty hard to match with any "
                    "other method.")
SEED_LIKE_TRACING = ("Reflections, hard shadows [...] are essentially identical to how you do them with ray tracing.")
SEED_AO_FREE = "[ambient occlusion] This works great in practice, and it doesn't have any extra calculations."
SEED_GLOW = "Glow is another effect you can get for free."
SEED_SOFT = "Another effect Is soft shadows. And again, it doesn't add much computation at all."
SEED_MODULO = "Suddenly, we have an infinite number of spheres, and it runs at nearly the same speed."
SEED_BUDGET_001 = ("Given that about half of the picture is sky, we need to cast an additional 180,000 or so rays [...] "
                   "another 140,000 rays for this scenario bringing our total to 680,000 rays")
COMMAND = "python -m compare effects"
# "Marginal" and "not much": at most this share of the plain frame's render time.
MARGINAL = 0.10


def _rule(verdict_fn) -> str:
    return " ".join(inspect.getdoc(verdict_fn).split())


def _cell(record, effect, method):
    return next(c for c in record["matrix"] if c["effect"] == effect and c["method"] == method)


def _ms(spread) -> str:
    return f"{1e3 * spread['median']:.3g} ms [{1e3 * spread['min']:.3g}-{1e3 * spread['max']:.3g}]"


def _overhead(cell, plain) -> float:
    """Extra render time over the plain frame, as a share of the plain frame's."""
    return (cell["render_s"]["median"] - plain["render_s"]["median"]) / plain["render_s"]["median"]


def _within_noise(cell, plain) -> bool:
    return cell["render_s"]["min"] <= plain["render_s"]["max"] and plain["render_s"]["min"] <= cell["render_s"]["max"]


def _row(seed, words, verdict_fn, verdict, number, section="effects") -> dict:
    return {"seed": seed, "claim": words, "rule": _rule(verdict_fn), "verdict": verdict, "number": number,
            "command": COMMAND, "section": section}


def free_verdict(extra_evaluations: int, overhead: float, noise: bool) -> str:
    """Holds when the effect adds no ray, step or DE evaluation and its extra render time is within the
    repeats' spread or at most 10% (MARGINAL) of the plain march; in part when it adds no work but costs
    more time than that; does not hold when it adds work."""
    if extra_evaluations:
        return "does not hold"
    return "holds" if noise or overhead <= MARGINAL else "holds in part"


def _free(record, effect, seed, words) -> dict:
    cell, plain = _cell(record, effect, "march"), _cell(record, "light", "march")
    extra = sum(sum(v.values()) for v in cell["extra_work"].values())
    overhead = _overhead(cell, plain)
    return _row(seed, words, free_verdict, free_verdict(extra, overhead, _within_noise(cell, plain)),
                f"march {effect}: {_ms(cell['render_s'])} against {_ms(plain['render_s'])} without "
                f"({100 * overhead:+.0f}%), {extra:,} extra DE steps")


def ao_free(record) -> dict:
    return _free(record, "ao", "000", SEED_AO_FREE)


def glow_free(record) -> dict:
    return _free(record, "glow", "000", SEED_GLOW)


def soft_verdict(extra_over_hard: int, overhead_over_hard: float, trace_factor: float) -> str:
    """Holds when march's soft shadows take no more steps than its hard shadows (the same shadow march)
    and at most 10% more render time; in part when they cost more than that but still less than trace's
    N-ray area light does over its hard shadows; does not hold otherwise."""
    if extra_over_hard <= 0 and overhead_over_hard <= MARGINAL:
        return "holds"
    return "holds in part" if trace_factor > 1 + overhead_over_hard else "does not hold"


def soft_cheap(record) -> dict:
    soft, hard = _cell(record, "soft-shadows", "march"), _cell(record, "shadows", "march")
    steps = sum((soft["extra_work"].get("steps_by_kind") or {}).values())
    hard_steps = sum((hard["extra_work"].get("steps_by_kind") or {}).values())
    overhead = _overhead(soft, hard)
    t_soft, t_hard = _cell(record, "soft-shadows", "trace"), _cell(record, "shadows", "trace")
    factor = t_soft["render_s"]["median"] / t_hard["render_s"]["median"]
    return _row("000", SEED_SOFT, soft_verdict, soft_verdict(steps - hard_steps, overhead, factor),
                f"march soft {_ms(soft['render_s'])} vs hard {_ms(hard['render_s'])} ({100 * overhead:+.0f}%, "
                f"{steps - hard_steps:+,} steps); trace's area light costs x{factor:.1f} its "
                f"hard shadows")


def modulo_verdict(ratio: float) -> str:
    """Holds when march's render time at the most copies measured is at most 1.5x its time for one copy
    ("nearly the same speed"); in part up to 3x; does not hold beyond."""
    return "holds" if ratio <= 1.5 else "holds in part" if ratio <= 3.0 else "does not hold"


def modulo(record) -> dict:
    from .effects import mesh_repetition_text, repetition_growth

    march = repetition_growth(record["repetition"], "march")
    one, most = march["first"], march["last"]
    return _row("000", SEED_MODULO, modulo_verdict, modulo_verdict(march["render_ratio"]),
                f"march: {most['copies']} copies render in {_ms(most['render_s'])} against {_ms(one['render_s'])} "
                f"for {one['copies']} cop{'y' if one['copies'] == 1 else 'ies'} (x{march['render_ratio']:.2f}); " + mesh_repetition_text(record["repetition"]))


def lambert_verdict(extra_rays: int, shading_share: float) -> str:
    """Holds when trace's lit frame casts no ray beyond one per pixel and shading (Lambert and inverse
    square, on the host) is at most 10% of its render time; in part when no rays are added but shading
    takes more; does not hold when shading adds rays."""
    if extra_rays:
        return "does not hold"
    return "holds" if shading_share <= MARGINAL else "holds in part"


def lambert(record) -> dict:
    cell = _cell(record, "light", "trace")
    parts = cell.get("render_parts") or {}
    share = parts.get("secondary_s", 0.0) / max(sum(parts.values()), 1e-12)
    rays = cell.get("rays_by_kind") or {}
    extra = sum(v for k, v in rays.items() if k != "primary")
    return _row("001", SEED_LAMBERT, lambert_verdict, lambert_verdict(extra, share),
                f"trace, lit by one point light: {rays.get('primary', 0):,} primary rays and {extra:,} others; "
                f"shading is {100 * share:.0f}% of its {_ms(cell['render_s'])} render")


def lights_verdict(proportional: bool) -> str:
    """Holds when trace's shadow rays at 2 and 4 lights are exactly 2x and 4x those at 1 light; does not
    hold otherwise (no partial verdict: the count either doubles or it does not)."""
    return "holds" if proportional else "does not hold"


def lights(record) -> dict:
    rows = {(r["method"], r["lights"]): r for r in record["lights"]}
    shadow = {k: rows[("trace", k)]["rays_by_kind"]["shadow"] for k in (1, 2, 4)}
    ok = shadow[2] == 2 * shadow[1] and shadow[4] == 4 * shadow[1]
    times = ", ".join(f"{k} lights {_ms(rows[('trace', k)]['render_s'])}" for k in (1, 2, 4))
    march = ", ".join(f"{k}: {_ms(rows[('march', k)]['render_s'])}" for k in (1, 2, 4) if ("march", k) in rows)
    raster = ", ".join(f"{k}: {(rows[('raster', k)].get('passes_by_kind') or {}).get('shadow_map', '?')} shadow maps"
                       for k in (1, 2, 4) if ("raster", k) in rows)
    return _row("001", SEED_LIGHTS, lights_verdict, lights_verdict(ok),
                f"trace shadow rays {shadow[1]:,} / {shadow[2]:,} / {shadow[4]:,} for 1 / 2 / 4 lights ({times}); "
                f"march {march}; raster {raster}")


def reflections_verdict(raster_can: bool, march_matches: bool) -> str:
    """Holds when neither other technique can draw reflections within reflections; in part when the
    rasterizer cannot but the marcher matches trace's image (mean error at most 2 of 255, at most 1% of
    pixels off by more than 8); does not hold when the rasterizer can."""
    if raster_can:
        return "does not hold"
    return "holds in part" if march_matches else "holds"


def _march_matches(error) -> bool:
    image = (error or {}).get("image") or {}
    return bool(image) and image["mean_abs"] <= 2.0 and image["above_8_fraction"] <= 0.01


def reflections(record) -> dict:
    raster = _cell(record, "reflections:2", "raster")
    march = _cell(record, "reflections:2", "march")
    rows = {(r["method"], r["depth"]): r for r in record["reflections"]}
    by_depth = "; ".join(
        f"depth {d}: trace {rows[('trace', d)]['rays_by_kind']['reflection']:,} rays {_ms(rows[('trace', d)]['render_s'])}, "
        f"march {_ms(rows[('march', d)]['render_s'])}" for d in (1, 2, 6) if ("trace", d) in rows and ("march", d) in rows)
    matches = _march_matches(march.get("error"))
    return _row("001", SEED_REFLECTIONS, reflections_verdict,
                reflections_verdict(raster["kind"] != "not possible", matches),
                f"raster: {raster['kind']}; march at depth 2 against trace: {_error_text(march.get('error'))}; {by_depth}")


def _error_text(error) -> str:
    image = (error or {}).get("image")
    return "no figure" if not image else (f"mean |error| {image['mean_abs']:.2f}/255, "
                                          f"{100 * image['above_8_fraction']:.2f}% of pixels off by more than 8")


def like_tracing_verdict(shadows_pass: bool, reflections_match: bool) -> str:
    """Holds when march's hard-shadow mask passes the shadow check against trace's (every mismatch within
    march's shadow resolution of trace's boundary, up to SHADOW_UNEXPLAINED_FRACTION) and its reflections
    match trace's image (as in the reflections rule); in part when one of the two does; else does not hold."""
    return {2: "holds", 1: "holds in part"}.get(int(shadows_pass) + int(reflections_match), "does not hold")


def like_tracing(record) -> dict:
    shadow = (_cell(record, "shadows", "march").get("error") or {}).get("shadow") or {}
    march = _cell(record, "reflections:2", "march")
    passes = bool(shadow.get("passes"))
    return _row("000", SEED_LIKE_TRACING, like_tracing_verdict,
                like_tracing_verdict(passes, _march_matches(march.get("error"))),
                f"shadow masks: {100 * shadow.get('mismatch_fraction', float('nan')):.2f}% of {shadow.get('judged', 0):,} "
                f"pixels differ, {100 * shadow.get('unexplained_fraction', float('nan')):.3f}% unexplained; "
                f"reflections: {_error_text(march.get('error'))}")


def budget_verdict(rules_hold: bool, total: int, seed_total: int, sky: float) -> str:
    """Holds when the seed's counting rules hold (one primary ray a pixel, one shadow ray a hit per light,
    one reflection ray a reflective hit per bounce), its premise holds here (sky 40..60% of the frame) and
    the total is within 10% of 680,000; in part when only the rules hold; does not hold otherwise."""
    if not rules_hold:
        return "does not hold"
    return "holds" if 0.4 <= sky <= 0.6 and abs(total - seed_total) <= 0.1 * seed_total else "holds in part"


def ray_budget(record) -> dict:
    rows = record["ray_budget"]
    one = next(r for r in rows if r["depth"] == 1)
    w, h = one["size"]
    rules = (one["rays"]["primary"] == w * h and one["rays"]["reflection"] == one["tetrahedron_hits"]
             and one["rays"]["shadow"] >= one["hits"])
    seed_total = 680_000
    lines = "; ".join(f"depth {r['depth']}: {r['line']}" for r in rows)
    return _row("001", SEED_BUDGET_001, budget_verdict, budget_verdict(rules, one["total"], seed_total, 1 - one["covered"]),
                f"{lines} (seed: {one['seed_line']}); {100 * one['covered']:.0f}% of the frame is object or ground "
                f"(the seed assumes half), the tetrahedron {100 * one['tetrahedron_covered']:.0f}%; shadow rays "
                f"beyond the hits test the points mirror rays reach")


CLAIMS = (lambert, lights, ray_budget, reflections, like_tracing, ao_free, glow_free, soft_cheap, modulo)


def all_claims(record) -> list[dict]:
    """Every effect claim's row; a claim this record cannot judge says why instead."""
    out = []
    for claim in CLAIMS:
        try:
            out.append(claim(record))
        except (KeyError, StopIteration, ZeroDivisionError, TypeError) as error:  # TypeError: no rows (None)
            out.append({"seed": "", "claim": claim.__name__, "rule": "", "verdict": "not measured",
                        "number": f"the effects record lacks what it needs ({type(error).__name__}: {error})",
                        "command": COMMAND, "section": "effects"})
    return out
