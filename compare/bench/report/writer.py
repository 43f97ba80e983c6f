"""The benchmark report: what ``python -m compare report [--quick]`` writes (:func:`write`):
``reports/<name>/README.md`` and ``index.html`` with the same content. Every figure comes from this run; every
ranking rests on the family of Holm-corrected rank tests of :mod:`compare.bench.report.verdicts`, every rule
on ``rules.toml`` (its hash printed).
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from renderers import OURS, render_each
from renderers.frame import SPAN
from renderers.registry import PEER_DIFFERENCES, PEER_OF, technique

from ...io import replace_folder, scratch_beside
from ...stats import FASTER, NOT_DECIDED, SLOWER
from .. import rules
from ..claims import costs as cost_claims
from ..claims import registry as claims
from ..claims.protocol import CLAIMS_SECTION, FACTS_SECTION, NOT_MEASURED, Inputs
from ..path import crossover, reconcile
from ..runs import error_budget, machines, record_files
from ..runs import sweep as sweeps
from ..runs.code_versions import check_inputs, code_sentence, code_versions, refuse_mixed
from . import costs, plots, verdicts
from . import crossover as report_crossover
from . import path as report_path
from .doc import Doc, link, ms, spread_cell, timing_cell
from .plots import COLORS, figure

# The peers the findings name (each against ours at its defaults); the table holds them all.
FINDING_PEERS = ("peer-trimesh", "peer-pyrender", "peer-glsl-march", "peer-open3d", "peer-mitsuba", "peer-numba-march",
                 "peer-vtk")


def ok(records, group=None, method=None):
    return [r for r in records if r.get("ok") and (group is None or r["spec"]["group"] == group)
            and (method is None or r["spec"]["method"] == method)]


def setting_label(spec) -> str:
    return ", ".join(f"{k}={v}" for k, v in spec["settings"].items()) or "default"


def antialiased(record) -> bool:
    s = record["spec"]["settings"]
    multisample = technique(record["spec"]["method"]).multisample
    return s.get("supersample", 1) > 1 or (multisample is not None and s.get(multisample, True))


def error_axis(record) -> str:
    """The error a setting is judged on: coverage error where it anti-aliases, centre-ray status mismatch otherwise."""
    return "coverage_mae" if antialiased(record) else "mismatch_pct"


def err(record, key):
    """An error figure of a pooled record, None where its error was not measured (its first round failed)."""
    return (record.get("error") or {}).get(key)


def showcase(n, size, out_dir):
    """Render the three techniques and the exact reference once, and the picture of them.

    The status differences are ringed, and each panel carries a zoom inset of
    its densest 40 x 40 window enlarged 4x, so a dozen differing pixels among
    360,000 can be found by eye.
    """
    from matplotlib.patches import Rectangle

    from renderers import exact
    from scenes import Scene, view_camera

    from ... import maps
    from ...score import compare_frames

    scene = Scene(n, view_camera(*size))
    frames = render_each(OURS, scene)
    reference = exact.render(scene)
    summaries = {}

    def draw(fig):
        for col, (method, frame) in enumerate(frames.items()):
            ax = fig.add_subplot(2, 4, col + 1)
            ax.imshow(frame.color)
            ax.set_title(method, fontsize=9)
            ax.axis("off")
            summary, found = compare_frames(frame, reference, flip=False)
            summaries[method] = summary
            ax = fig.add_subplot(2, 4, col + 5)
            differ = found["status"]
            picture = maps.marked_differences(maps.diff_maps(frame, reference)["status"], differ)
            ax.imshow(picture)
            r, c = maps.densest_window(differ, 40)
            inset = ax.inset_axes([0.62, 0.62, 0.38, 0.38])
            inset.imshow(np.kron(picture[r:r + 40, c:c + 40], np.ones((4, 4, 1), dtype=np.uint8)))
            inset.set_xticks([])
            inset.set_yticks([])
            ax.add_patch(Rectangle((c, r), 40, 40, fill=False, edgecolor="yellow", lw=0.8))
            ax.set_title(f"vs exact: {summary['status']['count']} px differ (ringed; inset 4x)", fontsize=8)
            ax.axis("off")
        ax = fig.add_subplot(2, 4, 4)
        ax.imshow(reference.color)
        ax.set_title("exact (float64)", fontsize=9)
        ax.axis("off")
        ax = fig.add_subplot(2, 4, 8)
        steps = frames["march"].steps
        im = ax.imshow(steps, cmap="magma", vmax=max(1, np.percentile(steps, 99.5)))
        fig.colorbar(im, ax=ax, fraction=0.046, label="steps")
        ax.set_title(f"march steps per pixel (max {steps.max()})", fontsize=8)
        ax.axis("off")
    figure(out_dir / "images.png", draw, (13, 6.6))
    return summaries


# ---------------------------------------------------------------- the sections

HOW_MEASURED = "How this report was measured"


def title(quick: bool, kind: str) -> str:
    return f"Sierpinski tetrahedron: raster vs trace vs march ({'quick' if quick else kind} grid)"


def header(doc, records, machine, quick, held, kind="default") -> None:
    rounds = sorted({r.get("rounds", 1) for r in ok(records)}) or [1]
    repeats = max((r.get("repeats", 1) for r in ok(records)), default=1)
    decided = verdicts.of(records)
    runs = sum(r.get("rounds", 1) for r in ok(records))
    loaded = sum(r.get("under_load", 0) for r in ok(records))
    between = [r["timing"]["render_s"].get("between_cv") for r in ok(records)]
    between = [b for b in between if b is not None]
    command = "python -m compare report" + (" --quick" if quick else f" --grid {kind}" if kind != "default" else "")
    doc.h(HOW_MEASURED)
    doc.p(f"Generated {machine.get('date')} by `{command}` on "
          f"{machine.get('cpu')} ({machine.get('cores')} cores), GL: {machine.get('gl', {}).get('GL_RENDERER')}. "
          f"Every number below was measured in this run. Each case ran in "
          f"{'-'.join(map(str, (rounds[0], rounds[-1]))) if len(rounds) > 1 else rounds[0]} fresh processes, one per "
          f"round, the rounds in shuffled order, {repeats} timed repeats after a warm-up each"
          + (" (the quick grid: too few processes for any corrected comparison to decide; every comparison below "
             "says not decided)" if quick else "")
          + ". A time is the typical process's: the geometric mean of the processes' medians, with its Student t 95% "
          "interval over the processes in brackets (the process is the unit: a simulation of this scheme in "
          "tests/compare/test_process_statistics.py covers 94.8-95.0%); the spread between processes and within one "
          f"is given beside it (median between-process spread here {100 * float(np.median(between)) if between else float('nan'):.0f}%). "
          f"One is called faster than another only where Mann-Whitney tests on the process medians, Holm-corrected "
          f"over the report's family of {decided.size} comparisons (family-wise alpha {rules.ALPHA}), say it is "
          f"faster by more than rules.toml's {100 * rules.MARGIN:.0f}% margin (a smaller lead is one a machine's state "
          f"can reverse between runs), with the ratio and its 95% interval; otherwise \"not decided\", which is "
          f"never support for a rule. Sameness is decided only by an equivalence test (TOST) within the same margin. "
          f"Errors are against "
          f"the exact float64 reference on a pixel sample.")
    if kind == "default" and not quick:
        doc.p(f"This is the default grid, sized for the main command: it leaves out {sweeps.DEFAULT_LEAVES_OUT}. "
              f"`python -m compare report --grid full` measures them all.")
    doc.p(f"The rules (alpha, margins, thresholds, processes) are fixed in `compare/bench/rules.toml`, sha256 "
          f"`{rules.RULES_SHA256[:16]}`; every sweep record carries the hash it ran under. "
          f"{loaded} of {runs} case runs ran under load (load average above {rules.LOAD_PER_CORE:g} x the cores "
          f"before or after; each record holds the load, steal time, frequencies and thread counts around it); "
          f"llvmpipe ran with LP_NUM_THREADS = {(machine.get('child_env') or {}).get('LP_NUM_THREADS', 'unset')}.")
    doc.p(f"The timed span (`render_s`), the same words for every method and peer: {SPAN}. Setup (mesh build, "
          f"copy into Embree, BVH build, shader compile, upload, llvmpipe's JIT) is timed apart and added for the total.")
    doc.p(code_sentence(held))


def cost_section(doc, records, out_dir) -> None:
    doc.h("Cost against n")
    plots.plot_cost(records, out_dir / "cost.png")
    doc.img("cost.png", "setup and render time against n with fits")
    doc.p("What is plotted: the timed span (`render_s`) and setup, each frame built from scratch (the sweep's "
          "cases are one-shot renders). The whole call as a user times it (`call_s`: the one-shot render call, "
          "setup, span, the host-side colour image and the conversion outside the span) is in the table below "
          "beside them, and the camera path's section plots the sustained rate of kept renderers. "
          "Medians with 95% intervals; lines are least-squares fits of a fixed cost plus a cost per triangle "
          "(mesh methods) or per level (march), weighted so each level's relative error counts alike, drawn only "
          f"where {rules.FIT_MIN_LEVELS} levels carry them and the highest is held out to check them. Look at "
          "where the mesh methods' render curves bend upward from their fixed floor, and at march's slope.")
    rows, unfitted = [], []
    for method, keys in costs.fits(records).items():
        for key, f in keys.items():
            if not f["residuals"]:
                unfitted.append(f"{method} {key}: {f['reason']}")
                continue
            worst = max(f["residuals"], key=lambda r: abs(r["rel"]))
            held = f["held_out"]
            rows.append([method, key, ms(f["fixed_s"]), costs.rate_text(f), f"{f['r2']:.3f}",
                         f"{100 * worst['rel']:+.0f}% at n = {worst['n']}",
                         f"n = {held['n']}: measured {ms(held['measured_s'])}, predicted {ms(held['predicted_s'])} "
                         f"({100 * held['rel']:+.0f}%)"])
    if rows:
        doc.table(["method", "time", "fixed", "rate", "R^2", "largest residual", "held-out level"], rows)
    if unfitted:
        doc.p("Not fitted (the crossover grid above measures the levels; `--grid full` fits them): "
              + "; ".join(unfitted) + ".")
    plots.plot_total(records, out_dir / "total.png")
    doc.img("total.png", "total time against n with the crossovers")
    decided = verdicts.of(records)
    doc.p("Total time from scratch (setup + render) for the three, with the level from which march is faster "
          "marked. " + " ".join(costs.sentence(costs.crossover(records, m, "total_s", decisions=decided), m)
                                .capitalize() + " (total)." for m in costs.OUR_MESH_METHODS)
          + " On render alone: " + "; ".join(costs.sentence(costs.crossover(records, m, "render_s", decisions=decided),
                                                            m) for m in costs.OUR_MESH_METHODS) + ".")
    by_size = costs.crossover_by_size(records, decisions=decided)
    if len(by_size) > 1:
        doc.h("Crossover by image size", 3)
        doc.table(["size", "pixels", *(f"march against {m} (total), by n: verdict, march/{m} [95%]"
                                       for m in costs.OUR_MESH_METHODS)],
                  [[f"{w}x{h}", w * h, *(_verdict_cells(found[m]) for m in costs.OUR_MESH_METHODS)]
                   for (w, h), found in by_size.items()])
        doc.p(size_sentence(by_size))
    cost_table(doc, records)
    matched_table(doc, records)


def _mismatch_cell(record) -> str:
    pct, ci = err(record, "mismatch_pct"), err(record, "mismatch_pct_ci95")
    return "-" if pct is None else f"{pct:.3g}" + (f" [{ci[0]:.3g}-{ci[1]:.3g}]" if ci else "")


def matched_table(doc, records) -> None:
    """March at one error budget: each matched level's tuned eps, its recorded error and its times."""
    cases = costs.matched_cases(records)
    if not cases:
        return
    limits = error_budget.recorded(cases[0])
    doc.h("March at one error budget", 3)
    doc.p("The march-cost claim compares levels at one error, not one eps (a fixed eps thickens the dust more "
          "as n grows): before the sweep, each level's eps was tuned (bisection in log eps, "
          "compare/bench/runs/error_budget.py) to the loosest whose error against the exact reference, on the pixels "
          f"the case's error is measured on, is within the budget of rules.toml ({cost_claims.budget_words(limits)}). "
          "The error columns are the case's own, measured after its timed renders.")
    doc.table(["n", "eps (tuned from)", "mismatch % vs exact [95%]", "depth p99", "within the budget",
               "steps per hit", "render (span)", "total (setup + span)", "processes", "under load"],
              [[r["spec"]["n"], f"{r['spec']['settings']['eps']:.3g} ({r['spec']['match'].get('tuned_from', '-')})",
                _mismatch_cell(r), err(r, "depth_rel_p99"),
                "yes" if error_budget.within(r.get("error"), limits) else "NO",
                f"{r['steps']['mean_per_hit']:.1f}" if r.get("steps") else "-", timing_cell(r, "render_s"),
                timing_cell(r, "total_s"), r.get("rounds"), r.get("under_load", 0)] for r in cases])


