"""The report's opening section: the answer (:mod:`compare.bench.path.crossover`) as a decision map, a box and tables."""
from __future__ import annotations

import math

from .. import rules
from ..path import crossover
from .doc import ms
from .plots import COLORS, figure

SECTION = "The answer: which technique costs least"
DETAIL = "The crossover grid, pair by pair and level by level"
MAP = "decision_map.png"


def plot_map(decisions, out) -> None:
    """One panel per size and cache state: level n across, frames F up; a cell is coloured by the technique
    decided fastest on the path's total, hatched (in the leader's colour, faded) where not decided."""
    def draw(fig):
        cols = max(1, len(decisions) // 2 + len(decisions) % 2)
        for k, d in enumerate(decisions):
            ax = fig.add_subplot(2, cols, k + 1)
            for i, n in enumerate(d["levels"]):
                for j, F in enumerate(d["frames"]):
                    cell = d["cells"][(n, F)]
                    colour = COLORS[cell["fastest"] or cell["leader"]]
                    ax.add_patch(_patch(i, j, colour, decided=cell["fastest"] is not None))
                    ax.text(i + 0.5, j + 0.5, cell["fastest"] or "\nor ".join(cell["contenders"]) + "?",
                            ha="center", va="center", fontsize=6.5, color="white" if cell["fastest"] else "black")
            ax.set_xlim(0, len(d["levels"]))
            ax.set_ylim(0, len(d["frames"]))
            ax.set_xticks([i + 0.5 for i in range(len(d["levels"]))], [str(n) for n in d["levels"]])
            ax.set_yticks([j + 0.5 for j in range(len(d["frames"]))], [str(F) for F in d["frames"]])
            ax.set_xlabel("level n")
            ax.set_ylabel("frames F")
            ax.set_title(f"{d['size'][0]}x{d['size'][1]}, {d['label']} caches", fontsize=9)
        from matplotlib.patches import Patch

        fig.suptitle("Which technique draws F frames of level n in the least time, setup included\n"
                     "hatched '?': not decided among those named (coloured as the one ahead on the median)",
                     fontsize=10)
        fig.legend(handles=[Patch(facecolor=c, label=m) for m, c in COLORS.items()], loc="lower center", ncol=3,
                   fontsize=8, frameon=False)
    rows = 2 if len(decisions) > 1 else 1
    figure(out, draw, (11.0, 3.0 * rows + 0.9))


def _patch(i, j, colour, decided):
    from matplotlib.patches import Rectangle

    if decided:
        return Rectangle((i, j), 1, 1, facecolor=colour, edgecolor="white")
    return Rectangle((i, j), 1, 1, facecolor="white", edgecolor=colour, hatch="///", alpha=0.6)


def box(decisions, summaries, agreement: str | None) -> list[str]:
    """The answer box: the cost lines (:func:`compare.bench.path.crossover.answer`) and whether they draw the same, with
    where march's eps met the error budget in the maps (from the tuning's own reached flags)."""
    if not agreement:
        return crossover.answer(decisions)
    missed = [(n, size) for n, size in unreached(summaries)
              if any(n in d["levels"] and tuple(d["size"]) == size for d in decisions)]
    budget = ("march draws every level of the map at its error budget's eps" if not missed else
              "march's eps missed its error budget at " + ", ".join(f"n = {n} ({w}x{h})" for n, (w, h) in missed))
    return crossover.answer(decisions) + [f"{agreement}; {budget}."]


def unreached(summaries) -> list[tuple]:
    """``(n, size)`` of each march level whose eps tuning ended before the error budget was met."""
    return sorted({(s["n"], tuple(s["size"])) for s in summaries
                   if (s["match"] or {}).get("reached") is False})


def section(doc, records, out_dir, agreement: str | None = None) -> list[dict]:
    """The answer's section from the crossover runs ``records``: the box, the map and how they were measured;
    returns the decision maps (:func:`detail_section` gives what they were read from)."""
    summaries = crossover.summarise(records)
    doc.h(SECTION)
    decisions = crossover.maps(summaries)
    if not decisions:
        doc.p("No crossover run finished: " + "; ".join(
            f"{r['spec']['method']} n={r['spec']['n']}: {r.get('error')}" for r in records[:5] if not r.get("ok")))
        return decisions
    doc.p("**The answer** (generated from the tables below):")
    doc.bullets(box(decisions, summaries, agreement))
    plot_map(decisions, out_dir / MAP)
    doc.img(MAP, "decision map: the technique decided fastest for F frames at level n, by image size and cache state")
    rounds, orbit = decisions[0]["rounds"], next(r["spec"]["frames"] for r in records if r.get("ok"))
    few = (f" (fewer than rules.toml's {rules.CROSSOVER['processes']}: too few to decide, so every cell says not "
           f"decided)" if rounds < rules.CROSSOVER["processes"] else "")
    doc.p(f"How it was measured: each technique at each level in a fresh process per run, "
          f"{rounds} process{'es' if rounds != 1 else ''} a case{few} (rules.toml `[crossover]`, fixed before the run), in shuffled "
          f"rounds: `renderers.open`, then an orbit of {orbit} cameras. **cold**: Mesa's shader cache off, "
          f"every compile paid (a first run); **warm**: the caches a one-frame priming run filled (any later run). "
          f"A path of F frames costs, in each process, the open, the first frame's whole call (colour included) "
          f"and F - 1 later calls at that process's median later call: measured parts, nothing fitted or "
          f"extrapolated. March draws each level at the error budget's eps where its tuning reached it "
          f"({_reached_words(summaries, decisions)}; status mismatch <= "
          f"{rules.BUDGET_MISMATCH_PCT}% of sampled pixels, depth p99 <= {rules.BUDGET_DEPTH_REL_P99} against the "
          f"exact reference). A cell's technique is **faster** than another when a t-test on the rounds' log ratios "
          f"of totals (every round runs every case once, so the two are paired by round, which cancels the "
          f"machine's drift between rounds) puts it ahead by more than the {100 * rules.MARGIN:.0f}% margin, "
          f"Holm-corrected over the "
          f"{len(decisions[0]['tests'])} tests of its map; **not decided** otherwise: *within the margin* where "
          f"the equivalence test (TOST) passes, *too noisy* where neither does.")
    return decisions


def detail_section(doc, decisions) -> None:
    """The crossovers pair by pair and every case's parts: what the answer and its maps were read from."""
    summaries = [s for d in decisions for s in d["cases"]]
    doc.h(DETAIL)
    doc.p("Each pair of techniques at every level both drew, F by F (values of F with the same verdicts said once); "
          "the ratio of path totals a / b at each level for the first F named.")
    doc.bullets(crossover.findings(decisions))
    doc.h("Each technique's parts, level by level", 3)
    doc.table(["technique", "n", "size", "caches", "eps", "setup", "first frame (open + call)", "later frame",
               *[f"F = {F}" for F in crossover.FRAMES], "processes (under load)"],
              [_row(s) for s in sorted(summaries, key=lambda s: (s["size"][0], s["label"], s["method"], s["n"]))])
    short = unreached(summaries)
    if short:
        eps = {(s["n"], tuple(s["size"])): s["eps"] for s in summaries if s["match"]}
        doc.p("Not within the error budget: march at " + ", ".join(
            f"n = {n} ({w}x{h}, eps {eps[(n, (w, h))]:.3g})" for n, (w, h) in short)
            + ": the eps tuning's bracket (64x below the default eps) ended before the budget was met, so these "
              "levels are drawn coarser than the others; their eps cells say so.")
    only = sorted({n for d in decisions for n in d["march_only"]})
    if only:
        doc.p(f"March alone at n = {', '.join(map(str, only))}: the mesh methods' 4 x 4^n triangles (at n = 12, "
              f"67 million) outgrow the main command's time and memory, so no pair is compared there; the table "
              f"gives march's cost, which grows with the folds, not the triangles.")


def _reached_words(summaries, decisions) -> str:
    """Where march's eps tuning met the error budget: 'every level of the maps; not at n = 16 (600x600), ...'."""
    missed = unreached(summaries)
    in_maps = [(n, size) for n, size in missed
               if any(n in d["levels"] and tuple(d["size"]) == size for d in decisions)]
    said = "every level of the maps" if not in_maps else "not at " + ", ".join(
        f"n = {n} ({w}x{h}) of the maps" for n, (w, h) in in_maps)
    rest = [(n, size) for n, size in missed if (n, size) not in in_maps]
    return said + ("" if not rest else "; not at " + ", ".join(f"n = {n} ({w}x{h})" for n, (w, h) in rest)
                   + ", march-only levels")


def _cell(v) -> str:
    """A time with its interval, the interval in the centre's unit: '347 ms [310-389]', '1.58 s [1.1-2.27]'."""
    low, high = v["ci95"] or (math.nan, math.nan)
    if not (math.isfinite(low) and math.isfinite(high)):
        return ms(v["center"])
    scale = 1e3 if ms(v["center"]).endswith(" ms") else 1.0
    return f"{ms(v['center'])} [{low * scale:.3g}-{high * scale:.3g}]"


def _row(s) -> list:
    eps = "-" if s["eps"] is None else f"{s['eps']:.3g}" + (
        " (budget not reached)" if (s["match"] or {}).get("reached") is False else "")
    return [s["method"], s["n"], f"{s['size'][0]}x{s['size'][1]}", s["label"], eps, _cell(s["setup"]),
            _cell(s["first"]), _cell(s["later"]), *[_cell(s["total"][F]) for F in crossover.FRAMES],
            f"{s['rounds']} ({s['under_load']})"]
