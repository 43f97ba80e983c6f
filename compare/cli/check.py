"""``check`` (judge renderers, or your own npz, against the exact reference) and ``de-bound``."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from renderers import OURS, render_each
from scenes import scene_from_record

from .. import crosscheck, debound
from ..io import json_text, machine, now, print_table, versions, write_outputs
from . import args as a


def register(commands) -> dict:
    check = commands.add_parser("check", help="judge raster, trace and march (or --frame yours.npz) against a reference")
    a.add_scene_arguments(check)
    # None marks a flag left out: the size defaults to 600x600 or the shape of
    # --frame, and --cameras draws n, eye, target and fov unless they are given.
    check.set_defaults(size=None, n=None, eye=None, target=None, fov=None)
    check.add_argument("--frame", type=Path, help="judge this npz of yours (depth, status, optional normal, color) "
                                                  "instead of our renderers; --size defaults to its shape")
    check.add_argument("--tolerances", choices=OURS, default=None,
                       help="with --frame: hold it to this method's tolerances (default: the method the file says "
                            "rendered it, else trace: float32 ray casting)")
    check.add_argument("--against", choices=("exact", "trace"), default="exact",
                       help="reference: exact float64 intersector (default) or trace")
    check.add_argument("--sample", type=a.whole_number(1, "--sample", 10_000_000), default=crosscheck.DEFAULT_SAMPLE,
                       help=f"exact pixels to sample when W*H > {crosscheck.SAMPLE_ABOVE} (default {crosscheck.DEFAULT_SAMPLE})")
    check.add_argument("--cameras", type=a.whole_number(1, "--cameras", 100_000),
                       help="check every method on this many random cameras (eye at radius 2.2-8 in any direction, "
                            "target within 0.2 of the origin, fov 15-80, sides 32-256 px, n 0..12; --n and --size "
                            "fix those) and print the pass rate per method and n and the worst pixel of each failure")
    check.add_argument("--seed", type=a.whole_number(0, "--seed", 2**32 - 1),
                       help="with --cameras: the random seed that draws them (default 0)")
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


def _fill_scene_defaults(args) -> None:
    """The scene flags left out (None) take the cross-check camera's values and n = 6."""
    from scenes import default_camera

    cam = default_camera()
    for name, value in (("n", 6), ("eye", cam.eye), ("target", cam.target), ("fov", cam.fov)):
        if getattr(args, name) is None:
            setattr(args, name, value)


def cmd_check(args) -> int:
    if args.frame is None and args.tolerances is not None:
        raise a.UsageError("--tolerances holds --frame yours.npz to a method's tolerances; our renderers are each "
                           "held to their own: pass --frame too, or leave --tolerances out")
    if args.cameras is not None:
        return cmd_check_cameras(args)
    if args.seed is not None:
        raise a.UsageError("--seed draws the cameras of --cameras K: pass --cameras too, or leave --seed out")
    if args.frame is not None:
        yours = _read_your_frame(args)
    else:
        a.check_settings_apply(args, OURS, None)
    _fill_scene_defaults(args)
    scene = a.scene_from_args(args)
    a.check_writable(args.out)
    _check_cost(scene.camera, args.sample, 1 if args.frame is not None else len(OURS))
    if args.frame is not None:
        cam = scene.camera
        if yours.status.shape != (cam.height, cam.width):
            raise a.UsageError(f"--frame {args.frame} is {yours.status.shape[1]}x{yours.status.shape[0]} but --size is "
                               f"{cam.width}x{cam.height}: pass the size you rendered at")
        frames, settings = {"yours": yours}, {"tolerances": args.tolerances}
    else:
        settings = a.settings_from_args(args)
        a.check_feasible(scene, OURS, settings)
        a.warn_eye(scene)
        with a.progress_printer(scene, settings) as progress:
            frames = render_each(OURS, scene, settings, progress=progress)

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
        with a.Ticker("the exact reference"):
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


