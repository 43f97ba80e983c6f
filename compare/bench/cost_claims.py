"""The seeds' claims read from pooled sweep records (and the camera path): what march's cost does with n, and who is fast.

Each claim is a :class:`compare.bench.protocol.Claim` measured from the
records alone (``Inputs.records``, :func:`compare.bench.sweep.aggregate`'s
pooled cases; the real-time claim from the camera path's summaries,
``Inputs.path``), so it costs nothing to judge and a stored record gives the
same verdict; every ranking rests on disjoint bootstrap intervals
(:func:`compare.stats.compare_intervals`), as in :mod:`compare.bench.costs`.
"""
from __future__ import annotations

import numpy as np

from scenes import default_camera

from ..stats import compare_intervals
from . import costs
from .protocol import (
    DOES_NOT_HOLD,
    HOLDS,
    IN_PART,
    PATH,
    SWEEP,
    Claim,
    Measured,
    number,
)

SEED_MARCH_COST = ("Notice that the mirrors can take a single object and appear to split it into multiple pieces. "
                   "[...] That completes one iteration. [...] After just ten iterations we're already rendering a "
                   "million triangles. [the marcher folds n times instead of drawing 4^n pieces]")
SEED_RT_SLOW = ("since every pixel has to trace so many paths and test intersection so many objects, it's very slow.")
SEED_REAL_TIME = ("GPUs are heavily optimized for this which is why you'll generally see this used in video games "
                  "[...] This allows games to run in real-time. / Imagine trying to render this for a game 60 times "
                  "every second.")
SEED_BETTER_ESTIMATE = "obviously the better the estimate, the less marches it'll take. And the faster it can render."
FRAME_BUDGET_S = 1 / 60
TECHNIQUES = ("raster", "trace", "march")


# --------------------------------------------------------------------------
# march's cost against n, at matched error (seed 000)
# --------------------------------------------------------------------------

MARCH_COST_RULE = ("The rule: holds when march's render time at the top matched level is indistinguishable from the "
                   "lowest (intervals overlap); in part when it grows, but by less than the square root of the mesh's "
                   "per-level growth (a cost in the fold count n grows by a constant per level, one in the triangle "
                   "count 4x per level); does not hold otherwise.")


def resolved_levels(size, eps: float = 0.01) -> int:
    """The last level whose leaf edge (2 sqrt(2) / 2^n) is still longer than march's hit threshold
    (eps pixel footprints at the default eye's distance): past it the marcher draws the set
    thickened by eps, so its error grows with n and costs across n are no longer at matched error."""
    cam = default_camera(*size)
    threshold = eps * cam.pixel_angle * float(np.linalg.norm(cam.eye))
    return next(n for n in range(60) if 2 * np.sqrt(2) / 2.0 ** (n + 1) < threshold)


def march_cost_verdict(flat: bool, march_growth: float, mesh_growth: float) -> str:
    """:data:`MARCH_COST_RULE` on its figures."""
    if flat:
        return HOLDS
    if np.isfinite(march_growth) and np.isfinite(mesh_growth) and march_growth < np.sqrt(mesh_growth):
        return IN_PART
    return DOES_NOT_HOLD


def march_cost_vs_triangles(records) -> Measured:
    """Does march's cost grow with the mesh's triangle count? Render against render, at matched error."""
    rows = costs.series(records, "march", "render_s")
    if len(rows) < 2:
        raise LookupError("fewer than two march levels in the cost group")
    top = min(resolved_levels(rows[0]["size"]), rows[-1]["n"])
    matched = [row for row in rows if row["n"] <= top]
    low, high = matched[0], matched[-1]
    flat = compare_intervals(high["ci95"], low["ci95"]) == "indistinguishable"
    span = max(1, high["n"] - low["n"])
    march_growth = (high["median"] / low["median"]) ** (1 / span)
    mesh = {}
    for method in costs.OUR_MESH_METHODS:
        mrows = costs.series(records, method, "render_s")
        if len(mrows) >= 2:  # the fitted fixed + per-triangle cost's factor at its last level
            mesh[method] = costs.growth_at(costs.fit(mrows, "triangle"), mrows[-1]["n"])
    totals = {row["n"]: row["median"] for row in costs.series(records, "march", "total_s")}
    figure = (f"march render x{high['median'] / low['median']:.2f} from n = {low['n']} to {high['n']} "
              f"(x{march_growth:.3f} per level{', indistinguishable' if flat else ''}; levels past "
              f"{top} are not at matched error); mesh render x" + "/".join(f"{g:.2f}" for g in mesh.values())
              + " a level at its last level (fitted)")
    return Measured({"matched_levels": [row["n"] for row in matched], "resolved_levels": top,
                     "march_render": {row["n"]: row["median"] for row in rows}, "march_total": totals,
                     "march_growth_per_level": march_growth, "mesh_render_growth_last_level": mesh,
                     "mesh_growth": min(mesh.values()) if mesh else float("nan"), "flat": flat}, figure)


MARCH_COST = Claim(
    "march_cost", "000", SEED_MARCH_COST, MARCH_COST_RULE, SWEEP,
    measure=lambda inputs: march_cost_vs_triangles(inputs.records),
    judge=lambda d: march_cost_verdict(d["flat"], number(d["march_growth_per_level"]), number(d["mesh_growth"])))


# --------------------------------------------------------------------------
# speed claims (seed 000)
# --------------------------------------------------------------------------

