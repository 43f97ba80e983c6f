"""The report's effects section and effect findings, from one ``python -m compare effects`` record."""
from __future__ import annotations

import shutil
from pathlib import Path

from renderers import OURS
from renderers.registry import draws

from ..effects import costs as effect_costs
from ..effects import matching as effect_matching
from ..effects import matrix as effects
from ..effects.unit import inexact_cell
from ..effects.units import ao, repeat
from .doc import ms

SECTION = "Effects, technique by technique"


def obtain(record_path: Path | None, out_dir: Path, quick: bool, progress=print) -> dict:
    """The effects record with its pictures in ``out_dir``: read from ``record_path``'s folder, or measured now."""
    from ..runs import record_files

    if record_path is not None:
        record = record_files.read_effects(record_path)
        for picture in Path(record_path).parent.glob("*.png"):
            shutil.copy(picture, out_dir / picture.name)
        return record
    return measure(out_dir, quick, progress)


def measure(out_dir: Path, quick: bool, progress=print) -> dict:
    """Run the effects benchmark now and write its files (effects.json and the pictures) into ``out_dir``."""
    record, frames = effects.run(quick=quick, progress=progress)
    for name, write in effects.files(record, frames).items():
        write(out_dir / name)
    return record


def section(doc, record: dict) -> None:
    n, (w, h) = record["n"], record["size"]
    doc.h(SECTION)
    doc.p(f"Seed 001's lit scene (a point light with Lambert's cosine law and inverse-square falloff, a ground "
          f"square) and every effect of both seeds, at {w}x{h}, n = {n}, from the picture view (`python -m compare "
          f"effects`, {record['date']}). The matrix's times are one process's ({_matrix_renders(record)}): figures "
          f"to read, not to compare; the extra costs the claims judge are timed in fresh processes (the table "
          f"after the pictures). A cell's "
          f"kind says what the technique pays: native (its own pass does it), extra rays, extra pass, approximation "
          f"(a different quantity, measured against the reference), mesh copies, not built (a way exists: the cell "
          f"says which and what it would cost) or not possible (with the reason no way exists). "
          f"Extra time and work are over the same technique's light-only frame; errors are against trace's frame "
          f"of the same effect, on the pixels both see on the same surface.")
    doc.table(["effect", *OURS], [[row["effect"], *(row.get(m, "") for m in OURS)]
                                  for row in effects.matrix_rows(record)])
    reasons = {(c["effect"], c["method"]): (c["kind"], c["how"]) for c in record["matrix"] if not draws(c["kind"])}
    doc.bullets([f"{method}, {effect} ({kind}): {how}" for (effect, method), (kind, how) in reasons.items()])
    doc.img("effects.png", "every effect (rows) by every technique (columns)")
    doc.p("Look across a row: the same effect by each technique that has it, the cell's kind and render time "
          "under each picture; the table gives each one's error against trace's. " + _ao_sentence(record))
    _costs(doc, record)
    _matched(doc, record)
    _repetition(doc, record)
    _shadow_maps(doc, record)
    _lights(doc, record)
    _reflections(doc, record)
    if "refraction" in record:
        _refraction(doc, record)
    if "dof" in record:
        _dof(doc, record)
    _budget(doc, record)


def _matrix_renders(record) -> str:
    count = record.get("matrix_repeats", record["repeats"])
    return f"the median of {count} renders a cell" if count > 1 else "one render a cell"


COSTS_HEADING = "Extra costs, timed in fresh processes"


