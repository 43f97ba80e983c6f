"""The camera path's records pooled (:func:`summarise`): setup cold and warm, path totals, sustained frames per
second, and the crossovers of a still frame against an animation (:func:`crossovers`). Processes are the unit,
as in the sweep (:mod:`compare.stats`): each round is a fresh process, so a figure is the geometric mean of
the rounds' values with a Student t 95% interval over them (:func:`interval`).
"""
from __future__ import annotations

import math

import numpy as np

from ...stats import FASTER, NOT_DECIDED, SLOWER, center_interval, holm, two_cases
from .. import rules
from ..report.doc import ms
from ..report.verdicts import ratio_text
from .camera_path import FRAMES

PAIRS = (("march", "raster"), ("march", "trace"), ("raster", "trace"))


def _rate(values) -> float:
    return len(values) / float(np.sum(values)) if len(values) and np.sum(values) > 0 else math.nan


def interval(per_round) -> dict:
    """The rounds' values (one a fresh process): their geometric mean and its t 95% interval over the rounds."""
    found = center_interval([[v] for v in per_round], rules.LEVEL)
    return {"center": found["center"], "ci95": found["ci"], "rounds": len(per_round),
            "between_cv": found["between_cv"], "values": [float(v) for v in per_round]}


def _fps(groups) -> dict:
    """Each round's frames over the sum of their seconds, pooled as :func:`interval` (frames counted)."""
    return {**interval([_rate(g) for g in groups if len(g)]), "frames": sum(len(g) for g in groups)}


def summarise(records) -> list[dict]:
    """One summary per (method, n, size, label) from the finished runs.

    From the runs of :mod:`compare.bench.path.camera_path` (every round of one case pooled, as the sweep pools
    its rounds), per technique, level, size and label:

    * ``setup``: what the first frame paid to build (``open_s`` plus its
      ``setup_s``), and ``still``: the still frame's whole cost, ``open_s`` plus
      the first frame's call;
    * ``total[F]``: the path of F frames, ``open_s`` plus its F calls, for each
      F of :data:`~compare.bench.path.camera_path.FRAMES` every round reached;
    * ``fps_call``: **sustained frames per second with colour**, the frames after
      the first over the sum of their whole calls (the Frame's colour image is
      made inside the call), the figure the real-time claims use; ``fps_span``:
      the same frames over the sum of their spans (``render_s``, the timed span);
    * ``later_setups``: how many frames after the first ran setup (0 for a kept
      renderer; every one for a method still served one-shot).

    Each figure is ``center``, ``ci95``, ``values``; fps per round: its later frames over their summed
    seconds.
    """
    cases = {}
    for r in records:
        if r.get("ok") and not r.get("priming"):
            s = r["spec"]
            cases.setdefault((s["method"], s["n"], tuple(s["size"]), s["label"]), []).append(r)
    out = []
    for (method, n, size, label), runs in sorted(cases.items()):
        later_call = [r["frames"]["call_s"][1:] for r in runs]
        later_span = [r["frames"]["render_s"][1:] for r in runs]
        reached = min(r["frames_done"] for r in runs)
        summary = {
            "method": method, "n": n, "size": list(size), "label": label, "rounds": len(runs),
            "renderer": runs[0]["renderer"], "threads": runs[0].get("threads"),
            "setup": interval([r["open_s"] + r["frames"]["setup_s"][0] for r in runs]),
            "still": interval([r["open_s"] + r["frames"]["call_s"][0] for r in runs]),
            "total": {F: interval([r["open_s"] + sum(r["frames"]["call_s"][:F]) for r in runs])
                      for F in FRAMES if F <= reached},
            "later_call": interval([float(np.median(g)) for g in later_call if g]) if reached > 1 else None,
            "fps_call": _fps(later_call) if reached > 1 else None,
            "fps_span": _fps(later_span) if reached > 1 else None,
            "later_setups": int(sum(sum(r["frames"]["setup_ran"][1:]) for r in runs)),
            "later_frames": int(sum(len(g) for g in later_call)),
            "frames_reached": reached, "cut_short": any(r.get("cut_short") for r in runs),
            # Rounds whose machine was busier than rules.toml allows (None: records before the state was kept).
            "under_load": (sum(bool(r["machine_state"]["under_load"]) for r in runs)
                           if all("machine_state" in r for r in runs) else None),
            "first_setup_parts": runs[0].get("first_setup_parts", {}),
        }
        out.append(summary)
    return out


def find(summaries, method: str, n: int, label: str = "cold", size=None) -> dict | None:
    """The summary of one case, or None."""
    return next((s for s in summaries if s["method"] == method and s["n"] == n and s["label"] == label
                 and (size is None or s["size"] == list(size))), None)


def _test(a: dict, b: dict) -> dict:
    """Two figures' rounds compared: :func:`compare.stats.two_cases` on them (each round one process)."""
    return two_cases([[v] for v in a["values"]], [[v] for v in b["values"]], rules.MARGIN, rules.LEVEL)


