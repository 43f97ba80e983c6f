"""The camera path's records pooled: setup cold and warm, path totals, sustained frames per second, crossovers.

From the runs of :mod:`compare.bench.camera_path` (every round of one case
pooled, as the sweep pools its rounds), per technique, level, size and label:

* ``setup``: what the first frame paid to build (``open_s`` plus its
  ``setup_s``), and ``still``: the still frame's whole cost, ``open_s`` plus
  the first frame's call;
* ``total[F]``: the path of F frames, ``open_s`` plus its F calls, for each
  F of :data:`~compare.bench.camera_path.FRAMES` every round reached;
* ``fps_call``: **sustained frames per second with colour**, the frames after
  the first over the sum of their whole calls (the Frame's colour image is
  made inside the call), the figure the real-time claims use; ``fps_span``:
  the same frames over the sum of their spans (``render_s``: the timed span,
  which leaves out host-side colour for raster and trace until it moves into
  their passes);
* ``later_setups``: how many frames after the first ran setup (0 for a kept
  renderer; every one for a method still served one-shot).

Intervals are bootstrap 95% over the rounds (fresh processes) and, for the
rates, the frames within them, like the sweep's. The crossover of a still
frame against an animation, for two techniques A and B at one level: the
path length F from which the one behind on the still frame (F = 1) has the
lower total, from the medians (total(F) = still + (F - 1) x the median later
frame's call), with the verdicts at the measured F decided by disjoint intervals.
"""
from __future__ import annotations

import math

import numpy as np

from ..stats import bootstrap_ci, bootstrap_median_ci, compare_intervals
from .camera_path import FRAMES
from .doc import ms

PAIRS = (("march", "raster"), ("march", "trace"), ("raster", "trace"))


def _rate(values) -> float:
    return len(values) / float(np.sum(values)) if len(values) and np.sum(values) > 0 else math.nan


def _interval(per_round) -> dict:
    """Median of per-round values with a bootstrap 95% interval over the rounds."""
    return {"median": float(np.median(per_round)), "ci95": list(bootstrap_median_ci([[v] for v in per_round])),
            "rounds": len(per_round)}


def _fps(groups) -> dict:
    """Frames over the sum of their seconds, pooled, with a bootstrap 95% interval (rounds, then frames)."""
    pooled = [v for g in groups for v in g]
    return {"median": _rate(pooled), "ci95": list(bootstrap_ci(groups, _rate)), "frames": len(pooled)}


def summarise(records) -> list[dict]:
    """One summary per (method, n, size, label) from the finished runs (see the module docstring)."""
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
            "setup": _interval([r["open_s"] + r["frames"]["setup_s"][0] for r in runs]),
            "still": _interval([r["open_s"] + r["frames"]["call_s"][0] for r in runs]),
            "total": {F: _interval([r["open_s"] + sum(r["frames"]["call_s"][:F]) for r in runs])
                      for F in FRAMES if F <= reached},
            "later_call": _interval([float(np.median(g)) for g in later_call if g]) if reached > 1 else None,
            "fps_call": _fps(later_call) if reached > 1 else None,
            "fps_span": _fps(later_span) if reached > 1 else None,
            "later_setups": int(sum(sum(r["frames"]["setup_ran"][1:]) for r in runs)),
            "later_frames": int(sum(len(g) for g in later_call)),
            "frames_reached": reached, "cut_short": any(r.get("cut_short") for r in runs),
            "first_setup_parts": runs[0].get("first_setup_parts", {}),
        }
        out.append(summary)
    return out


def find(summaries, method: str, n: int, label: str = "cold", size=None) -> dict | None:
    """The summary of one case, or None."""
    return next((s for s in summaries if s["method"] == method and s["n"] == n and s["label"] == label
                 and (size is None or s["size"] == list(size))), None)


def crossover(a: dict, b: dict) -> dict:
    """Still frame against animation for techniques ``a`` and ``b`` (two summaries of one level and label).

    ``still``: who is ahead on the still frame (F = 1) by intervals;
    ``flips_at``: the path length from which the other has the lower total
    (from the medians; None when the lead never changes); ``verdicts``: at
    each measured F, ``a``'s total against ``b``'s by disjoint intervals.
    """
    verdicts = {F: compare_intervals(a["total"][F]["ci95"], b["total"][F]["ci95"])
                for F in sorted(set(a["total"]) & set(b["total"]))}
    flips = None
    if a["later_call"] and b["later_call"]:
        s_a, s_b = a["still"]["median"], b["still"]["median"]
        f_a, f_b = a["later_call"]["median"], b["later_call"]["median"]
        if (s_a - s_b) * (f_a - f_b) < 0:  # one is ahead on the still frame, the other on each later frame
            flips = 1 + math.ceil((s_a - s_b) / (f_b - f_a))
    return {"a": a["method"], "b": b["method"], "n": a["n"], "label": a["label"],
            "still": compare_intervals(a["still"]["ci95"], b["still"]["ci95"]),
            "flips_at": flips, "verdicts": verdicts}


def crossovers(summaries, pairs=PAIRS) -> list[dict]:
    """:func:`crossover` for each pair at each level and label where both were measured."""
    out = []
    for a_name, b_name in pairs:
        for a in (s for s in summaries if s["method"] == a_name):
            b = find(summaries, b_name, a["n"], a["label"], a["size"])
            if b is not None:
                out.append(crossover(a, b))
    return out


def crossover_sentence(c: dict) -> str:
    """One crossover in words."""
    words = {"faster": f"{c['a']} ahead", "slower": f"{c['b']} ahead", "indistinguishable": "indistinguishable"}
    at = "; ".join(f"F = {F}: {words[v]}" for F, v in c["verdicts"].items())
    if c["flips_at"] is None:
        lead = "the lead never changes (one is ahead on setup and on every frame, or they tie)"
    else:
        lead = f"the lead changes from F = {c['flips_at']} on"
    return f"{c['a']} vs {c['b']} at n = {c['n']} ({c['label']}): {at}; {lead}"


def rows(summaries) -> list[dict]:
    """One row per case for :func:`compare.io.print_table`."""
    def cell(v):
        return "-" if v is None else f"{ms(v['median'])} [{ms(v['ci95'][0])}-{ms(v['ci95'][1])}]"

    def rate(v):
        return "-" if v is None else f"{v['median']:.3g} [{v['ci95'][0]:.3g}-{v['ci95'][1]:.3g}]"

    return [{"method": s["method"], "n": s["n"], "label": s["label"], "renderer": s["renderer"],
             "setup": cell(s["setup"]), "still (F=1)": cell(s["still"]),
             **{f"F={F}": cell(s["total"].get(F)) for F in FRAMES if F > 1},
             "fps with colour (calls)": rate(s["fps_call"]), "fps (spans)": rate(s["fps_span"]),
             "later setups": f"{s['later_setups']}/{s['later_frames']}" + (" (cut short)" if s["cut_short"] else "")}
            for s in summaries]
