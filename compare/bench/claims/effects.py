"""The seeds' claims about effects, judged from one ``python -m compare effects`` record.

Each claim is a :class:`compare.bench.claims.protocol.Claim` measured from the
record alone (``Inputs.effects``): its figures, the rule (a string beside
its verdict function, which decides) and the verdict. An extra cost comes from
the record's ``costs`` (:mod:`compare.bench.effects.costs`): the effect against
its base timed in the same fresh processes, paired in each, as a ratio of
geometric means with its Student t interval over the processes. A timed rule
judges the interval's ends: "holds" (free, marginal) only when the whole
interval of the extra share is at most rules.toml's marginal share (an
equivalence-style bound: its upper end), and an interval that straddles the
bound is "not decided", never support. The matrix's one-process times are
printed as figures ("one process", min-max in parentheses) and decide nothing.
"""
from __future__ import annotations

import math

from ... import tolerances as tol
from .. import rules
from ..effects.costs import MOST_COPIES, part_share, share_text, time_text
from ..effects.costs import cell as timed_cell
from ..effects.costs import extra as timed_extra
from .protocol import (CLAIMS_SECTION, DOES_NOT_HOLD, EFFECTS, EFFECTS_COMMAND, FACTS_SECTION, HOLDS, IN_PART, NOT_DECIDED, SEED_OUTCOMES, TIMED_OUTCOMES, Claim, Measured, number)

SEED_LAMBERT = ("This is super simple to implement and it makes things look way better with only a marginal "
                "increase in processing time because we don't actually have to cast any new rays. / [inverse-square] "
                "it didn't add any more rays so it didn't affect compute time too much.")
SEED_LIGHTS = "If we add another light source that number doubles to 360,000 and so on."
SEED_REFLECTIONS = ("you can go to a depth of reflections within reflections that is pretty hard to match with any "
                    "other method.")
SEED_LIKE_TRACING = ("For a lot of effects, like reflections, hard shadows, depth of field. They're essentially identical "
                     "to how you do them with ray tracing")
SEED_RECURSIVE = ("This is done recursively to allow for reflections, refractions, reflections of reflections and so on. "
                  "/ (seed 001) another common feature to include is refraction")
SEED_AO_FREE = "[ambient occlusion] This works great in practice, and it doesn't have any extra calculations."
SEED_GLOW = "Glow is another effect you can get for free."
SEED_SOFT = "Another effect Is soft shadows. And again, it doesn't add much computation at all."
SEED_MODULO = "Suddenly, we have an infinite number of spheres, and it runs at nearly the same speed."
SEED_BUDGET_001 = ("Given that about half of the picture is sky, we need to cast an additional 180,000 or so rays [...] "
                   "another 140,000 rays for this scenario bringing our total to 680,000 rays")
# "Marginal" and "not much": at most this share of the plain frame's render time (rules.toml).
MARGINAL = rules.MARGINAL


def _cell(record, effect, method):
    return next(c for c in record["matrix"] if c["effect"] == effect and c["method"] == method)


def _ms(spread) -> str:
    """A median of one process's renders with their range, in parentheses: not an interval (the sweep's and the
    fresh-process costs' are in brackets)."""
    return (f"{1e3 * spread['median']:.3g} ms (one process, min-max {1e3 * spread['min']:.3g}-"
            f"{1e3 * spread['max']:.3g})")


def _share(record, method, effect, base="light") -> dict:
    """The extra render time of ``effect`` over ``base`` as a share of the base's (ratio - 1), its interval's
    ends and the processes, from the fresh-process costs; nan ends (one process) decide nothing."""
    found = timed_extra(record["costs"], method, effect, base)["render_s"]
    low, high = (math.nan if v is None else v for v in found["ci"])
    return {"share": found["ratio"] - 1, "share_low": low - 1, "share_high": high - 1,
            "processes": found["processes"], "covers_zero": found["covers_one"]}


def _timed(record, method, effect) -> str:
    return time_text(timed_cell(record["costs"], method, effect)["render_s"])


def _claim(name, seed, words, rule, measure, judge, outcomes=SEED_OUTCOMES, section=CLAIMS_SECTION) -> Claim:
    """An effect claim: measured from the effects record, by ``python -m compare effects``."""
    return Claim(name, seed, words, rule, EFFECTS, measure=lambda inputs: measure(inputs.effects), judge=judge,
                 command=EFFECTS_COMMAND, outcomes=outcomes, section=section)


