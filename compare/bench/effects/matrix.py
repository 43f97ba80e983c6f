"""``python -m compare effects``: every effect of every technique, what it costs and how far it is from the
reference. :func:`run` draws the feature matrix, times the extra costs and builds each unit's own tables on the
picture view; the timings are reported, never asserted (they drift between runs, so each comparison is made
inside one run).
"""
from __future__ import annotations

from renderers import OURS, render
from renderers.registry import EFFECTS_REFERENCE, draws, effect_support
from scenes import Scene, view_camera
from scenes.effects import parse
from scenes.status import HIT

from .unit import image_text, timed
from .units import ROWS, UNITS, dof, lights, reflections, refraction, repeat, shadows

# The matrix's renders of each cell, in one process after one light-only warm-up frame per technique: descriptive
# figures (the claims read the fresh-process extra costs, compare.bench.effects.costs), so one render keeps the main
# command's time.
MATRIX_REPEATS = 1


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
    """Each effect's part of the error against the reference's frame of the same scene (None for the reference
    itself): every unit's judge, in the registry's order."""
    if frame.method == EFFECTS_REFERENCE or reference is None:
        return None
    out = {}
    for unit in UNITS:
        if unit.judge is not None:
            out.update(unit.judge(frame, reference))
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
        # A variant row (its own settings) is drawn by the techniques it is a variant of, and by the reference.
        methods = [m for m in OURS if not settings or m in settings or m == EFFECTS_REFERENCE]
        for method in methods:
            kind, how = effect_support(method)[name]
            cell = {"effect": label, "method": method, "kind": kind, "how": how}
            if draws(kind):
                progress(f"effects: {label} by {method} ...")
                frame, render_s, setup_s = timed(method, Scene(n, camera, effects=effects),
                                                 settings.get(method, {}), repeats)
                frames[(label, method)] = frame
                if label == ROWS[0].label:  # the light-only row: every later cell is measured against it
                    plains[method] = (frame, render_s)
                plain, plain_s = plains[method]
                cell.update(render_s=render_s, setup_s=setup_s, extra_ms=1e3 * (render_s["median"] - plain_s["median"]),
                            extra_work=extra_work(frame, plain), hits=int((frame.status == HIT).sum()),
                            render_parts=frame.stats["render_parts"], rays_by_kind=frame.stats.get("rays_by_kind"))
            cells.append(cell)
        for cell in cells[-len(methods):]:
            if draws(cell["kind"]):
                cell["error"] = error_against_trace(frames[(label, cell["method"])], frames.get((label, EFFECTS_REFERENCE)))
    return cells, frames


def run(n: int = 6, size=(600, 600), repeats: int = 3, quick: bool = False, copies=None, budget_size=(600, 600),
        progress=print, depths=refraction.DEPTHS, lens=None, matrix_repeats: int = MATRIX_REPEATS,
        costs: dict | None = None, matching: dict | None = None) -> tuple[dict, dict]:
    """Every effect of every technique on the picture view (``scenes.view_camera``): ``(record, frames)``.

    Back to back in this one process except the extra costs:

    * the feature matrix (:func:`matrix`): each row of each effect's unit (``units.ROWS``) x technique, with the
      cell's kind (``renderers.registry.effect_support``), its render time in this one process, the extra work
      over the same technique's light-only frame (rays, DE steps or passes) and each unit's part of its error
      against the reference's frame of the same effect (``renderers.registry.EFFECTS_REFERENCE``: trace);
    * the extra costs the effect claims judge (:mod:`compare.bench.effects.costs`): the timed cells in fresh
      processes, each with a warm-up and shuffled rounds, every extra cost paired inside each process and given
      with its interval over the processes;
    * the effects' own tables, each in its unit: repetition against the copies (``repeat``), lights
      (``lights``), reflections and refraction by depth (``reflections``, ``refraction``), depth of field against
      the lens samples (``dof``), the shadow map's resolution (``shadows``) and seed 001's ray budget
      (``reflections``); soft shadows and AO at matched error (``matching``).

    ``costs`` overrides the keywords of :func:`compare.bench.effects.costs.run` (processes, repeats, warmup;
    rules.toml's processes otherwise). The matrix draws each cell ``matrix_repeats`` times in this one
    process (descriptive figures: no claim rests on them), the other tables ``repeats`` times. ``quick``:
    n <= 4 at 200x200, one render a cell, rules.toml's quick processes (labelled), up to 64 copies, the ray
    budget at 200x200, lens samples up to 8 against 64; ``copies``, ``budget_size``, the refraction ``depths``
    and ``lens``, ``(lens samples, reference samples)``, override (tests run tiny ones), and ``matching`` the
    keywords of :func:`compare.bench.effects.matching.match` (soft shadows and AO at matched error)."""
    from renderers import gl

    from ...io import machine, now, versions
    from .. import rules
    from . import costs as effect_costs
    from . import matching as effect_matching

    if quick:
        n, size, repeats, matrix_repeats, budget_size = min(n, 4), (200, 200), 1, 1, (200, 200)
    copies = copies or (repeat.COPIES[:4] if quick else repeat.COPIES)
    cells, frames = matrix(n, size, matrix_repeats, progress)
    timed_costs = effect_costs.run(n, size, **{"processes": rules.QUICK_PROCESSES if quick else rules.PROCESSES,
                                              "quick": quick, "progress": progress, **(costs or {})})
    record = {
        "n": n, "size": list(size), "repeats": repeats, "matrix_repeats": matrix_repeats, "machine": machine(), "rules": rules.identity(),
        "gl": gl.renderer_info(), "versions": versions(), "date": now(), "camera": "scenes.view_camera",
        "matrix": cells, "costs": timed_costs,
        "repetition": repeat.repetition(n, size, copies, 1, progress=progress),  # descriptive: the claim's are timed
        "lights": lights.table(n, size, repeats, progress),
        "reflections": reflections.depths(n, size, repeats, progress),
        "refraction": refraction.depths(n, size, repeats, depths=depths, progress=progress),
        "dof": dof.convergence(n, min(size, dof.DOF_SIZE, key=lambda s: s[0] * s[1]),
                               *(lens or ((dof.LENS_SAMPLES[:4], 64) if quick else (dof.LENS_SAMPLES,
                                                                                     dof.REFERENCE_LENS))),
                               repeats, progress),
        "shadow_maps": shadows.shadow_map_error(n, size, shadows.SHADOW_MAPS[:3] if quick else shadows.SHADOW_MAPS,
                                                    progress),
        "ray_budget": reflections.ray_budget(n, budget_size),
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


def _error_text(cell: dict) -> str:
    """A drawn cell's error in words: the first effect's own words, in the registry's order, else its image error."""
    error = cell.get("error")
    if cell["method"] == EFFECTS_REFERENCE:
        return "the reference"
    if not error:
        return f"no reference ({EFFECTS_REFERENCE} cannot draw it)"
    return next((text for unit in UNITS if unit.text and (text := unit.text(error))), None) or image_text(error)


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
           "repetition.png": lambda p: repeat.plot(record["repetition"], p)}
    for (label, method), frame in frames.items():
        out[f"{picture_name(label)}_{method}.png"] = lambda p, f=frame: imsave(p, f.color, check_contrast=False)
    return out
