"""The effects' extra costs, timed like the sweep: fresh processes, a warm-up, shuffled rounds, paired. One process
(``python -m compare.bench.effects.costs '<json spec>'``) draws every cell of :data:`CELLS` (:func:`run_process`);
:func:`run` runs such processes one after another and :func:`summarise` pools them into each pair's extra cost
with its interval over the processes.
"""
from __future__ import annotations

import json
import random
import sys
import time

import numpy as np

from .. import rules

MODULE = "compare.bench.effects.costs"
# The modulo claim's copies (compare.bench.effects.matrix.COPIES' last): march's render at this many against one copy, each
# drawn from the repetition's camera (scenes.repetition_camera, every copy in frame).
MOST_COPIES = 4096
# (technique, effect): the cells the effect claims time (compare/bench/claims/effects.py).
CELLS = (("march", "light"), ("march", "shadows"), ("march", "soft-shadows"), ("march", "ao"), ("march", "glow"),
         ("trace", "light"), ("trace", "shadows"), ("trace", "soft-shadows"), ("march", "repeat:1"),
         ("march", f"repeat:{MOST_COPIES}"))
# (technique, effect, base): each extra cost, the effect's render over the base's in the same process.
PAIRS = (("march", "shadows", "light"), ("march", "soft-shadows", "light"), ("march", "ao", "light"),
         ("march", "glow", "light"), ("march", "soft-shadows", "shadows"),
         ("trace", "shadows", "light"), ("trace", "soft-shadows", "light"), ("trace", "soft-shadows", "shadows"),
         ("march", f"repeat:{MOST_COPIES}", "repeat:1"))
# Cells timed once a process with no warm-up render of their own, and why: the record says so. Every warm-up runs
# before any timed render, so such a cell's technique (its library, device, compiled kernel) is warm by then.
ONE_REPEAT = {("trace", "soft-shadows"): "its 64-ray area light makes it the slowest cell by far (seconds a render at "
                                         "n = 6, 600x600): one timed render and no warm-up of its own (trace's other "
                                         "cells warm its kernel first) keep it under a third of a process's time"}
TIMED = ("render_s", "call_s")


def cell_specs(cells=CELLS, repeats: int = rules.REPEATS, warmup: int = rules.WARMUP) -> list[dict]:
    """What a process draws: each cell's technique, effect, warm-up renders and timed repeats."""
    def warmed_by_another(method, effect):  # another cell of its technique warms up in the same process
        return any(other == method and other_effect != effect for other, other_effect in cells)

    return [{"method": method, "effect": effect,
             "warmup": 0 if (method, effect) in ONE_REPEAT and warmed_by_another(method, effect) else warmup,
             "repeats": 1 if (method, effect) in ONE_REPEAT else repeats} for method, effect in cells]


def run_process(spec: dict) -> dict:
    """One process's renders: each cell's timings in the order drawn.

    Run by :func:`compare.bench.runs.sweep.run_one` in a fresh process: every cell once as a warm-up, then
    ``repeats`` rounds, each round every cell once in its own shuffled order. Every render is a one-shot
    ``renderers.render`` with every cache cleared after it (:func:`compare.bench.runs.case.clear_caches`), as the
    sweep's cases are. The process prints one JSON line: each cell's ``render_s``, ``call_s`` and the span's
    parts (``render_parts``) per render."""
    from renderers import render
    from scenes import Scene, repetition_camera, view_camera
    from scenes.effects import parse

    from ..runs.case import clear_caches

    cells = spec["cells"]
    effects = [parse(cell["effect"]) for cell in cells]
    scenes = [Scene(spec["n"], repetition_camera(e.copies, *spec["size"]) if e.copies > 1 else view_camera(*spec["size"]),
                    effects=e) for e in effects]
    timings = [{key: [] for key in TIMED} for _ in cells]
    shuffle = random.Random(spec["seed"]).shuffle
    cleared = []

    def draw(k):
        frame = render(cells[k]["method"], scenes[k])  # its call_s: the whole one-shot call
        cleared[:] = clear_caches()
        return frame.stats["render_s"], frame.stats["call_s"], frame.stats.get("render_parts") or {}

    warm = [k for k, cell in enumerate(cells) for _ in range(cell["warmup"])]
    shuffle(warm)
    for k in warm:
        draw(k)
    order = []
    for r in range(max(cell["repeats"] for cell in cells)):
        due = [k for k, cell in enumerate(cells) if cell["repeats"] > r]
        shuffle(due)
        for k in due:
            render_s, call_s, parts = draw(k)
            timings[k]["render_s"].append(render_s)
            timings[k]["call_s"].append(call_s)
            timings[k].setdefault("render_parts", []).append(parts)
            order.append(k)
    return {"cells": [{**cell, **timings[k]} for k, cell in enumerate(cells)], "order": order,
            "caches": {"cleared_after_every_render": cleared}}


def run(n: int = 6, size=(600, 600), processes: int = rules.PROCESSES, cells=CELLS, repeats: int = rules.REPEATS,
        warmup: int = rules.WARMUP, quick: bool = False, progress=print) -> dict:
    """``processes`` fresh processes one after another, each with its own shuffle; their records and their
    summary (:func:`summarise`). ``quick`` labels a run with fewer processes than the rules ask."""
    from ..runs.sweep import observed, run_one

    specs = cell_specs(cells, repeats, warmup)
    started, runs = time.perf_counter(), []
    for r in range(processes):
        progress(f"effects: extra costs, fresh process {r + 1}/{processes} ...")
        spec = {"n": n, "size": list(size), "cells": specs, "seed": r}
        runs.append({"round": r, **observed(lambda: run_one(spec, module=MODULE))})
    return {"n": n, "size": list(size), "processes": processes, "quick": quick, "warmup": warmup, "repeats": repeats,
            "one_repeat": [{"method": m, "effect": e, "why": why} for (m, e), why in ONE_REPEAT.items()
                           if (m, e) in cells],
            "level": rules.LEVEL, "wall_s": time.perf_counter() - started, "runs": runs, **summarise(runs, rules.LEVEL)}