FREE_RULE = ("Judged on the effect's extra render time as a share of the light-only march's, timed in the same "
             "fresh processes (rules.toml's processes, each with a warm-up and shuffled rounds) and paired in each: "
             "the ratio of geometric means with its Student t interval (rules.toml's level) over the processes. "
             "Holds when the effect adds no ray, step or DE evaluation and the whole interval is at most rules.toml's "
             "marginal share (its upper end); in part when it adds no work but the whole interval lies above that "
             "share (its lower end); does not hold when it adds work; not decided otherwise (an interval across the "
             "margin, or a single process: a cost inside the noise is no support).")


def free_verdict(extra_evaluations: int, share_high: float, share_low: float) -> str:
    """:data:`FREE_RULE` on the effect's extra work and its extra share's interval, upper and lower end."""
    if extra_evaluations:
        return DOES_NOT_HOLD
    if share_high <= MARGINAL:
        return HOLDS
    return IN_PART if share_low > MARGINAL else NOT_DECIDED


def _free(record, effect) -> Measured:
    cell = _cell(record, effect, "march")
    extra = sum(sum(v.values()) for v in cell["extra_work"].values())
    share = _share(record, "march", effect)
    return Measured({"extra_evaluations": extra, **share},
                    f"march {effect}: {_timed(record, 'march', effect)} against {_timed(record, 'march', 'light')} "
                    f"light-only; extra {share_text(timed_extra(record['costs'], 'march', effect)['render_s'])}; "
                    f"{extra:,} extra DE steps")


def _judge_free(d) -> str:
    return free_verdict(d["extra_evaluations"], number(d["share_high"]), number(d["share_low"]))


AO_FREE = _claim("ao_free", "000", SEED_AO_FREE, FREE_RULE, lambda record: _free(record, "ao"), _judge_free,
                 outcomes=TIMED_OUTCOMES)
GLOW_FREE = _claim("glow_free", "000", SEED_GLOW, FREE_RULE, lambda record: _free(record, "glow"), _judge_free,
                   outcomes=TIMED_OUTCOMES)


SOFT_RULE = ("Judged on render times paired in the same fresh processes (ratios of geometric means with their "
             "Student t intervals over the processes, as in the free rule): holds when march's soft shadows take no "
             "more steps than its hard shadows (the same shadow march) and the whole interval of their extra share "
             "over the hard shadows is at most rules.toml's marginal share; in part when they cost more than that but "
             "the whole interval lies below trace's N-ray area light over its hard shadows (the lower end of trace's "
             "ratio above the upper end of march's); does not hold when trace's upper end is at most march's lower "
             "end; not decided otherwise.")


def soft_verdict(extra_over_hard: int, share_high: float, share_low: float, trace_low: float,
                 trace_high: float) -> str:
    """:data:`SOFT_RULE` on march's extra steps, the interval of its extra share over its hard shadows (upper,
    lower end) and the interval of trace's soft-over-hard ratio (lower, upper end)."""
    if extra_over_hard <= 0 and share_high <= MARGINAL:
        return HOLDS
    if trace_low > 1 + share_high:
        return IN_PART
    return DOES_NOT_HOLD if trace_high <= 1 + share_low else NOT_DECIDED


def soft_cheap(record) -> Measured:
    soft, hard = _cell(record, "soft-shadows", "march"), _cell(record, "shadows", "march")
    steps = sum((soft["extra_work"].get("steps_by_kind") or {}).values())
    hard_steps = sum((hard["extra_work"].get("steps_by_kind") or {}).values())
    share = _share(record, "march", "soft-shadows", "shadows")
    trace = timed_extra(record["costs"], "trace", "soft-shadows", "shadows")["render_s"]
    trace_low, trace_high = (math.nan if v is None else v for v in trace["ci"])
    return Measured({"extra_steps_over_hard": steps - hard_steps, **share, "trace_factor": trace["ratio"],
                     "trace_low": trace_low, "trace_high": trace_high},
                    f"march soft {_timed(record, 'march', 'soft-shadows')} vs hard {_timed(record, 'march', 'shadows')}: "
                    f"extra {share_text(timed_extra(record['costs'], 'march', 'soft-shadows', 'shadows')['render_s'])}, "
                    f"{steps - hard_steps:+,} steps; trace's area light {_timed(record, 'trace', 'soft-shadows')} costs "
                    f"x{trace['ratio']:.1f} [{trace_low:.1f}-{trace_high:.1f}] its hard shadows "
                    f"({_timed(record, 'trace', 'shadows')})")


