"""The benchmark commands: ``hardcases``, ``sweep``, ``report``, ``bench``, ``path`` and ``effects``."""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from ..bench.path import camera_path
from ..bench.runs import code_versions, sweep
from ..bench.claims import hardcases
from ..bench.report import writer as report
from ..bench.rules import PROCESSES, QUICK_PROCESSES
from ..io import print_table, write_outputs
from . import args as a


def register(commands) -> dict:
    hard = commands.add_parser("hardcases", help="run the hard cases against the exact reference")
    hard.add_argument("--out", type=a.out_dir, default=Path("out/hardcases"), help="output folder (default out/hardcases)")
    hard.add_argument("--quick", action="store_true", help="smaller images and fewer levels")

    run = commands.add_parser("sweep", help="run the benchmark grid, one process per case, resumable")
    run.add_argument("--quick", action="store_true", help="a small grid that finishes in about a minute")
    run.add_argument("--out", type=a.out_dir, help="results folder (default out/sweep or out/sweep-quick)")
    run.add_argument("--retry-failed", action="store_true", help="run failed cases again")
    run.add_argument("--rounds", type=a.whole_number(1, "--rounds", 20),
                     help=f"fresh processes per case, in shuffled rounds (default {sweep.ROUNDS}, quick {sweep.QUICK_ROUNDS})")
    run.add_argument("--group", action="append", help="only cases of this group (cost, pareto, resolution, peers, matched)")
    run.add_argument("--grid", choices=("default", "full"),
                     help="default: the main command's grid (about 15 minutes with the report on 2 cores); full: every "
                          "level, setting, size and peer of the committed report (default: default)")
    run.add_argument("--specs", type=Path, help="a JSON list of your own case specs instead of the default grid")
    run.add_argument("--scheduler", metavar="tcp://HOST:8786",
                     help="run every case as a task on this Dask scheduler's workers (see the README; records still "
                          "land in --out here); default: on this machine")

    rep = commands.add_parser("report", help="run or reuse a sweep and write reports/<name>/")
    rep.add_argument("--quick", action="store_true", help="the quick sweep (about a minute)")
    rep.add_argument("--grid", choices=("default", "full"), default="default",
                     help="default: a grid sized to finish in about 15 minutes on 2 cores (it says what it leaves out); "
                          "full: the committed report's grid, every level, setting, size and peer (default: default)")
    rep.add_argument("--name", type=a.folder_name, help="report folder name under --reports (default: quick, default "
                                                        "or full, after the grid)")
    rep.add_argument("--sweep", type=a.out_dir, help="sweep folder to run or reuse (default out/sweep, "
                                                     "out/sweep-full or out/sweep-quick)")
    rep.add_argument("--reports", type=a.out_dir, default=Path("reports"), help="where report folders go (default reports)")
    rep.add_argument("--bench", type=Path, nargs="+", default=[],
                     help="bench.json files of `python -m compare bench`, one per machine, shown side by side")
    rep.add_argument("--effects", type=Path, help="effects.json of `python -m compare effects` (its pictures "
                                                  "beside it); default: measure the effects now")
    rep.add_argument("--scheduler", metavar="tcp://HOST:8786",
                     help="run the report's sweep (what --sweep lacks) on this Dask scheduler's workers")
    rep.add_argument("--machines", type=a.out_dir, nargs="+", default=[], metavar="DIR",
                     help="finished sweep folders of other machines (each one's `sweep --out`), reported beside "
                          "--sweep machine by machine; read, never run")
    rep.add_argument("--mixed", action="store_true",
                     help="report records of several versions of the code together (reusing finished sweep runs of "
                          "any version; the report names each); default: refuse them")
    ben = commands.add_parser("bench", help="ours against every peer back to back, each ratio against its target")
    ben.add_argument("--size", type=a.size, default=(600, 600), help="WIDTHxHEIGHT (default 600x600)")
    ben.add_argument("--repeats", type=a.whole_number(1, "--repeats", 100), default=7,
                     help="timed renders of each side, alternating (default 7)")
    ben.add_argument("--quick", action="store_true", help="the n = 8 targets and march at n = 10 only "
                                                           "(held frames at n = 8)")
    ben.add_argument("--out", type=a.out_dir, default=Path("out/bench"), help="folder for bench.json (default out/bench)")
    path = commands.add_parser("path", help="the camera-path benchmark: a kept renderer along an orbit of frames, "
                                            "setup cold and warm, sustained fps, still frame against animation")
    path.add_argument("--quick", action="store_true", help="a small grid (n = 2, 3 at 96x96, 10 frames) that "
                                                           "finishes in about a minute")
    path.add_argument("--out", type=a.out_dir, help="results folder (default out/path or out/path-quick)")
    path.add_argument("--rounds", type=a.whole_number(1, "--rounds", 20),
                      help=f"fresh processes per case, in shuffled rounds (default {camera_path.ROUNDS}, "
                           f"quick {camera_path.QUICK_ROUNDS})")
    path.add_argument("--method", action="append", choices=camera_path.OURS + camera_path.KEPT_PEERS,
                      help="only this technique (repeat it for several; default: ours and the kept peers)")
    path.add_argument("--n", type=a.level, action="append", help="only this level (repeat it; default 6..12)")
    path.add_argument("--frames", type=a.whole_number(1, "--frames", 1000),
                      help=f"frames of the orbit (default {max(camera_path.FRAMES)}; quick 10)")
    path.add_argument("--size", type=a.size, help="WIDTHxHEIGHT (default 600x600; quick 96x96)")
    fx = commands.add_parser("effects", help="every effect of every technique: the feature matrix, repetition, "
                                             "lights, reflection and refraction depth, depth of field against its lens "
                                             "samples and seed 001's ray budget")
    fx.add_argument("--n", type=a.level, help="level (default 6)")
    fx.add_argument("--size", type=a.size, help="WIDTHxHEIGHT (default 600x600)")
    fx.add_argument("--repeats", type=a.whole_number(1, "--repeats", 50), default=3,
                    help="renders of each figure of the lights, depth and lens tables, in one process, median "
                         "reported (default 3; the matrix draws each cell once: the extra costs the claims judge "
                         "are timed in fresh processes)")
    fx.add_argument("--processes", type=a.whole_number(2, "--processes", 100),
                    help=f"fresh processes timing the effects' extra costs (default {PROCESSES}, rules.toml; "
                         f"--quick {QUICK_PROCESSES})")
    fx.add_argument("--quick", action="store_true", help="n <= 4 at 200x200, one render a cell, "
                                                         f"{QUICK_PROCESSES} fresh processes, up to 64 copies")
    fx.add_argument("--out", type=a.out_dir, default=Path("out/effects"), help="output folder (default out/effects)")
    rep.add_argument("--crossover", type=a.out_dir, help="the crossover grid's results folder, run or resumed "
                                                         "(default: crossover beside the sweep's folder)")
    rep.add_argument("--browser", type=Path, nargs="+", default=[],
                     help="browser sweep JSON files of the demo page (its Sweep button's download), one per GPU: a "
                          "section of their own, never pooled with this machine's figures")
    rep.add_argument("--path", type=a.out_dir, help="a camera-path results folder of `python -m compare path` "
                                                    "(its section and the real-time claims on sustained path fps)")
    return {"hardcases": cmd_hardcases, "sweep": cmd_sweep, "report": cmd_report, "bench": cmd_bench,
            "effects": cmd_effects, "path": cmd_path}