def _verdict_cells(found) -> str:
    return "; ".join(f"n={n}: {v}, x{r[0]:.3g} [{r[1]:.3g}-{r[2]:.3g}]"
                     for n, v, r in zip(found["levels"], found["verdicts"], found["ratios"])) or "not measured"


def size_sentence(by_size) -> str:
    """Whether the verdicts on total time move with the image size, read off the crossover-by-size table.

    It moves where one level is decided one way at one size and the other way, or decided at one size and
    not at another; it does not move where every level measured at every size is decided alike at every
    size; else (a level decided nowhere) whether it moves is not decided.
    """
    common = sorted(set.intersection(*(set(found[m]["levels"]) for found in by_size.values() for m in found)))
    if len(by_size) < 2 or not common:
        return "Whether the verdicts move with the image size needs two sizes with common levels; this run has fewer."
    moved, undecided = [], []
    for m in costs.OUR_MESH_METHODS:
        for n in common:
            seen = {f"{w}x{h}": found[m]["verdicts"][found[m]["levels"].index(n)] for (w, h), found in by_size.items()}
            if len(set(seen.values())) > 1:
                moved.append(f"{m} at n = {n} (" + ", ".join(f"{size}: {v}" for size, v in seen.items()) + ")")
            elif set(seen.values()) == {NOT_DECIDED}:
                undecided.append(f"{m} at n = {n}")
    span = f"over the levels measured at every size (n = {', '.join(map(str, common))})"
    if moved:
        return f"The verdicts on total time move with the image size {span}: " + "; ".join(moved) + "."
    if undecided:
        return (f"Whether the verdicts on total time move with the image size is not decided {span}: not decided at "
                f"any size for " + "; ".join(undecided) + "; every other level is decided alike at every size.")
    return f"The verdicts on total time do not move with the image size {span}: each level is decided alike at every size."


