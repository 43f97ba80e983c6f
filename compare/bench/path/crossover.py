"""The answer: which technique costs least at which level, for a still frame or a path of F frames, cold or warm.
The grid (:func:`grid`, ``rules.toml`` ``[crossover]``, fixed before the run) is run as camera paths
(:mod:`compare.bench.path.camera_path`), each path's cost is measured parts with no fitted curve
(:func:`path_total`), and each map is decided pair by pair (:func:`decide`).
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from renderers.registry import OURS, technique

from ...stats import FASTER, NOT_DECIDED, SLOWER, holm, paired_difference
from .. import rules
from ..runs import error_budget
from ..runs import sweep as sweeps
from . import camera_path
from .summary import interval

# Past the mesh levels only what draws no mesh runs (the mesh would not fit).
WITHOUT_MESH = tuple(m for m in OURS if not technique(m).mesh)
PAIRS = tuple(itertools.combinations(sorted(OURS), 2))  # march-raster, march-trace, raster-trace
LABELS = camera_path.LABELS
RULES = rules.CROSSOVER
FRAMES = tuple(RULES["frames"])
GROUP = "crossover"
RESULTS = camera_path.RESULTS
# "The same": the equivalence test passes (the ratio lies inside the margin's band).
SAME = "the same"
WITHIN_MARGIN, TOO_NOISY = "within the margin", "too noisy"
# A map whose cases ran in fewer processes than rules.toml's design (the quick grid) decides nothing.
TOO_FEW = "too few processes"


def design(quick: bool = False) -> dict:
    """The grid's sampling as ``rules.toml`` fixes it: processes, orbit frames, and per size its levels."""
    if quick:
        return {"processes": RULES["quick_processes"], "orbit": RULES["quick_orbit_frames"],
                "sizes": [(tuple(RULES["quick_size"]), tuple(RULES["quick_levels"]), tuple(RULES["quick_march_levels"]))]}
    return {"processes": RULES["processes"], "orbit": RULES["orbit_frames"],
            "sizes": [(tuple(RULES["size"]), tuple(RULES["levels"]), tuple(RULES["march_levels"])),
                      (tuple(RULES["large_size"]), tuple(RULES["large_levels"]), ())]}


def grid(quick: bool = False) -> list[dict]:
    """The runs' specs (one technique, level, size and cache state each); march's ask for the budget's eps.

    Raster and trace at the levels where the leads change, march at the same levels and beyond, each at the
    error budget's eps for its level (:mod:`compare.bench.runs.error_budget`), at one image size and at a
    larger one. Each run is one technique at one level in a fresh process, as a user meets it:
    ``renderers.open``, then a short orbit of cameras, **cold** (Mesa's shader cache off, every compile paid)
    or **warm** (the caches a one-frame priming run filled, as on any second run).
    """
    found = design(quick)
    specs = []
    for size, levels, march_only in found["sizes"]:
        for n in (*levels, *march_only):
            for method in OURS if n in levels else WITHOUT_MESH:
                for label in LABELS:
                    spec = {"group": GROUP, "method": method, "n": int(n), "size": list(size),
                            "frames": found["orbit"], "label": label, "budget_s": camera_path.BUDGET_S, "settings": {}}
                    specs.append({**spec, "match": True} if technique(method).budget_setting else spec)
    return specs


def run(out_dir, quick: bool = False, progress=None, mixed: bool = False) -> list[dict]:
    """Tune march's eps per level and size (kept in ``out_dir``), then run every run not yet finished there (with
    ``mixed``, finished under any version of the code: :func:`compare.bench.path.camera_path.run`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    specs = error_budget.resolve(grid(quick), out_dir, progress=progress, mixed=mixed)
    records = camera_path.run(out_dir, specs, design(quick)["processes"], progress=progress, mixed=mixed)
    wanted = {sweeps.spec_id(spec) for spec in specs}  # a folder may hold runs of an older grid
    return [r for r in records if sweeps.spec_id(r["spec"]) in wanted]


def path_total(record: dict, frames: int) -> float:
    """One process's cost of a path of ``frames`` frames: open + first call + (frames - 1) x its median later call."""
    calls = record["frames"]["call_s"]
    later = float(np.median(calls[1:])) if len(calls) > 1 else math.nan
    return record["open_s"] + calls[0] + (frames - 1) * later if frames > 1 else record["open_s"] + calls[0]