def _check_cost(camera, sample: int, frames: int) -> None:
    """Refuse a check that would not fit in memory, naming the largest size that does; say how long a long one
    takes before it starts."""
    from renderers.meshes import available_bytes

    cost, have = crosscheck.estimate(camera, sample, frames), available_bytes()
    if cost["bytes"] > have:
        per_pixel = cost["bytes"] / (camera.width * camera.height)
        side = int((have / per_pixel) ** 0.5)
        raise a.UsageError(f"judging {frames} {camera.width}x{camera.height} frame{'s' if frames > 1 else ''} needs "
                           f"about {cost['bytes'] / 2**30:.1f} GiB but {have / 2**30:.1f} GiB is available: pass a "
                           f"--size of at most {side}x{side} (same pixel count)")
    if cost["seconds"] > 30:
        print(f" estimate: about {cost['seconds'] / 60:.0f} min here (the exact reference casts {cost['traced']:,} "
              f"rays) and {cost['bytes'] / 2**30:.1f} GiB", file=sys.stderr, flush=True)


def _read_your_frame(args):
    """``--frame``'s Frame; the scene it carries fills the scene flags left out, and one given otherwise is refused."""
    from ..npz import read_frame

    if args.against == "trace":
        raise a.UsageError("--frame is judged against the exact reference: leave out --against trace")
    a.check_settings_apply(args, (), None, "--frame (check renders nothing then)")
    try:
        yours, record, method = read_frame(args.frame)
    except ValueError as error:
        raise a.UsageError(f"--frame: {error}") from None
    if record is not None:
        _take_scene(args, record)
    if args.tolerances is None:
        args.tolerances = method if method in OURS else "trace"
    if args.size is None:
        args.size = (yours.status.shape[1], yours.status.shape[0])
    return yours


def _take_scene(args, record: dict) -> None:
    """The scene flags left out take the file's values; a flag given with another value is refused."""
    if record.get("effects") is not None:
        raise a.UsageError(f"--frame {args.frame} was rendered with --effects {record['effects']}, but check judges "
                           "the bare scene: render it again without --effects")
    try:
        scene = scene_from_record(record)
    except (ValueError, TypeError) as error:
        raise a.UsageError(f"--frame {args.frame} carries a scene check cannot read ({error}): "
                           "render it again, or remove its 'scene' array") from None
    cam = scene.camera
    for name, value, text in (("n", scene.n, str), ("size", cam.size, "{0[0]}x{0[1]}".format),
                              ("eye", cam.eye, _xyz), ("target", cam.target, _xyz), ("fov", cam.fov, repr)):
        given = getattr(args, name)
        if given is None:
            setattr(args, name, value)
        elif tuple(np.atleast_1d(given)) != tuple(np.atleast_1d(value)):
            raise a.UsageError(f"--frame {args.frame} was rendered with --{name} {text(value)} but --{name} "
                               f"{text(given)} was given: leave --{name} out (the file's is used) or pass the same")


def _xyz(vector) -> str:
    return ",".join(repr(float(v)) for v in vector)


def cmd_check_cameras(args) -> int:
    """``check --cameras K [--seed S]``: every method on K random cameras; exit 1 when any fails."""
    from ..bench.runs import camera_sweep

    given = [f"--{name}" for name in ("eye", "target", "fov") if getattr(args, name) is not None]
    if given:
        raise a.UsageError(f"--cameras draws each camera's eye, target and fov: leave out {' and '.join(given)} "
                           "(--n and --size fix the level and the image)")
    if args.frame is not None or args.against != "exact":
        raise a.UsageError("--cameras judges our renderers against the exact reference: leave out "
                           + ("--frame" if args.frame is not None else "--against trace"))
    seed = 0 if args.seed is None else args.seed
    a.check_settings_apply(args, OURS, None)
    a.check_writable(args.out)
    probe = a.scene_from_args(_with_scene_defaults(args))  # the size and the settings, refused before any work
    settings = a.settings_from_args(args)
    if args.n is not None:
        a.check_feasible(probe, OURS, settings)

    def progress(number, record, seconds):
        s = record["scene"]
        verdicts = ", ".join(f"{m} {_word(r)}" for m, r in record["methods"].items())
        print(f" camera {number}/{args.cameras}: n={s['n']} {s['size'][0]}x{s['size'][1]}: "
              f"{verdicts if record['judged'] else 'nothing on screen, not judged'} ({seconds:.1f} s)",
              file=sys.stderr, flush=True)

    record = camera_sweep.sweep(args.cameras, seed, OURS, settings, n=args.n, size=args.size,
                                sample=args.sample, progress=progress)
    _print_sweep(record, _settings_flags(args))
    write_outputs(args.out, {"cameras.json": lambda p: p.write_text(json_text(record))})
    print(f"wrote cameras.json to {args.out}", file=sys.stderr)
    return 0 if record["passed"] else 1


