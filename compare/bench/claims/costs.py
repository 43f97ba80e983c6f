"""The seeds' claims read from pooled sweep records (``Inputs.records``,
:func:`compare.bench.runs.sweep.aggregate`'s pooled cases) and the camera path's summaries (``Inputs.path``,
the real-time claim): what march's cost does with n, and who is fast. Measured from records alone, each costs
nothing to judge and a stored record gives the same verdict; every ranking rests on the report's
Holm-corrected family of rank tests (:mod:`compare.bench.report.verdicts`), sameness on an equivalence test
with the margin of ``rules.toml``; "not decided" is an outcome, never support.
"""
from __future__ import annotations

import numpy as np

from renderers.registry import OURS

from ...stats import FASTER, SLOWER
from .. import rules
from ..report import costs, verdicts
from ..runs import error_budget
from .protocol import DOES_NOT_HOLD, HOLDS, IN_PART, NOT_DECIDED, PATH, SWEEP, TIMED_OUTCOMES, Claim, Measured, number

SEED_MARCH_COST = ("Notice that the mirrors can take a single object and appear to split it into multiple pieces. "
                   "[...] That completes one iteration. [...] After just ten iterations we're already rendering a "
                   "million triangles. [the marcher folds n times instead of drawing 4^n pieces]")
SEED_RT_SLOW = ("since every pixel has to trace so many paths and test intersection so many objects, it's very slow.")
SEED_REAL_TIME = ("GPUs are heavily optimized for this which is why you'll generally see this used in video games "
                  "[...] This allows games to run in real-time. / Imagine trying to render this for a game 60 times "
                  "every second.")
SEED_BETTER_ESTIMATE = "obviously the better the estimate, the less marches it'll take. And the faster it can render."
FRAME_BUDGET_S = 1 / rules.REALTIME["fps"]


# --------------------------------------------------------------------------
# march's cost against n, at one error budget (seed 000)
# --------------------------------------------------------------------------

MARCH_COST_RULE = ("The rule, on the sweep's matched group (march at its lowest and highest level, each drawn with the "
                   "loosest eps whose error against the exact reference is within the error budget of rules.toml, "
                   "tuned before the run): not decided when either level's recorded error misses the budget; else "
                   "holds when the highest level's render time is equivalent to the lowest's (TOST on the log ratio "
                   "of process medians, margin rules.toml's equivalence_margin, Holm over the equivalence family); in "
                   "part when it is decided slower (rank test, Holm over the report's family) but grows per level by "
                   "less than the square root of the mesh's fitted per-level growth (a cost in the fold count n grows "
                   "by a constant per level, one in the triangle count 4x per level); does not hold when decided "
                   "slower and growing faster; not decided otherwise.")


def march_cost_verdict(within_budget: bool, equivalent: bool, decided_slower: bool, march_growth: float,
                       mesh_growth: float) -> str:
    """:data:`MARCH_COST_RULE` on its figures."""
    if not within_budget:
        return NOT_DECIDED
    if equivalent:
        return HOLDS
    if not decided_slower:
        return NOT_DECIDED
    if np.isfinite(march_growth) and np.isfinite(mesh_growth) and march_growth < np.sqrt(mesh_growth):
        return IN_PART
    return DOES_NOT_HOLD


def budget_words(limits: dict) -> str:
    """The error budget in words: "mismatch <= 0.25% of the sampled pixels, depth p99 <= 0.01"."""
    return (f"mismatch <= {limits['mismatch_pct']:g}% of the sampled pixels, depth p99 <= "
            f"{limits['depth_rel_p99']:g} against exact")


