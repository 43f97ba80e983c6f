"""Matched error: tune one side's accuracy parameter until its error meets the other side's, then time it. "At
equal error" means the same error against one reference, not the same setting: for a marcher the parameter is its
hit threshold ``eps`` (in pixel footprints), which :func:`tune_eps` sets to the cheapest value whose error is no
worse than the target's on either axis.
"""
from __future__ import annotations

import math

import renderers
from scenes import Scene

from ...score import PixelSample, score

# The bracket searched, as factors of the starting eps, and the bisection's steps in log eps (each a render):
# 2^-6..2^6 in 8 halvings ends within a factor 2^(12/256) ~ 1.03 of the boundary.
BRACKET, HALVINGS = 64.0, 8


def mismatches(method: str, scene: Scene, settings: dict, sample: PixelSample) -> dict:
    """One render's status mismatch count and percent on ``sample``, and its depth error p99 where both hit."""
    frame = renderers.render(method, scene, **settings)
    figures = score(frame, sample).figures
    return {"count": int(figures["status"]["count"]), "percent": figures["status"]["percent"],
            "depth_rel_p99": figures["depth"]["rel_p99"], "unresolved": figures["status"]["frame_unresolved"]}


def meets(found: dict, target: dict) -> bool:
    """Whether an error (:func:`mismatches`) is no worse than ``target``'s on both axes."""
    if found["count"] > target["count"]:
        return False
    depth, limit = found["depth_rel_p99"], target.get("depth_rel_p99")
    return limit is None or math.isnan(limit) or (depth is not None and not math.isnan(depth) and depth <= limit)


def tune_eps(method: str, scene: Scene, settings: dict, sample: PixelSample, target: dict,
             bracket: float = BRACKET, halvings: int = HALVINGS) -> dict:
    """The largest eps (within ``[eps / bracket, eps * bracket]`` of the one in ``settings``, else the
    method's default) whose error on ``sample`` :func:`meets` ``target`` (a :func:`mismatches` result).

    Returns ``parameter`` ("eps"), ``start``, ``value`` (the eps to use), ``reached`` (False when even the
    smallest eps of the bracket misses the target: ``value`` is then that smallest eps), ``target``,
    ``error`` (at ``value``) and ``tried`` (every eps rendered with its error, in order).

    A larger eps stops rays sooner (cheaper), thickens the set's dust (more status mismatches against the exact
    float64 reference) and stops them farther from the surface (a larger depth error). The error is the status
    mismatch count on one fixed pixel sample (:class:`compare.score.PixelSample`: the same pixels for every
    render, so the count is a deterministic function of eps for a deterministic renderer) and the depth error's
    99th percentile where both hit. The search is a bisection in log eps for the largest eps whose count and
    depth error are both at most the target's: the cheapest setting of that side whose error is no worse on
    either axis.
    """
    from renderers.registry import declaration
    from renderers.settings import find

    start = float(settings.get("eps", find(declaration(method), "eps").default))
    tried = []

    def count_at(eps):
        found = mismatches(method, scene, {**settings, "eps": eps}, sample)
        tried.append({"eps": eps, **found})
        return found

    low, high = math.log(start / bracket), math.log(start * bracket)
    if meets(count_at(math.exp(high)), target):
        value, reached = math.exp(high), True  # even the loosest eps of the bracket meets it
    elif not meets(count_at(math.exp(low)), target):
        value, reached = math.exp(low), False
    else:
        for _ in range(halvings):  # low meets the target, high does not
            middle = (low + high) / 2
            if meets(count_at(math.exp(middle)), target):
                low = middle
            else:
                high = middle
        value, reached = math.exp(low), True
    at_value = next(t for t in reversed(tried) if t["eps"] == value)
    return {"parameter": "eps", "start": start, "value": value, "reached": reached, "target": dict(target),
            "error": {k: v for k, v in at_value.items() if k != "eps"}, "tried": tried}


def sentence(tuned: dict, side: str = "ours") -> str:
    """What was tuned, in words: "ours' eps tuned from 0.01 to 0.034 (mismatch 12, depth p99 0.021; the
    target's 13, 0.023)"."""
    error, target = tuned["error"], tuned["target"]

    def depth(value):
        return "-" if value is None or math.isnan(value) else f"{value:.2g}"

    figures = (f"mismatch {error['count']}, depth p99 {depth(error['depth_rel_p99'])}; the target's "
               f"{target['count']}, {depth(target.get('depth_rel_p99'))}")
    if not tuned["reached"]:
        return f"{side}' eps tuned from {tuned['start']:.3g} down to {tuned['value']:.3g} ({figures}): NOT matched"
    return f"{side}' eps tuned from {tuned['start']:.3g} to {tuned['value']:.3g} ({figures})"
