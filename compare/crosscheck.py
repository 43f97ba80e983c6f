"""``python -m compare check`` and ``python -m compare de-bound``.

``check`` renders raster, trace and march and holds each against a reference
(the exact float64 intersector by default, or trace) with
:func:`compare.checks.check`. ``de-bound`` measures how far below the true
distance the marcher's DE stays, and which DE shape marches in fewer steps.

Sampled reference (images over ``SAMPLE_ABOVE`` pixels with ``--against
exact``): the exact reference is traced at ``--sample`` uniformly drawn pixels
*and their 3x3 neighbourhoods* (so the edge and interior tests of ``check``
see real reference pixels around each sample). Outside that union the test
frame is overwritten with the reference's (untraced, UNRESOLVED) pixels, so
nothing there counts as agreement or disagreement: every judged pixel was
really traced. Mismatch percentages and their 95% Wilson interval are over
the sampled centre pixels only (they are independent and uniform; the
neighbours are not), and the 1% edge-mismatch allowance is applied to that
sample too. Image metrics (SSIM/PSNR/FLIP) are left out (None) in that mode:
they would mostly compare the filled-in pixels.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from . import cli, metrics
from .metrics import wilson
from . import tolerances as tol

SAMPLE_ABOVE = 250_000  # pixels: above this the exact reference is sampled
DEFAULT_SAMPLE = 20_000
OVER_ESTIMATE_REL = 1e-9  # DE / true > 1 + this is an over-estimate
DE_SCALES = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


def register(commands) -> dict:
    """Add ``check`` and ``de-bound`` to the argparse subparsers ``commands``."""
    check = commands.add_parser("check", help="render all three and judge them against a reference")
    cli.add_scene_arguments(check)
    check.add_argument("--against", choices=("exact", "trace"), default="exact",
                       help="reference: exact float64 intersector (default) or trace")
    check.add_argument("--sample", type=cli.whole_number(1, "--sample"), default=DEFAULT_SAMPLE,
                       help=f"exact pixels to sample when W*H > {SAMPLE_ABOVE} (default {DEFAULT_SAMPLE})")
    check.add_argument("--out", type=Path, default=Path("out/check"), help="output folder (default out/check)")

    bound = commands.add_parser("de-bound", help="measure DE / true distance (must never exceed 1)")
    bound.add_argument("--n", type=cli._level, default=4, help="recursion level (default 4)")
    bound.add_argument("--samples", type=cli.whole_number(1, "--samples"), default=20_000,
                       help="points per group, roughly (default 20000)")
    bound.add_argument("--seed", type=int, default=0)
    bound.add_argument("--march-size", type=cli._size, default=(200, 200),
                       help="image size of the planes-vs-exact march comparison (default 200x200)")
    bound.add_argument("--no-march", action="store_true", help="skip the march step comparison")
    bound.add_argument("--out", type=Path, default=Path("out/de-bound"), help="output folder (default out/de-bound)")
    return {"check": cmd_check, "de-bound": cmd_de_bound}


# --------------------------------------------------------------------------
# check
# --------------------------------------------------------------------------

def _sampled_reference(scene, count: int):
    """Exact reference at ``count`` sampled pixels plus their 3x3 neighbourhoods."""
    from renderers import exact

    cam = scene.camera
    count = min(count, cam.width * cam.height)
    rows, cols = exact.sample_pixels(cam, count)
    centre = np.zeros((cam.height, cam.width), dtype=bool)
    centre[rows, cols] = True
    from scipy import ndimage

    traced = ndimage.binary_dilation(centre, structure=np.ones((3, 3), dtype=bool))
    tr, tc = np.nonzero(traced)
    reference = exact.render(scene, tr, tc)
    return reference, centre, traced


def _masked(frame, reference, traced):
    """``frame`` with the reference's pixels wherever the reference was not traced."""
    from renderers.frame import Frame

    keep = traced
    pick = lambda a, b: np.where(keep[(...,) + (None,) * (a.ndim - 2)], a, b).astype(a.dtype)
    return Frame(method=frame.method, color=pick(frame.color, reference.color),
                 depth=pick(frame.depth, reference.depth), normal=pick(frame.normal, reference.normal),
                 status=pick(frame.status, reference.status), steps=frame.steps, stats=frame.stats)


def judge(frame, reference, scene, sample=None) -> dict:
    """:func:`compare.checks.check` plus, when ``sample`` = (centre, traced), the sampled figures."""
    from . import checks

    judged = frame if sample is None else _masked(frame, reference, sample[1])
    verdict = checks.check(judged, reference, scene)
    summary = verdict["summary"]
    if sample is None:
        flip = metrics._flip is not None
        summary["image"] = metrics.image_similarity(frame.color, reference.color, flip=flip)
        summary["image"].pop("flip_map", None)
    else:
        centre = sample[0]
        diff = verdict["maps"]["status"] & centre
        k, n = int(diff.sum()), int(centre.sum())
        low, high = wilson(k, n)
        summary["image"] = None
        summary["sample"] = {
            "pixels": n, "traced_pixels": int(sample[1].sum()), "mismatches": k,
            "percent": 100.0 * k / n, "wilson95_percent": [low, high],
            "unexplained_at_samples": int((verdict["maps"]["status_unexplained"] & centre).sum()),
        }
    return verdict