def cost_table(doc, records) -> None:
    table = []
    for method in OURS:
        for r in sorted(ok(records, "cost", method), key=lambda r: r["spec"]["n"]):
            if r["spec"]["settings"]:
                continue
            table.append([method, r["spec"]["n"], r["triangles"], timing_cell(r, "setup_s"), timing_cell(r, "render_s"),
                          spread_cell(r, "render_s"), timing_cell(r, "total_s"),
                          timing_cell(r, "call_s") if "call_s" in r["timing"] else "-",
                          err(r, "mismatch_pct"), r.get("de_evals"), r.get("rounds"), r.get("under_load", 0)])
    doc.table(["method", "n", "triangles", "setup [95% CI]", "render (span)", "render spread between / within processes",
               "total (setup + span)", "whole call", "mismatch % vs exact", "DE evals", "processes", "under load"], table)
    failed = [r for r in records if not r.get("ok")]
    if failed:
        doc.p("Cases that did not finish: " + "; ".join(
            f"{r['spec']['method']} n={r['spec']['n']} ({r['error']})" for r in failed))


def speed_error_section(doc, records, out_dir) -> None:
    doc.h("Speed against error")
    points = [r for r in ok(records, "pareto") if r["spec"]["method"] in COLORS]
    if not points:
        return
    n, size = points[0]["spec"]["n"], points[0]["spec"]["size"]
    # Each technique's default at that level and size (the cost group's case where the pareto group has none):
    # all three on the plot, each setting beside its own default.
    for method in COLORS:
        if not any(r["spec"]["method"] == method and not r["spec"]["settings"] for r in points):
            points += [r for r in costs.default_cases(records, method, "cost", size) if r["spec"]["n"] == n][:1]
    plots.plot_pareto(points, out_dir / "pareto.png", error_axis)
    doc.img("pareto.png", "render time against error with Pareto fronts")
    doc.p(f"Level {n} at {size[0]}x{size[1]}; each point one setting at its render time (setup is paid once per "
          f"scene and shown above). Centre-ray settings are judged on status mismatch at pixel centres; "
          f"anti-aliased ones (supersampling, hollow markers) on coverage error, the mean |covered fraction - "
          f"exact| over one shared sample of edge pixels (the same pixels for every method: pixels whose centre "
          f"and corners disagree in the exact reference, covered by 8x8 exact rays).")
    decided = verdicts.of(records)

    def against_default(r):
        default = next((d for d in points if d["spec"]["method"] == r["spec"]["method"] and not d["spec"]["settings"]),
                       None)
        if default is None or default is r:
            return "-"
        found = decided.get(r, default, "render_s")
        return f"{found['verdict']}, x{found['ratio']:.3g} [{found['ratio_ci'][0]:.3g}-{found['ratio_ci'][1]:.3g}]"

    doc.table(["method", "setting", "axis", "render [95% CI]", "against the default", "mismatch %", "Wilson 95%",
               "coverage err", "depth rel p99", "steps/hit"],
              [[r["spec"]["method"], setting_label(r["spec"]), error_axis(r), timing_cell(r, "render_s"),
                against_default(r),
                err(r, "mismatch_pct"), "{:.2g}-{:.2g}".format(*(err(r, "mismatch_pct_ci95") or (float("nan"),) * 2)),
                err(r, "coverage_mae"), err(r, "depth_rel_p99"), (r.get("steps") or {}).get("mean_per_hit")]
               for r in sorted(points, key=lambda r: (r["spec"]["method"], r["timing"]["render_s"]["median"]))])
    doc.p(beats_the_default(points, decided))


