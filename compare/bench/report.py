"""The benchmark report: what ``python -m compare report [--quick]`` writes.

:func:`write` runs (or resumes, reusing every finished case) a sweep, then writes
``reports/<name>/README.md`` and ``index.html`` with the same content: images
of the three techniques with diff and step maps, cost against n with fitted
growth and crossovers, speed against error with Pareto fronts, the peers, the
seeds' claims measured, and the machine. Every figure comes from this run.
"""
from __future__ import annotations

import html
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from renderers import OURS, render_each
from renderers.registry import PEER_OF

from ..stats import pareto
from . import claims
from . import sweep as sweeps

MESH = ("raster", "trace")
COLORS = {"raster": "tab:blue", "trace": "tab:orange", "march": "tab:green"}


# ---------------------------------------------------------------- the records

def ok(records, group=None, method=None):
    return [r for r in records if r.get("ok") and (group is None or r["spec"]["group"] == group)
            and (method is None or r["spec"]["method"] == method)]


def median(record, key="total_s"):
    return record["timing"][key]["median"]


def by_n(records, method, key="total_s"):
    rows = sorted(ok(records, "cost", method), key=lambda r: r["spec"]["n"])
    return np.array([r["spec"]["n"] for r in rows]), np.array([median(r, key) for r in rows]), rows


def setting_label(spec):
    s = spec["settings"]
    return ", ".join(f"{k}={v}" for k, v in s.items()) or "default"


# ---------------------------------------------------------------- the pictures

def _figure(path, draw, size=(7.0, 4.2)):
    from matplotlib.figure import Figure  # no pyplot: no global backend, no GUI state

    fig = Figure(figsize=size, dpi=100)
    draw(fig)
    fig.tight_layout()
    fig.savefig(path)


def plot_cost(records, path):

    growth = claims.mesh_growth(records)

    def draw(fig):
        for col, key, title in ((1, "setup_s", "setup (mesh, BVH, compile, upload)"), (2, "render_s", "render")):
            ax = fig.add_subplot(1, 2, col)
            for method in ("raster", "trace", "march"):
                ns, t, _ = by_n(records, method, key)
                if not len(ns):
                    continue
                ax.semilogy(ns, t, "o", color=COLORS[method], label=method, ms=4)
                if method in MESH:
                    fit = growth[method][key]
                    g, fn, ft = fit["growth_per_level"], np.array(fit["n"]), np.array(fit["seconds"])
                    if np.isfinite(g) and len(fn) >= 2:
                        c = np.exp(np.mean(np.log(ft) - fn * np.log(g)))
                        ax.semilogy(fn, c * g ** fn, "-", color=COLORS[method], alpha=0.6,
                                    label=f"{method} fit x{g:.2f}/level")
                elif len(ns) >= 2:
                    b, a = np.polyfit(ns, t, 1)
                    ax.semilogy(ns, np.maximum(a + b * ns, 1e-6), "-", color=COLORS[method],
                                alpha=0.6, label=f"march fit {b * 1e3:+.2f} ms/level")
            ax.set_xlabel("level n")
            ax.set_ylabel(f"{key} (median, s)")
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=7)
    _figure(path, draw, (10, 4.2))


def plot_memory(records, path):
    def draw(fig):
        ax = fig.add_subplot(1, 1, 1)
        for method in ("raster", "trace", "march"):
            ns, _, rows = by_n(records, method)
            if not len(ns):
                continue
            ax.semilogy(ns, [r["scene_bytes"] for r in rows], "o-", color=COLORS[method], label=f"{method} scene bytes")
            ax.semilogy(ns, [r["peak_rss_bytes"] for r in rows], "x--", color=COLORS[method], alpha=0.6,
                        label=f"{method} peak RSS")
        ax.set_xlabel("level n")
        ax.set_ylabel("bytes")
        ax.legend(fontsize=7)
    _figure(path, draw)


ERRORS = (("mismatch_pct", "status mismatch vs exact (%)"), ("coverage_mae", "coverage error (mean |Δ| per edge pixel)"),
          ("depth_rel_p99", "depth error p99 (relative)"))


def pareto_points(records, n):
    pts = []
    for r in ok(records):
        spec = r["spec"]
        if spec["n"] == n and spec["group"] == "pareto" and spec["method"] in COLORS:
            pts.append(r)
    return pts


def _pareto_size(records):
    sizes = [r["spec"]["size"] for r in ok(records, "pareto")]
    return sizes[0] if sizes else None