def march_cost_vs_triangles(records) -> Measured:
    """Does march's cost grow with the mesh's triangle count? Render against render, at one error budget."""
    low, high = costs.matched_march_ends(records)
    if low is None:
        raise LookupError("fewer than two march levels in the matched group (the sweep's grids hold it)")
    found = verdicts.of(records).get(high, low, "render_s")
    [equivalence] = verdicts.equivalent([found])
    span = max(1, high["spec"]["n"] - low["spec"]["n"])
    march_growth = found["ratio"] ** (1 / span)
    mesh, mesh_levels = {}, None
    for method in costs.OUR_MESH_METHODS:
        mrows = costs.series(records, method, "render_s")
        if len(mrows) >= 2:  # measured between its last two levels, no fit
            mesh[method] = costs.measured_growth(mrows)
            mesh_levels = (mrows[-2]["n"], mrows[-1]["n"])
    limits = error_budget.recorded(high)
    ends = []
    for case in (low, high):
        error = case.get("error") or {}
        ends.append({"n": case["spec"]["n"], "eps": case["spec"]["settings"].get("eps"),
                     "mismatch_pct": error.get("mismatch_pct"), "depth_rel_p99": error.get("depth_rel_p99"),
                     "samples": error.get("samples"), "reached": case["spec"].get("match", {}).get("reached"),
                     "within_budget": None not in limits.values() and error_budget.within(error, limits)})
    within_budget = all(e["within_budget"] for e in ends)

    def end_words(e):
        mismatch = "-" if e["mismatch_pct"] is None else f"{e['mismatch_pct']:.3g}%"
        return (f"n = {e['n']} at eps {e['eps']:.3g} (mismatch {mismatch}"
                + ("" if e["within_budget"] else ", NOT within the budget") + ")")

    budget = budget_words(limits) if None not in limits.values() else "no budget recorded"
    figure = (f"march render {verdicts.ratio_text(found)} from n = {low['spec']['n']} to {high['spec']['n']} at one "
              f"error budget ({budget}; " + ", ".join(end_words(e) for e in ends)
              + f"; x{march_growth:.3f} per level; {found['verdict']}, {equivalence} within "
              f"{100 * rules.MARGIN:.0f}%); mesh render x" + "/".join(f"{g:.2f}" for g in mesh.values())
              + (f" a level, measured from n = {mesh_levels[0]} to {mesh_levels[1]}" if mesh else " not measured"))
    return Measured({"levels": [e["n"] for e in ends], "ends": ends, "budget": limits,
                     "within_budget": within_budget, "march_growth_per_level": march_growth,
                     "mesh_render_growth_last_level": mesh, "mesh_growth": min(mesh.values()) if mesh else float("nan"),
                     "comparison": found, "equivalent": equivalence == verdicts.EQUIVALENT,
                     "decided_slower": found["verdict"] == SLOWER}, figure)


MARCH_COST = Claim(
    "march_cost", "000", SEED_MARCH_COST, MARCH_COST_RULE, SWEEP,
    measure=lambda inputs: march_cost_vs_triangles(inputs.records),
    judge=lambda d: march_cost_verdict(d["within_budget"], d["equivalent"], d["decided_slower"],
                                       number(d["march_growth_per_level"]), number(d["mesh_growth"])),
    outcomes=TIMED_OUTCOMES)


# --------------------------------------------------------------------------
# speed claims (seed 000)
# --------------------------------------------------------------------------

RAY_TRACING_SLOW_RULE = ("The rule: holds when trace is decided slower than raster and than march on total time at the "
                         "top level (rank tests, Holm over the report's family) and its render is decided slower than "
                         "march's; in part when it is slowest on total but its render is decided faster (slow only "
                         "because of its setup, the BVH); does not hold when it is decided faster than either on "
                         "total; not decided otherwise.")


def ray_tracing_slow_verdict(total_verdicts: list, render_verdict: str) -> str:
    """:data:`RAY_TRACING_SLOW_RULE` on trace's total-time verdicts against raster and march and its render verdict."""
    if FASTER in total_verdicts:
        return DOES_NOT_HOLD
    if any(v != SLOWER for v in total_verdicts):
        return NOT_DECIDED
    return {SLOWER: HOLDS, FASTER: IN_PART}.get(render_verdict, NOT_DECIDED)


