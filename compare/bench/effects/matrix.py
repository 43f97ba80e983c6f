"""``python -m compare effects``: every effect of every technique, what it costs and how far it is from trace.

On the picture view (``scenes.view_camera``), back to back in this one process
except the extra costs:

* the feature matrix: each effect x technique at 600x600, n = 6, with the
  cell's kind (``renderers.registry.effect_support``), its render time in this
  one process (``MATRIX_REPEATS`` renders: a descriptive figure), the extra work
  over the same technique's light-only frame (rays, DE steps or passes) and the
  error against trace's frame of the same effect (``compare.effects``);
* the extra costs the effect claims judge (``costs``,
  :mod:`compare.bench.effects.costs`): the timed cells in fresh processes, each
  with a warm-up and shuffled rounds, every extra cost paired inside each
  process and given with its interval over the processes;
* repetition: setup and render against the number of copies (1, 4, 16, ...),
  per technique, until a mesh method runs out of memory or of the time budget;
* lights: rays and time against the number of lights (1, 2, 4), with shadows;
* reflections: rays and time against the depth 0..6 (trace and march);
* refraction: rays, steps and time against the depth 0..6 (trace and march);
* depth of field: image error against trace's many-sample reference and render
  time, each against the lens samples N (trace, march, and raster's
  accumulated lens views);
* raster's shadow-map resolution against its shadow error;
* seed 001's ray budget from trace's real counts.

Timings are reported, never asserted; they drift between runs, so each
comparison is made inside one run.
"""
from __future__ import annotations

import time

from renderers import OURS, render
from renderers.meshes import MeshTooLarge
from renderers.registry import check_feasible, draws, effect_support
from scenes import Scene, repetition_camera, view_camera
from scenes.effects import parse
from scenes.status import HIT

from ... import effects as judge
from ...stats import spread
from .costs import MOST_COPIES

# The matrix's rows: (label, --effects text, per-method settings).
ROWS = (
    ("light", "light", {}),
    ("shadows", "shadows", {}),
    ("soft-shadows", "soft-shadows", {}),
    ("ao", "ao", {}),
    ("ao (five-sample)", "ao", {"march": {"ao_method": "five-sample"}}),
    ("glow", "glow", {}),
    ("orbit-trap", "orbit-trap", {}),
    ("reflections:2", "reflections:2", {}),
    ("refraction:2", "refraction:2@1.5", {}),
    ("dof x8", "dof:0.15@5.75x8", {}),
    ("repeat:16", "repeat:16", {}),
)
COPIES = (1, 4, 16, 64, 256, 1024, MOST_COPIES)
LIGHTS = (1, 2, 4)
DEPTHS = tuple(range(7))
# The matrix's renders of each cell, in one process after one light-only warm-up frame per technique: descriptive
# figures (the claims read the fresh-process extra costs, compare.bench.effects.costs), so one render keeps the main
# command's time.
MATRIX_REPEATS = 1
# A repetition case whose setup + render passes this is the technique's last.
BUDGET_S = 60.0


def timed(method: str, scene: Scene, settings: dict, repeats: int) -> tuple:
    """The last of ``repeats`` frames and the spread of their render and setup seconds."""
    renders, setups, frame = [], [], None
    for _ in range(repeats):
        frame = render(method, scene, **settings)
        renders.append(frame.stats["render_s"])
        setups.append(frame.stats["setup_s"])
    return frame, spread(renders), spread(setups)


def extra_work(frame, plain) -> dict:
    """What the frame did beyond the light-only frame of its technique: rays, DE steps, passes by kind."""
    out = {}
    for key in ("rays_by_kind", "steps_by_kind", "passes_by_kind"):
        mine, theirs = frame.stats.get(key) or {}, plain.stats.get(key) or {}
        extra = {k: int(v) - int(theirs.get(k, 0)) for k, v in mine.items() if int(v) != int(theirs.get(k, 0))}
        if extra:
            out[key] = extra
    return out


def error_against_trace(frame, reference) -> dict | None:
    """The effect's own error measure against trace's frame of the same scene (None for trace itself)."""
    if frame.method == "trace" or reference is None:
        return None
    out = {"image": judge.image_error(frame, reference)}
    names = parse(frame.stats["effects"]).names() if frame.stats.get("effects") else []
    if "dof" in names or "glow" in names:  # blur and glow reach past the surfaces both hit
        out["whole_image"] = judge.whole_image_error(frame, reference)
    if "shadow" in frame.maps and "shadow" in reference.maps:
        agreement = judge.shadow_agreement(frame, reference)
        agreement.pop("masks")
        out["shadow"] = agreement | {"passes": judge.shadow_passes(agreement)}
    if "visibility" in frame.maps and "visibility" in reference.maps:
        out["penumbra"] = judge.penumbra_error(frame, reference)
    if "ao" in frame.maps and "ao" in reference.maps:
        out["ao"] = judge.ao_error(frame, reference)
    return out