def _costs(doc, record) -> None:
    """The extra costs the claims judge: each pair's effect and base with their intervals, the paired extra share
    with its interval, and whether that interval covers zero."""
    costs = record.get("costs")
    doc.h(COSTS_HEADING, 3)
    if not costs:
        doc.p("This effects record has no fresh-process timings (it predates them): its timed claims are not "
              "measured. Rerun `python -m compare effects`.")
        return
    cells = {(c["method"], c["effect"]): c for c in costs["cells"]}
    rows = []
    for x in costs["extras"]:
        ratio = x["render_s"]
        low, high = ratio["ci"]
        share = (f"{100 * (ratio['ratio'] - 1):+.1f}%" + ("" if ratio["covers_one"] is None else
                                                         f" [{100 * (low - 1):+.1f}% to {100 * (high - 1):+.1f}%]"))
        rows.append([x["method"], x["effect"], x["base"],
                     effect_costs.time_text(cells[(x["method"], x["effect"])]["render_s"]),
                     effect_costs.time_text(cells[(x["method"], x["base"])]["render_s"]), share, ratio["processes"],
                     {True: "covers zero: no extra cost shown", False: "above zero" if ratio["ratio"] > 1 else
                      "below zero", None: "no interval (one process)"}[ratio["covers_one"]]])
    doc.table(["technique", "effect", "over", "effect render", "base render", "extra share [interval]", "processes",
               "interval"], rows)
    once = "; ".join(f"{o['method']} {o['effect']} is timed once a process ({o['why']})" for o in costs["one_repeat"])
    label = " (`--quick`: too few processes for the rules, labelled so)" if costs.get("quick") else ""
    warm = {0: "no warm-up", 1: "a warm-up render of every cell above"}.get(
        costs["warmup"], f"{costs['warmup']} warm-up renders of every cell above")
    doc.p(f"{costs['processes']} fresh processes{label}, one after another ({costs['wall_s']:.0f} s), each drawing "
          f"{warm}, then {costs['repeats']} round{'s' if costs['repeats'] != 1 else ''}, each round every cell once in its own shuffled order; every render "
          f"one-shot, with every cache cleared after it, as in the sweep's cases. " + (once + ". " if once else "")
          + f"A cell's render is the geometric mean of its process medians with its {100 * costs['level']:.0f}% t "
          f"interval; an extra share is paired: each process's effect median over its own base median (what moves a "
          f"whole process cancels), pooled as a ratio of geometric means with its t interval over the processes' log "
          f"ratios. An interval that covers zero says no extra cost was shown, not that there is none. "
          f"{costs['under_load']} of the processes ran under load (rules.toml's load per core)"
          + (f"; {len(costs['failed'])} failed and are left out ({'; '.join(costs['failed'])})" if costs["failed"]
             else "") + ".")


MATCHED_HEADING = "Soft shadows and AO at matched error"


def _matched(doc, record) -> None:
    """Trace's sample rays tuned to march's error against a many-ray trace (compare.bench.effects.matching)."""
    matched = record.get("matched")
    if not matched:
        return
    doc.h(MATCHED_HEADING, 3)
    doc.p("The extra costs above set march's one-march soft shadows and step-count AO against trace's 64 rays a hit, "
          "whatever their errors. Here both are measured against trace with many rays (its estimate converges on "
          "the area light's visibility and the hemisphere's occlusion): march's mean error against it is the target, "
          "and trace's ray count is the fewest (1, 2, 4, ...) whose error is no worse; then both are timed, medians "
          "of a few renders in one process (labelled: not the fresh processes above).")
    doc.table(["effect", "size, n", "reference", "march's error", "trace's error by rays", "matched at",
               "trace / march render"],
              [[m["effect"], f"{m['size'][0]}x{m['size'][1]}, n = {m['n']}", f"trace x{m['reference_rays']}",
                f"{m['march_error']:.3g} ({m['judged']})",
                ", ".join(f"{t['rays']}: {t['mean_abs_error']:.3g}" for t in m["tried"]),
                "never (up to the last count)" if m["matched_rays"] is None else f"{m['parameter']} = {m['matched_rays']}",
                "-" if m["matched_rays"] is None else
                f"{1e3 * m['trace_s']['median']:.3g} / {1e3 * m['march_s']['median']:.3g} ms = "
                f"x{m['trace_s']['median'] / m['march_s']['median']:.3g}"] for m in matched])


def _ao_sentence(record) -> str:
    """How well each AO tracks trace's hemisphere rays, from the record (Spearman over same-surface pixels)."""
    parts = []
    for cell in record["matrix"]:
        found = ((cell.get("error") or {}).get("ao") or {})
        if cell["effect"].startswith(ao.NAME) and found:
            parts.append(f"{cell['method']} ({ao.variant(cell)}) rank-correlates {found['spearman']:.2f} with it "
                         f"(mean |error| {found['mean_abs_error']:.3f})")
    return ("Ambient occlusion against trace's hemisphere rays: " + "; ".join(parts) + ".") if parts else ""


def _repetition(doc, record) -> None:
    doc.h("Repetition: copies against cost", 3)
    rows = []
    for r in record["repetition"]:
        if "render_s" not in r:
            rows.append([r["copies"], r["method"], "-", "-", "-", r.get("stopped", "")])
            continue
        rows.append([r["copies"], r["method"], f"{r['setup_s']['median']:.3f} s", ms(r["render_s"]["median"]),
                     f"{r['triangles']:,}", r.get("stopped", "")])
    doc.table(["copies", "method", "setup", "render", "triangles", "stopped"], rows)
    stops = [f"{r['method']} stops at {r['copies']} copies ({r['stopped']})" for r in record["repetition"] if r.get("stopped")]
    doc.p("The camera pulls back until every copy is in frame. March folds space into one tile (a modulo), so "
          "its cost follows the pixels the copies cover, not their number; raster draws one mesh instanced; "
          "trace copies the mesh per tile (embreex has no instancing) and builds a BVH over all of it. "
          + ("; ".join(stops) + "." if stops else f"No technique ran out of memory or of the {repeat.BUDGET_S:.0f} s "
             f"budget per frame up to the largest grid ({record['repetition'][-1]['copies']} copies, the most "
             f"`repeat` takes).")
          + " Setup here is measured in one process with Mesa's shader cache on, so shader compiles after the "
            "first are served from it; the sweep's fresh processes (cache off) give the cold compile times.")
    doc.img("repetition.png", "setup and render time against copies")
    doc.p("Look at the slopes: a technique whose line rises with the copies pays per copy; a flat line pays per pixel."
          " The table's times are one process's (a descriptive figure); the modulo claim reads march's in the "
          "effects' fresh processes: " + _timed_modulo(record) + ".")