RAY_TRACING_SLOW_RULE = ("The rule: holds when trace is the slowest of the three on total time at the top level and "
                         "its render is slower than march's (disjoint intervals); in part when it is slowest only "
                         "because of its setup (the BVH), its render being faster or indistinguishable; does not hold "
                         "when it is not the slowest on total.")


def ray_tracing_slow_verdict(slowest_total: bool, render_verdict: str) -> str:
    """:data:`RAY_TRACING_SLOW_RULE` on its figures."""
    if not slowest_total:
        return DOES_NOT_HOLD
    return HOLDS if render_verdict == "slower" else IN_PART


def ray_tracing_slow(records) -> Measured:
    """Is ray tracing the slow one? Render and setup apart, at the highest level all three measured."""
    series = {m: {row["n"]: row for row in costs.series(records, m, "total_s")} for m in TECHNIQUES}
    renders = {m: {row["n"]: row for row in costs.series(records, m, "render_s")} for m in TECHNIQUES}
    common = sorted(set.intersection(*(set(v) for v in series.values())))
    if not common:
        raise LookupError("no level measured by all three in the cost group")
    n = common[-1]
    totals = {m: series[m][n] for m in series}
    slowest = all(compare_intervals(totals["trace"]["ci95"], totals[m]["ci95"]) == "slower" for m in ("raster", "march"))
    render_verdict = compare_intervals(renders["trace"][n]["ci95"], renders["march"][n]["ci95"])
    setup_share = 1 - renders["trace"][n]["median"] / totals["trace"]["median"]
    figure = (f"at n = {n}: trace total {totals['trace']['median'] * 1e3:.4g} ms ({100 * setup_share:.0f}% setup: "
              f"copy + BVH), render {renders['trace'][n]['median'] * 1e3:.3g} ms against march's "
              f"{renders['march'][n]['median'] * 1e3:.3g} ms ({render_verdict}) and raster's "
              f"{renders['raster'][n]['median'] * 1e3:.3g} ms; on total, "
              + "; ".join(costs.sentence(costs.crossover(records, m, "total_s"), m) for m in costs.OUR_MESH_METHODS))
    return Measured({"n": n, "trace_slowest_on_total": slowest, "trace_render_vs_march": render_verdict,
                     "trace_setup_share": setup_share}, figure)


RAY_TRACING_SLOW = Claim(
    "ray_tracing_slow", "000", SEED_RT_SLOW, RAY_TRACING_SLOW_RULE, SWEEP,
    measure=lambda inputs: ray_tracing_slow(inputs.records),
    judge=lambda d: ray_tracing_slow_verdict(d["trace_slowest_on_total"], d["trace_render_vs_march"]))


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
        if s["label"] != "cold" or s["method"] not in TECHNIQUES or s["fps_call"] is None:
            continue
        found = out.setdefault(tuple(s["size"]), {}).setdefault(s["method"], {"levels": [], "fps": {}, "top_60fps": None})
        found["levels"].append(s["n"])
        found["fps"][s["n"]] = s["fps_call"]["median"]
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
    tops = {m: levels[largest].get(m, {}).get("top_60fps") for m in TECHNIQUES}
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
                        "bound and renders faster (disjoint intervals); in part when it takes fewer steps but is not "
                        "faster (each exact evaluation costs more); does not hold when it does not take fewer steps.")


def better_estimate_verdict(fewer_steps: bool, time_verdict: str) -> str:
    """:data:`BETTER_ESTIMATE_RULE` on its figures."""
    if not fewer_steps:
        return DOES_NOT_HOLD
    return HOLDS if time_verdict == "faster" else IN_PART


def better_estimate(records) -> Measured:
    """The plane bound against the exact tetrahedron distance: steps per hit and render time (pareto group)."""
    marches = [r for r in records if r.get("ok") and r["spec"]["method"] == "march" and r["spec"]["group"] == "pareto"]
    plain = next((r for r in marches if not r["spec"]["settings"]), None)
    exact = next((r for r in marches if r["spec"]["settings"] == {"shape": "exact"}), None)
    if plain is None or exact is None:
        raise LookupError("no march default and shape=exact pair in the pareto group")
    steps = {k: r["steps"]["mean_per_hit"] for k, r in (("planes", plain), ("exact", exact))}
    t = {k: r["timing"]["render_s"] for k, r in (("planes", plain), ("exact", exact))}
    verdict = compare_intervals(t["exact"].get("ci95", [t["exact"]["min"], t["exact"]["max"]]),
                                t["planes"].get("ci95", [t["planes"]["min"], t["planes"]["max"]]))
    figure = (f"n = {plain['spec']['n']}: exact distance {steps['exact']:.1f} steps per hit, "
              f"{t['exact']['median'] * 1e3:.3g} ms; plane bound {steps['planes']:.1f} steps, "
              f"{t['planes']['median'] * 1e3:.3g} ms ({verdict})")
    return Measured({"steps_per_hit": steps, "render_s": {k: v["median"] for k, v in t.items()}, "time": verdict},
                    figure)


BETTER_ESTIMATE = Claim(
    "better_estimate", "000", SEED_BETTER_ESTIMATE, BETTER_ESTIMATE_RULE, SWEEP,
    measure=lambda inputs: better_estimate(inputs.records),
    judge=lambda d: better_estimate_verdict(number(d["steps_per_hit"]["exact"]) < number(d["steps_per_hit"]["planes"]),
                                            d["time"]))