# A Frame's arrays a pixel: depth 4, status 1, normal 12, colour 3, steps 4 and five effect maps of 4.
FRAME_BYTES_PER_PIXEL = 44


def peak_bytes(size) -> int:
    """The memory the matrix's frames hold at ``size`` (every row drawn by every technique, all kept for the
    pictures and the errors against trace), twice over for the renders' own working arrays."""
    return 2 * len(ROWS) * len(OURS) * size[0] * size[1] * FRAME_BYTES_PER_PIXEL


def matrix(n: int = 6, size=(600, 600), repeats: int = 3, progress=print) -> tuple[list, dict]:
    """The feature matrix's cells and the frames drawn (``{(label, method): Frame}``)."""
    camera = view_camera(*size)
    cells, frames, plains = [], {}, {}
    for method in OURS:  # first use (driver, JIT, Embree's device) paid outside every cell, not by the first row's
        progress(f"effects: warm-up light frame by {method} ...")
        render(method, Scene(n, camera, effects=parse("light")))
    for label, text, settings in ROWS:
        effects = parse(text)
        name = (effects.names() or ["light"])[0]
        # A variant row (its own settings) is drawn by the techniques it is a variant of, and by trace.
        methods = [m for m in OURS if not settings or m in settings or m == "trace"]
        for method in methods:
            kind, how = effect_support(method)[name]
            cell = {"effect": label, "method": method, "kind": kind, "how": how}
            if draws(kind):
                progress(f"effects: {label} by {method} ...")
                frame, render_s, setup_s = timed(method, Scene(n, camera, effects=effects),
                                                 settings.get(method, {}), repeats)
                frames[(label, method)] = frame
                if label == "light":  # the first row: every later cell is measured against it
                    plains[method] = (frame, render_s)
                plain, plain_s = plains[method]
                cell.update(render_s=render_s, setup_s=setup_s, extra_ms=1e3 * (render_s["median"] - plain_s["median"]),
                            extra_work=extra_work(frame, plain), hits=int((frame.status == HIT).sum()),
                            render_parts=frame.stats["render_parts"], rays_by_kind=frame.stats.get("rays_by_kind"))
            cells.append(cell)
        for cell in cells[-len(methods):]:
            if draws(cell["kind"]):
                cell["error"] = error_against_trace(frames[(label, cell["method"])], frames.get((label, "trace")))
    return cells, frames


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
            if method != "march":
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
    from ..report.doc import ms

    parts = []
    for method in ("raster", "trace"):
        growth = repetition_growth(rows, method)
        if growth:
            last = growth["last"]
            parts.append(f"{method} x{growth['render_ratio']:.1f} render and {ms(last['setup_s']['median'])} setup "
                         f"at {last['copies']} copies"
                         + (f", then {growth['stopped'].split(':')[0]}" if growth["stopped"] else ""))
    return "; ".join(parts)


def lights(n: int = 6, size=(600, 600), repeats: int = 3, progress=print) -> list:
    """Rays (or steps, passes) and time against the number of lights, each with hard shadows."""
    rows = []
    for count in LIGHTS:
        scene = Scene(n, view_camera(*size), effects=parse(f"lights:{count},shadows"))
        for method in OURS:
            progress(f"effects: lights:{count} by {method} ...")
            frame, render_s, _ = timed(method, scene, {}, repeats)
            rows.append({"lights": count, "method": method, "render_s": render_s,
                         **{k: frame.stats.get(k) for k in ("rays_by_kind", "steps_by_kind", "passes_by_kind")
                            if frame.stats.get(k)}})
    return rows


def _by_depth(text_of, n, size, repeats, depths, progress) -> list:
    """Rays (steps) and time of trace and march against a depth, the effect ``text_of(depth)``."""
    rows = []
    for depth in depths:
        scene = Scene(n, view_camera(*size), effects=parse(text_of(depth)))
        for method in ("trace", "march"):
            progress(f"effects: {text_of(depth)} by {method} ...")
            frame, render_s, _ = timed(method, scene, {}, repeats)
            rows.append({"depth": depth, "method": method, "render_s": render_s,
                         **{k: frame.stats.get(k) for k in ("rays_by_kind", "steps_by_kind") if frame.stats.get(k)}})
    return rows