def ray_tracing_slow(records) -> Measured:
    """Is ray tracing the slow one? Render and setup apart, at the highest level all three measured."""
    cases = {m: {r["spec"]["n"]: r for r in costs.default_cases(records, m)} for m in OURS}
    common = sorted(set.intersection(*(set(v) for v in cases.values())))
    if not common:
        raise LookupError("no level measured by all three in the cost group")
    n = common[-1]
    decided = verdicts.of(records)
    at = {m: cases[m][n] for m in OURS}
    totals = {m: decided.get(at["trace"], at[m], "total_s") for m in ("raster", "march")}
    render = decided.get(at["trace"], at["march"], "render_s")
    t = {m: {k: at[m]["timing"][k].get("center", at[m]["timing"][k]["median"]) for k in ("render_s", "total_s")}
         for m in OURS}
    setup_share = 1 - t["trace"]["render_s"] / t["trace"]["total_s"]
    figure = (f"at n = {n}: trace total {t['trace']['total_s'] * 1e3:.4g} ms ({100 * setup_share:.0f}% setup: "
              f"copy + BVH), against raster {verdicts.ratio_text(totals['raster'])} ({totals['raster']['verdict']}), "
              f"against march {verdicts.ratio_text(totals['march'])} ({totals['march']['verdict']}); render "
              f"{t['trace']['render_s'] * 1e3:.3g} ms against march's {t['march']['render_s'] * 1e3:.3g} ms "
              f"({render['verdict']})")
    return Measured({"n": n, "total_verdicts": [totals["raster"]["verdict"], totals["march"]["verdict"]],
                     "trace_render_vs_march": render["verdict"], "trace_setup_share": setup_share}, figure)


RAY_TRACING_SLOW = Claim(
    "ray_tracing_slow", "000", SEED_RT_SLOW, RAY_TRACING_SLOW_RULE, SWEEP,
    measure=lambda inputs: ray_tracing_slow(inputs.records),
    judge=lambda d: ray_tracing_slow_verdict(d["total_verdicts"], d["trace_render_vs_march"]), outcomes=TIMED_OUTCOMES)


REAL_TIME_RULE = ("The rule, on the camera path (each technique kept for its level along an orbit, sustained "
                  "frames per second with colour: the frames after the first over their summed whole calls, cold "
                  "label): rasterization is the real-time technique when it sustains 60 fps (its interval's low end "
                  "at or above 60) at the highest level any technique does; in part when it sustains 60 fps at some "
                  "level but another technique at a higher one; does not hold when it never does.")


def sixty_fps_levels(path) -> dict:
    """Per image size and technique of the camera path (cold label): sustained fps with colour by level, the
    highest level whose interval's low end reaches 60 fps."""
    out = {}
    for s in path:
        if s["label"] != "cold" or s["method"] not in OURS or s["fps_call"] is None:
            continue
        found = out.setdefault(tuple(s["size"]), {}).setdefault(s["method"], {"levels": [], "fps": {}, "top_60fps": None})
        found["levels"].append(s["n"])
        found["fps"][s["n"]] = s["fps_call"]["center"]
        if s["fps_call"]["ci95"][0] >= 1 / FRAME_BUDGET_S:
            found["top_60fps"] = max(s["n"], found["top_60fps"] if found["top_60fps"] is not None else s["n"])
    return out


def real_time_verdict(raster_top, others_top) -> str:
    """:data:`REAL_TIME_RULE` on the top 60 fps levels at the largest size (None: never)."""
    if raster_top is None:
        return DOES_NOT_HOLD
    return HOLDS if all(o is None or raster_top >= o for o in others_top) else IN_PART