SOFT_CHEAP = _claim("soft_cheap", "000", SEED_SOFT, SOFT_RULE, soft_cheap,
                    lambda d: soft_verdict(d["extra_steps_over_hard"], number(d["share_high"]), number(d["share_low"]),
                                           number(d["trace_low"]), number(d["trace_high"])),
                    outcomes=TIMED_OUTCOMES)


MODULO_RULE = ("Judged on march's render at the most copies against one copy (each from the repetition's camera, every "
               "copy in frame), timed in the effects' fresh processes and paired inside each: the ratio of geometric "
               "means with its Student t interval over the processes. Holds when the whole interval is at most "
               "rules.toml's modulo_holds (\"nearly the same speed\", its upper end); in part when the whole interval "
               "lies above modulo_holds and at most modulo_in_part; does not hold when the whole interval lies above "
               "modulo_in_part; not decided otherwise (an interval across a threshold).")


def modulo_verdict(ratio_low: float, ratio_high: float) -> str:
    """:data:`MODULO_RULE` on the interval ends of march's render ratio, most copies over one."""
    if ratio_high <= rules.MODULO_HOLDS:
        return HOLDS
    if ratio_low > rules.MODULO_IN_PART:
        return DOES_NOT_HOLD
    if ratio_low > rules.MODULO_HOLDS and ratio_high <= rules.MODULO_IN_PART:
        return IN_PART
    return NOT_DECIDED


def modulo(record) -> Measured:
    from ..effects.matrix import mesh_repetition_text

    copies = MOST_COPIES
    ratio = timed_extra(record["costs"], "march", f"repeat:{copies}", "repeat:1")["render_s"]
    low, high = ratio["ci"]
    most, one = (timed_cell(record["costs"], "march", e)["render_s"] for e in (f"repeat:{copies}", "repeat:1"))
    return Measured({"render_ratio": ratio["ratio"], "ratio_low": low, "ratio_high": high, "copies": copies,
                     "processes": ratio["processes"]},
                    f"march: {copies} copies render in {time_text(most)} against {time_text(one)} for 1 copy "
                    f"(x{ratio['ratio']:.2f} [{low:.2f}-{high:.2f}], {ratio['processes']} fresh processes, paired); "
                    "in one process, " + mesh_repetition_text(record["repetition"]))


MODULO = _claim("modulo", "000", SEED_MODULO, MODULO_RULE, modulo,
                lambda d: modulo_verdict(number(d["ratio_low"]), number(d["ratio_high"])), outcomes=TIMED_OUTCOMES)


LAMBERT_RULE = ("Judged on trace's lit frame (one point light), timed in the effects' fresh processes: holds when it "
                "casts no ray beyond one per pixel and shading (Lambert and inverse square, and the colour made from "
                "it: the span's secondary and shade parts) takes at most rules.toml's marginal share of its span, the "
                "whole interval (the ratio of geometric means over the processes, paired inside each, its upper end); "
                "in part when no rays are added but the whole interval lies above that share; does not hold when "
                "shading adds rays; not decided otherwise (an interval across the margin).")
# The parts of trace's span that shade (renderers/trace: its kernel's secondary pass, then the colour).
SHADING_PARTS = ("secondary_s", "shade_s")


def lambert_verdict(extra_rays: int, share_high: float, share_low: float) -> str:
    """:data:`LAMBERT_RULE` on trace's rays beyond the primary ones and its shading share's interval ends."""
    if extra_rays:
        return DOES_NOT_HOLD
    if share_high <= MARGINAL:
        return HOLDS
    return IN_PART if share_low > MARGINAL else NOT_DECIDED


def lambert(record) -> Measured:
    cell = _cell(record, "light", "trace")
    rays = cell.get("rays_by_kind") or {}
    extra = sum(v for k, v in rays.items() if k != "primary")
    timed = timed_cell(record["costs"], "trace", "light")
    share = part_share(timed, SHADING_PARTS)
    low, high = share["ci"]
    return Measured({"extra_rays": extra, "share": share["ratio"], "share_low": low, "share_high": high,
                     "processes": share["processes"]},
                    f"trace, lit by one point light: {rays.get('primary', 0):,} primary rays and {extra:,} others; "
                    f"shading is {100 * share['ratio']:.0f}% [{100 * low:.0f}-{100 * high:.0f}%] of its "
                    f"{time_text(timed['render_s'])} span ({share['processes']} fresh processes)")