def cmd_effects(args) -> int:
    from ..bench.effects import costs as effect_costs, matrix as effects

    if args.quick and ((args.n or 0) > 4 or args.size is not None):
        raise a.UsageError("--quick runs n <= 4 at 200x200: pass --n 4 or less and no --size, or leave out --quick")
    args.n, args.size = 6 if args.n is None else args.n, (600, 600) if args.size is None else args.size
    _check_effects_fit(args.size)
    a.check_writable(args.out)
    a.need_gl()
    record, frames = effects.run(args.n, args.size, args.repeats, args.quick,
                                 progress=lambda line: print(line, file=sys.stderr, flush=True),
                                 costs={"processes": args.processes} if args.processes else None)
    print_table(effects.matrix_rows(record))
    for found in record["costs"]["extras"]:
        print(f"extra cost of {found['method']} {found['effect']} over {found['base']}, fresh processes: "
              f"{effect_costs.share_text(found['render_s'])}")
    dof = record["dof"]
    for row in dof["rows"]:
        print(f"depth of field x{row['samples']} by {row['method']}: {1e3 * row['render_s']['median']:.0f} ms, whole "
              f"image mean |error| {row['error']['mean_abs']:.2f}/255 against trace x{dof['reference_samples']}")
    for row in record["ray_budget"]:
        print(f"seed 001's ray budget, reflection depth {row['depth']}: {row['line']} "
              f"(seed: {row['seed_line']}; {100 * row['covered']:.0f}% of pixels hit)")
    write_outputs(args.out, effects.files(record, frames))
    print(f"wrote {args.out / 'effects.json'} and {len(frames) + 2} pictures", file=sys.stderr)
    return 0