def beats_the_default(points, decided) -> str:
    """Which settings beat their method's default: decided faster, and no worse on the error that fits them."""
    parts = []
    for method in COLORS:
        mine = [r for r in points if r["spec"]["method"] == method]
        default = next((r for r in mine if not r["spec"]["settings"]), None)
        if default is None:
            continue
        better, tied = [], 0
        for r in mine:
            if r is default:
                continue
            axis = error_axis(r)
            no_worse = err(r, axis) is not None and err(default, axis) is not None and err(r, axis) <= err(default, axis)
            verdict = decided.get(r, default, "render_s")["verdict"]
            if no_worse and verdict == FASTER:
                better.append(setting_label(r["spec"]))
            tied += verdict == NOT_DECIDED
        parts.append(f"{method}: " + (", ".join(better) + " beat the default" if better else "nothing beats the default")
                     + f" ({tied} of {len(mine) - 1} settings not decided against it in time)")
    return ("A setting beats its default when the corrected test decides it renders faster and it is no worse on its "
            "error axis. " + "; ".join(parts) + ".")


def peers_section(doc, records) -> None:
    doc.h("Peers, side by side in the same run")
    rows = []
    for r in ok(records, "peers"):
        ours_name = PEER_OF.get(r["spec"]["method"])
        if ours_name is None:
            continue  # ours configured like a peer (trace on one thread): a row of its own below
        same = [o for o in ok(records) if o["spec"]["method"] == ours_name and o["spec"]["n"] == r["spec"]["n"]
                and o["spec"]["size"] == r["spec"]["size"]]
        # Ours at its defaults (the cost group's case, with the most rounds), and configured like the peer.
        default = sorted((o for o in same if not o["spec"]["settings"]), key=lambda o: o["spec"]["group"] != "cost")
        alike = [o for o in same if o["spec"]["group"] == "peers"]
        for ours in default[:1] + alike:
            rows.append(_peer_row(r, ours, verdicts.of(records)))
    doc.table(["peer", "setting", "ours", "peer render", "our render", "peer/ours [95%]", "verdict (corrected test)",
               "peer mismatch %", "what differs"], rows)
    for r in records:
        if not r.get("ok") and r["spec"]["group"] == "peers":
            doc.p(f"Peer {r['spec']['method']} did not run: {r['error']}")


def _peer_row(peer, ours, decided) -> list:
    found = decided.get(peer, ours, "render_s")
    label = ours["spec"]["method"] + (f" ({setting_label(ours['spec'])})" if ours["spec"]["settings"] else "")
    return [peer["spec"]["method"], setting_label(peer["spec"]), label, timing_cell(peer, "render_s"),
            timing_cell(ours, "render_s"),
            f"{found['ratio']:.2f}x [{found['ratio_ci'][0]:.2f}-{found['ratio_ci'][1]:.2f}]",
            {SLOWER: "ours faster", FASTER: "peer faster"}.get(found["verdict"], found["verdict"]),
            err(peer, "mismatch_pct"), PEER_DIFFERENCES.get(peer["spec"]["method"], "")]