def _row(method, verdict, frame) -> dict:
    s = verdict["summary"]
    status, depth = s["status"], s["depth_judged"]
    normal, image = s.get("normal_judged") or {}, s.get("image") or {}
    sample = s.get("sample")
    row = {"method": method, "vs": s["vs"]}
    if sample:
        row.update({"sampled_px": sample["pixels"], "mismatch_px": sample["mismatches"],
                    "mismatch_%": sample["percent"], "ci95_lo_%": sample["wilson95_percent"][0],
                    "ci95_hi_%": sample["wilson95_percent"][1]})
    else:
        row.update({"mismatch_px": status["count"], "mismatch_%": status["percent"]})
    row.update({
        "unexplained": status["unexplained"],
        "judged_px": depth["count"],
        "depth_rel_p99": depth["rel_p99"], "depth_rel_max": depth["rel_max"],
        "normal_deg_max": normal.get("deg_max"),
        "ssim": image.get("ssim"), "psnr": image.get("psnr"), "flip": image.get("flip_mean"),
        "time_s": frame.stats["total_s"],
        "verdict": "PASS" if verdict["passed"] else "FAIL",
    })
    return row


def _unexplained_png(frame, reference, unexplained, traced=None) -> np.ndarray:
    """Greyed-out status picture with unexplained mismatches in bright yellow (3x3 blobs)."""
    from scipy import ndimage

    base = metrics.diff_maps(frame, reference)["status"] // 3
    if traced is not None:
        base[~traced] = 0
    blob = ndimage.binary_dilation(unexplained, structure=np.ones((3, 3), dtype=bool))
    base[blob] = (255, 230, 0)
    base[unexplained] = (255, 255, 255)
    return base


