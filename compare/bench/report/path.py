"""The report's camera-path section: a kept renderer along an orbit, from ``python -m compare path`` records."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import rules
from ..path import summary as path_summary
from ..path.camera_path import FRAMES, RESULTS
from .plots import figure, level_axis

SECTION = "The camera path: a renderer kept along an orbit"
STYLE = {"raster": ("tab:blue", "-"), "trace": ("tab:orange", "-"), "march": ("tab:green", "-"),
         "peer-open3d": ("tab:orange", ":"), "peer-mitsuba": ("tab:red", ":"), "peer-numba-march": ("tab:green", ":"),
         "peer-vtk": ("tab:blue", ":")}


def load(path_dir) -> list[dict]:
    """The finished runs of a camera-path results folder (priming runs left out); ValueError if it holds none."""
    from ..runs import sweep as sweeps

    if not (Path(path_dir) / RESULTS).is_file():
        raise ValueError(f"--path {path_dir} holds no {RESULTS}: run `python -m compare path --out {path_dir}` first")
    return [r for r in sweeps.load(path_dir) if not r.get("priming")]


def plot_fps(summaries, out) -> None:
    """Sustained frames per second with colour against n, cold, each technique, with 60 fps marked."""
    def draw(fig):
        ax = fig.add_subplot(1, 1, 1)
        for method, (color, line) in STYLE.items():
            rows = sorted((s for s in summaries if s["method"] == method and s["label"] == "cold" and s["fps_call"]),
                          key=lambda s: s["n"])
            if not rows:
                continue
            ns = [s["n"] for s in rows]
            med = np.array([s["fps_call"]["center"] for s in rows])
            low = med - np.array([s["fps_call"]["ci95"][0] for s in rows])
            high = np.array([s["fps_call"]["ci95"][1] for s in rows]) - med
            ax.errorbar(ns, med, yerr=[np.maximum(low, 0), np.maximum(high, 0)], color=color, linestyle=line,
                        marker="o", ms=3, capsize=2, label=f"{method} ({rows[0]['renderer']})")
        ax.axhline(60, color="grey", lw=0.8, linestyle="--", label="60 fps")
        ax.set_yscale("log")
        level_axis(ax)
        ax.set_ylabel("frames per second, colour included")
        ax.set_title("A kept renderer along an orbit, caches cold: who stays above 60 fps, and to which n", fontsize=9)
        ax.legend(fontsize=6)
    figure(out, draw, (7.0, 4.2))


def section(doc, records, out_dir: Path) -> list[dict]:
    """The camera-path section from ``records``; returns the summaries (the real-time claims read them)."""
    summaries = path_summary.summarise(records)
    doc.h(SECTION)
    if not summaries:
        doc.p("No camera-path run finished: " + "; ".join(f"{r['spec']['method']} n={r['spec']['n']}: {r.get('error')}"
                                                         for r in records[:5]))
        return summaries
    first = records[0]["spec"]
    rounds = max(s["rounds"] for s in summaries)
    doc.p(f"`python -m compare path`: each technique kept for its level (`renderers.open`) draws an orbit of "
          f"{first['frames']} frames at {first['size'][0]}x{first['size'][1]} (a full turn about the y axis at the "
          f"default camera's height and distance), in a fresh process per run, {rounds} round{'s' if rounds != 1 else ''} in shuffled order. "
          f"A path of F frames is a run's first F frames; its total is the open plus their whole calls (F = "
          f"{', '.join(map(str, FRAMES))}). Setup is what the first frame built: **cold** with Mesa's shader cache "
          f"off and Dr.Jit's kernel cache empty, **warm** with both caches filled by a one-frame priming run "
          f"(numba compiles in every process either way). Sustained fps with colour = the frames after the first "
          f"over the sum of their whole calls (`call_s`, the colour image included), the figure the real-time "
          f"claim is judged on; fps by span = the same frames over their spans (`render_s`). Each round is a fresh "
          f"process: geometric means of the rounds' values with Student t 95% intervals over the rounds"
          f"{' (fewer than ' + str(rules.PROCESSES) + ' rounds: wide intervals, and no rank test can decide)' if rounds < rules.PROCESSES else ''}. A renderer named OneShot keeps nothing yet "
          f"and builds on every frame (its later setups count them).")
    plot_fps(summaries, out_dir / "path_fps.png")
    doc.img("path_fps.png", "sustained frames per second with colour against n on the camera path")
    doc.table(list(path_summary.rows(summaries)[0]), [list(r.values()) for r in path_summary.rows(summaries)])
    realtime = path_summary.realtime(summaries)
    if realtime:
        goal = rules.REALTIME
        doc.p(f"Real time, seed 001's bar: sustained fps with colour at n = {goal['level']}, "
              f"{goal['size'][0]}x{goal['size'][1]}, cold (the later frames' rate), against {goal['fps']:g} fps; met or missed where the "
              "whole interval over the rounds lies on one side (rules.toml's [realtime]).")
        doc.table(list(realtime[0]), [list(r.values()) for r in realtime])
    found = path_summary.crossovers(summaries)
    if found:
        doc.p("Still frame against animation: at each measured F, whose path total is lower by more than "
              f"rules.toml's {100 * rules.MARGIN:.0f}% margin (rank tests on the rounds' totals, Holm-corrected over "
              f"the {sum(len(c['tests']) for c in found)} comparisons of "
              f"this section; 'not decided' where the corrected p-value is above {rules.ALPHA}), the ratio of totals "
              "with its interval, and the path length from which the lead changes (from the centres: total(F) = the "
              "still frame + (F - 1) x the later frame).")
        doc.bullets(path_summary.crossover_sentence(c) for c in found)
    failed = [r for r in records if not r.get("ok")]
    if failed:
        doc.p("Runs that did not finish: " + "; ".join(
            f"{r['spec']['method']} n={r['spec']['n']} {r['spec']['label']} ({r['error']})" for r in failed))
    return summaries
