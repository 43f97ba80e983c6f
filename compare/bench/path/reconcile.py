"""One frame, three benchmarks: the sweep's one-shot case, bench's kept pair and the camera path, side by side.
The report times the same technique at the same level three ways, and their figures differ; this table puts
them in one row (:func:`rows`) so a reader sees by how much and why. No verdict is drawn: they measure
different things.
"""
from __future__ import annotations

from renderers.registry import OURS

from ..report import costs
from ..report.doc import ms
from . import summary as path_summary

SECTION = "One frame, three benchmarks"


def _sweep_case(records, method: str, n: int, size) -> dict | None:
    return next((r for r in costs.default_cases(records, method, "cost", size) if r["spec"]["n"] == n), None)


def _bench_ours(benches, method: str, n: int, size) -> dict | None:
    """Our side of the first bench pair at this level with our defaults (its span and call spreads)."""
    for bench in benches:
        if list(bench.get("size", [])) != list(size):
            continue
        for pair in bench.get("pairs", []):
            if pair.get("target", "").startswith(f"{method} vs ") and pair["target"].endswith(f"at n = {n}") \
                    and "ours" in pair:
                return pair
    return None


def _path_case(path, method: str, n: int, size) -> dict | None:
    return next((s for s in path or () if s["method"] == method and s["n"] == n and s["label"] == "cold"
                 and list(s["size"]) == list(size) and s.get("later_call")), None)


def _bench_load(pair) -> str:
    if pair is None:
        return "-"
    state = pair.get("machine_state")
    return "not recorded" if state is None else ("yes" if state["under_load"] else "no")


def _cell(center, low=None, high=None) -> str:
    if center is None:
        return "-"
    return ms(center) + (f" [{ms(low)}-{ms(high)}]" if low is not None and high is not None else "")


def rows(records, benches=(), path=None, size=(600, 600)) -> list[dict]:
    """One row per technique and level that at least two of the three benchmarks measured at ``size``.

    * **sweep** (one-shot, :mod:`compare.bench.runs.case`): a fresh process per round,
      every cache cleared before each repeat, so each frame builds its level
      again; the span (``render_s``) leaves setup out, the call (``call_s``) is
      the whole ``renderers.render``; the default camera, still;
    * **bench** (kept, :mod:`compare.bench.targets.bench`): one process, the renderer
      kept for its level after a warm-up frame, its frames alternating with a
      peer's (whose work shares the cores' caches and llvmpipe's threads); the
      default camera, still;
    * **path** (kept, :mod:`compare.bench.path.camera_path`): a fresh process per
      round, the renderer kept, the frames after the first along an orbit (a
      different view each frame: a different amount of work than the default
      camera's).

    Each cell is that benchmark's own figure with its own interval; the last column says whether bench's and
    the path's kept spans fall inside the sweep's interval of one-shot spans.
    """
    levels = {(r["spec"]["method"], r["spec"]["n"]) for r in records if r.get("ok")}
    levels |= {(s["method"], s["n"]) for s in path or ()}
    out = []
    for method, n in sorted(levels, key=lambda k: (k[0], k[1])):
        if method not in OURS:
            continue
        sweep, bench, kept = _sweep_case(records, method, n, size), _bench_ours(benches, method, n, size), \
            _path_case(path, method, n, size)
        if sum(x is not None for x in (sweep, bench, kept)) < 2:
            continue
        span = sweep["timing"]["render_s"] if sweep else None
        interval = (span.get("ci95") or [span["min"], span["max"]]) if span else None
        inside = []
        if interval:
            for name, value in (("bench", bench and bench["ours"]["median"]),
                                ("path", kept and kept["later_call"]["center"])):
                if value:
                    inside.append(f"{name} {'inside' if interval[0] <= value <= interval[1] else 'outside'} "
                                  f"(x{value / span.get('center', span['median']):.2f})")
        call = sweep["timing"].get("call_s") if sweep else None
        out.append({
            "technique": method, "n": n,
            "sweep span (one-shot)": _cell(span and span.get("center", span["median"]), *(interval or (None, None))),
            "sweep call (one-shot)": _cell(call and call.get("center", call["median"])),
            "bench span (kept, still)": _cell(bench and bench["ours"]["median"], *(
                (bench["ours"]["min"], bench["ours"]["max"]) if bench else (None, None))),
            "bench call (kept, still)": _cell(bench and bench.get("ours_call", {}).get("median")),
            "path call (kept, moving)": _cell(kept and kept["later_call"]["center"], *(
                kept["later_call"]["ci95"] if kept else (None, None))),
            "against the sweep's span": "; ".join(inside) or "-",
            "under load (sweep; bench; path)": "; ".join((
                f"{sweep['under_load']}/{sweep['rounds']}" if sweep and "under_load" in sweep else "-",
                _bench_load(bench), path_summary.loaded(kept) if kept else "-")),
        })
    return out


def section(doc, records, benches=(), path=None, size=(600, 600)) -> None:
    """The table and what differs between its columns; nothing when no level was measured twice."""
    found = rows(records, benches, path, size)
    if not found:
        return
    doc.h(SECTION)
    doc.p(f"The same technique and level at {size[0]}x{size[1]}, timed by the sweep (one-shot: a fresh process a "
          "round, every cache cleared before each repeat; geometric mean [t 95% over processes]), by `python -m "
          "compare bench` (kept after a warm-up frame, alternating with a peer in one process; median [min-max] of "
          "its repeats) and by the camera path (kept, the frames after the first along an orbit, each a different "
          "view; geometric mean [t 95% over rounds], cold label). They differ by design: the one-shot span runs "
          "on a level just rebuilt (its buffers cold in the caches), bench's frames share the cores with a peer's, "
          "the path's views differ from the default camera's and its call includes the colour. A kept span outside "
          "the sweep's interval is a difference of method, not a contradiction; every claim names the benchmark it "
          "reads.")
    doc.table(list(found[0]), [list(r.values()) for r in found])