def _check_effects_fit(size) -> None:
    """Refuse an effects benchmark whose frames would not fit in memory, naming the largest size that does."""
    from renderers.meshes import available_bytes

    from ..bench.effects.matrix import peak_bytes

    need, have = peak_bytes(size), available_bytes()
    if need > have:
        side = int((have / peak_bytes((1, 1))) ** 0.5)
        raise a.UsageError(f"the effects benchmark keeps every cell's frame: at {size[0]}x{size[1]} about "
                           f"{need / 2**30:.0f} GiB, but {have / 2**30:.1f} GiB is available: pass a --size of at "
                           f"most {side}x{side}")


def cmd_bench(args) -> int:
    from ..bench.targets import bench as targets
    from ..io import json_text

    a.check_writable(args.out)
    a.need_gl()
    chosen = targets.QUICK_TARGETS if args.quick else targets.TARGETS
    record = targets.run(chosen, args.size, args.repeats, progress=lambda line: print(line, file=sys.stderr, flush=True),
                         floor_targets=targets.QUICK_FLOOR_TARGETS if args.quick else targets.FLOOR_TARGETS,
                         held_targets=targets.QUICK_HELD_TARGETS if args.quick else targets.HELD_TARGETS)
    print(f"{record['gl'].get('GL_RENDERER')} on {record['machine']['cpu']} ({record['machine']['cores']} cores), "
          f"{args.size[0]}x{args.size[1]}, {args.repeats} repeats each, Mesa's shader cache {record['mesa_shader_cache']}; "
          f"figures: {record['intervals']}")
    print_table(targets.table(record))
    print_table(targets.floor_rows(record))
    write_outputs(args.out, {"bench.json": lambda p: p.write_text(json_text(record))})
    print(f"wrote {args.out / 'bench.json'}", file=sys.stderr)
    return 0


def cmd_path(args) -> int:
    from ..bench.path import summary as path_summary

    out = args.out or Path("out/path-quick" if args.quick else "out/path")
    a.check_writable(out)
    a.need_gl()
    specs = camera_path.grid(args.quick, args.method, args.n, args.frames, args.size)
    _check_path_feasible(specs)
    rounds = args.rounds or (camera_path.QUICK_ROUNDS if args.quick else camera_path.ROUNDS)
    records = camera_path.run(out, specs, rounds, progress=lambda line: print(line, file=sys.stderr, flush=True))
    summaries = path_summary.summarise(records)
    print(f"camera path: an orbit of {specs[0]['frames']} frames at {specs[0]['size'][0]}x{specs[0]['size'][1]}, "
          f"{rounds} rounds of fresh processes; geometric means [t 95% over rounds]; fps = frames after the first "
          f"over their summed whole calls (colour included) or spans")
    print_table(path_summary.rows(summaries))
    for c in path_summary.crossovers(summaries):
        print(path_summary.crossover_sentence(c))
    if path_summary.realtime(summaries):
        print("real time (rules.toml [realtime]):")
        print_table(path_summary.realtime(summaries))
    failed = [r for r in records if not r.get("ok")]
    for r in failed:
        print(f"  failed: {r['spec']['method']} n={r['spec']['n']} {r['spec']['label']}: {r['error']}", file=sys.stderr)
    print(f"{len(records)} runs in {out / camera_path.RESULTS}; {len(failed)} failed", file=sys.stderr)
    return 1 if failed else 0


def _check_path_feasible(specs) -> None:
    """Refuse, at render's own door, a camera-path case that cannot run here (too big a mesh, settings)."""
    from scenes import Scene, default_camera

    for spec in {(s["method"], s["n"], tuple(s["size"])): s for s in specs}.values():
        scene = Scene(spec["n"], default_camera(*spec["size"]))
        a.check_feasible(scene, (spec["method"],), {spec["method"]: spec.get("settings", {})})


def cmd_hardcases(args) -> int:
    from ..bench.claims import registry as claims
    from ..bench.claims.protocol import HARD_CASES_SECTION, NOT_MEASURED, Inputs

    a.check_writable(args.out)
    a.need_gl()
    rows = claims.run_all(claims.REGISTRY.in_section(HARD_CASES_SECTION), Inputs(quick=args.quick), progress=True)
    print_table([{"#": k, "case": r["name"], "numbers": r["figure"], "s": r["seconds"]}
                 for k, r in enumerate(rows, 1)])
    files = hardcases.files(rows, args.quick)
    write_outputs(args.out, files)
    print(f"wrote {len(files)} files to {args.out}", file=sys.stderr)
    unmeasured = [r["name"] for r in rows if r["verdict"] == NOT_MEASURED]
    if unmeasured:  # a case that crashed is reported in its row and fails the command
        print(f"could not measure {', '.join(unmeasured)}: see {args.out / 'index.md'}", file=sys.stderr)
    return 1 if unmeasured else 0