def plot_pareto(records, n, path):
    points = pareto_points(records, n)

    def draw(fig):
        for col, (key, label) in enumerate(ERRORS, 1):
            ax = fig.add_subplot(1, 3, col)
            for method in COLORS:
                mine = [r for r in points if r["spec"]["method"] == method and r["error"].get(key) is not None]
                if not mine:
                    continue
                # A zero has no place on a log axis: draw it at half the sample's resolution.
                floor = {"mismatch_pct": 50.0 / max(r["error"]["samples"] for r in mine)}.get(key, 1e-9)
                xy = [(median(r, "render_s"), max(r["error"][key], floor)) for r in mine]
                ax.loglog(*zip(*xy), "o", color=COLORS[method], ms=4, label=method, alpha=0.7)
                front = pareto(xy)
                fx = [xy[i] for i in front]
                ax.loglog(*zip(*fx), "-", color=COLORS[method], alpha=0.5)
                for r, (x, y) in zip(mine, xy):
                    if not r["spec"]["settings"]:
                        ax.loglog([x], [y], "*", color=COLORS[method], ms=13, markeredgecolor="k")
            ax.set_xlabel("render time per frame (median, s)")
            ax.set_ylabel(label, fontsize=8)
            ax.legend(fontsize=7, title="* = default", title_fontsize=7)
    _figure(path, draw, (13, 4.2))


def where_defaults_sit(points) -> str:
    """For each method: which settings beat its default beyond the timing noise.

    A setting beats the default when its error is no larger and its slowest
    repeat renders faster than the default's fastest one (with 3 repeats on a
    shared machine, closer timings are not a difference).
    """
    parts = []
    for method in COLORS:
        mine = [r for r in points if r["spec"]["method"] == method]
        default = next((r for r in mine if not r["spec"]["settings"]), None)
        if default is None:
            continue
        fastest = default["timing"]["render_s"]["min"]
        error = default["error"]["mismatch_pct"]
        better = [setting_label(r["spec"]) for r in mine if r is not default
                  and r["timing"]["render_s"]["max"] < fastest and r["error"]["mismatch_pct"] <= error]
        if method == "march":  # DE evaluations count the work without the timing noise
            fewer = [setting_label(r["spec"]) for r in mine if r is not default
                     and r["de_evals"] < default["de_evals"] and r["error"]["mismatch_pct"] <= error]
            better.append("by DE evaluations: " + (", ".join(fewer) if fewer else "none"))
        depth = default["error"]["depth_rel_p99"]
        parts.append(f"{method}'s default is " + ("beaten by " + ", ".join(better) if better else
                                                  "on its front (no setting is both faster beyond noise and as accurate)")
                     + f"; depth error p99 {depth:.2g}" + (", the float32 floor" if method != "march" else ""))
    return "Where the defaults sit (render time against status mismatch): " + "; ".join(parts) + "."


def plot_steps(records, path):
    rows = sorted((r for r in ok(records, "cost", "march") if r.get("steps")), key=lambda r: r["spec"]["n"])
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
    _figure(path, draw)


def showcase(n, size, out_dir):
    """Render the three techniques and the exact reference once, and the picture of them."""
    from renderers import exact
    from scenes import Scene, default_camera

    from .. import maps, metrics

    scene = Scene(n, default_camera(*size))
    frames = render_each(OURS, scene)
    reference = exact.render(scene)
    summaries = {}

    def draw(fig):
        for col, (method, frame) in enumerate(frames.items()):
            ax = fig.add_subplot(2, 4, col + 1)
            ax.imshow(frame.color)
            ax.set_title(method, fontsize=9)
            ax.axis("off")
            summary, _ = metrics.compare_frames(frame, reference, flip=False)
            summaries[method] = summary
            ax = fig.add_subplot(2, 4, col + 5)
            ax.imshow(maps.diff_maps(frame, reference)["status"])
            ax.set_title(f"vs exact: {summary['status']['count']} px differ", fontsize=8)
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
    _figure(out_dir / "images.png", draw, (13, 6.6))
    return summaries


# ---------------------------------------------------------------- the document

