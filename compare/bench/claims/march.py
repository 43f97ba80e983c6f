"""The marches the seeds warn about, measured: fixed steps against sphere tracing, and the minimum of 4**n
distance estimators against the fold and against trace. Both render (``Inputs.quick`` picks the smaller size)
and are judged against the exact reference or against trace in the same run; times are reported in their
figures and enter a verdict only as ratios measured side by side.
"""
from __future__ import annotations

import numpy as np

from ...score import score
from ...stats import linfit
from .protocol import DOES_NOT_HOLD, HOLDS, IN_PART, RENDERS, Claim, Measured, number

# --------------------------------------------------------------------------
# fixed steps against sphere tracing (seeds 000 and 001)
# --------------------------------------------------------------------------

SEED_FIXED_STEP = ("If the march is too big we'll overshoot, so it needs to be small. But when it's small, it has to "
                   "march so many times that the algorithm becomes completely inefficient and useless. / You can try "
                   "making the step-size larger so you'll have to take less of them, but then you can step right over "
                   "the edge of an object without even realizing it.")
# "Completely inefficient": an order of magnitude more work than sphere tracing for the same picture.
INEFFICIENT_FACTOR = 10.0
FIXED_STEP_RULE = ("holds when, against the exact reference, fixed steps at sphere tracing's mean steps per pixel "
                   "make a larger error (status or depth) AND fixed steps small enough for sphere tracing's error "
                   f"take at least {INEFFICIENT_FACTOR:g}x its steps and its render time; holds in part when only "
                   "the first half is met, or fixed steps need more steps (but under "
                   f"{INEFFICIENT_FACTOR:g}x) at equal error; does not hold when fixed steps are no worse at equal "
                   "cost and no costlier at equal error")


def fixed_step_verdict(worse_at_equal_cost: bool, steps_ratio: float, time_ratio: float) -> str:
    """The fixed-step rule (:data:`FIXED_STEP_RULE`): ``steps_ratio`` and ``time_ratio`` are fixed steps'
    mean steps and render time over sphere tracing's at equal error (lower bounds where no fixed step
    tried reached it); ``worse_at_equal_cost``: its error at sphere tracing's mean steps is larger."""
    costly = np.isfinite(steps_ratio) and np.isfinite(time_ratio) and min(steps_ratio, time_ratio) >= INEFFICIENT_FACTOR
    if worse_at_equal_cost and costly:
        return HOLDS
    if worse_at_equal_cost or (np.isfinite(steps_ratio) and steps_ratio > 1):
        return IN_PART
    return DOES_NOT_HOLD


def _no_worse(error: dict, target: dict) -> bool:
    """Error at most the target's on both measures; status within one pixel counts as a tie."""
    return error["mismatch_px"] <= target["mismatch_px"] + 1 and error["depth"] <= target["depth"]


def _best_render(scene, repeats: int, **settings):
    """March ``scene`` ``repeats`` times and keep the fastest frame (the frames are identical)."""
    from renderers import march

    frames = [march.render(scene, **settings) for _ in range(max(1, repeats))]
    return min(frames, key=lambda f: f.stats["render_s"])


def _march_row(frame, reference, **extra) -> dict:
    """One march's cost and its error against the exact reference, as the fixed-step claim reports it:
    status mismatch, median relative depth error where both hit, and ``missed`` (reference hits the
    frame misses: surfaces stepped over)."""
    figures = score(frame, reference).figures
    status = figures["status"]
    return {**extra, "mean_steps": float(frame.steps.mean()), "max_steps_used": int(frame.steps.max()),
            "render_s": frame.stats["render_s"], "passes": frame.stats["passes"],
            "mismatch_px": status["count"], "status_pct": status["percent"], "depth": figures["depth"]["rel_median"],
            "missed": status["a_miss_b_hit"]}


def _step_at_cost(rows, steps: float) -> float:
    """The fixed step whose mean steps per pixel would equal ``steps``: log-log interpolation in the sweep."""
    h = np.log([r["fixed_step"] for r in rows])
    s = np.log([r["mean_steps"] for r in rows])
    order = np.argsort(s)
    return float(np.exp(np.interp(np.log(steps), s[order], h[order])))