def cmd_check(args) -> int:
    from renderers import exact

    scene = cli.scene_from_args(args)
    march_kw = cli.march_settings(args)
    raster_kw = cli.raster_settings(args)
    cli.check_feasible(scene, cli.METHODS)
    frames = cli.render_frames(scene, cli.METHODS, march_kw, raster_kw)
    cam = scene.camera
    pixels = cam.width * cam.height
    sample = None
    start = time.perf_counter()
    if args.against == "trace":
        reference = frames["trace"]
    elif pixels > SAMPLE_ABOVE:
        print(f" exact: sampling {min(args.sample, pixels)} of {pixels} pixels (+ 3x3 neighbours) ...",
              file=sys.stderr, flush=True)
        reference, centre, traced = _sampled_reference(scene, args.sample)
        sample = (centre, traced)
    else:
        print(f" exact: rendering all {pixels} pixels ...", file=sys.stderr, flush=True)
        reference = exact.render(scene)
    reference_s = time.perf_counter() - start

    judged = [m for m in cli.METHODS if not (args.against == "trace" and m == "trace")]
    verdicts, rows, files = {}, [], {}
    for method in judged:
        frame = frames[method]
        verdict = judge(frame, reference, scene, sample)
        verdicts[method] = verdict
        rows.append(_row(method, verdict, frame))
        shown = frame if sample is None else _masked(frame, reference, sample[1])
        pictures = metrics.diff_maps(shown, reference)
        pictures["status_unexplained"] = _unexplained_png(
            shown, reference, verdict["maps"]["status_unexplained"], None if sample is None else sample[1])
        for name, rgb in pictures.items():
            files[f"{method}_{name}.png"] = _png_writer(method, name, rgb)
    metrics.print_table(rows)
    failed = [m for m, v in verdicts.items() if not v["passed"]]
    for method in failed:
        for line in verdicts[method]["failures"]:
            print(f"FAIL {method}: {line}")
    print("all renderers within tolerance" if not failed else f"FAILED: {', '.join(failed)}")

    record = {
        "passed": not failed,
        "failed": failed,
        "against": args.against,
        "reference": {"method": reference.method, "render_s": reference_s,
                      "sampled": sample is not None,
                      "sample_pixels": int(sample[0].sum()) if sample else None,
                      "traced_pixels": int(sample[1].sum()) if sample else None},
        "settings": {"n": scene.n, "size": [cam.width, cam.height], "eye": list(cam.eye),
                     "target": list(cam.target), "fov": cam.fov, "march": march_kw, "raster": raster_kw},
        "methods": {m: {"passed": v["passed"], "failures": v["failures"], "summary": v["summary"],
                        "stats": {k: x for k, x in frames[m].stats.items() if k != "settings"},
                        "row": r}
                    for (m, v), r in zip(verdicts.items(), rows)},
        "versions": cli.versions(),
        "machine": cli.machine(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    text = json.dumps(metrics.jsonable(record), indent=2, allow_nan=False, default=cli._json_default) + "\n"
    files["check.json"] = lambda p: p.write_text(text)
    cli.write_outputs(args.out, files)
    print(f"wrote check.json and {len(files) - 1} maps to {args.out}", file=sys.stderr)
    return 1 if failed else 0


def _png_writer(method, name, rgb):
    def write(path):  # write_maps names it <method>_<name>.png, which is ``path``
        metrics.write_maps({name: rgb}, path.parent, prefix=method)
    return write


# --------------------------------------------------------------------------
# de-bound
# --------------------------------------------------------------------------

def _unit(rng, count):
    v = rng.normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def sample_groups(n: int, count: int, seed: int = 0) -> dict:
    """Named (N, 3) point sets that probe the DE where it is most likely to go wrong."""
    from renderers import exact
    from scenes.sierpinski import _EDGES, tetrahedra

    rng = np.random.default_rng(seed)
    groups = {"box": rng.uniform(-2, 2, size=(count, 3))}

    # Exact hits of random rays from a sphere of radius 4 towards the box.
    per_scale = max(1, count // len(DE_SCALES))
    origins = 4.0 * _unit(rng, 4 * per_scale)
    directions = rng.uniform(-1, 1, size=origins.shape) - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    t, normal, status, _ = exact.intersect(origins, directions, n)
    hit = status == 1
    surface = origins[hit] + t[hit, None] * directions[hit]
    normal = normal[hit]
    near = []
    for scale in DE_SCALES:
        pick = rng.integers(0, len(surface), per_scale)
        offset = normal[pick] + 0.5 * _unit(rng, per_scale)
        near.append(surface[pick] + scale * offset)
    groups["near_surface"] = np.concatenate(near)

    vertices, corners = tetrahedra(n)
    pick = rng.integers(0, len(vertices), per_scale * len(DE_SCALES))
    jitter = np.repeat(np.array(DE_SCALES), per_scale)[:, None] * _unit(rng, len(pick))
    groups["vertices"] = np.concatenate([vertices, vertices[pick] + jitter])

    tet = rng.integers(0, len(corners), count)
    edge = _EDGES[rng.integers(0, 6, count)]
    a = vertices[corners[tet, edge[:, 0]]]
    b = vertices[corners[tet, edge[:, 1]]]
    on_edge = a + rng.uniform(0, 1, (count, 1)) * (b - a)
    scales = np.array(DE_SCALES)[rng.integers(0, len(DE_SCALES), count)]
    groups["edges"] = on_edge + scales[:, None] * _unit(rng, count)

    planes = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        p = rng.uniform(-2, 2, size=(count // 3 + 1, 3))
        p[:, j] = -p[:, i]
        planes.append(p)
    groups["fold_planes"] = np.concatenate(planes)

    groups["far"] = _unit(rng, count) * rng.uniform(500, 2000, (count, 1))
    return groups


def de_ratios(n: int, groups: dict) -> dict:
    """Per group and shape: DE / exact distance over points with distance > 0."""
    from scenes import de, exact

    out = {}
    for name, points in groups.items():
        true = exact.distance(points, n)
        keep = true > 0
        out[name] = {"points": len(points), "skipped_zero": int((~keep).sum()), "ratios": {}, "excess": {}}
        for shape in de.SHAPES:
            d = de.distance(points[keep], n, shape=shape)
            out[name]["ratios"][shape] = d / true[keep]
            out[name]["excess"][shape] = d - true[keep]
            out[name].setdefault("true", true[keep])
    return out


def over_estimates(excess: np.ndarray, true: np.ndarray) -> np.ndarray:
    """DE - true beyond rounding: more than 1e-9 relative plus ``DE_BOUND_ATOL`` (1e-12) absolute.

    The absolute part matters only for points within ~1e-3 of the surface: at a
    true distance of 1e-9, one float64 ulp of a unit coordinate (1e-16) is
    already 1e-7 relative, so a relative test alone flags rounding.
    """
    return excess > OVER_ESTIMATE_REL * true + tol.DE_BOUND_ATOL


def _ratio_stats(r: np.ndarray, excess: np.ndarray, true: np.ndarray) -> dict:
    if r.size == 0:
        return {"count": 0, "max": None, "min": None, "median": None, "over_estimates": 0,
                "ratio_above_1e-9": 0, "max_excess": None}
    return {"count": int(r.size), "max": float(r.max()), "min": float(r.min()), "median": float(np.median(r)),
            "over_estimates": int(over_estimates(excess, true).sum()),
            "ratio_above_1e-9": int((r > 1 + OVER_ESTIMATE_REL).sum()),
            "max_excess": float(excess.max())}


def march_steps(n: int, size: tuple) -> dict:
    """Mean steps per hit pixel and render time for each DE shape at the default view."""
    from renderers import march
    from scenes import Scene, default_camera

    scene = Scene(n=n, camera=default_camera(*size))
    out = {}
    for shape in ("planes", "exact"):
        frame = march.render(scene, shape=shape)
        hit = frame.status == 1
        out[shape] = {"mean_steps_per_hit": float(frame.steps[hit].mean()) if hit.any() else None,
                      "mean_steps_all": float(frame.steps.mean()), "hits": int(hit.sum()),
                      "unresolved": int((frame.status == 2).sum()),
                      "render_s": frame.stats["render_s"], "total_s": frame.stats["total_s"]}
    steps = {k: v["mean_steps_per_hit"] for k, v in out.items()}
    if None not in steps.values():
        out["fewer_steps"] = min(steps, key=steps.get)
    return out


def _histogram_writer(ratios: dict):
    def write(path):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 4.5), dpi=100)
        ax = fig.add_subplot()
        bins = np.linspace(0, 1.0 + 1e-6, 101)
        for shape, r in ratios.items():
            if r.size:
                ax.hist(np.clip(r, 0, None), bins=bins, histtype="step", log=True, label=f"{shape} ({r.size})")
        ax.axvline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel("DE / true distance (all groups; < 0 clipped to 0)")
        ax.set_ylabel("count (log)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(path, format="png")
    return write


def cmd_de_bound(args) -> int:
    n = args.n
    if n > cli.MAX_MARCH_LEVEL:
        raise cli.UsageError(f"n = {n} folds below float64 resolution: use n <= {cli.MAX_MARCH_LEVEL}")
    start = time.perf_counter()
    groups = sample_groups(n, args.samples, args.seed)
    measured = de_ratios(n, groups)
    sample_s = time.perf_counter() - start

    rows, report = [], {"n": n, "samples": args.samples, "seed": args.seed, "groups": {}, "overall": {}}
    for name, m in measured.items():
        report["groups"][name] = {"points": m["points"], "skipped_zero": m["skipped_zero"]}
        for shape, r in m["ratios"].items():
            st = _ratio_stats(r, m["excess"][shape], m.get("true", np.zeros(0)))
            report["groups"][name][shape] = st
            rows.append({"group": name, "shape": shape, "points": st["count"], "skipped": m["skipped_zero"],
                         "min": st["min"], "median": st["median"], "max": st["max"],
                         "ratio>1+1e-9": st["ratio_above_1e-9"], "max_excess": st["max_excess"],
                         "over_est": st["over_estimates"]})
    all_ratios = {}
    for shape in ("planes", "exact"):
        r = np.concatenate([m["ratios"][shape] for m in measured.values()])
        excess = np.concatenate([m["excess"][shape] for m in measured.values()])
        true = np.concatenate([m.get("true", np.zeros(0)) for m in measured.values()])
        all_ratios[shape] = r
        st = _ratio_stats(r, excess, true)
        report["overall"][shape] = st
        rows.append({"group": "ALL", "shape": shape, "points": st["count"],
                     "skipped": sum(m["skipped_zero"] for m in measured.values()),
                     "min": st["min"], "median": st["median"], "max": st["max"],
                     "ratio>1+1e-9": st["ratio_above_1e-9"], "max_excess": st["max_excess"],
                     "over_est": st["over_estimates"]})
    over = sum(report["overall"][s]["over_estimates"] for s in report["overall"])
    report["over_estimates"] = over
    report["passed"] = over == 0
    report["sample_s"] = sample_s
    metrics.print_table(rows)

    if not args.no_march:
        from renderers import gl

        try:
            gl.context()
        except gl.GLUnavailable as error:
            raise cli.UsageError(str(error)) from None
        steps = march_steps(n, args.march_size)
        report["march"] = {"size": list(args.march_size), **steps}
        metrics.print_table([{"shape": s, **v} for s, v in steps.items() if isinstance(v, dict)])
        if "fewer_steps" in steps:
            print(f"fewer steps per hit: {steps['fewer_steps']} (timings are reported, not asserted)")
    print(f"over-estimates: {over}" + ("" if over == 0 else "  <-- the DE is not a lower bound"))

    text = json.dumps(metrics.jsonable(report), indent=2, allow_nan=False, default=cli._json_default) + "\n"
    cli.write_outputs(args.out, {"de_bound.json": lambda p: p.write_text(text),
                                 "de_bound.png": _histogram_writer(all_ratios)})
    print(f"wrote de_bound.json and de_bound.png to {args.out}", file=sys.stderr)
    return 0 if over == 0 else 1
