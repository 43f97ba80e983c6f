"""Repetition (copies of the tetrahedron): setup and render against the copies, and the claim that march's modulo
runs at nearly the same speed."""
from __future__ import annotations

import time

from renderers import OURS
from renderers.meshes import MeshTooLarge
from renderers.registry import MESH_METHODS, check_feasible
from scenes import Scene, repetition_camera
from scenes.effects import parse
from scenes.status import HIT

from ... import rules
from ...claims.protocol import DOES_NOT_HOLD, HOLDS, IN_PART, NOT_DECIDED, TIMED_OUTCOMES, Measured, number
from ..costs import MOST_COPIES, time_text
from ..costs import cell as timed_cell
from ..costs import extra as timed_extra
from ..unit import Effect, Row, claim, timed

NAME = "repeat"
ROWS = (Row("repeat:16", "repeat:16"),)
COPIES = (1, 4, 16, 64, 256, 1024, MOST_COPIES)
# A repetition case whose setup + render passes this is the technique's last.
BUDGET_S = 60.0
# Ours that copy the mesh (or draw it once per copy): their copies must fit in memory, their draws in time.
MESH_OURS = tuple(m for m in OURS if m in MESH_METHODS)


def repetition(n: int = 6, size=(600, 600), copies=COPIES, repeats: int = 2, budget_s: float = BUDGET_S,
               progress=print) -> list:
    """Setup and render against copies, per technique; a mesh method stops at its memory or time limit."""
    rows, stopped = [], {}
    for count in copies:
        scene = Scene(n, repetition_camera(count, *size), effects=parse(f"repeat:{count}"))
        for method in OURS:
            if method in stopped:
                continue
            row = {"copies": count, "method": method}
            if method in MESH_OURS:
                try:
                    check_feasible(method, scene)  # trace's copies must fit in memory, raster's draws in time
                except (MeshTooLarge, ValueError) as error:
                    reason = "out of memory" if isinstance(error, MeshTooLarge) else "too many triangles"
                    stopped[method] = row["stopped"] = f"{reason}: {error}"
                    rows.append(row)
                    continue
            progress(f"effects: repeat:{count} by {method} ...")
            started = time.perf_counter()
            frame, render_s, setup_s = timed(method, scene, {}, repeats)
            row.update(render_s=render_s, setup_s=setup_s, triangles=frame.stats.get("triangles", 0),
                       scene_bytes=frame.stats.get("scene_bytes", 0), hits=int((frame.status == HIT).sum()))
            if (time.perf_counter() - started) / repeats > budget_s:
                # Measured, and the last: the row says why nothing larger follows.
                stopped[method] = row["stopped"] = f"past the {budget_s:.0f} s budget per frame at {count} copies"
            rows.append(row)
    return rows


def repetition_growth(rows: list, method: str) -> dict | None:
    """One technique's repetition rows from its fewest copies to its most: the two rows, the render ratio
    between them and where (and why) it stopped, if it did; None if it measured none."""
    measured = sorted((r for r in rows if r["method"] == method and "render_s" in r), key=lambda r: r["copies"])
    if not measured:
        return None
    stopped = next((r["stopped"] for r in rows if r["method"] == method and r.get("stopped")), None)
    return {"first": measured[0], "last": measured[-1], "stopped": stopped,
            "render_ratio": measured[-1]["render_s"]["median"] / measured[0]["render_s"]["median"]}


def mesh_repetition_text(rows: list) -> str:
    """The mesh methods' repetition in words: render growth and setup at their most copies, and any stop."""
    from ...report.doc import ms

    parts = []
    for method in MESH_OURS:
        growth = repetition_growth(rows, method)
        if growth:
            last = growth["last"]
            parts.append(f"{method} x{growth['render_ratio']:.1f} render and {ms(last['setup_s']['median'])} setup "
                         f"at {last['copies']} copies"
                         + (f", then {growth['stopped'].split(':')[0]}" if growth["stopped"] else ""))
    return "; ".join(parts)


def plot(rows, path) -> None:
    """Setup and render time against the number of copies (log-log), each technique until it stops."""
    from ...report.plots import COLORS, figure

    def draw(fig):
        setup_ax, render_ax = fig.subplots(1, 2)
        for method in OURS:
            mine = [r for r in rows if r["method"] == method and "render_s" in r]
            if not mine:
                continue
            copies = [r["copies"] for r in mine]
            for ax, key in ((setup_ax, "setup_s"), (render_ax, "render_s")):
                ax.loglog(copies, [max(r[key]["median"], 1e-4) for r in mine], "o-", color=COLORS[method], label=method)
        for ax, title in ((setup_ax, "setup (s)"), (render_ax, "render (s)")):
            ax.set_xlabel("copies of the tetrahedron")
            ax.set_title(title)
            ax.legend(fontsize=8)

    figure(path, draw, size=(8.0, 3.4))


SEED_MODULO = "Suddenly, we have an infinite number of spheres, and it runs at nearly the same speed."
MODULO_RULE = ("Judged on march's render at the most copies against one copy (each from the repetition's camera, every "
               "copy in frame), timed in the effects' fresh processes and paired inside each: the ratio of geometric "
               "means with its Student t interval over the processes. Holds when the whole interval is at most "
               "rules.toml's modulo_holds (\"nearly the same speed\", its upper end); in part when the whole interval "
               "lies above modulo_holds and at most modulo_in_part; does not hold when the whole interval lies above "
               "modulo_in_part; not decided otherwise (an interval across a threshold).")


def modulo_verdict(ratio_low: float, ratio_high: float) -> str:
    """:data:`MODULO_RULE` on the interval ends of march's render ratio, most copies over one."""
    if ratio_high <= rules.MODULO_HOLDS:
        return HOLDS
    if ratio_low > rules.MODULO_IN_PART:
        return DOES_NOT_HOLD
    if ratio_low > rules.MODULO_HOLDS and ratio_high <= rules.MODULO_IN_PART:
        return IN_PART
    return NOT_DECIDED


def modulo(record) -> Measured:
    copies = MOST_COPIES
    ratio = timed_extra(record["costs"], "march", f"repeat:{copies}", "repeat:1")["render_s"]
    low, high = ratio["ci"]
    most, one = (timed_cell(record["costs"], "march", e)["render_s"] for e in (f"repeat:{copies}", "repeat:1"))
    return Measured({"render_ratio": ratio["ratio"], "ratio_low": low, "ratio_high": high, "copies": copies,
                     "processes": ratio["processes"]},
                    f"march: {copies} copies render in {time_text(most)} against {time_text(one)} for 1 copy "
                    f"(x{ratio['ratio']:.2f} [{low:.2f}-{high:.2f}], {ratio['processes']} fresh processes, paired); "
                    "in one process, " + mesh_repetition_text(record["repetition"]))


MODULO = claim("modulo", "000", SEED_MODULO, MODULO_RULE, modulo,
               lambda d: modulo_verdict(number(d["ratio_low"]), number(d["ratio_high"])), outcomes=TIMED_OUTCOMES)

UNIT = Effect(NAME, ROWS, claims=(MODULO,))