def reflection_depths(n: int = 6, size=(600, 600), repeats: int = 3, progress=print) -> list:
    """Rays (steps) and time against the reflection depth, for the techniques that mirror every bounce."""
    return _by_depth(lambda depth: f"reflections:{depth}", n, size, repeats, DEPTHS, progress)


def refraction_depths(n: int = 6, size=(600, 600), repeats: int = 3, ior: float = 1.5, depths=DEPTHS,
                      progress=print) -> list:
    """Rays (steps) and time against the refraction depth, for the techniques that refract."""
    return _by_depth(lambda depth: f"refraction:{depth}@{ior}", n, size, repeats, depths, progress)


# Depth of field on the picture view: a lens of radius APERTURE focused on the target (5.75 along the view axis,
# where the tetrahedron's middle is), the back and the ground blurred; N lens samples against trace's REFERENCE_LENS.
APERTURE, FOCUS = 0.15, 5.75
LENS_SAMPLES = (1, 2, 4, 8, 16)
REFERENCE_LENS = 256
# March's lens marches share one invocation's loop budget: every N here marches with this many steps at most
# (unresolved pixels would show in the error; the rows count them).
DOF_MARCH_STEPS = 192
# Depth of field's own size: its reference (256 lens rays a pixel) took 79 s of the main command at 600x600; at a
# quarter of the pixels it takes a quarter of that (its errors are means over this size's image).
DOF_SIZE = (300, 300)


def dof_convergence(n: int = 6, size=(600, 600), samples=LENS_SAMPLES, reference_samples: int = REFERENCE_LENS,
                    repeats: int = 3, progress=print) -> dict:
    """Depth of field: each technique's image error against trace's ``reference_samples``-sample frame and its
    render time, against the lens samples N; and march and raster (its accumulated lens views) against trace at
    the same N (the same lens points)."""
    def scene(count):
        return Scene(n, view_camera(*size), effects=parse(f"dof:{APERTURE}@{FOCUS}x{count}"))

    progress(f"effects: dof reference, trace x{reference_samples} ...")
    reference, reference_s, _ = timed("trace", scene(reference_samples), {}, 1)
    rows = []
    for count in samples:
        frames = {}
        for method, settings in (("trace", {}), ("march", {"max_steps": DOF_MARCH_STEPS}), ("raster", {}),
                                 ("raster", {"dof_method": "blur"})):
            progress(f"effects: dof x{count} by {method} ...")
            frame, render_s, _ = timed(method, scene(count), settings, repeats)
            frames.setdefault(method, frame)
            label = method + (" (blur)" if settings.get("dof_method") == "blur" else "")
            rows.append({"samples": count, "method": label, "render_s": render_s, "settings": settings,
                         "error": judge.whole_image_error(frame, reference),
                         "unresolved": int((frame.status == 2).sum()),
                         **{k: frame.stats.get(k) for k in ("rays_by_kind", "steps_by_kind", "passes_by_kind")
                            if frame.stats.get(k)}})
            if method != "trace":
                rows[-1]["against_trace"] = judge.whole_image_error(frame, frames["trace"])
    raster = effect_support("raster")["dof"]
    return {"aperture": APERTURE, "focus": FOCUS, "reference_samples": reference_samples,
            "reference_render_s": reference_s, "rows": rows, "raster": {"kind": raster[0], "how": raster[1]},
            "size": list(size)}


SHADOW_MAPS = (256, 512, 1024, 2048, 4096)


def shadow_map_error(n: int = 6, size=(600, 600), texels=SHADOW_MAPS, progress=print) -> list:
    """Raster's hard-shadow mask against trace's as its shadow map grows: mismatch, unexplained, render time."""
    scene = Scene(n, view_camera(*size), effects=parse("shadows"))
    reference = render("trace", scene)
    rows = []
    for count in texels:
        progress(f"effects: raster shadow map {count} ...")
        frame = render("raster", scene, shadow_map=count)
        agreement = judge.shadow_agreement(frame, reference)
        rows.append({"shadow_map": count, "render_s": frame.stats["render_s"],
                     **{k: agreement[k] for k in ("judged", "mismatch", "mismatch_fraction", "unexplained",
                                                  "unexplained_fraction", "edge_px")}})
    return rows


SEED_BUDGET = {"primary": 360_000, "shadow": 180_000, "reflection": 140_000}