def fixed_step(n: int = 6, size=(200, 200), smallest: float = 1e-4, repeats: int = 3) -> Measured:
    """Fixed-step marching against sphere tracing on one scene, both judged against ``renderers.exact``.

    The fixed step halves from a quarter of the longest march down to ``smallest`` (world units);
    the first (largest) step whose error is no worse than sphere tracing's (status within one pixel,
    median relative depth no larger) gives the steps and render time at equal error, and a fixed
    step interpolated to sphere tracing's mean steps per pixel gives the error at equal cost.
    """
    from renderers import exact, march
    from scenes import Scene, default_camera

    scene = Scene(n, default_camera(*size))
    reference = exact.render(scene)
    sphere = _march_row(_best_render(scene, repeats), reference, fixed_step=None)
    sweep, h = [], march.LONGEST_MARCH / 4
    while h >= smallest:
        sweep.append(_march_row(march.render(scene, stepping="fixed", fixed_step=h), reference, fixed_step=h))
        h /= 2
    equal = next((r for r in sweep if _no_worse(r, sphere)), None)
    reached = equal is not None
    if reached:  # retime it as sphere tracing was timed
        equal = _march_row(_best_render(scene, repeats, stepping="fixed", fixed_step=equal["fixed_step"]), reference,
                           fixed_step=equal["fixed_step"])
    else:  # the smallest step tried bounds the cost from below
        equal = sweep[-1]
    h_cost = _step_at_cost(sweep, sphere["mean_steps"])
    at_cost = _march_row(march.render(scene, stepping="fixed", fixed_step=h_cost), reference, fixed_step=h_cost)
    worse = not _no_worse(at_cost, sphere)
    steps_ratio = equal["mean_steps"] / sphere["mean_steps"]
    time_ratio = equal["render_s"] / sphere["render_s"]
    at_least = "" if reached else "at least "
    figure = (f"n = {n}, {size[0]}x{size[1]}: sphere tracing {sphere['mean_steps']:.2f} steps a pixel, "
              f"{sphere['render_s'] * 1e3:.3g} ms, {sphere['status_pct']:.2f}% status / {sphere['depth']:.2g} "
              f"depth error; fixed steps reach that error at step {equal['fixed_step']:.3g} with {at_least}"
              f"{steps_ratio:.1f}x the steps and {time_ratio:.1f}x the time; at equal steps (step "
              f"{h_cost:.3g}) they make {at_cost['status_pct']:.2f}% status / {at_cost['depth']:.2g} depth "
              f"error and miss {at_cost['missed']} hit pixels")
    return Measured({"n": n, "size": list(size), "sphere": sphere, "sweep": sweep, "equal_error": equal,
                     "equal_error_reached": reached, "equal_cost": at_cost, "worse_at_equal_cost": worse,
                     "steps_ratio_at_equal_error": steps_ratio, "time_ratio_at_equal_error": time_ratio,
                     "smallest_step": smallest, "repeats": repeats}, figure)


FIXED_STEP = Claim(
    "fixed_step", "000, 001", SEED_FIXED_STEP, FIXED_STEP_RULE, RENDERS,
    measure=lambda inputs: fixed_step(n=4, size=(100, 100)) if inputs.quick else fixed_step(n=6, size=(200, 200)),
    judge=lambda d: fixed_step_verdict(d["worse_at_equal_cost"], number(d["steps_ratio_at_equal_error"]),
                                       number(d["time_ratio_at_equal_error"])))


# --------------------------------------------------------------------------
# the minimum of 4**n distance estimators (seed 000)
# --------------------------------------------------------------------------

SEED_MIN_OF_N = ("So one way to build up the scene with a million objects, is just to take the minimum of a million "
                 "distance estimators. But that's just as slow as ray-tracing, so we haven't really gained any "
                 "advantages yet.")
# A cost in the tetrahedron count grows 4x a level; 2x (the geometric middle of 1x and 4x) or more reads as that.
MIN_OF_N_GROWTH = 2.0
MIN_OF_N_RULE = ("holds when min-of-N's frame time grows at least 2x a level over its top levels (a cost in the "
                 "4**n tetrahedra: 4x a level; the fold's n folds: nearly flat) AND at the top level measured it "
                 "is at least trace's (Embree) render time at the same level and size; holds in part when only one "
                 "is met; does not hold when neither is")


def min_of_n_verdict(growth_per_level: float, slower_than_trace: bool) -> str:
    """The min-of-N rule (:data:`MIN_OF_N_RULE`): ``growth_per_level`` fitted over its top levels,
    ``slower_than_trace`` at the top level measured."""
    grows = np.isfinite(growth_per_level) and growth_per_level >= MIN_OF_N_GROWTH
    if grows and slower_than_trace:
        return HOLDS
    if grows or slower_than_trace:
        return IN_PART
    return DOES_NOT_HOLD


def min_sample_side() -> int:
    """Pixels a side of the smallest sampled image: 4 x 4 of march's work groups. llvmpipe runs a
    work group on one thread, so fewer would leave cores idle and inflate the time per ray."""
    from renderers import march

    packet_w, packet_h = march.PACKET_SHAPE[march.DEFAULTS["packet"]]
    return 4 * max(march.GROUP_SHAPE[0] * packet_w, march.GROUP_SHAPE[1] * packet_h)


def sample_size(size, n: int, budget: int) -> tuple[int, int]:
    """The image size min-of-N marches at level ``n``: ``size`` scaled down (aspect kept, not below
    :func:`min_sample_side` unless ``size`` is) until pixels times 4**n tetrahedra is within ``budget``."""
    w, h = size
    scale = min(1.0, np.sqrt(budget / (w * h * 4.0**n)))
    low = min_sample_side()
    # Rounded down: within the budget.
    return max(min(w, low), int(w * scale)), max(min(h, low), int(h * scale))