class Doc:
    """Blocks rendered twice: Markdown (README.md) and HTML (index.html)."""

    def __init__(self):
        self.blocks = []

    def h(self, text, level=2):
        self.blocks.append(("h", level, text))

    def p(self, text):
        self.blocks.append(("p", text))

    def img(self, name, alt):
        self.blocks.append(("img", name, alt))

    def table(self, header, rows):
        self.blocks.append(("table", header, [[_cell(c) for c in row] for row in rows]))

    def markdown(self) -> str:
        out = []
        for block in self.blocks:
            if block[0] == "h":
                out.append("#" * block[1] + " " + block[2])
            elif block[0] == "p":
                out.append(block[1])
            elif block[0] == "img":
                out.append(f"![{block[2]}]({block[1]})")
            else:
                header, rows = block[1], block[2]
                out.append("| " + " | ".join(header) + " |")
                out.append("|" + "---|" * len(header))
                out.extend("| " + " | ".join(r) + " |" for r in rows)
            out.append("")
        return "\n".join(out)

    def html(self, title) -> str:
        out = [f"<!doctype html><meta charset='utf-8'><title>{html.escape(title)}</title>",
               "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
               "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px}"
               "img{max-width:100%}</style>"]
        for block in self.blocks:
            if block[0] == "h":
                out.append(f"<h{block[1]}>{html.escape(block[2])}</h{block[1]}>")
            elif block[0] == "p":
                out.append(f"<p>{_inline(block[1])}</p>")
            elif block[0] == "img":
                out.append(f"<p><img src='{html.escape(block[1])}' alt='{html.escape(block[2])}'></p>")
            else:
                out.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in block[1]) + "</tr>")
                out.extend("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in block[2])
                out.append("</table>")
        return "\n".join(out) + "\n"


def _inline(text):
    escaped = html.escape(text)
    parts = escaped.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _cell(value):
    if value is None:
        return "-"
    if isinstance(value, float):
        if value == 0:
            return "0"
        return f"{value:.3g}" if abs(value) < 1e4 else f"{value:,.0f}"
    if isinstance(value, int):
        return f"{value:,}"
    return str(value)


def timing_cell(record, key="total_s"):
    t = record["timing"][key]
    return f"{t['median'] * 1e3:.3g} ms [{t['min'] * 1e3:.3g}-{t['max'] * 1e3:.3g}]"


def build(records, machine, out_dir: Path, quick: bool) -> None:
    """Write the report's files into ``out_dir`` (which must exist and be empty)."""

    doc = Doc()
    size = tuple(_pareto_size(records) or (600, 600))
    pareto_n = next((r["spec"]["n"] for r in ok(records, "pareto")), 4 if quick else 8)
    doc.h(f"Sierpinski tetrahedron: raster vs trace vs march ({'quick' if quick else 'full'} sweep)", 1)
    doc.p(f"Generated {machine.get('date')} by `python -m compare report{' --quick' if quick else ''}` on "
          f"{machine.get('cpu')} ({machine.get('cores')} cores), GL: {machine.get('gl', {}).get('GL_RENDERER')}. "
          f"Every number below was measured in this run; times are medians of "
          f"{max((r.get('repeats', 1) for r in ok(records)), default=1)} runs after a warm-up "
          f"(min and max in brackets), "
          f"each case in its own process. Errors are against the exact float64 reference on a pixel sample.")

    doc.h("The three techniques side by side")
    show_n, show_size = (4, (300, 300)) if quick else (6, (600, 600))
    summaries = showcase(show_n, show_size, out_dir)
    doc.img("images.png", "raster, trace, march and exact; status differences; march step heatmap")
    doc.p(f"Level {show_n} at {show_size[0]}x{show_size[1]}. Second row: status against the exact reference "
          f"(grey both hit, red only the renderer hits, blue only the reference hits).")
    doc.table(["method", "status mismatch px", "depth rel p99 (both hit)", "normal deg p99", "SSIM"],
              [[m, s["status"]["count"], s["depth"]["rel_p99"], (s["normal"] or {}).get("deg_p99"),
                (s["image"] or {}).get("ssim")] for m, s in summaries.items()])

    doc.h("Cost against n")
    plot_cost(records, out_dir / "cost.png")
    plot_memory(records, out_dir / "memory.png")
    doc.img("cost.png", "setup and render time against n")
    growth = claims.mesh_growth(records)
    march_cost = claims.march_cost_vs_triangles(records)["details"]["march"]
    rows = [[m, key, f"x{growth[m][key]['growth_per_level']:.2f} per level (fit n >= 5, R^2 {growth[m][key]['r2']:.2f}; "
             f"the mesh grows x4)"] for m in MESH for key in ("setup_s", "render_s", "total_s")]
    rows.append(["march", "render_s", f"{march_cost['render_slope_s_per_level'] * 1e3:+.3f} ms per level "
                 f"(linear fit R^2 {march_cost['render_linear_r2']:.2f}), x{march_cost['render_ratio_max_over_min_n']:.2f} "
                 f"from the lowest to the highest n"])
    doc.table(["method", "time", "fitted growth"], rows)

    def crossing(key):
        found = claims.crossover(records, key=key)
        return "; ".join(f"{m} from n = {c['crossover_n']}" if c["crossover_n"] is not None else
                         f"{m} at no measured n" for m, c in found.items())

    doc.p(f"Crossover, total time (median): march is cheaper than {crossing('total_s')}. "
          f"Render time alone, without setup: {crossing('render_s')}.")
    doc.img("memory.png", "scene bytes and peak memory against n")
    table = []
    for method in ("raster", "trace", "march"):
        for r in by_n(records, method)[2]:
            table.append([method, r["spec"]["n"], r["triangles"], timing_cell(r, "setup_s"), timing_cell(r, "render_s"),
                          timing_cell(r, "total_s"), r["scene_bytes"], r["peak_rss_bytes"] // 2**20,
                          r["error"]["mismatch_pct"], r.get("de_evals")])
    doc.table(["method", "n", "triangles", "setup [min-max]", "render", "total", "scene bytes", "peak RSS MiB",
               "mismatch % vs exact", "DE evals"], table)
    failed = [r for r in records if not r.get("ok")]
    if failed:
        doc.p("Cases that did not finish: " + "; ".join(
            f"{r['spec']['method']} n={r['spec']['n']} ({r['error']})" for r in failed))

    doc.h("Speed against error")
    plot_pareto(records, pareto_n, out_dir / "pareto.png")
    doc.img("pareto.png", "time against error with Pareto fronts")
    points = pareto_points(records, pareto_n)
    doc.p(f"Level {pareto_n} at {size[0]}x{size[1]}; each point is one setting, plotted at its render time per "
          f"frame (setup is paid once per scene and shown above); lines join each method's Pareto "
          f"front, stars mark the defaults; a zero mismatch is drawn at half the sample's resolution. Coverage error compares each pixel's covered fraction with an 8x8 grid "
          f"of exact rays, so supersampling can show its worth.")
    doc.table(["method", "setting", "render", "total", "mismatch %", "95% CI", "coverage err", "depth rel p99", "unresolved",
               "steps/hit"],
              [[r["spec"]["method"], setting_label(r["spec"]), timing_cell(r, "render_s"), timing_cell(r),
                r["error"]["mismatch_pct"],
                "{:.2g}-{:.2g}".format(*r["error"]["mismatch_pct_ci95"]), r["error"]["coverage_mae"],
                r["error"]["depth_rel_p99"], r["unresolved"], (r.get("steps") or {}).get("mean_per_hit")]
               for r in sorted(points, key=lambda r: (r["spec"]["method"], median(r, "render_s")))])
    doc.p(equal_time_and_error(points))
    doc.p(where_defaults_sit(points))
    plot_steps(records, out_dir / "steps.png")
    doc.img("steps.png", "march step-count histograms")
    doc.p("March steps per ray at the default settings, by level: the histogram the sweep records per case "
          "(rays that miss the circumsphere take 0 steps and are left out).")

    doc.h("Peers, side by side in the same run")
    doc.table(["peer", "setting", "ours", "peer total", "our total", "peer/ours (total)", "peer/ours (render)",
               "peer mismatch %"], peer_rows(records, pareto_n))
    missing = [r for r in records if not r.get("ok") and r["spec"]["group"] == "peers"]
    for r in missing:
        doc.p(f"Peer {r['spec']['method']} did not run: {r['error']}")

    doc.h("The seeds' claims, measured")
    rows = []
    for name, run in claim_runs(records, quick, out_dir):
        try:
            result = run()
        except Exception as error:  # a claim that cannot be measured is reported, not hidden
            result = {"claim": name, "verdict": "not measured", "number": f"{type(error).__name__}: {error}"}
        rows.append([result["claim"], result["verdict"], result["number"]])
    doc.table(["claim", "verdict", "measured"], rows)
    for picture in ("ao.png", "convergence.png"):
        if (out_dir / picture).exists():
            doc.img(picture, picture[:-4])

    doc.h("Machine")
    doc.table(["what", "value"], [[k, json.dumps(v) if isinstance(v, dict) else v] for k, v in machine.items()])
    (out_dir / "README.md").write_text(doc.markdown())
    (out_dir / "index.html").write_text(doc.html("Sierpinski: raster vs trace vs march"))


def equal_time_and_error(points) -> str:
    """Compare the methods at equal error and at equal render time, the way rendering papers do."""
    defaults = {r["spec"]["method"]: r for r in points if not r["spec"]["settings"]}
    if "march" not in defaults:
        return ""
    target = defaults["march"]["error"]["mismatch_pct"]
    budget = median(defaults["march"], "render_s")
    parts = []
    for method in COLORS:
        mine = [r for r in points if r["spec"]["method"] == method]
        reach = [median(r, "render_s") for r in mine if r["error"]["mismatch_pct"] <= target]
        within = [r["error"]["mismatch_pct"] for r in mine if median(r, "render_s") <= budget]
        parts.append(f"{method}: " + (f"reaches march's default error ({target:.2g}%) in {min(reach) * 1e3:.3g} ms"
                                      if reach else f"no setting reaches {target:.2g}%")
                     + "; " + (f"best error within march's default render time ({budget * 1e3:.3g} ms) {min(within):.2g}%"
                               if within else "no setting renders within march's default time"))
    return "At equal error and at equal render time: " + ". ".join(parts) + "."


def peer_rows(records, n):
    rows = []
    # Ours from the same stretch of the run as the peers: the defaults of the Pareto group.
    ours = {r["spec"]["method"]: r for r in ok(records, "pareto")
            if r["spec"]["n"] == n and not r["spec"]["settings"]}
    for r in ok(records, "peers"):
        mine = ours.get(PEER_OF[r["spec"]["method"]])
        if not mine:
            continue
        rows.append([r["spec"]["method"], setting_label(r["spec"]), mine["spec"]["method"], timing_cell(r),
                     timing_cell(mine), f"{median(r) / median(mine):.2f}x",
                     f"{median(r, 'render_s') / median(mine, 'render_s'):.2f}x", r["error"]["mismatch_pct"]])
    return rows


def claim_runs(records, quick, out_dir):

    small = quick
    return [
        ("after ten iterations a million triangles", lambda: claims.triangles(10)),
        ("marching cost does not grow with the number of triangles", lambda: claims.march_cost_vs_triangles(records)),
        ("converges exponentially as it gets closer",
         lambda: claims.convergence(n=4 if small else 8, plot_path=out_dir / "convergence.png")),
        ("step count gives ambient occlusion for free",
         lambda: claims.ambient_occlusion(n=4 if small else 6, size=(120, 120) if small else (200, 200),
                                          rays_per_pixel=16 if small else 64, plot_path=out_dir / "ao.png")),
        ("a DE must not overestimate", lambda: claims.de_bound(n=4 if small else 6, samples=4000 if small else 20000)),
        ("the ray budget", lambda: ray_budget(records)),
    ]


def ray_budget(records):
    """The seed's 360,000 + 180,000 + 140,000 = 680,000, counted for this scene from the sweep's
    shadows + one-bounce trace case and the primary-only trace case of the same level and size."""
    one = [r for r in ok(records, "budget") if r["spec"]["settings"].get("bounces") == 1]
    if not one:
        raise LookupError("no ray-budget case in this sweep")
    r = one[0]
    plain = next((p for p in ok(records, method="trace") if not p["spec"]["settings"]
                  and p["spec"]["n"] == r["spec"]["n"] and p["spec"]["size"] == r["spec"]["size"]), None)
    if plain is None:
        raise LookupError("no primary-only trace case beside the ray-budget case")
    return claims.ray_budget_counts(r["spec"]["size"], plain["hits"], plain["rays_by_kind"], r["hits"],
                                    r["rays_by_kind"])


# ---------------------------------------------------------------- the command

def write(sweep_dir, target: Path, quick: bool, progress=True) -> Path:
    """Run or resume the sweep in ``sweep_dir``, then write the report into ``target`` whole.

    The report is built in a scratch folder beside ``target`` and moved into
    place only when it is complete.
    """
    records = sweeps.sweep(sweep_dir, sweeps.selected(quick), progress=progress)
    machine = json.loads((Path(sweep_dir) / sweeps.MACHINE).read_text())
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        if progress:
            print("writing the report (showcase renders and the claims take a minute) ...", file=sys.stderr)
        build(records, machine, scratch, quick)
        if target.exists():
            shutil.rmtree(target)
        scratch.rename(target)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return target
