"""The report's plots, each drawn from pooled sweep records onto a matplotlib Figure (no pyplot)."""
from __future__ import annotations

import numpy as np

from ...stats import pareto
from . import costs, verdicts

COLORS = {"raster": "tab:blue", "trace": "tab:orange", "march": "tab:green"}
ERRORS = (("mismatch_pct", "status mismatch vs exact (%): centre-ray settings"),
          ("coverage_mae", "coverage error on shared edge pixels: all settings"))


def figure(path, draw, size=(7.0, 4.2)) -> None:
    from matplotlib.figure import Figure  # no pyplot: no global backend, no GUI state

    fig = Figure(figsize=size, dpi=100)
    draw(fig)
    fig.tight_layout()
    fig.savefig(path)


def level_axis(ax) -> None:
    """The x axis of a plot against n: whole levels only, labelled in words."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("level n (iterations)")


def time_axis(ax, label: str) -> None:
    """A log y axis of seconds, its ticks written as people read them (0.5 ms, 20 ms, 1.2 s)."""
    from matplotlib.ticker import FuncFormatter

    from .doc import ms

    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: ms(v) if v > 0 else "0"))
    ax.set_ylabel(label)


def _errorbars(ax, rows, color, label, fmt="o"):
    ns = [row["n"] for row in rows]
    med = np.array([row["median"] for row in rows])
    low = med - np.array([row["ci95"][0] for row in rows])
    high = np.array([row["ci95"][1] for row in rows]) - med
    ax.errorbar(ns, med, yerr=[np.maximum(low, 0), np.maximum(high, 0)], fmt=fmt, color=color, ms=4,
                capsize=2, label=label)


def plot_cost(records, path) -> None:
    """Setup and render against n, medians with 95% intervals, and the fixed + per-unit fits."""
    fitted = costs.fits(records)

    def draw(fig):
        for col, key, title in ((1, "setup_s", "setup (mesh, copy, BVH, compile, upload, JIT)"),
                                (2, "render_s", "render (the one span)")):
            ax = fig.add_subplot(1, 2, col)
            for method, color in COLORS.items():
                rows = costs.series(records, method, key)
                if not rows:
                    continue
                _errorbars(ax, rows, color, method)
                f = fitted[method][key]
                if f["residuals"]:
                    unit = "tri" if f["per"] == "triangle" else "level"
                    ax.plot([r["n"] for r in f["residuals"]], [max(r["fitted_s"], 1e-6) for r in f["residuals"]], "-",
                            color=color, alpha=0.5,
                            label=f"{method}: {f['fixed_s'] * 1e3:.3g} ms + {f['rate_s'] * 1e9:.3g} ns/{unit}")
            time_axis(ax, f"{title.split(' (')[0]} time (95% interval)")
            level_axis(ax)
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=6)
        fig.suptitle("One-shot cost against n: the mesh's setup and render grow with its triangles, march's with "
                     "its folds", fontsize=10)
    figure(path, draw, (11, 4.6))


def plot_total(records, path) -> None:
    """Total time (setup + render) against n for the three, with march's crossovers marked."""
    def draw(fig):
        ax = fig.add_subplot(1, 1, 1)
        for method, color in COLORS.items():
            rows = costs.series(records, method, "total_s")
            if rows:
                _errorbars(ax, rows, color, method, fmt="o-")
        for method in costs.OUR_MESH_METHODS:
            found = costs.crossover(records, method, "total_s", decisions=verdicts.of(records))
            if found["crossover_n"] is not None:
                ax.axvline(found["crossover_n"] - 0.5, color=COLORS[method], ls="--", alpha=0.6,
                           label=f"march faster than {method} from n = {found['crossover_n']}")
        time_axis(ax, "total time of one frame from scratch")
        level_axis(ax)
        ax.set_title("A still frame from scratch (setup + render), one-shot: who is ahead at each level", fontsize=9)
        ax.legend(fontsize=7)
    figure(path, draw, (8, 4.6))