def ray_budget(n: int = 6, size=(600, 600), depths=(1, 6)) -> list:
    """Seed 001's scene (object, ground, one light, reflective object) counted by trace, per reflection depth."""
    rows = []
    for depth in depths:
        frame = render("trace", Scene(n, view_camera(*size), effects=parse(f"shadows,reflections:{depth}")))
        kinds = {k: frame.stats["rays_by_kind"][k] for k in ("primary", "shadow", "reflection")}
        hits = int((frame.status == HIT).sum())
        tetra = int(((frame.status == HIT) & ~frame.maps["ground"]).sum())
        rows.append({"depth": depth, "size": list(size), "rays": kinds, "total": sum(kinds.values()),
                     "hits": hits, "tetrahedron_hits": tetra, "covered": hits / (size[0] * size[1]),
                     "tetrahedron_covered": tetra / (size[0] * size[1]),
                     "line": budget_line(kinds), "seed_line": budget_line(SEED_BUDGET)})
    return rows


def budget_line(kinds: dict) -> str:
    """Rays by kind the way seed 001 writes them: '360,000 + 180,000 + 140,000 = 680,000'."""
    parts = [kinds["primary"], kinds["shadow"], kinds["reflection"]]
    return " + ".join(f"{v:,}" for v in parts) + f" = {sum(parts):,}"


def run(n: int = 6, size=(600, 600), repeats: int = 3, quick: bool = False, copies=None, budget_size=(600, 600),
        progress=print, depths=DEPTHS, lens=None, matrix_repeats: int = MATRIX_REPEATS,
        costs: dict | None = None, matching: dict | None = None) -> tuple[dict, dict]:
    """Everything above: ``(record, frames)``, with ``costs``: the effects' extra costs timed in fresh
    processes (:func:`compare.bench.effects.costs.run`, rules.toml's processes; ``costs`` overrides its
    keywords: processes, repeats, warmup). The matrix draws each cell ``matrix_repeats`` times in this one
    process (descriptive figures: no claim rests on them), the other tables ``repeats`` times. ``quick``:
    n <= 4 at 200x200, one render a cell, rules.toml's quick processes (labelled), up to 64 copies, the ray
    budget at 200x200, lens samples up to 8 against 64; ``copies``, ``budget_size``, the refraction ``depths``
    and ``lens``, ``(lens samples, reference samples)``, override (tests run tiny ones), and ``matching`` the
    keywords of :func:`compare.bench.effects.matching.match` (soft shadows and AO at matched error)."""
    from renderers import gl

    from ...io import machine, now, versions
    from . import costs as effect_costs, matching as effect_matching
    from .. import rules

    if quick:
        n, size, repeats, matrix_repeats, budget_size = min(n, 4), (200, 200), 1, 1, (200, 200)
    copies = copies or (COPIES[:4] if quick else COPIES)
    cells, frames = matrix(n, size, matrix_repeats, progress)
    timed_costs = effect_costs.run(n, size, **{"processes": rules.QUICK_PROCESSES if quick else rules.PROCESSES,
                                              "quick": quick, "progress": progress, **(costs or {})})
    record = {
        "n": n, "size": list(size), "repeats": repeats, "matrix_repeats": matrix_repeats, "machine": machine(), "rules": rules.identity(),
        "gl": gl.renderer_info(), "versions": versions(), "date": now(), "camera": "scenes.view_camera",
        "matrix": cells, "costs": timed_costs,
        "repetition": repetition(n, size, copies, 1, progress=progress),  # descriptive: the claim's are timed above
        "lights": lights(n, size, repeats, progress),
        "reflections": reflection_depths(n, size, repeats, progress),
        "refraction": refraction_depths(n, size, repeats, depths=depths, progress=progress),
        "dof": dof_convergence(n, min(size, DOF_SIZE, key=lambda s: s[0] * s[1]),
                               *(lens or ((LENS_SAMPLES[:4], 64) if quick else (LENS_SAMPLES, REFERENCE_LENS))),
                               repeats, progress),
        "shadow_maps": shadow_map_error(n, size, SHADOW_MAPS[:3] if quick else SHADOW_MAPS, progress),
        "ray_budget": ray_budget(n, budget_size),
        "matched": [effect_matching.match(effect, n, progress=progress,
                                          **({"size": (100, 100), "reference_rays": 128} if quick else {}),
                                          **(matching or {})) for effect in effect_matching.EFFECTS],
    }
    return record, frames