def summarise(records) -> list[dict]:
    """One summary per (method, n, size, label): setup, the first frame, the later frame and each F's total."""
    cases = {}
    for r in records:
        if r.get("ok") and not r.get("priming") and r["spec"].get("group") == GROUP:
            s = r["spec"]
            cases.setdefault((s["method"], s["n"], tuple(s["size"]), s["label"]), []).append(r)
    out = []
    for (method, n, size, label), runs in sorted(cases.items()):
        runs = sorted(runs, key=lambda r: r.get("round", 0))
        out.append({
            "method": method, "n": n, "size": list(size), "label": label, "rounds": len(runs),
            "round_ids": [r.get("round", 0) for r in runs],
            "renderer": runs[0]["renderer"], "eps": runs[0]["spec"]["settings"].get("eps"),
            "match": runs[0]["spec"].get("match"),
            "setup": interval([r["open_s"] + r["frames"]["setup_s"][0] for r in runs]),
            "first": interval([path_total(r, 1) for r in runs]),
            "later": interval([float(np.median(r["frames"]["call_s"][1:])) for r in runs]),
            "total": {F: interval([path_total(r, F) for r in runs]) for F in FRAMES},
            "under_load": sum(bool((r.get("machine_state") or {}).get("under_load")) for r in runs),
        })
    return out


def find(summaries, method, n, size, label) -> dict | None:
    return next((s for s in summaries if (s["method"], s["n"], s["size"], s["label"]) == (method, n, list(size), label)),
                None)


def maps(summaries) -> list[dict]:
    """:func:`decide` for every size and cache state the summaries hold."""
    keys = sorted({(tuple(s["size"]), s["label"]) for s in summaries}, key=lambda k: (k[0][0] * k[0][1], k[1]))
    return [decide(summaries, size, label) for size, label in keys]