def plot_memory(records, path) -> None:
    """The scene's memory (the frame's ``scene_memory``, by what holds it) and the process's peak RSS above its floor."""
    def draw(fig):
        ax = fig.add_subplot(1, 1, 1)
        for method, color in COLORS.items():
            rows = costs.default_cases(records, method)
            if not rows:
                continue
            ns = [r["spec"]["n"] for r in rows]
            measured = [r for r in rows if r.get("scene_memory_bytes") is not None]  # records before it: none
            ax.semilogy([r["spec"]["n"] for r in measured], [max(r["scene_memory_bytes"], 1) for r in measured], "o-",
                        color=color, label=f"{method} scene memory")
            # records made before the figure was renamed call it scene_peak_bytes
            above = [max(r.get("process_peak_above_floor_bytes", r.get("scene_peak_bytes")) or 0, 1) for r in rows]
            ax.semilogy(ns, above, "x--", color=color, alpha=0.6,
                        label=f"{method} process peak RSS above its floor (transients included)")
        level_axis(ax)
        ax.set_ylabel("bytes")
        ax.set_title("Memory against n: the mesh's grows 4x a level, march's not at all", fontsize=9)
        ax.legend(fontsize=7)
    figure(path, draw)


def plot_pareto(points, path, axis_of) -> None:
    """Render time against error, one panel per error axis; hollow markers are anti-aliased settings.

    ``axis_of(record)`` names the axis a setting is judged on: centre-ray
    settings on status mismatch, anti-aliased ones on coverage error.
    """
    def draw(fig):
        for col, (key, label) in enumerate(ERRORS, 1):
            ax = fig.add_subplot(1, len(ERRORS), col)
            for method, color in COLORS.items():
                mine = [r for r in points if r["spec"]["method"] == method and (r.get("error") or {}).get(key) is not None
                        and (key == "coverage_mae" or axis_of(r) == key)]
                if not mine:
                    continue
                # A zero has no place on a log axis: draw it at half the sample's resolution.
                floor = {"mismatch_pct": 50.0 / max(r["error"]["samples"] for r in mine)}.get(key, 1e-4)
                xy = [(r["timing"]["render_s"]["median"], max(r["error"][key], floor)) for r in mine]
                for r, (x, y) in zip(mine, xy):
                    t = r["timing"]["render_s"]
                    low, high = t.get("ci95") or (t["min"], t["max"])
                    hollow = axis_of(r) == "coverage_mae"
                    ax.errorbar([x], [y], xerr=[[x - low], [high - x]], fmt="o", ms=5 if not r["spec"]["settings"] else 4,
                                color=color, mfc="white" if hollow else color, alpha=0.8)
                    if not r["spec"]["settings"]:
                        ax.plot([x], [y], "*", color=color, ms=13, markeredgecolor="k")
                front = [xy[i] for i in pareto(xy)]
                ax.plot(*zip(*front), "-", color=color, alpha=0.5, label=method)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("render time per frame (median, 95% CI; s)")
            ax.set_ylabel(label, fontsize=8)
            ax.legend(fontsize=7, title="* default, hollow anti-aliased", title_fontsize=7)
    figure(path, draw, (12, 4.4))


def plot_steps(records, path) -> None:
    rows = [r for r in costs.default_cases(records, "march") if r.get("steps")]
    chosen = [r for r in rows if r["spec"]["n"] in (0, 4, 8, 16, 24)] or rows[:4]

    def draw(fig):
        ax = fig.add_subplot(1, 1, 1)
        for r in chosen:
            counts = np.asarray(r["steps"]["histogram"], dtype=float)
            counts[0] = 0.0
            if counts.sum():
                ax.semilogy(np.arange(len(counts)), counts / counts.sum(), label=f"n = {r['spec']['n']}")
        ax.set_xlabel("steps per ray")
        ax.set_ylabel("fraction of rays that enter the sphere")
        ax.set_xlim(0, 200)
        ax.legend(fontsize=8)
    figure(path, draw)