def memory_section(doc, records, out_dir) -> None:
    doc.h("Memory")
    plots.plot_memory(records, out_dir / "memory.png")
    doc.img("memory.png", "the scene's bytes and the process's peak above its floor against n")
    doc.p("The scene's memory is what the scene holds, measured by what holds it (`scene_memory` of the frame): "
          "raster's GL buffers as GL sizes them (vertex, index and culled-index buffers) and its culling's host "
          "arrays; trace's host arrays handed to Embree and what Embree itself reports holding for the scene "
          "(its geometry buffers and BVH, counted by a memory monitor on its device: "
          "rtcSetDeviceMemoryMonitorFunction); march's uniforms (the level is compiled into its shaders). The "
          "image's own targets (framebuffers, result planes), which scale with the image and not the scene, are "
          "the next column. The process's peak above its floor is resident memory at its peak while rendering "
          "minus what the process held after drawing the smallest scene (level 0, 8x8: its libraries, Embree's "
          "device, the GL context and compiled shaders), in a fresh process per case: the scene plus every "
          "transient of building and drawing it (mesh builds, driver copies, JIT, readbacks); it is not the "
          "scene's size. A peer that measures nothing of its own shows a dash.")
    rows = [[r["spec"]["method"], r["spec"]["n"], _bytes_cell(r.get("scene_memory_bytes")),
             _bytes_cell(r.get("image_memory_bytes")), _parts_cell(r.get("scene_memory")),
             process_peak_above_floor(r), r.get("baseline_rss_bytes")]
            for r in sorted(ok(records, "cost"), key=lambda r: (r["spec"]["method"], r["spec"]["n"]))
            if not r["spec"]["settings"] and r["spec"]["n"] in (0, 4, 8, 10, 16, 24)]
    doc.table(["method", "n", "scene memory (bytes)", "image targets (bytes)", "scene memory by part",
               "process peak above its floor (transients included)", "floor (after the smallest scene)"], rows)


def process_peak_above_floor(record):
    """The process's peak RSS above its floor; records made before it was named so call it ``scene_peak_bytes``."""
    return record.get("process_peak_above_floor_bytes", record.get("scene_peak_bytes"))


def _bytes_cell(value):
    return "-" if value is None else int(value)


def _parts_cell(parts) -> str:
    return "-" if not parts else "; ".join(f"{name} {int(size):,}" for name, size in parts.items())


def claims_section(doc, records, quick, out_dir, effects_record=None, path=None) -> None:
    """One row per claim of the registry's claims section: the seed's words, the rule that decides, the
    verdict, the figure, and the command that measures it."""
    doc.h(CLAIMS_SECTION)
    doc.p("Each verdict is one of holds / holds in part / does not hold, decided by the rule in its row from this "
          "run's numbers; a claim this run could not measure says why.")
    inputs = Inputs(quick=quick, records=records, effects=effects_record, out_dir=out_dir, path=path)
    rows = claims.run_all(claims.REGISTRY.in_section(CLAIMS_SECTION), inputs)
    doc.table(["seed", "claim (the seed's words)", "rule", "verdict", "measured", "command"],
              [[r["seed"], r["claim"], r["rule"], r["verdict"], r["figure"], f"`{r['command']}`"] for r in rows])
    facts = claims.run_all(claims.REGISTRY.in_section(FACTS_SECTION), inputs)
    if facts:
        doc.h(FACTS_SECTION, 3)
        doc.p("These seeds' words are true by how the counters are built (one ray counted per ray cast, per light, "
              "per bounce), so no run could refute them: they leave the verdict table, their numbers stay as facts.")
        doc.table(["seed", "claim (the seed's words)", "measured", "command"],
                  [[r["seed"], r["claim"], r["figure"], f"`{r['command']}`"] for r in facts])
    _fps_table(doc, records)
    for picture, caption in (("ao.png", "Step count against hemisphere occlusion: look for dark steps where the "
                                        "reference AO is dark (creases), not along silhouettes."),
                             ("convergence.png", "The DE along rays approaching the surface: straight lines on the "
                                                 "log axis are exponential convergence.")):
        if (out_dir / picture).exists():
            doc.img(picture, picture[:-4])
            doc.p(caption)


def _fps_table(doc, records) -> None:
    """One over the median span of each technique by level, per image size of the sweep: not a rate a caller
    reaches while every call rebuilds (the camera path's section has the sustained rates)."""
    rows = []
    for group in ("cost", "resolution"):
        sizes = {tuple(r["spec"]["size"]) for r in ok(records, group)}
        for size in sorted(sizes, key=lambda s: s[0] * s[1]):
            for method in OURS:
                found = costs.series(records, method, "render_s", group, size)
                if found:
                    rows.append([f"{size[0]}x{size[1]}", method,
                                 ", ".join(f"n={row['n']}: {1 / row['median']:.3g}" for row in found)])
    if not rows:
        return
    doc.p("One over the median span (`render_s`) by level, from the sweep's one-shot cases: the span alone, setup "
          "and the host-side colour left out, so not a rate any caller reaches while every call rebuilds. The "
          "real-time claim is judged on the camera path's sustained frames per second with colour instead "
          f"({link('its section', report_path.SECTION)}, where a `python -m compare path` record is given).")
    doc.table(["size", "method", "1 / median span by level"], rows)


def read_file_inputs(bench_paths=(), effects_path=None, path_dir=None, browser_paths=()) -> tuple[list, list, list]:
    """``(benches, path runs, browser sweeps)``: the report's file inputs read, each section built once into a
    throwaway document before any work (the effects record's too): InputError naming the file whose contents are
    not what its section reads (:func:`record_files.tried`)."""
    from . import browser
    from . import effects as report_effects

    benches, runs, browsers = [], [], []
    for path in bench_paths:
        record = record_files.read_bench(path)
        record_files.tried(lambda: bench_section(Doc(), [record]), "--bench", path, record_files.BENCH_FIX)
        benches.append(record)
    if effects_path is not None:
        record = record_files.read_effects(effects_path)
        record_files.tried(lambda: (report_effects.section(Doc(), record), report_effects.findings(record)),
                           "--effects", effects_path, record_files.EFFECTS_FIX)
    if path_dir is not None:
        runs = report_path.load(path_dir)
        with tempfile.TemporaryDirectory() as scratch:
            record_files.tried(lambda: report_path.section(Doc(), runs, Path(scratch)), "--path", path_dir,
                               record_files.PATH_FIX)
    for path in browser_paths:
        record = record_files.read_browser(path)
        record_files.tried(lambda: browser.section(Doc(), [record]), "--browser", path, record_files.BROWSER_FIX)
        browsers.append(record)
    return benches, runs, browsers