def real_time(path) -> Measured:
    """Sustained frames per second with colour of each technique by level on the camera path, against 60."""
    levels = sixty_fps_levels(path)
    if not levels:
        raise LookupError("the camera-path record holds no cold run of raster, trace or march past its first frame")
    largest = max(levels, key=lambda s: s[0] * s[1])
    tops = {m: levels[largest].get(m, {}).get("top_60fps") for m in OURS}
    words = "; ".join(f"{w}x{h}: " + ", ".join(f"{m} to n = {v['top_60fps']}" if v["top_60fps"] is not None
                                              else f"{m} never (of n = {min(v['levels'])}..{max(v['levels'])})"
                                              for m, v in found.items())
                      for (w, h), found in sorted(levels.items(), key=lambda kv: kv[0][0] * kv[0][1]))
    return Measured({"levels": {f"{w}x{h}": v for (w, h), v in levels.items()},
                     "largest_size": f"{largest[0]}x{largest[1]}", "top_60fps_at_largest": tops},
                    f"highest level sustaining 60 fps with colour on the camera path, on this machine: {words}")


REAL_TIME = Claim(
    "real_time", "000", SEED_REAL_TIME, REAL_TIME_RULE, PATH,
    measure=lambda inputs: real_time(inputs.path),
    command="python -m compare path",
    judge=lambda d: real_time_verdict(d["top_60fps_at_largest"]["raster"],
                                      [d["top_60fps_at_largest"]["trace"], d["top_60fps_at_largest"]["march"]]))


BETTER_ESTIMATE_RULE = ("The rule: holds when the exact tetrahedron distance takes fewer steps per hit than the plane "
                        "bound and is decided faster (rank test, Holm over the report's family); in part when it takes "
                        "fewer steps but is decided slower (each exact evaluation costs more); not decided when it "
                        "takes fewer steps and the test decides neither; does not hold when it does not take fewer "
                        "steps.")


def better_estimate_verdict(fewer_steps: bool, time_verdict: str) -> str:
    """:data:`BETTER_ESTIMATE_RULE` on its figures."""
    if not fewer_steps:
        return DOES_NOT_HOLD
    return {FASTER: HOLDS, SLOWER: IN_PART}.get(time_verdict, NOT_DECIDED)


def better_estimate(records) -> Measured:
    """The plane bound against the exact tetrahedron distance: steps per hit and render time (the pareto group's
    shape=exact against march's default beside it, :func:`compare.bench.report.verdicts.setting_pairs`)."""
    pairs = [(r, d) for r, d, _ in verdicts.setting_pairs(records)
             if r["spec"]["method"] == "march" and r["spec"]["settings"] == {"shape": "exact"}]
    if not pairs:
        raise LookupError("no march default and shape=exact pair in the pareto group")
    exact, plain = pairs[0]
    steps = {k: r["steps"]["mean_per_hit"] for k, r in (("planes", plain), ("exact", exact))}
    found = verdicts.of(records).get(exact, plain, "render_s")
    t = {k: r["timing"]["render_s"].get("center", r["timing"]["render_s"]["median"])
         for k, r in (("planes", plain), ("exact", exact))}
    figure = (f"n = {plain['spec']['n']}: exact distance {steps['exact']:.1f} steps per hit, {t['exact'] * 1e3:.3g} ms; "
              f"plane bound {steps['planes']:.1f} steps, {t['planes'] * 1e3:.3g} ms (exact/planes "
              f"{verdicts.ratio_text(found)}: {found['verdict']})")
    return Measured({"steps_per_hit": steps, "render_s": t, "time": found["verdict"]}, figure)


BETTER_ESTIMATE = Claim(
    "better_estimate", "000", SEED_BETTER_ESTIMATE, BETTER_ESTIMATE_RULE, SWEEP,
    measure=lambda inputs: better_estimate(inputs.records),
    judge=lambda d: better_estimate_verdict(number(d["steps_per_hit"]["exact"]) < number(d["steps_per_hit"]["planes"]),
                                            d["time"]), outcomes=TIMED_OUTCOMES)