def _with_scene_defaults(args):
    """A copy of ``args`` with the scene flags a sweep draws filled in, to validate the others with."""
    import argparse

    probe = argparse.Namespace(**vars(args))
    _fill_scene_defaults(probe)
    return probe


def _settings_flags(args) -> str:
    """The settings flags given (those the command offers, from the declarations), for a rerun command."""
    return "".join(f" --{name.replace('_', '-')} {getattr(args, name)}" for name in args.setting_flags
                   if getattr(args, name, None) is not None)


def _word(result: dict) -> str:
    return "not run" if "not_run" in result else ("PASS" if result["passed"] else "FAIL")


def _print_sweep(record: dict, flags: str = "") -> None:
    print(f"{record['count']} random cameras, seed {record['seed']}: {record['distribution']}"
          + (f" ({record['redrawn_degenerate']} degenerate draws drawn again)" if record["redrawn_degenerate"] else ""))
    rates = record["rates"]
    rows = [{"method": m, "passed": r["passed"], "cameras": r["cameras"],
             "rate_%": 100.0 * r["passed"] / r["cameras"] if r["cameras"] else float("nan")} for m, r in rates.items()]
    print_table(rows)
    levels = sorted({n for r in rates.values() for n in r["by_n"]})
    print_table([{"n": n, **{m: f"{r['by_n'][n]['passed']}/{r['by_n'][n]['cameras']}" if n in r["by_n"] else "-"
                             for m, r in rates.items()}} for n in levels])
    for camera in record["cameras"]:
        s = camera["scene"]
        where = (f"camera {camera['camera']} (n={s['n']}, {s['size'][0]}x{s['size'][1]}, "
                 f"eye {','.join(f'{v:.6g}' for v in s['eye'])}, target {','.join(f'{v:.6g}' for v in s['target'])}, "
                 f"fov {s['fov']:.6g})")
        if not camera["judged"]:
            print(f"NOT JUDGED {where}: the exact reference sees nothing")
        for method, result in camera["methods"].items():
            if "not_run" in result:
                print(f"NOT RUN {where} {method}: {result['not_run']}")
            for worst in result.get("worst", []):
                pixel = "" if worst["pixel"] is None else f" pixel (row {worst['pixel'][0]}, col {worst['pixel'][1]})"
                print(f"FAIL {where} {method}{pixel} {worst['kind']}: {worst['text']}")
        if any(r.get("passed") is False for r in camera["methods"].values()):
            print(f"  rerun it: python -m compare check --n {s['n']} --size {s['size'][0]}x{s['size'][1]} "
                  f"--eye={','.join(repr(v) for v in s['eye'])} --target={','.join(repr(v) for v in s['target'])} "
                  f"--fov {s['fov']!r}{flags}")
    failed = sum(1 for c in record["cameras"] if c["judged"]
                 for r in c["methods"].values() if r.get("passed") is False)
    print("all cameras within tolerance" if record["passed"] else f"FAILED: {failed} frames")


def cmd_de_bound(args) -> int:
    a.check_writable(args.out)
    debound.check_fits(args.n)
    if not args.no_march:
        a.need_gl()
    start = time.perf_counter()
    report = debound.measure(args.n, args.samples, args.seed, progress=a.stage_printer(start))
    report["sample_s"] = time.perf_counter() - start
    print_table(report.pop("rows"))
    ratios = report.pop("ratios")
    if not args.no_march:
        a.stage_printer(start)(f"marching level {args.n} at {args.march_size[0]}x{args.march_size[1]} with each DE shape")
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