def bench_section(doc, benches) -> None:
    """``python -m compare bench`` results, one column per machine, side by side."""
    from ..targets import bench as targets

    doc.h("Ours against the peers, target by target (`python -m compare bench`)")
    names = [f"{b['gl'].get('GL_RENDERER')} / {b['machine'].get('cpu')}" for b in benches]
    doc.p("Each pair rendered alternately in one process, each side kept for its level; ratio = theirs / ours on "
          "the span, the geometric mean of the paired repeats with its Student t 95% interval over them; a target is "
          "met or missed only where a t-test of the ratios against the goal, Holm-corrected over the targets, decides "
          "on that side, else not decided. At equal error, our eps is first tuned to the largest whose status "
          "mismatches and depth error p99 on the exact reference's pixel sample are no worse than the peer's at its "
          "settings (what it was tuned to is listed below the table). The repeats are one "
          "process's, so the interval speaks of that process's noise. The floor: Embree called natively over our "
          "span. Held frames: a kept renderer's frames after the first must run no setup and their whole call stay "
          "within 1.2x their span. Records from before these tests kept only a median and [min-max]: they print "
          "that, not decided. Machines: "
          + "; ".join(f"{k + 1}: {name} ({b['date']}, {b['size'][0]}x{b['size'][1]}, {b['repeats']} repeats)"
                      for k, (name, b) in enumerate(zip(names, benches))) + ".")
    by_machine = [{r["target"]: r for r in targets.table({k: v for k, v in b.items() if k != "ablations"})}
                  for b in benches]
    labels = list(dict.fromkeys(label for rows in by_machine for label in rows))
    rows = []
    for label in labels:
        goal = next(rows[label]["goal"] for rows in by_machine if label in rows)
        cells = ["-" if label not in found else f"{found[label]['measured']}: {found[label]['verdict']}"
                 for found in by_machine]
        rows.append([label, goal, *cells])
    doc.table(["target", "goal", *(f"machine {k + 1}" for k in range(len(benches)))], rows)
    tuned = [f"machine {k + 1}, {pair['target']}: {pair['matched']['sentence']}"
             for k, b in enumerate(benches) for pair in b.get("pairs", []) if pair.get("matched")]
    if tuned:
        doc.bullets(tuned)
    ablation_notes(doc, benches)
    doc.table(["technique", "floor", *(f"machine {k + 1}" for k in range(len(benches)))],
              [[name, floor, *(floor_cell(b["floors"][name], name, same) for b in benches)]
               for name in ("march", "raster", "trace")
               for same, floor in ((True, targets.FLOOR_OF[name]), (False, targets.PLAIN_FLOOR_OF[name]))])
    doc.p("Each technique's fraction of its floor (the floor's seconds over ours): first on the same work (the rays "
          "ours casts, the triangles ours draws, the lanes' steps as they run), then on the plain floor. A record "
          "made before the same-work floors shows '-' there. The machine's yardsticks when each record ran, which "
          "tell two records of one machine apart (a shared machine drifts): "
          + "; ".join(f"machine {k + 1}: {yardsticks(b['floors'])}" for k, b in enumerate(benches)) + ".")


def yardsticks(floors: dict) -> str:
    """The fixed workloads of a bench record's floors in words: GLSL FMA peak, numpy's matrix multiply, the trivial
    pipeline's triangles, Embree's native floor over every ray (each where the record has it)."""
    words = [f"GLSL FMA peak {floors['gl_flops']['flops_per_s'] / 1e9:.1f} GFLOP/s" if "gl_flops" in floors else None,
             f"numpy matmul {floors['numpy_flops']['flops_per_s'] / 1e9:.0f} GFLOP/s" if "numpy_flops" in floors else None,
             f"trivial pipeline {floors['raster']['triangles_per_s'] / 1e6:.1f} M triangles/s"
             if "triangles_per_s" in floors.get("raster", {}) else None]
    words += [f"Embree's floor on every ray {level['floor_ms']['median']:.1f} ms at n = {level['n']}"
              for level in floors.get("trace", {}).get("levels", [])]
    return ", ".join(w for w in words if w) or "none recorded"


def floor_cell(floor: dict, name: str, same: bool) -> str:
    """One machine's fraction of one floor, with its level; '-' where the record has none."""
    from ..targets import bench as targets

    value = targets.floor_fractions(floor, name)[0 if same else 1]
    return "-" if value is None else f"{value:.2f} (n = {floor['n']})"


def ablation_notes(doc, benches) -> None:
    """The speed notes: each speed technique of ours switched off, its speed-up and whether the frames stay the same."""
    from ..targets import bench as targets

    rows = [[k + 1, result["target"], result["why"], "-", "-"] if "why" in result else
            [k + 1, result["target"], targets.row(result)["measured"], *targets.ablation_words(result)]
            for k, b in enumerate(benches) for result in targets.decide([dict(r) for r in b.get("ablations", [])])]
    if not rows:
        return
    doc.h("Speed notes: each technique on and off", level=3)
    doc.p("Each speed technique of ours switched off in a second kept renderer (the settings named), both drawing "
          "the same orbit cameras in turn at the bench's size, one paired ratio a camera (the whole call off / on, "
          "colour included): the speed-up is their geometric mean with its Student t 95% interval; fps = the "
          "cameras over the summed calls; the frames are compared array by array (colour, depth, normal, status).")
    doc.table(["machine", "technique", "speed-up (on over off)", "fps and span, on and off", "frames"], rows)