def plot_matrix(cells, frames, path) -> None:
    """Every effect (rows) by every technique (columns): its image, or why it cannot be drawn."""
    from ..report.plots import figure

    labels = [label for label, _, _ in ROWS]

    def draw(fig):
        axes = fig.subplots(len(labels), len(OURS))
        for ax in axes.ravel():
            ax.axis("off")  # cells a row does not have (a variant's) stay blank
        for cell in cells:
            ax = axes[labels.index(cell["effect"]), OURS.index(cell["method"])]
            ax.axis("on")
            ax.set_xticks([])
            ax.set_yticks([])
            frame = frames.get((cell["effect"], cell["method"]))
            if frame is None:
                ax.text(0.5, 0.5, cell["kind"], ha="center", va="center", fontsize=9, color="0.4")
                ax.set_facecolor("0.93")
            else:
                ax.imshow(frame.color)
                ms = 1e3 * cell["render_s"]["median"]
                ax.set_xlabel(f"{cell['kind']}, {ms:.0f} ms (one process)", fontsize=7)
            if cell is next(c for c in cells if c["effect"] == cell["effect"]):  # the row's first cell
                ax.set_ylabel(cell["effect"], fontsize=8)
            if cell["effect"] == labels[0]:
                ax.set_title(cell["method"], fontsize=9)

    figure(path, draw, size=(6.0, 2.0 * len(labels)))


def plot_repetition(rows, path) -> None:
    """Setup and render time against the number of copies (log-log), each technique until it stops."""
    from ..report.plots import COLORS, figure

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


def _error_text(cell: dict) -> str:
    error = cell.get("error")
    if cell["method"] == "trace":
        return "the reference"
    if not error:
        return "no reference (trace cannot draw it)"
    if "shadow" in error:
        s = error["shadow"]
        return (f"shadow mask {100 * s['mismatch_fraction']:.2f}% differ, {100 * s['unexplained_fraction']:.3f}% "
                f"unexplained ({'passes' if s['passes'] else 'FAILS'})")
    if "penumbra" in error:
        return f"visibility mean |error| {error['penumbra']['mean_abs_error']:.3f}"
    if "ao" in error:
        return f"AO mean |error| {error['ao']['mean_abs_error']:.3f}, Spearman {error['ao']['spearman']:.2f}"
    if "whole_image" in error:
        whole = error["whole_image"]
        return f"whole image mean |error| {whole['mean_abs']:.1f}/255, {100 * whole['above_8_fraction']:.1f}% > 8"
    return f"image mean |error| {error['image']['mean_abs']:.1f}/255, {100 * error['image']['above_8_fraction']:.1f}% > 8"


def _work_text(extra: dict) -> str:
    parts = []
    for key, unit in (("rays_by_kind", "rays"), ("steps_by_kind", "steps"), ("passes_by_kind", "passes")):
        for kind, count in (extra.get(key) or {}).items():
            parts.append(f"+{count:,} {kind} {unit}")
    return ", ".join(parts) or "none"


def matrix_rows(record: dict) -> list[dict]:
    """The feature matrix as table rows: effect, then one cell per technique (kind, its one-process ms and
    extra ms, extra work, error)."""
    rows = []
    for label, _, _ in ROWS:
        row = {"effect": label, **{m: "-" for m in OURS}}
        for cell in (c for c in record["matrix"] if c["effect"] == label):
            if not draws(cell["kind"]):
                row[cell["method"]] = cell["kind"]
                continue
            row[cell["method"]] = (f"{cell['kind']}: {1e3 * cell['render_s']['median']:.0f} ms, one process "
                                   f"({cell['extra_ms']:+.0f} ms); {_work_text(cell['extra_work'])}; "
                                   f"{_error_text(cell)}")
        rows.append(row)
    return rows


def picture_name(label: str) -> str:
    """File stem of a matrix cell's picture: 'ao (five-sample)' -> 'ao-five-sample'."""
    return label.replace(" ", "-").replace(":", "").replace("(", "").replace(")", "")


def files(record: dict, frames: dict) -> dict:
    """``{name: writer}``: effects.json, the matrix and repetition plots, and each cell's picture."""
    from skimage.io import imsave

    from ...io import json_text

    out = {"effects.json": lambda p: p.write_text(json_text(record)),
           "effects.png": lambda p: plot_matrix(record["matrix"], frames, p),
           "repetition.png": lambda p: plot_repetition(record["repetition"], p)}
    for (label, method), frame in frames.items():
        out[f"{picture_name(label)}_{method}.png"] = lambda p, f=frame: imsave(p, f.color, check_contrast=False)
    return out