def _per_ray(frame) -> dict:
    s = frame.stats
    return {"render_s": s["render_s"], "rays": s["rays"], "s_per_ray": s["render_s"] / s["rays"],
            "de_evals": s["de_evals"], "s_per_de": s["render_s"] / max(1, s["de_evals"]),
            "mean_steps": float(frame.steps.mean())}


def _min_of_n_level(n: int, size, budget: int, repeats: int) -> dict:
    """One level: fold and trace at ``size``; min-of-N and the fold at the sampled size, per ray."""
    from renderers import trace
    from scenes import Scene, default_camera

    full = Scene(n, default_camera(*size))
    sampled = sample_size(size, n, budget)
    small = Scene(n, default_camera(*sampled))
    # The same hit threshold in world units as at full size: eps is in pixel footprints.
    eps = 0.01 * small.camera.height / full.camera.height
    fold_small = _best_render(small, repeats, eps=eps)
    mins = _best_render(small, repeats, eps=eps, de="min-of-n")
    fold_full = _best_render(full, repeats)
    traced = min((trace.render(full) for _ in range(max(1, repeats))), key=lambda f: f.stats["render_s"])
    pixels = size[0] * size[1]
    row = {"n": n, "tetrahedra": 4**n, "sample_size": list(sampled), "sampled": list(sampled) != list(size),
           "fold": {**_per_ray(fold_full)}, "fold_sampled": _per_ray(fold_small), "min_of_n": _per_ray(mins),
           "trace": {"render_s": traced.stats["render_s"], "setup_s": traced.stats["setup_s"]},
           "same_status_sampled": float(np.mean(fold_small.status == mins.status))}
    # Per ray at the sampled size times the full frame's rays (same view, same world hit threshold).
    row["min_of_n_frame_s"] = row["min_of_n"]["s_per_ray"] * pixels
    row["min_over_fold_per_ray"] = row["min_of_n"]["s_per_ray"] / row["fold_sampled"]["s_per_ray"]
    row["min_over_fold_per_de"] = row["min_of_n"]["s_per_de"] / row["fold_sampled"]["s_per_de"]
    row["min_over_trace"] = row["min_of_n_frame_s"] / row["trace"]["render_s"]
    return row


def min_of_n(levels=(0, 1, 2, 3, 4, 5), size=(200, 200), budget: int = 1 << 24, repeats: int = 3) -> Measured:
    """Min-of-N against the fold (same DE values) and against trace, by level.

    Min-of-N marches a smaller image of the same view where ``size`` times 4**n would pass
    ``budget`` ray-tetrahedron pairs (:func:`sample_size`), with the hit threshold kept in world
    units; its frame time is its time per ray times the full frame's rays (``min_of_n_frame_s``).
    Levels past ``renderers.march.min_of_n_max_level()`` are refused by the marcher.
    """
    rows = [_min_of_n_level(n, size, budget, repeats) for n in levels]
    top = rows[-3:]  # where the 4**n loop outweighs the fixed costs
    fit = linfit([r["n"] for r in top], np.log([r["min_of_n_frame_s"] for r in top]))
    growth = float(np.exp(fit["slope"]))
    last = rows[-1]
    slower = last["min_of_n_frame_s"] >= last["trace"]["render_s"]
    crossover = next((r["n"] for r in rows if r["min_of_n_frame_s"] >= r["trace"]["render_s"]), None)
    fold_fit = linfit([r["n"] for r in top], np.log([r["fold"]["render_s"] for r in top]))
    figure = (f"{size[0]}x{size[1]}, n = {last['n']}: min-of-N {last['min_of_n_frame_s'] * 1e3:.4g} ms a frame "
              f"({'extrapolated from ' + 'x'.join(map(str, last['sample_size'])) if last['sampled'] else 'measured'}), "
              f"fold {last['fold']['render_s'] * 1e3:.3g} ms, trace render {last['trace']['render_s'] * 1e3:.3g} ms; "
              f"min-of-N x{growth:.2f} a level (fold x{np.exp(fold_fit['slope']):.2f}); "
              + (f"at least trace's from n = {crossover}" if crossover is not None else "never as slow as trace"))
    return Measured({"size": list(size), "budget": budget, "repeats": repeats, "levels": rows,
                     "growth_per_level": growth, "fit_levels": [r["n"] for r in top], "fit_r2": fit["r2"],
                     "fold_growth_per_level": float(np.exp(fold_fit["slope"])), "slower_than_trace_at_top": slower,
                     "crossover_level": crossover,
                     "extrapolation": "min_of_n_frame_s = seconds per ray at sample_size x the full frame's rays"},
                    figure)


MIN_OF_N = Claim(
    "min_of_n", "000", SEED_MIN_OF_N, MIN_OF_N_RULE, RENDERS,
    measure=lambda inputs: (min_of_n(levels=tuple(range(4)), size=(100, 100)) if inputs.quick
                            else min_of_n(levels=tuple(range(6)), size=(200, 200))),
    judge=lambda d: min_of_n_verdict(number(d["growth_per_level"]), d["slower_than_trace_at_top"]))