LAMBERT = _claim("lambert", "001", SEED_LAMBERT, LAMBERT_RULE, lambert,
                 lambda d: lambert_verdict(d["extra_rays"], number(d["share_high"]), number(d["share_low"])),
                 outcomes=TIMED_OUTCOMES)


LIGHTS_RULE = ("Holds when trace's shadow rays at 2 and 4 lights are exactly 2x and 4x those at 1 light; does not "
               "hold otherwise (no partial verdict: the count either doubles or it does not).")


def lights_verdict(proportional: bool) -> str:
    """:data:`LIGHTS_RULE`."""
    return HOLDS if proportional else DOES_NOT_HOLD


def lights(record) -> Measured:
    rows = {(r["method"], r["lights"]): r for r in record["lights"]}
    shadow = {k: rows[("trace", k)]["rays_by_kind"]["shadow"] for k in (1, 2, 4)}
    times = ", ".join(f"{k} lights {_ms(rows[('trace', k)]['render_s'])}" for k in (1, 2, 4))
    march = ", ".join(f"{k}: {_ms(rows[('march', k)]['render_s'])}" for k in (1, 2, 4) if ("march", k) in rows)
    raster = ", ".join(f"{k}: {(rows[('raster', k)].get('passes_by_kind') or {}).get('shadow_map', '?')} shadow maps"
                       for k in (1, 2, 4) if ("raster", k) in rows)
    return Measured({"shadow_rays": shadow,
                     "proportional": shadow[2] == 2 * shadow[1] and shadow[4] == 4 * shadow[1]},
                    f"trace shadow rays {shadow[1]:,} / {shadow[2]:,} / {shadow[4]:,} for 1 / 2 / 4 lights "
                    f"({times}); march {march}; raster {raster}")


LIGHTS = _claim("lights", "001", SEED_LIGHTS, LIGHTS_RULE, lights, lambda d: lights_verdict(d["proportional"]),
                outcomes=(HOLDS, DOES_NOT_HOLD), section=FACTS_SECTION)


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


def _march_matches(error) -> bool:
    from ...effects import image_passes

    image = (error or {}).get("image") or {}
    return bool(image) and image_passes(image, tol.REFLECTION_MEAN_ABS, tol.REFLECTION_ABOVE_8)


def reflections(record) -> Measured:
    raster = _cell(record, "reflections:2", "raster")
    march = _cell(record, "reflections:2", "march")
    rows = {(r["method"], r["depth"]): r for r in record["reflections"]}
    by_depth = "; ".join(
        f"depth {d}: trace {rows[('trace', d)]['rays_by_kind']['reflection']:,} rays {_ms(rows[('trace', d)]['render_s'])}, "
        f"march {_ms(rows[('march', d)]['render_s'])}" for d in (1, 2, 6) if ("trace", d) in rows and ("march", d) in rows)
    # An approximation (screen-space reflections) sees one bounce of the screen: not reflections within reflections.
    raster_can = raster["kind"] not in ("not built", "not possible", "approximation")
    return Measured({"raster_can": raster_can, "march_matches": _march_matches(march.get("error"))},
                    f"raster: {raster['kind']}; march at depth 2 against trace: {_error_text(march.get('error'))}; "
                    f"{by_depth}")


REFLECTIONS = _claim("reflections", "001", SEED_REFLECTIONS, REFLECTIONS_RULE, reflections,
                     lambda d: reflections_verdict(d["raster_can"], d["march_matches"]))


def _error_text(error) -> str:
    image = (error or {}).get("image")
    return "no figure" if not image else (f"mean |error| {image['mean_abs']:.2f}/255, "
                                          f"{100 * image['above_8_fraction']:.2f}% of pixels off by more than 8")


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


def _dof_matches(error) -> bool:
    from ...effects import image_passes

    whole = (error or {}).get("whole_image")
    return bool(whole) and image_passes(whole, tol.DOF_MEAN_ABS, tol.DOF_ABOVE_8)


def _dof_label(record) -> str:
    return next(c["effect"] for c in record["matrix"] if c["effect"].startswith("dof"))


