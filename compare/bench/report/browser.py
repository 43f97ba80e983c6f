"""The report's "measured in a browser" section: the demo page's browser sweeps (raster and march drawn live in
WebGL2 over the levels), one GPU a row group, never pooled with the CPU figures of the rest of the report."""
from __future__ import annotations

import re
import statistics

from ...inputs import crop
from .doc import cell
from .plots import COLORS, figure, level_axis

HEADING = "Measured in a browser"
# WebGL drawn on the CPU: the renderer string names a software rasterizer.
SOFTWARE = ("swiftshader", "llvmpipe", "softpipe", "software", "microsoft basic render")


def plain(text: str, limit: int = 120) -> str:
    """A string from the file as report text: no Markdown or HTML markup (links, tables, code), one line, cropped."""
    return crop(re.sub(r"[\[\]`|*<>\\_#]", " ", " ".join(str(text).split())), limit)


def device(record: dict) -> str:
    """What drew the frames: the renderer string, and whether it is a CPU (software WebGL) or a GPU."""
    software = any(word in record["renderer"].lower() for word in SOFTWARE)
    return f"{plain(record['renderer'])} ({'a CPU: software WebGL' if software else 'a GPU'})"


def medians(record: dict) -> dict:
    """``{(technique, n): median frame ms}`` of one sweep."""
    return {(r["technique"], r["n"]): statistics.median(r["frame_ms"]) for r in record["runs"]}


def lead(record: dict) -> str:
    """Which technique's median frame is shorter at each level both drew, in words: where the lead changes, or
    that one leads at every level."""
    found = medians(record)
    levels = sorted(n for t, n in found if t == "march" and ("raster", n) in found)
    if not levels:
        return "raster and march share no level"
    leader = {n: "march" if found[("march", n)] < found[("raster", n)] else "raster" for n in levels}
    changes = [n for a, n in zip(levels, levels[1:]) if leader[n] != leader[a]]
    if not changes:
        return f"{leader[levels[0]]} faster at every level both drew (n = {levels[0]}-{levels[-1]})"
    return "; ".join(f"{leader[n]} faster from n = {n}" for n in [levels[0], *changes])


def section(doc, records: list, out_dir=None) -> None:
    """One table per browser sweep (one GPU each) and, with ``out_dir``, a plot of fps against n for all of them."""
    doc.h(HEADING)
    doc.p("The demo page's browser sweep (`python -m compare serve`, the Sweep button): raster (the level-n mesh as "
          "instanced tetrahedra) and march (the project's lit marcher, translated to GLSL ES) drawn live in WebGL2 "
          "at one size along a short orbit, each level's frames timed by the GPU's timer query where the browser "
          "has one, else by the wall time until the frame is finished (a pixel read back). One run of a few frames "
          "in one browser: medians to read, not decided by any test, and never pooled with the CPU figures above "
          "(another device, another driver).")
    for k, record in enumerate(records, 1):
        width, height = record["size"]
        timer = "GPU timer query" if record["timer"] == "gpu" else "wall time to a finished frame (no GPU timer query)"
        doc.p(f"Browser {k}: {device(record)}, vendor {plain(record['vendor'])}, {width}x{height}, "
              f"{record['frames']} frames a level, timer: {timer}, {plain(record['date'], 40)}. Lead by median "
              f"frame: {lead(record)}.")
        found = medians(record)
        runs = {(r["technique"], r["n"]): r for r in record["runs"]}
        rows = []
        for n in sorted({n for _, n in found}):
            row = [n]
            for technique in ("raster", "march"):
                run = runs.get((technique, n))
                if run is None:
                    row += ["-", "-"]
                    continue
                row += [f"{cell(found[(technique, n)])} [{cell(min(run['frame_ms']))}-{cell(max(run['frame_ms']))}]",
                        cell(1000.0 / found[(technique, n)])]
            row += [cell(runs[("raster", n)]["triangles"]) if ("raster", n) in runs else "-",
                    cell(runs[("march", n)]["steps_per_pixel"]) if ("march", n) in runs else "-"]
            rows.append(row)
        doc.table(["n", "raster frame ms, median [min-max]", "raster fps", "march frame ms, median [min-max]",
                   "march fps", "triangles", "march steps a pixel"], rows)
        if record.get("refused"):
            doc.p("Refused by the browser: " + "; ".join(f"{r['technique']} at n = {r['n']} ({plain(r['reason'])})"
                                                       for r in record["refused"]) + ".")
    if out_dir is not None:
        figure(out_dir / "browser.png", lambda fig: _plot(fig, records))
        doc.img("browser.png", "frames per second against n in each browser, raster and march")


def _plot(fig, records) -> None:
    ax = fig.add_subplot(1, 1, 1)
    styles = ("-o", "--s", ":^", "-.d")
    for k, record in enumerate(records):
        found = medians(record)
        for technique in ("raster", "march"):
            levels = sorted(n for t, n in found if t == technique)
            ax.plot(levels, [1000.0 / found[(technique, n)] for n in levels], styles[k % len(styles)],
                    color=COLORS[technique], label=f"{technique}, browser {k + 1}")
    ax.set_yscale("log")
    ax.set_ylabel("frames per second (median frame)")
    level_axis(ax)
    ax.legend(fontsize=8)