def decide(summaries, size, label) -> dict:
    """The decision map of one size and cache state: ``levels`` (those at least two
    techniques drew), ``cells[(n, F)]`` with ``fastest`` (or None), ``leader`` (lowest centre), ``why`` and the
    pair ``tests``, each with its ratio a / b, interval, Holm p and ``verdict``; ``cases``, the summaries it was
    read from, and ``enough``, whether they ran in the design's processes.

    It compares every pair of techniques at every level both drew and every F of ``frames``: each round runs
    every case once, in a shuffled order, so the two are paired by round and the test is a t-test on the
    rounds' log ratios of totals beyond the margin (:func:`compare.stats.paired_difference`: pairing cancels
    the machine's drift between rounds), Holm-corrected over that map's tests. A technique is the cell's
    *fastest* when it is decided faster than each other one; otherwise the cell is *not decided*, and says
    why: within the margin (the equivalence test passes) or too noisy; a map whose cases ran in fewer
    processes than the design's (the quick grid) decides nothing (too few processes).
    """
    here = [s for s in summaries if s["size"] == list(size) and s["label"] == label]
    levels = sorted({s["n"] for s in here if sum(1 for t in here if t["n"] == s["n"]) >= 2})
    tests = []
    for n in levels:
        for F in FRAMES:
            for a, b in PAIRS:
                sa, sb = find(here, a, n, size, label), find(here, b, n, size, label)
                if sa and sb:
                    both = sorted(set(sa["round_ids"]) & set(sb["round_ids"]))
                    pick = [[s["total"][F]["values"][s["round_ids"].index(k)] for k in both] for s in (sa, sb)]
                    found = paired_difference(*pick, rules.MARGIN, rules.LEVEL)
                    tests.append({"a": a, "b": b, "n": n, "F": F, **found})
    rounds = min((s["rounds"] for s in here), default=0)
    enough = rounds >= RULES["processes"]
    if tests:
        for t, pd, pe in zip(tests, holm([t["p_difference"] for t in tests]), holm([t["p_equivalence"] for t in tests])):
            t["p_holm"], t["p_equivalence_holm"] = float(pd), float(pe)
            t["verdict"] = NOT_DECIDED if not enough else (FASTER if t["ratio"] < 1 else SLOWER) if pd <= rules.ALPHA \
                else (SAME if pe <= rules.ALPHA else NOT_DECIDED)
    cells = {}
    for n in levels:
        for F in FRAMES:
            mine = [t for t in tests if t["n"] == n and t["F"] == F]
            drawn = [m for m in OURS if find(here, m, n, size, label)]
            centre = {m: find(here, m, n, size, label)["total"][F]["center"] for m in drawn}
            leader = min(drawn, key=lambda m: centre[m])
            beats = [_verdict_of(mine, leader, other) for other in drawn if other != leader]
            fastest = leader if all(v == FASTER for v in beats) else None
            # The leader and every technique it is not decided faster than: the cell's open question.
            # (in OURS' order, so neighbouring levels with the same question read as one run).
            contenders = [m for m in drawn if m == leader or _verdict_of(mine, leader, m) != FASTER]
            open_pairs = [t for t in mine if leader in (t["a"], t["b"]) and t["verdict"] != FASTER
                          and t["verdict"] != SLOWER]
            why = None if fastest else TOO_FEW if not enough else (
                WITHIN_MARGIN if all(t["verdict"] == SAME for t in open_pairs) else TOO_NOISY)
            cells[(n, F)] = {"fastest": fastest, "leader": leader, "contenders": contenders, "why": why,
                             "tests": mine, "centre": centre, "drawn": drawn}
    return {"size": list(size), "label": label, "levels": levels, "frames": FRAMES, "cells": cells, "tests": tests,
            "cases": here, "enough": enough,
            "rounds": rounds, "march_only": sorted({s["n"] for s in here} - set(levels))}


def _verdict_of(tests, x, y) -> str:
    """x against y from the pair's test, whichever way round it was made."""
    for t in tests:
        if (t["a"], t["b"]) == (x, y):
            return t["verdict"]
        if (t["a"], t["b"]) == (y, x):
            return {FASTER: SLOWER, SLOWER: FASTER}.get(t["verdict"], t["verdict"])
    return NOT_DECIDED


def _runs(levels, key):
    """Consecutive columns of ``levels`` with the same ``key(cell)``: [(value, first n, last n), ...]."""
    out = []
    for n in levels:
        value = key(n)
        if out and out[-1][0] == value:
            out[-1][2] = n
        else:
            out.append([value, n, n])
    return out


def cell_words(cell: dict) -> str:
    """One cell in words: 'trace fastest', 'raster or trace (not decided between them: too noisy)' (the third decided
    slower than both), or 'not decided (too noisy)'."""
    if cell["fastest"]:
        return f"{cell['fastest']} fastest"
    if len(cell["contenders"]) < len(cell["drawn"]):
        return f"{' or '.join(cell['contenders'])} (not decided between them: {cell['why']})"
    return f"{NOT_DECIDED} ({cell['why']})"


def fastest_words(decision: dict, F: int) -> str:
    """Who is fastest at each level for paths of F frames, as runs of levels (:func:`cell_words`): 'trace fastest
    at every level measured, n = 0-10' or 'raster fastest at n = 0-4; raster or trace (not decided between them:
    within the margin) at n = 6; trace fastest at n = 8-10'."""
    levels = decision["levels"]

    def word(n):
        return cell_words(decision["cells"][(n, F)])

    parts = []
    for value, lo, hi in _runs(levels, word):
        span = f"n = {lo}" if lo == hi else f"n = {lo}-{hi}"
        parts.append(f"{value} at {span}")
    whole = len(parts) == 1 and " fastest at " in parts[0]
    return parts[0].replace(" at n = ", " at every level measured, n = ") if whole else "; ".join(parts)


