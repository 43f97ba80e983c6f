"""Effects at matched error: trace's sample rays tuned to march's error, then both timed. Setting march's one-march
heuristic against trace's many-ray estimate by time alone says nothing of how good either is, so both are measured
against one reference, trace with many rays, and compared where trace's error is no worse than march's
(:func:`match`).
"""
from __future__ import annotations

from renderers import render
from renderers.registry import EFFECTS_REFERENCE
from scenes import Scene, view_camera
from scenes.effects import parse

from ...stats import spread
from .units import UNITS

# effect: (the reference's ray-count setting, the error measure, the pixels it is read on), each unit's ``match``.
EFFECTS = {unit.name: unit.match for unit in UNITS if unit.match}
COUNTS = (1, 2, 4, 8, 16, 32, 64, 128, 256)
REFERENCE_RAYS = 1024


def timed_median(method: str, scene: Scene, settings: dict, repeats: int) -> dict:
    """``repeats`` renders in this process: the spread of their spans."""
    return spread([render(method, scene, **settings).stats["render_s"] for _ in range(repeats)])


def match(effect: str, n: int = 6, size=(300, 300), counts=COUNTS, reference_rays: int = REFERENCE_RAYS,
          repeats: int = 3, progress=print) -> dict:
    """March's error on ``effect`` against trace's ``reference_rays`` frame, trace's error at each count until
    one is no worse, and both timed at the match: a record.

    The reference's estimate converges on the true area-light visibility and hemisphere occlusion; march's error
    against it is the target, and trace's ray count (``shadow_rays`` for soft shadows, ``ao_rays`` for AO) is the
    smallest of ``counts`` whose error is at most march's. Then trace at that count and march are timed alike
    (median of ``repeats`` renders in this process, labelled so). A count of 1 that already beats march says trace
    matches march's error with one ray a pixel; a count past the largest tried says it never did."""
    if effect not in EFFECTS:
        raise ValueError(f"unknown effect {effect!r} for matching: use one of {', '.join(EFFECTS)}")
    setting, measure, where = EFFECTS[effect]

    def error_of(frame, reference):
        found = measure(frame, reference)
        return (found["in_penumbra"] if where == "penumbra" else found)["mean_abs_error"]

    scene = Scene(n, view_camera(*size), effects=parse(effect))
    progress(f"effects: {effect} matched error, {EFFECTS_REFERENCE} x{reference_rays} reference ...")
    reference = render(EFFECTS_REFERENCE, scene, **{setting: reference_rays})
    target = error_of(render("march", scene), reference)
    tried, matched = [], None
    for count in counts:
        error = error_of(render(EFFECTS_REFERENCE, scene, **{setting: count}, seed=1), reference)
        tried.append({"rays": count, "mean_abs_error": error})
        if error <= target:
            matched = count
            break
    out = {"effect": effect, "n": n, "size": list(size), "parameter": setting, "reference_rays": reference_rays,
           "judged": "the reference's penumbra" if where == "penumbra" else "every pixel both see alike",
           "march_error": target, "tried": tried, "matched_rays": matched, "repeats": repeats,
           "timing": "median of the repeats' spans in one process (not the sweep's fresh processes)"}
    if matched is not None:
        progress(f"effects: {effect} timed at the match ({setting}={matched}) ...")
        out["trace_s"] = timed_median(EFFECTS_REFERENCE, scene, {setting: matched, "seed": 1}, repeats)
        out["march_s"] = timed_median("march", scene, {}, repeats)
    return out


def sentence(record: dict) -> str:
    """The match in words."""
    effect, setting = record["effect"], record["parameter"]
    head = (f"{effect} at n = {record['n']}, {record['size'][0]}x{record['size'][1]}, against trace with "
            f"{record['reference_rays']} rays, on {record['judged']}: march's mean error {record['march_error']:.3g}")
    if record["matched_rays"] is None:
        last = record["tried"][-1]
        return (f"{head}; trace never matched it up to {setting} = {last['rays']} (error {last['mean_abs_error']:.3g})")
    trace, march = record["trace_s"]["median"], record["march_s"]["median"]
    return (f"{head}; trace matches it with {setting} = {record['matched_rays']} (error "
            f"{record['tried'][-1]['mean_abs_error']:.3g}): trace {1e3 * trace:.3g} ms, march {1e3 * march:.3g} ms "
            f"(trace / march x{trace / march:.3g}, medians of {record['repeats']} renders in one process)")