def _shadow_maps(doc, record) -> None:
    rows = record.get("shadow_maps") or []
    if not rows:
        return
    doc.h("Raster's shadow map: resolution against error", 3)
    doc.table(["texels per side", "mask differs from trace", "unexplained (beyond the edge band)", "render"],
              [[r["shadow_map"], f"{100 * r['mismatch_fraction']:.3f}% ({r['mismatch']:,} px)",
                f"{100 * r['unexplained_fraction']:.4f}% ({r['unexplained']:,} px)", ms(r["render_s"])] for r in rows])
    fractions = [r["mismatch_fraction"] for r in rows]
    trend = ("fall as the map grows" if all(a >= b for a, b in zip(fractions, fractions[1:]))
             else "do not fall steadily with the map's size")
    doc.p(f"The same scene and camera as the matrix. The differences gather on the shadow's edge, where a texel "
          f"covers several screen pixels, and {trend}: {100 * fractions[0]:.2f}% at {rows[0]['shadow_map']} texels, "
          f"{100 * fractions[-1]:.2f}% at {rows[-1]['shadow_map']} (the edge band is {rows[0]['edge_px']:g} px, "
          f"`compare.tolerances.SHADOW_EDGE_PX`).")


def _lights(doc, record) -> None:
    doc.h("Lights: one, two, four", 3)
    rows = []
    for r in record["lights"]:
        work = r.get("rays_by_kind") or r.get("passes_by_kind") or {}
        rows.append([r["lights"], r["method"], ms(r["render_s"]["median"]),
                     ", ".join(f"{k} {v:,}" for k, v in work.items() if v)])
    doc.table(["lights", "method", "render", "rays or passes"], rows)


def _depth_table(doc, rows, kind: str) -> None:
    """Render time, ``kind`` rays and DE steps by depth and technique."""
    doc.table(["depth", "method", "render", f"{kind} rays", f"{kind} DE steps"],
              [[r["depth"], r["method"], ms(r["render_s"]["median"]), f"{(r.get('rays_by_kind') or {}).get(kind, 0):,}",
                f"{(r.get('steps_by_kind') or {}).get(kind, 0):,}"] for r in rows])


def _reflections(doc, record) -> None:
    doc.h("Reflections by depth", 3)
    _depth_table(doc, record["reflections"], "reflection")
    doc.p("Depth 0 is the light-only frame exactly (tested). Rasterization mirrors only by approximation: its "
          "screen-space reflections (one pass) see one bounce of what the screen shows: " + _raster_how(record, "reflections"))


def _refraction(doc, record) -> None:
    doc.h("Refraction by depth", 3)
    _depth_table(doc, record["refraction"], "refraction")
    doc.p("The tetrahedron as a dielectric (index 1.5, exact unpolarised Fresnel; total internal reflection "
          "mirrors): one refracted ray per interface a path meets, the Fresnel-reflected share taking the face's own "
          "shading (a single path, not a tree). March steps inside the solid on the negated DE, which inside every "
          "level-n leaf is minus the exact distance to its faces (tested). Depth 0 is the opaque frame exactly "
          "(tested). Rasterization draws the first surface only: " + _raster_how(record, "refraction"))


def _dof(doc, record) -> None:
    dof = record["dof"]
    doc.h("Depth of field against the lens samples", 3)
    rows = []
    for r in dof["rows"]:
        same = r.get("against_trace")
        rows.append([r["samples"], r["method"], ms(r["render_s"]["median"]),
                     f"{r['error']['mean_abs']:.2f}", f"{100 * r['error']['above_8_fraction']:.1f}%",
                     f"{same['mean_abs']:.2f}" if same else "-", r.get("unresolved", 0)])
    doc.table(["N", "method", "render", f"mean |error| vs trace x{dof['reference_samples']}", "> 8 of 255",
               "vs trace, same N", "unresolved"], rows)
    at = f" at {dof['size'][0]}x{dof['size'][1]}" if "size" in dof else ""
    doc.p(f"A thin lens of radius {dof['aperture']} focused {dof['focus']} along the view axis{at}; N lens points "
          f"(Vogel's spiral, the same for every pixel and technique), each lens ray shaded with every effect; errors "
          f"over the whole image (blur crosses silhouettes) against trace's {dof['reference_samples']}-sample frame, "
          f"which took {ms(dof['reference_render_s']['median'])}. Raster ({dof['raster']['kind']}): "
          f"{dof['raster']['how']}. Trace, march and raster at the same N see the same lens points, so their "
          f"difference is the technique's, not the sampling's.")