def cmd_sweep(args) -> int:
    if args.specs is not None:
        chosen = [flag for flag, given in (("--group", args.group), ("--grid", args.grid)) if given]
        if chosen:
            raise a.UsageError(f"--specs runs your cases instead of the grid: leave out {' and '.join(chosen)}")
    args.grid = args.grid or "default"
    out = args.out or sweep.default_dir(args.quick, args.grid)
    a.check_writable(out)
    try:
        specs = sweep.read_specs(args.specs) if args.specs else sweep.selected(args.quick, args.group, args.grid)
    except ValueError as error:
        raise a.UsageError(str(error)) from None
    rounds = args.rounds or (sweep.QUICK_ROUNDS if args.quick else sweep.ROUNDS)
    with _executor(args.scheduler) as executor:
        records = sweep.sweep(out, specs, retry_failed=args.retry_failed, rounds=rounds, executor=executor)
    cases = sweep.aggregate(records)
    failed = [r for r in cases if not r.get("ok")]
    print(f"{len(cases)} cases ({len(records)} runs in {rounds} rounds) in {Path(out) / sweep.RESULTS}; "
          f"{len(failed)} failed", file=sys.stderr)
    for r in failed:
        print(f"  failed {r['case_id']}: {r['spec']['method']} n={r['spec']['n']} {r['spec']['settings']}: {r['error']}",
              file=sys.stderr)
    return 1 if failed else 0


@contextlib.contextmanager
def _executor(scheduler):
    """The sweep's executor: None (this machine) without ``scheduler``, else a Dask one, connected before anything
    is written (a bad or unreachable address is bad input); a scheduler lost mid-sweep is one line and exit 1."""
    if scheduler is None:
        yield None
        return
    from ..bench.runs import distributed

    with distributed.DaskExecutor(scheduler) as executor:
        try:
            yield executor
        except distributed.SchedulerLost as error:
            print(f"error: {error}", file=sys.stderr)
            raise SystemExit(1) from None


def cmd_report(args) -> int:
    import tempfile
    import time

    from ..demo.animation import make_animation

    if args.sweep is not None and not (args.sweep / sweep.RESULTS).is_file():
        raise a.UsageError(f"--sweep {args.sweep} holds no {sweep.RESULTS}: run `python -m compare sweep --out "
                           f"{args.sweep}` first, or leave --sweep out to run the default sweep")
    for folder in args.machines:
        if not ((folder / sweep.RESULTS).is_file() and (folder / sweep.MACHINE).is_file()):
            raise a.UsageError(f"--machines {folder} holds no finished sweep ({sweep.RESULTS} and {sweep.MACHINE}): "
                               f"pass the --out folder of `python -m compare sweep` run on that machine")
    kind = "quick" if args.quick else args.grid
    sweep_dir = args.sweep or sweep.default_dir(args.quick, kind)
    target = args.reports / (args.name or kind)
    a.check_writable(target)
    a.check_writable(sweep_dir, "--sweep")
    benches, path_records, browsers = report.read_file_inputs(args.bench, args.effects, args.path, args.browser)
    crossover_dir = args.crossover or sweep_dir.parent / ("crossover-quick" if args.quick else "crossover")
    a.check_writable(crossover_dir, "--crossover")
    # before the animation and the sweep
    code_versions.check_inputs(sweep_dir, benches, args.effects, args.mixed, path_records, crossover_dir)
    a.need_gl()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch, _executor(args.scheduler) as executor:
        # The report takes the fold animation as a file: the demo makes it, the report only shows it.
        animation = Path(scratch) / "fold.gif"
        make_animation(animation, n=3, progress=None)
        written = report.write(sweep_dir, target, args.quick, animation, benches=benches, effects_path=args.effects,
                               path_dir=args.path,
                               mixed=args.mixed, executor=executor, machine_dirs=args.machines, kind=kind,
                               crossover_dir=crossover_dir, browsers=browsers)
    print(f"report written to {written / 'index.html'} and {written / 'README.md'} "
          f"({time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return 0