def agreement(summaries, n, size) -> str:
    """Whether the three draw the same thing: each one's pixels whose hit or miss differs from the exact
    float64 reference's, and its depth error, on the showcase frame (:func:`showcase`)."""
    pixels = size[0] * size[1]
    parts = [f"{m} {s['status']['count']:,} ({100 * s['status']['count'] / pixels:.2g}%, depth p99 "
             f"{s['depth']['rel_p99']:.2g})" for m, s in summaries.items()]
    return (f"Do they draw the same? At n = {n}, {size[0]}x{size[1]}, the pixels whose hit or miss differs from "
            f"the exact float64 reference's, of {pixels:,}: " + ", ".join(parts))


def findings(records, one_shot_costs: bool = True) -> list[tuple[str, str]]:
    """The sentences a reader can quote, each generated from the table of its section, from these records;
    ``one_shot_costs``: the one-shot cost group's level-by-level verdicts too (left out where the crossover grid's
    findings say who is faster at each level)."""
    decided = verdicts.of(records)
    out = []
    for key, word in (("total_s", "on total time (setup + render)"), ("render_s", "on render time alone")):
        if not one_shot_costs:
            break
        parts = [costs.sentence(costs.crossover(records, m, key, decisions=decided), m) for m in costs.OUR_MESH_METHODS]
        out.append((f"At the default size, {word}: " + "; ".join(parts) + ".", "Cost against n"))
    by_size = costs.crossover_by_size(records, decisions=decided)
    if len(by_size) > 1 and one_shot_costs:
        out.append((size_sentence(by_size), "Crossover by image size"))
    cost = claims.REGISTRY.get("march_cost").run(Inputs(records=records))
    if cost["verdict"] != NOT_MEASURED:
        out.append((f"Marching cost against n at one error: {cost['figure']}; verdict: {cost['verdict']}.",
                    CLAIMS_SECTION))
    peers = []
    # In the peers' order (the records' order is the sweep's shuffle): two runs word it alike.
    in_order = sorted(verdicts.peer_pairs(records), key=lambda p: (p[1]["spec"]["method"], p[0]["spec"]["method"]))
    for ours, r, key in in_order:
        if r["spec"]["method"] in FINDING_PEERS and r["spec"]["settings"] in ({}, {"multisample": False}) \
                and not ours["spec"]["settings"] and ours["spec"]["group"] == "cost":
            found = decided.get(ours, r, key)
            peers.append(f"{r['spec']['method']}{' single-sampled' if r['spec']['settings'] else ''} "
                         f"{timing_cell(r, 'render_s')} against ours ({ours['spec']['method']}) "
                         f"{timing_cell(ours, 'render_s')} at n = {r['spec']['n']}: "
                         + {FASTER: "ours is faster", SLOWER: "theirs is faster"}.get(found["verdict"], NOT_DECIDED)
                         + f" (ours/theirs {verdicts.ratio_text(found)})")
    if peers:
        out.append(("Against the peers, on render time: " + "; ".join(peers) + " (what differs is in the table).",
                    "Peers, side by side in the same run"))
    return out