def crossover(a: dict, b: dict) -> dict:
    """Still frame against animation for techniques ``a`` and ``b`` (two summaries of one level and label),
    uncorrected: ``tests`` at each measured F (F = 1 is the still frame) and ``flips_at``, the path length
    from which the other has the lower total (from the centres; None when the lead never changes).
    :func:`crossovers` adds the verdicts, corrected over the family.

    For two techniques A and B at one level: the path length F from which the one behind on the still frame (F
    = 1) has the lower total, from the centres (total(F) = still + (F - 1) x the later frame's call); at each
    measured F rank tests on the rounds' totals of a difference beyond rules.toml's margin
    (:func:`compare.stats.two_samples`), Holm-corrected over every comparison of the path's family
    (:func:`crossovers`), decide "faster" or "slower", else "not decided".
    """
    flips = None
    if a["later_call"] and b["later_call"]:
        s_a, s_b = a["still"]["center"], b["still"]["center"]
        f_a, f_b = a["later_call"]["center"], b["later_call"]["center"]
        if (s_a - s_b) * (f_a - f_b) < 0:  # one is ahead on the still frame, the other on each later frame
            flips = 1 + math.ceil((s_a - s_b) / (f_b - f_a))
    return {"a": a["method"], "b": b["method"], "n": a["n"], "label": a["label"], "flips_at": flips,
            "tests": {F: _test(a["total"][F], b["total"][F]) for F in sorted(set(a["total"]) & set(b["total"]))}}


def crossovers(summaries, pairs=PAIRS) -> list[dict]:
    """:func:`crossover` for each pair at each level and label where both were measured, the verdicts
    decided as one family: every test's p-value Holm-adjusted over all of them, "faster" (a's total
    lower by more than the margin) or "slower" where the adjusted p is at most ``rules.ALPHA``, else
    "not decided"."""
    out = []
    for a_name, b_name in pairs:
        for a in (s for s in summaries if s["method"] == a_name):
            b = find(summaries, b_name, a["n"], a["label"], a["size"])
            if b is not None:
                out.append(crossover(a, b))
    tests = [t for c in out for t in c["tests"].values()]
    adjusted = iter(holm([t["p_difference"] for t in tests]) if tests else [])
    for c in out:
        for t in c["tests"].values():
            t["p_holm"] = float(next(adjusted))
            t["verdict"] = NOT_DECIDED if t["p_holm"] > rules.ALPHA else (FASTER if t["ratio"] < 1 else SLOWER)
        c["verdicts"] = {F: t["verdict"] for F, t in c["tests"].items()}
        c["still"] = c["verdicts"].get(1, NOT_DECIDED)
    return out


def crossover_sentence(c: dict) -> str:
    """One crossover in words, each F's verdict with its ratio of totals (a / b), interval and Holm p."""
    words = {FASTER: f"{c['a']} ahead", SLOWER: f"{c['b']} ahead", NOT_DECIDED: NOT_DECIDED}
    at = "; ".join(f"F = {F}: {words[t['verdict']]} ({ratio_text(t)})" for F, t in c["tests"].items())
    if c["flips_at"] is None:
        lead = "the lead never changes (one is ahead on setup and on every frame, or they tie)"
    else:
        lead = f"the lead changes from F = {c['flips_at']} on (from the centres)"
    return f"{c['a']} vs {c['b']} at n = {c['n']} ({c['label']}): {at}; {lead}"


def loaded(summary: dict) -> str:
    """How many of a case's rounds ran under load, or "not recorded" (records before the state was kept)."""
    return "not recorded" if summary.get("under_load") is None else f"{summary['under_load']}/{summary['rounds']}"


def rows(summaries) -> list[dict]:
    """One row per case for :func:`compare.io.print_table`."""
    def cell(v):
        return "-" if v is None else f"{ms(v['center'])} [{ms(v['ci95'][0])}-{ms(v['ci95'][1])}]"

    def rate(v):
        return "-" if v is None else f"{v['center']:.3g} [{v['ci95'][0]:.3g}-{v['ci95'][1]:.3g}]"

    return [{"method": s["method"], "n": s["n"], "label": s["label"], "renderer": s["renderer"],
             "setup": cell(s["setup"]), "still (F=1)": cell(s["still"]),
             **{f"F={F}": cell(s["total"].get(F)) for F in FRAMES if F > 1},
             "fps with colour (calls)": rate(s["fps_call"]), "fps (spans)": rate(s["fps_span"]),
             "later setups": f"{s['later_setups']}/{s['later_frames']}" + (" (cut short)" if s["cut_short"] else ""),
             "rounds under load": loaded(s)}
            for s in summaries]


def realtime(summaries) -> list[dict]:
    """Each technique's sustained fps with colour at rules.toml's real-time level and size (cold, as the real-time
    claim reads it) against its goal.

    Met where the whole t 95% interval over the rounds lies above the goal, missed where it lies below, else not
    decided; the intervals are each case's own (one case a technique, so no family to correct over).
    """
    goal, n, size = rules.REALTIME["fps"], rules.REALTIME["level"], rules.REALTIME["size"]
    out = []
    for s in summaries:
        if s["n"] != n or s["size"] != list(size) or s["label"] != "cold" or not s["fps_call"]:
            continue
        low, high = s["fps_call"]["ci95"]
        verdict = "met" if low > goal else "missed" if high < goal else NOT_DECIDED
        out.append({"method": s["method"], "n": n, "fps with colour": f"{s['fps_call']['center']:.3g} "
                    f"[{low:.3g}-{high:.3g}]", "goal": f">= {goal:g} fps", "verdict": verdict,
                    "rounds": s["rounds"]})
    return out