def like_tracing(record) -> Measured:
    shadow = (_cell(record, "shadows", "march").get("error") or {}).get("shadow") or {}
    march = _cell(record, "reflections:2", "march")
    dof = _cell(record, _dof_label(record), "march")
    whole = (dof.get("error") or {}).get("whole_image") or {}
    return Measured({"shadows_pass": bool(shadow.get("passes")), "reflections_match": _march_matches(march.get("error")),
                     "dof_match": _dof_matches(dof.get("error"))},
                    f"shadow masks: {100 * shadow.get('mismatch_fraction', float('nan')):.2f}% of "
                    f"{shadow.get('judged', 0):,} pixels differ, {100 * shadow.get('unexplained_fraction', float('nan')):.3f}% "
                    f"unexplained; reflections: {_error_text(march.get('error'))}; depth of field ({dof['effect']}): "
                    f"whole image mean |error| {whole.get('mean_abs', float('nan')):.2f}/255, "
                    f"{100 * whole.get('above_8_fraction', float('nan')):.2f}% of pixels off by more than 8")


LIKE_TRACING = _claim("like_tracing", "000", SEED_LIKE_TRACING, LIKE_TRACING_RULE, like_tracing,
                      lambda d: like_tracing_verdict(d["shadows_pass"], d["reflections_match"], d["dof_match"]))


RECURSIVE_RULE = ("Holds when trace follows refracted rays recursively (its refraction rays grow with the depth up to "
                  "at least 2, depth 0 casts none) and the marcher matches trace's refraction image at depth 2 "
                  "(REFRACTION_MEAN_ABS, REFRACTION_ABOVE_8); in part when trace does and the marcher does not; does "
                  "not hold when trace does not.")


def recursive_verdict(trace_recurses: bool, march_matches: bool) -> str:
    """:data:`RECURSIVE_RULE`."""
    if not trace_recurses:
        return DOES_NOT_HOLD
    return HOLDS if march_matches else IN_PART


def recursive(record) -> Measured:
    from ...effects import image_passes

    rows = {(r["method"], r["depth"]): r for r in record["refraction"]}
    rays = [(rows[("trace", d)].get("rays_by_kind") or {}).get("refraction", 0) for d in sorted(
        d for m, d in rows if m == "trace")]
    recurses = len(rays) >= 3 and rays[0] == 0 and all(b > a for a, b in zip(rays[:3], rays[1:3]))
    march = _cell(record, "refraction:2", "march")
    image = (march.get("error") or {}).get("image")
    matches = bool(image) and image_passes(image, tol.REFRACTION_MEAN_ABS, tol.REFRACTION_ABOVE_8)
    raster = _cell(record, "refraction:2", "raster")
    return Measured({"trace_recurses": recurses, "march_matches": matches},
                    f"trace refraction rays by depth {', '.join(f'{r:,}' for r in rays)}; march at depth 2 against "
                    f"trace: {_error_text(march.get('error'))}; raster: {raster['kind']}")


RECURSIVE = _claim("recursive", "000", SEED_RECURSIVE, RECURSIVE_RULE, recursive,
                   lambda d: recursive_verdict(d["trace_recurses"], d["march_matches"]))


BUDGET_RULE = ("Holds when the seed's counting rules hold (one primary ray a pixel, one shadow ray a hit per light, "
               "one reflection ray a reflective hit per bounce), its premise holds here (sky 40..60% of the frame) and "
               "the total is within 10% of 680,000; in part when only the rules hold; does not hold otherwise.")
SEED_TOTAL = 680_000


def budget_verdict(rules_hold: bool, total: int, seed_total: int, sky: float) -> str:
    """:data:`BUDGET_RULE`."""
    if not rules_hold:
        return DOES_NOT_HOLD
    return HOLDS if 0.4 <= sky <= 0.6 and abs(total - seed_total) <= 0.1 * seed_total else IN_PART


def ray_budget(record) -> Measured:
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


RAY_BUDGET = _claim("ray_budget", "001", SEED_BUDGET_001, BUDGET_RULE, ray_budget,
                    lambda d: budget_verdict(d["rules_hold"], d["total"], SEED_TOTAL, number(d["sky"])),
                    section=FACTS_SECTION)

# The report's order.
CLAIMS = (LAMBERT, LIGHTS, RAY_BUDGET, REFLECTIONS, LIKE_TRACING, RECURSIVE, AO_FREE, GLOW_FREE, SOFT_CHEAP, MODULO)
