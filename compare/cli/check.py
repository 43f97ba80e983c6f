"""``check`` (judge renderers, or your own npz, against the exact reference) and ``de-bound``."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from renderers import OURS, render_each

from .. import crosscheck, debound
from ..io import json_text, machine, now, print_table, versions, write_outputs
from . import args as a


def register(commands) -> dict:
    check = commands.add_parser("check", help="judge raster, trace and march (or --frame yours.npz) against a reference")
    a.add_scene_arguments(check)
    check.set_defaults(size=None)  # 600x600, or the shape of --frame
    check.add_argument("--frame", type=Path, help="judge this npz of yours (depth, status, optional normal, color) "
                                                  "instead of our renderers; --size defaults to its shape")
    check.add_argument("--tolerances", choices=OURS, default="trace",
                       help="with --frame: hold it to this method's tolerances (default trace: float32 ray casting)")
    check.add_argument("--against", choices=("exact", "trace"), default="exact",
                       help="reference: exact float64 intersector (default) or trace")
    check.add_argument("--sample", type=a.whole_number(1, "--sample", 10_000_000), default=crosscheck.DEFAULT_SAMPLE,
                       help=f"exact pixels to sample when W*H > {crosscheck.SAMPLE_ABOVE} (default {crosscheck.DEFAULT_SAMPLE})")
    check.add_argument("--out", type=a.out_dir, default=Path("out/check"), help="output folder (default out/check)")

    bound = commands.add_parser("de-bound", help="measure DE / true distance (must never exceed 1)")
    bound.add_argument("--n", type=a.level, default=4, help="recursion level (default 4)")
    bound.add_argument("--samples", type=a.whole_number(1, "--samples", 10_000_000), default=20_000,
                       help="points per group, roughly (default 20000)")
    bound.add_argument("--seed", type=a.whole_number(0, "--seed", 2**32 - 1), default=0, help="random seed (default 0)")
    bound.add_argument("--march-size", type=a.size, default=(200, 200),
                       help="image size of the planes-vs-exact march comparison (default 200x200)")
    bound.add_argument("--no-march", action="store_true", help="skip the march step comparison")
    bound.add_argument("--out", type=a.out_dir, default=Path("out/de-bound"), help="output folder (default out/de-bound)")
    return {"check": cmd_check, "de-bound": cmd_de_bound}


def _png_writer(rgb):
    from skimage.io import imsave

    return lambda path: imsave(path, rgb, check_contrast=False)


def cmd_check(args) -> int:
    if args.frame is not None:
        if args.against == "trace":
            raise a.UsageError("--frame is judged against the exact reference: leave out --against trace")
        try:
            yours = crosscheck.load_frame(args.frame)
        except ValueError as error:
            raise a.UsageError(f"--frame {args.frame}: {error}") from None
        if args.size is None:
            args.size = (yours.status.shape[1], yours.status.shape[0])
    scene = a.scene_from_args(args)
    a.check_writable(args.out)
    if args.frame is not None:
        cam = scene.camera
        if yours.status.shape != (cam.height, cam.width):
            raise a.UsageError(f"--frame {args.frame} is {yours.status.shape[1]}x{yours.status.shape[0]} but --size is "
                               f"{cam.width}x{cam.height}: pass the size you rendered at")
        frames, settings = {"yours": yours}, {"tolerances": args.tolerances}
    else:
        settings = a.settings_from_args(args)
        a.check_feasible(scene, OURS, settings)
        frames = render_each(OURS, scene, settings, progress=a.progress_printer(scene))

    start = time.perf_counter()
    sample = None
    if args.against == "trace":
        reference = frames.pop("trace")
    else:
        cam = scene.camera
        pixels = cam.width * cam.height
        how = (f"sampling {min(args.sample, pixels)} of {pixels} pixels (+ 3x3 neighbours)"
               if pixels > crosscheck.SAMPLE_ABOVE else f"rendering all {pixels} pixels")
        print(f" exact: {how} ...", file=sys.stderr, flush=True)
        reference, sample = crosscheck.reference_for(scene, args.sample)
    reference_s = time.perf_counter() - start

    result = crosscheck.check_frames(frames, reference, scene, sample, settings,
                                     tolerances=args.tolerances if args.frame is not None else None)
    print_table(result["rows"])
    for method in result["failed"]:
        for line in result["verdicts"][method]["failures"]:
            print(f"FAIL {method}: {line}")
    print("all renderers within tolerance" if result["passed"] else f"FAILED: {', '.join(result['failed'])}")
    record = result["record"] | {"against": args.against, "frame": None if args.frame is None else str(args.frame)}
    record["reference"]["render_s"] = reference_s
    files = {f"{name}.png": _png_writer(rgb) for name, rgb in result["pictures"].items()}
    files["check.json"] = lambda p: p.write_text(json_text(record))
    write_outputs(args.out, files)
    print(f"wrote check.json and {len(files) - 1} maps to {args.out}", file=sys.stderr)
    return 0 if result["passed"] else 1


def cmd_de_bound(args) -> int:
    a.check_writable(args.out)
    if not args.no_march:
        a.need_gl()
    start = time.perf_counter()
    report = debound.measure(args.n, args.samples, args.seed)
    report["sample_s"] = time.perf_counter() - start
    print_table(report.pop("rows"))
    ratios = report.pop("ratios")
    if not args.no_march:
        steps = debound.march_steps(args.n, args.march_size)
        report["march"] = {"size": list(args.march_size), **steps}
        print_table([{"shape": s, **v} for s, v in steps.items() if isinstance(v, dict)])
        if "fewer_steps" in steps:
            print(f"fewer steps per hit: {steps['fewer_steps']} (timings are reported, not asserted)")
    over = report["over_estimates"]
    print(f"over-estimates: {over}" + ("" if over == 0 else "  <-- the DE is not a lower bound"))
    report.update(versions=versions(), machine=machine(), date=now())
    write_outputs(args.out, {"de_bound.json": lambda p: p.write_text(json_text(report)),
                             "de_bound.png": lambda p: debound.plot_ratio_histogram(ratios, p)})
    print(f"wrote de_bound.json and de_bound.png to {args.out}", file=sys.stderr)
    return 0 if over == 0 else 1