def pair_sentence(decision: dict, a: str, b: str) -> str:
    """a against b over the levels of one map, F by F (F values with the same verdicts said once), in three words:
    faster, slower, not decided (within the margin, or too noisy), each level's ratio of totals a / b given."""
    levels = [n for n in decision["levels"] if _has(decision, a, b, n)]
    groups = {}
    for F in decision["frames"]:
        verdicts = tuple(_pair_verdict(decision, a, b, n, F) for n in levels)
        groups.setdefault(verdicts, []).append(F)
    parts = []
    for verdicts, frames in groups.items():
        runs = _runs(list(range(len(levels))), lambda k: verdicts[k])
        said = []
        for value, lo, hi in runs:
            span = levels[lo] if lo == hi else f"{levels[lo]}-{levels[hi]}"
            said.append(f"{_word(value, a, b)} at n = {span}")
        if len(runs) == 1:
            said = [said[0].replace(" at n = ", " at every level measured, n = ")]
        ratios = ", ".join(f"n = {n}: x{_test(decision, a, b, n, frames[0])['ratio']:.2f}" for n in levels)
        parts.append(f"F = {', '.join(map(str, frames))}: " + "; ".join(said) + f" ({a}/{b} {ratios})")
    return f"{a} against {b}, {_where(decision)}: " + "; ".join(parts)


def _where(decision) -> str:
    return f"{decision['size'][0]}x{decision['size'][1]}, {decision['label']} caches"


def _test(decision, a, b, n, F) -> dict:
    for t in decision["cells"][(n, F)]["tests"]:
        if (t["a"], t["b"]) == (a, b):
            return t
        if (t["a"], t["b"]) == (b, a):
            ci = t["ratio_ci"]
            return {**t, "a": a, "b": b, "ratio": 1 / t["ratio"], "ratio_ci": [1 / ci[1], 1 / ci[0]],
                    "verdict": _verdict_of([t], a, b)}
    raise KeyError((a, b, n, F))


def _pair_verdict(decision, a, b, n, F) -> str:
    t = _test(decision, a, b, n, F)
    if t["verdict"] == NOT_DECIDED:
        return f"{NOT_DECIDED} ({TOO_NOISY if decision['enough'] else TOO_FEW})"
    if t["verdict"] == SAME:
        return f"{NOT_DECIDED} ({WITHIN_MARGIN})"
    return t["verdict"]


def _word(verdict: str, a: str, b: str) -> str:
    return {FASTER: f"{a} faster", SLOWER: f"{a} slower"}.get(verdict, verdict)


def answer(decisions: list[dict]) -> list[str]:
    """The answer box's cost lines: for the first size, a still frame cold and a 100-frame path warm."""
    first = [d for d in decisions if d["size"] == decisions[0]["size"]] if decisions else []
    lines = []
    for label, F, what in (("cold", 1, "A still frame, caches cold (a first run)"),
                           ("warm", 100, "An animation of 100 frames, caches warm (any later run)")):
        decision = next((d for d in first if d["label"] == label), None)
        if decision and F in decision["frames"] and decision["levels"]:
            lines.append(f"{what}, {decision['size'][0]}x{decision['size'][1]}: {fastest_words(decision, F)}.")
    return lines


def findings(decisions: list[dict]) -> list[str]:
    """One sentence per pair and map: the crossovers, generated from the same tests the map and tables show."""
    return [pair_sentence(d, a, b) for d in decisions for a, b in PAIRS
            if any(_has(d, a, b, n) for n in d["levels"])]


def _has(decision, a, b, n) -> bool:
    try:
        _test(decision, a, b, n, decision["frames"][0])
        return True
    except KeyError:
        return False