def build(raw_records, machine, out_dir: Path, quick: bool, animation: Path, benches=(), effects_path=None,
          mixed: bool = False, path_records=None, kind: str = "default", crossover_records=None,
          progress=None, browsers=()) -> None:
    """Write the report's files into ``out_dir`` (which must exist and be empty) from a sweep's runs,
    the fold animation (a .gif of ``python -m compare animate``), ``python -m compare bench`` results
    (one per machine), a ``python -m compare effects`` record (measured now when ``effects_path`` is None)
    and the crossover grid's runs (:mod:`compare.bench.path.crossover`: the answer that opens the report);
    ``browsers``: the demo page's browser sweeps (:func:`record_files.read_browser`), a section of their own.

    Records of two code versions are refused (ValueError, nothing written) unless ``mixed``.
    """
    if not Path(animation).is_file():
        raise ValueError(f"no animation at {animation}: make one with `python -m compare animate --out fold.gif`")
    from . import effects as report_effects

    held = code_versions(raw_records, benches, record_files.read_effects(effects_path) if effects_path else None,
                         path_records or (), crossover_records or ())
    refuse_mixed(held, mixed)
    # Split by machine before anything is pooled: every section below compares one machine's records alone.
    groups = machines.split(raw_records, machine)
    machine = next(iter(groups.values()))["machine"]
    records = next(iter(machines.pooled(groups).values()))
    say = progress or (lambda line: None)
    say("the effects benchmark ..." if effects_path is None else f"the effects record {effects_path}")
    effects_record = report_effects.obtain(effects_path, out_dir, quick, progress=say)
    doc = Doc()
    doc.h(title(quick, kind), 1)
    show_n, show_size = (4, (300, 300)) if quick else (6, (600, 600))
    say(f"the three techniques and the exact reference side by side at n = {show_n} ...")
    summaries = showcase(show_n, show_size, out_dir)
    decisions = (report_crossover.section(doc, crossover_records, out_dir, agreement(summaries, show_n, show_size))
                 if crossover_records else [])
    doc.h("Findings")
    answer = [(sentence, report_crossover.DETAIL) for sentence in crossover.findings(
        [d for d in decisions if d["size"] == decisions[0]["size"]])] if decisions else []
    doc.bullets(f"{sentence} ({link('section', heading)})"
                for sentence, heading in answer + findings(records, one_shot_costs=not decisions)
                + machines.findings(groups) + report_effects.findings(effects_record))
    header(doc, records, machine, quick, held, kind)
    if decisions:
        report_crossover.detail_section(doc, decisions)
    doc.h("The three techniques side by side")
    doc.img("images.png", "raster, trace, march and exact; status differences; march step heatmap")
    doc.p(f"Level {show_n} at {show_size[0]}x{show_size[1]}, from the picture view (`scenes.view_camera`, "
          f"`render`'s default since the lit scene: above the corner nearest the eye, so three faces in three "
          f"shades and the depth of the holes show; the sweep and the cross-check keep their cameras). Second row: status against the exact reference "
          f"(grey both hit, red only the renderer hits, blue only the reference hits), every differing pixel "
          f"ringed in yellow and the densest 40x40 window enlarged 4x in the corner: look for where the rings "
          f"gather (silhouettes, for march the dust it thickens), not at the grey.")
    doc.table(["method", "status mismatch px", "depth rel p99 (both hit)", "normal deg p99", "SSIM"],
              [[m, s["status"]["count"], s["depth"]["rel_p99"], (s["normal"] or {}).get("deg_p99"),
                (s["image"] or {}).get("ssim")] for m, s in summaries.items()])
    cost_section(doc, records, out_dir)
    speed_error_section(doc, records, out_dir)
    plots.plot_steps(records, out_dir / "steps.png")
    doc.img("steps.png", "march step-count histograms")
    doc.p("March steps per ray at the default settings, by level (rays that miss the circumsphere take 0 steps "
          "and are left out): the tail, not the mean, sets a SIMD renderer's time.")
    peers_section(doc, records)
    if benches:
        bench_section(doc, benches)
    if browsers:
        from . import browser

        browser.section(doc, browsers, out_dir)
    path = report_path.section(doc, path_records, out_dir) if path_records else None
    reconcile.section(doc, records, benches, path)
    memory_section(doc, records, out_dir)
    report_effects.section(doc, effects_record)
    say("the seeds' claims and hard cases ...")
    claims_section(doc, records, quick, out_dir, effects_record, path)
    doc.h("The construction in motion")
    shutil.copy(animation, out_dir / "fold.gif")
    doc.img("fold.gif", "the fold animation: the tetrahedron, each mirror plane sliding in and folding space, the scale")
    doc.p("Seed 000's construction, rendered by the marcher with a partially applied fold "
          "(`python -m compare animate --out fold.gif`): watch each mirror plane sweep in and fold its half of "
          "space onto the other, then the scale about (1,1,1) shrink the copy to a corner; three levels.")
    if len(groups) > 1:
        machines.section(doc, groups, out_dir)
    doc.h("Machine")
    doc.table(["what", "value"], [[k, json.dumps(v) if isinstance(v, dict) else v] for k, v in machine.items()])
    (out_dir / "README.md").write_text(doc.markdown())
    (out_dir / "index.html").write_text(doc.html("Sierpinski: raster vs trace vs march"))


def write(sweep_dir, target: Path, quick: bool, animation: Path, progress=True, benches=(), effects_path=None,
          mixed: bool = False, path_dir=None, executor=None, machine_dirs=(), kind: str | None = None,
          crossover_dir=None, browsers=()) -> Path:
    """Run or resume the sweep in ``sweep_dir`` and the crossover grid in ``crossover_dir`` (None: none, and the
    report opens without the answer), then write the report (with ``animation``, the fold .gif) into ``target``
    whole.

    ``path_dir``: a ``python -m compare path`` results folder, for the
    camera-path section and the real-time claim (None: both say not measured).
    ``executor``: where the sweep's cases run (:func:`compare.bench.runs.sweep.sweep`).
    ``machine_dirs``: finished sweep folders of other machines, read as they are (never run), their runs beside
    these machine by machine. ``browsers``: browser sweeps read by :func:`read_file_inputs`.

    Unless ``mixed``, every input must come from the code here now: runs of
    another version in ``sweep_dir`` or ``path_dir``, or a bench or effects record of one,
    are refused (ValueError) before anything runs. The report is built in a
    scratch folder beside ``target`` and moved into place only when it is complete.

    It runs (or resumes, reusing every finished run) a sweep, pools its rounds, then writes the three
    techniques side by side, cost against n with fits and crossovers (by image size too), speed against error,
    the peers with what differs, memory, the seeds' claims and the machine.
    """
    path_records = report_path.load(path_dir) if path_dir is not None else None
    check_inputs(sweep_dir, benches, effects_path, mixed, path_records or (), crossover_dir)
    kind = "quick" if quick else (kind or "default")
    records = sweeps.sweep(sweep_dir, sweeps.selected(quick, kind=kind), progress=progress,
                           rounds=sweeps.QUICK_ROUNDS if quick else sweeps.ROUNDS, mixed=mixed, executor=executor)
    records = records + [run for folder in machine_dirs for run in machines.load_folder(folder)]
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if progress else None
    crossover_records = None
    if crossover_dir is not None:
        if say:
            say(f"the crossover grid: every technique through the levels where the leads change, cold and warm "
                f"({crossover.design(quick)['processes']} processes a run) ...")
        crossover_records = crossover.run(crossover_dir, quick, progress=say, mixed=mixed)
    machine = record_files.read_machine(sweep_dir, sweeps.MACHINE)
    target = Path(target)
    with scratch_beside(target) as scratch:
        if progress:
            print("writing the report (showcase renders and the claims take a minute"
                  f"{'' if effects_path else ', the effects benchmark a few more'}) ...", file=sys.stderr)
        build(records, machine, scratch, quick, animation, benches, effects_path, mixed, path_records, kind,
              crossover_records, progress=say, browsers=browsers)
        replace_folder(scratch, target)
    return target