def _raster_how(record, effect) -> str:
    """How the rasterizer (the technique that does not draw ``effect`` itself) stands in for it."""
    cell = inexact_cell(record, effect)
    return f"{cell['kind']}, {cell['how']}." if cell else "no cell."


def _budget(doc, record) -> None:
    doc.h("Seed 001's ray budget, counted", 3)
    for r in record["ray_budget"]:
        doc.p(f"Reflection depth {r['depth']}: **{r['line']}** rays (primary + shadow + reflection), against the "
              f"seed's {r['seed_line']}. Here {100 * r['covered']:.0f}% of the {r['size'][0]}x{r['size'][1]} frame "
              f"is object or ground (the seed: about half is sky) and the tetrahedron covers "
              f"{100 * r['tetrahedron_covered']:.0f}% (the only reflective surface, as in the seed, where all but "
              f"the ground reflect); every hit sends a shadow ray, so do the points mirror rays reach.")


def findings(record: dict) -> list[tuple[str, str]]:
    """Quotable sentences from the effects record, each with its figure and its section's heading."""
    out = []
    cells = {(c["effect"], c["method"]): c for c in record["matrix"]}
    try:  # an effects record older than the fresh-process costs has no such sentence
        err = (cells[("soft-shadows", "march")].get("error") or {}).get("penumbra", {})
        costs = record["costs"]
        out.append((f"Soft shadows: march's one shadow march renders in "
                    f"{effect_costs.time_text(effect_costs.cell(costs, 'march', 'soft-shadows')['render_s'])} against "
                    f"trace's {effect_costs.time_text(effect_costs.cell(costs, 'trace', 'soft-shadows')['render_s'])} "
                    f"for its area light ({costs['processes']} fresh processes); its light visibility's mean error "
                    f"against trace's area light in the matrix's frame ({record['size'][0]}x{record['size'][1]}) is "
                    f"{(err.get('in_penumbra') or {}).get('mean_abs_error', float('nan')):.3f} of full light over the "
                    f"{(err.get('in_penumbra') or {}).get('pixels', 0):,} pixels where that light is partly hidden "
                    f"(the penumbra), {err.get('mean_abs_error', float('nan')):.3f} over all "
                    f"{err.get('pixels', 0):,} pixels both see.", COSTS_HEADING))
    except KeyError:
        pass
    for matched in (m for m in record.get("matched") or () if m["effect"] == "soft-shadows"):
        out.append((effect_matching.sentence(matched) + ".", MATCHED_HEADING))
    try:
        shadow = (cells[("shadows", "march")].get("error") or {}).get("shadow", {})
        raster = (cells[("shadows", "raster")].get("error") or {}).get("shadow", {})
        out.append((f"Hard shadows agree with trace's on {100 * (1 - shadow.get('mismatch_fraction', 1)):.2f}% of "
                   f"pixels for march and {100 * (1 - raster.get('mismatch_fraction', 1)):.2f}% for raster's shadow "
                   f"map, {100 * shadow.get('unexplained_fraction', 1):.3f}% and "
                   f"{100 * raster.get('unexplained_fraction', 1):.3f}% farther from its edge than each one's "
                   f"resolution.", SECTION))
    except KeyError:
        pass
    try:  # march's repetition from the fresh processes; the mesh methods' from the one-process table
        out.append((_modulo_words(record) + "; in one process, " + repeat.mesh_repetition_text(record["repetition"])
                    + ".", "Repetition: copies against cost"))
    except KeyError:
        pass
    return out


def _timed_modulo(record) -> str:
    try:
        return _modulo_words(record)
    except KeyError as error:
        return str(error).strip("'\"")


def _modulo_words(record) -> str:
    """March's render at the most copies against one, from the fresh processes (KeyError where not timed)."""
    copies = effect_costs.MOST_COPIES
    ratio = effect_costs.extra(record["costs"], "march", f"repeat:{copies}", "repeat:1")["render_s"]
    low, high = ratio["ci"]
    return (f"{copies} copies cost march x{ratio['ratio']:.2f} [{low:.2f}-{high:.2f}] its render for 1 copy "
            f"({ratio['processes']} fresh processes, paired)")