def summarise(runs: list[dict], level: float = rules.LEVEL) -> dict:
    """Each cell's per-process medians and centre, and each pair's paired extra cost, over the good runs.

    A cell's centre is the geometric mean of its per-process medians with its t interval. Each pair of
    :data:`PAIRS` (an effect against the same technique's light-only frame; soft against hard shadows) is paired
    inside each process (its effect median over its base median, so whatever moves a whole process cancels), as
    a ratio of geometric means with its Student t interval over the processes' log ratios
    (:func:`compare.stats.paired_ratio`). An extra cost whose interval covers zero (a ratio interval holding 1)
    says so."""
    from ...stats import center_interval, paired_ratio, process_medians

    good = [r for r in runs if r.get("ok")]
    cells = {}
    for run in good:
        for cell in run["cells"]:
            cells.setdefault((cell["method"], cell["effect"]), []).append(cell)
    summary = []
    for (method, effect), seen in cells.items():
        out = {"method": method, "effect": effect, "repeats": seen[0]["repeats"], "warmup": seen[0]["warmup"]}
        for key in TIMED:
            groups = [c[key] for c in seen]
            found = center_interval(groups, level)
            out[key] = {"center": found["center"], "ci95": found["ci"], "processes": found["processes"],
                        "between_cv": found["between_cv"], "process_medians": process_medians(groups).tolist()}
        parts = [c.get("render_parts") for c in seen]
        names = sorted(set.intersection(*(set(p) for c in parts if c for p in c))) if all(parts) else []
        if names:  # each part of the span: its median over a process's renders, one value per process
            out["parts_s"] = {name: process_medians([[p[name] for p in c] for c in parts]).tolist() for name in names}
        summary.append(out)
    by = {(c["method"], c["effect"]): c for c in summary}
    extras = []
    for method, effect, base in PAIRS:
        if (method, effect) in by and (method, base) in by:
            mine, theirs = by[(method, effect)], by[(method, base)]
            extras.append({"method": method, "effect": effect, "base": base,
                           **{key: paired_ratio(mine[key]["process_medians"], theirs[key]["process_medians"], level)
                              for key in TIMED}})
    return {"cells": summary, "extras": extras, "failed": [r.get("error") for r in runs if not r.get("ok")],
            "under_load": sum(bool((r.get("machine_state") or {}).get("under_load")) for r in good)}


def cell(costs: dict, method: str, effect: str) -> dict:
    """One cell's summary; KeyError saying what to rerun where the record has none."""
    found = next((c for c in costs["cells"] if c["method"] == method and c["effect"] == effect), None)
    if found is None:
        raise KeyError(f"no fresh-process timing of {method} {effect}: rerun `python -m compare effects`")
    return found


def extra(costs: dict, method: str, effect: str, base: str = "light") -> dict:
    """One pair's extra cost; KeyError saying what to rerun where the record has none."""
    found = next((x for x in costs["extras"] if (x["method"], x["effect"], x["base"]) == (method, effect, base)), None)
    if found is None:
        raise KeyError(f"no fresh-process extra cost of {method} {effect} over {base}: rerun `python -m compare effects`")
    return found


def part_share(found: dict, parts, level: float = rules.LEVEL) -> dict:
    """The share of a cell's span spent in ``parts`` (names of its ``parts_s``), paired inside each process: the
    ratio of geometric means of those parts' time over the whole span's parts (:func:`compare.stats.paired_ratio`)
    with its interval; KeyError saying what to rerun where the record has no parts."""
    from ...stats import paired_ratio

    by_part = {name: np.asarray(v) for name, v in found.get("parts_s", {}).items()}
    if not set(parts) & set(by_part):
        raise KeyError(f"no fresh-process parts {', '.join(parts)} of {found['method']} {found['effect']}: rerun "
                       f"`python -m compare effects`")
    chosen = sum(by_part[name] for name in parts if name in by_part)
    return paired_ratio(chosen, sum(by_part.values()), level)


def time_text(timing: dict) -> str:
    """A cell's typical time with its interval in brackets, as the sweep prints it."""
    low, high = timing["ci95"]
    scale, unit = (1.0, "s") if timing["center"] >= 0.9995 else (1e3, "ms")  # 3.91 s, not 3.91e+03 ms
    if low is None or low != low:  # one process: no interval
        return f"{scale * timing['center']:.3g} {unit} (one process, no interval)"
    return f"{scale * timing['center']:.3g} {unit} [{scale * low:.3g}-{scale * high:.3g}]"


def share_text(ratio: dict) -> str:
    """An extra cost as a share of its base, its interval in brackets, the processes, and whether it covers zero."""
    low, high = ratio["ci"]
    if ratio["covers_one"] is None:
        return f"{100 * (ratio['ratio'] - 1):+.0f}% ({ratio['processes']} process, no interval)"
    text = (f"{100 * (ratio['ratio'] - 1):+.1f}% [{100 * (low - 1):+.1f}% to {100 * (high - 1):+.1f}%], "
            f"{ratio['processes']} processes")
    return text + ("; the interval covers zero: no extra cost shown" if ratio["covers_one"] else "")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(json.dumps(run_process(json.loads(argv[0]))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
