"""Speed and error of ``march`` variants against ``peer-glsl-march``, measured back to back.
Every ratio is against the peer measured in the same run, not against another commit's marcher: loading
another commit's code would reach into GL internals that commit did not share, and fail in clones that lack
it. Timings are reported, never asserted.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time

import numpy as np

from renderers import exact
from renderers.frame import Timer
from scenes import Scene, default_camera

from ... import crosscheck


class _CpuTimer:
    """``renderers.frame.Timer`` that also sums the process's CPU seconds (all threads) by part.

    CPU time is the steadier number on a shared machine (wall time also
    counts waiting for other people's processes); it is reported beside
    ``render_s``, which stays the measure.
    """

    def __init__(self):
        self._wall, self.cpu = Timer(), {}
        self.parts = self._wall.parts

    @contextlib.contextmanager
    def __call__(self, name: str):
        start = time.process_time()
        try:
            with self._wall(name):
                yield
        finally:
            self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - start


@contextlib.contextmanager
def _cpu_clock(log: list):
    """Swap the Timer of every loaded renderer module for _CpuTimer; ``log`` gets every timer made, in order."""
    # Found rather than listed, so the probe follows the renderers wherever their modules move.
    modules = [m for name, m in sys.modules.items() if name.startswith("renderers.") and name != "renderers.frame"
               and getattr(m, "Timer", None) is Timer]

    def make():
        log.append(_CpuTimer())
        return log[-1]

    for module in modules:
        module.Timer = make
    try:
        yield
    finally:
        for module in modules:
            module.Timer = Timer


def _frames_and_times(scene, variants: dict, repeats: int):
    """Interleaved renders: ``{name: [render_s, ...]}``, CPU seconds of each span and the last frame of each."""
    from renderers import render

    times = {name: [] for name in variants}
    cpu = {name: [] for name in variants}
    frames = {}
    for name, (method, settings) in variants.items():  # warm-up: JIT, caches, page faults
        render(method, scene, **settings)
    timers = []
    with _cpu_clock(timers):
        for _ in range(repeats):
            for name, (method, settings) in variants.items():
                frames[name] = render(method, scene, **settings)
                times[name].append(frames[name].stats["render_s"])
                cpu[name].append(sum(timers[-1].cpu.values()))  # the last timer made is the span's
    return times, cpu, frames


def _error(frame, reference, sample, scene) -> dict:
    """The variant's error, as :func:`compare.crosscheck.judge` (its figures :func:`compare.score.score`'s) gives it."""
    verdict = crosscheck.judge(frame, reference, scene, sample, tolerances="march")
    summary = verdict["summary"]
    mismatch = summary["sample"]["percent"] if summary.get("sample") else summary["status"]["percent"]
    depth = summary["depth_judged"]
    return {"mismatch_%": mismatch, "depth_rel_p99": depth["rel_p99"], "depth_rel_max": depth["rel_max"],
            "bad_depth_px": depth["unexplained"], "unexplained_status": summary["status"]["unexplained"],
            "check_passed": verdict["passed"], "failures": verdict["failures"][:2]}


def measure(n: int, size: tuple[int, int], variants: dict, repeats: int = 9, sample: int = 0) -> dict:
    """Speed ratios against the peer, and errors against the exact reference, of each variant at level ``n``.

    ``sample`` 0 traces the exact reference at every pixel (the mismatch is
    then a count over the whole image, not an estimate); otherwise
    ``compare.crosscheck.reference_for`` samples that many pixels.

    Every variant is ``march`` with the given settings; ``peer`` (the plain GLSL sphere tracer) is always
    measured first. Renders are interleaved (peer, v1, v2, ..., peer, v1, ...) so that load from others on the
    machine hits all alike; the speed of a variant is the median over rounds of ``peer render_s / variant
    render_s`` in the same round (the span of ``renderers.frame.SPAN``). Errors are against the exact
    reference (every pixel, or ``sample`` pixels), held to march's tolerances by
    :func:`compare.crosscheck.judge`: status mismatch % (of all pixels, or of the sampled ones), depth error
    (p99 and max, relative, where both hit the same surface) and the verdict of ``compare.checks.check``.
    """
    scene = Scene(n, default_camera(*size))
    runs = {"peer": ("peer-glsl-march", {})} | {name: ("march", s) for name, s in variants.items()}
    times, cpu, frames = _frames_and_times(scene, runs, repeats)
    reference, sampled = (exact.render(scene), None) if sample == 0 else crosscheck.reference_for(scene, sample)
    peer, peer_cpu = np.array(times["peer"]), np.array(cpu["peer"])
    out = {}
    for name in runs:
        t, c = np.array(times[name]), np.array(cpu[name])
        frame = frames[name]
        out[name] = {"render_s_median": float(np.median(t)), "speed_vs_peer": float(np.median(peer / t)),
                     "cpu_s_median": float(np.median(c)), "cpu_speed_vs_peer": float(np.median(peer_cpu / c)),
                     "steps_mean": float(frame.steps.mean()), "de_evals": frame.stats["de_evals"],
                     **_error(frame, reference, sampled, scene)}
    return out


def _variants(texts, parser) -> dict:
    """``name=JSON`` texts as ``{name: settings}``; a malformed one is the parser's one-line error (exit 2)."""
    variants = {}
    for text in texts or ["ours={}"]:
        name, _, settings = text.partition("=")
        try:
            variants[name] = json.loads(settings)
        except ValueError:
            parser.error(f"--variant {text!r}: write name=JSON settings of march, e.g. 'sphere={{\"bound\": \"sphere\"}}'")
        if name == "peer" or not isinstance(variants[name], dict):
            parser.error(f"--variant {text!r}: the name must not be 'peer' and the settings a JSON object")
    return variants


def main(argv=None) -> None:
    """The command line. Run from the repository root::

        .venv/bin/python -m compare.bench.targets.march_speed_probe --n 10 20 --size 600x600 --repeats 9 \\
            --variant 'ours={}' --variant 'sphere={"bound": "sphere"}'
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--size", default="600x600")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--sample", type=int, default=0, help="exact pixels to sample (default 0: all)")
    parser.add_argument("--variant", action="append", default=[],
                        help="name=JSON settings of march (default: ours={})")
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    variants = _variants(args.variant, parser)
    for n in args.n:
        result = measure(n, size, variants, args.repeats, args.sample)
        for name, row in result.items():
            print(f"n={n:2d} {name:14s} render {row['render_s_median'] * 1e3:7.1f} ms  x{row['speed_vs_peer']:.2f} "
                  f"vs peer (cpu x{row['cpu_speed_vs_peer']:.2f})  steps {row['steps_mean']:6.2f}  mismatch {row['mismatch_%']:.3f}%  depth p99 "
                  f"{row['depth_rel_p99']:.2e} max {row['depth_rel_max']:.2e}  check "
                  f"{'pass' if row['check_passed'] else 'FAIL ' + '; '.join(row['failures'])}", flush=True)


if __name__ == "__main__":
    main()
