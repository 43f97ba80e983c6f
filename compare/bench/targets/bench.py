"""``python -m compare bench``: ours against the strongest peers, back to back on one scene, against the targets.
Three kinds of target, each printed with its measured figure, its interval and its verdict (never asserted):
pairs of ours and a peer (:data:`TARGETS`, :func:`run_pair`), trace against Embree's native floor
(:data:`FLOOR_TARGETS`, :func:`run_floor`) and held frames (:data:`HELD_TARGETS`, :func:`run_held`); every
target with a goal is decided as one family (:func:`decide`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import renderers
from scenes import Scene, default_camera

from ...stats import NOT_DECIDED, against_goal, holm, spread
from .. import rules
from ..claims.protocol import NOT_MEASURED
from ..path.camera_path import orbit
from ..runs.sweep import observed
from . import realtime, trace_floor

INTERVALS = ("geometric mean of the paired ratios (ours and theirs alternating in one process, each kept for its "
             "level, its warm-up frame (setup) not counted) with a Student t 95% interval over the repeats; met / "
             "missed by a t-test against the goal, Holm-corrected over the targets, else not decided")


@dataclass(frozen=True)
class Target:
    ours: str
    peer: str
    n: int
    ratio: float | None  # goal: peer / ours on the timed span (render_s); None: reported, no target
    peer_settings: dict = field(default_factory=dict)
    note: str = ""
    ours_settings: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        def side(method, settings):
            words = ", ".join(f"{k}={v}" for k, v in settings.items())
            return f"{method} ({words})" if words else method
        return f"{side(self.ours, self.ours_settings)} vs {side(self.peer, self.peer_settings)} at n = {self.n}"


TARGETS = (
    Target("trace", "peer-open3d", 8, 2.0),
    Target("trace", "peer-open3d", 10, 2.0),
    Target("trace", "peer-mitsuba", 8, None),
    Target("trace", "peer-mitsuba", 10, None),
    Target("trace", "peer-trimesh", 8, 1.8),
    Target("march", "peer-glsl-march", 10, 2.0, note="at equal error"),
    Target("march", "peer-glsl-march", 10, 2.0, {"eps": 0.5}, "at equal error", {"eps": 0.5}),
    Target("march", "peer-glsl-march", 20, 3.0, note="at equal error"),
    Target("march", "peer-numba-march", 10, None),
    Target("raster", "peer-pyrender", 8, 1.5, {"multisample": False}),
    Target("raster", "peer-pyrender", 10, 1.5, {"multisample": False}),
    Target("raster", "peer-pyrender", 8, 2.5),
    Target("raster", "peer-pyrender", 10, 2.5),
    Target("raster", "peer-vtk", 8, None),
    Target("raster", "peer-vtk", 10, None),
)
QUICK_TARGETS = tuple(t for t in TARGETS if t.n == 8 or t.ours == "march" and t.n == 10)


@dataclass(frozen=True)
class FloorTarget:
    """trace's span against Embree's native floor on the same rays at level n: floor seconds / our span >=
    ``fraction`` (the floor on every camera ray is measured alongside and reported)."""

    n: int
    fraction: float = trace_floor.GOAL

    @property
    def label(self) -> str:
        return f"trace vs Embree's native floor on the same rays at n = {self.n}"


@dataclass(frozen=True)
class HeldTarget:
    """``method`` kept for level n: later frames run no setup and their whole call is <= ``ratio`` x the span."""

    method: str
    n: int
    ratio: float = 1.2

    @property
    def label(self) -> str:
        return f"{self.method}: frames after the first of a held level at n = {self.n}"


FLOOR_TARGETS = tuple(FloorTarget(n) for n in trace_floor.LEVELS)
HELD_TARGETS = tuple(HeldTarget(m, 10) for m in renderers.OURS)
QUICK_FLOOR_TARGETS = FLOOR_TARGETS[:1]
QUICK_HELD_TARGETS = tuple(HeldTarget(m, 8) for m in renderers.OURS)


ERROR_SAMPLES = 4000


def error_of(frame, scene, samples: int = ERROR_SAMPLES) -> dict:
    """Status mismatch % and depth error p99 against the exact reference on a pixel sample."""
    from ..runs.case import error_against_exact

    e = error_against_exact(frame, scene, samples)
    return {"mismatch_pct": e["mismatch_pct"], "mismatch_ci95": e["mismatch_pct_ci95"], "depth_rel_p99": e["depth_rel_p99"]}


def no_worse(ours: dict, peer: dict) -> bool:
    """Our error is no worse than the peer's: mismatch within the peer's 95% Wilson interval or below,
    depth error p99 at most the peer's (the same pixel sample for both)."""
    if ours["mismatch_pct"] > peer["mismatch_ci95"][1]:
        return False
    return peer["depth_rel_p99"] is None or (ours["depth_rel_p99"] is not None
                                             and ours["depth_rel_p99"] <= peer["depth_rel_p99"])


def matched_settings(target: Target, scene) -> tuple[dict, dict | None]:
    """Our settings for the pair and how they were found: at equal error, our eps tuned until our error on the
    exact reference's pixel sample is no worse than the peer's at its settings (:mod:`compare.bench.runs.matching`);
    otherwise ours as the target says, and None."""
    if not target.note:
        return dict(target.ours_settings), None
    from ...score import PixelSample
    from ..runs import matching

    sample = PixelSample.exact(scene, ERROR_SAMPLES)
    theirs = matching.mismatches(target.peer, scene, target.peer_settings, sample)
    tuned = matching.tune_eps(target.ours, scene, target.ours_settings, sample, theirs)
    return {**target.ours_settings, "eps": tuned["value"]}, {**tuned, "sentence": matching.sentence(tuned)}


def run_pair(target: Target, size, repeats: int) -> dict:
    """Ours and the peer, each kept, alternately ``repeats`` times after a warm-up frame each; ratio and errors.
    At equal error (``note``), our eps is first tuned to the peer's error (:func:`matched_settings`).

    Ours and a peer, each kept (``renderers.open``) for the level, render alternately in one process (ours,
    theirs, ours, ...), after one warm-up frame each that pays the setup, so a slow minute of a shared machine
    lands on both. Each repeat gives a paired ratio, theirs / ours on the timed span (``render_s``). A pair
    without a goal is reported alike ("no target"). A pair "at equal error" first tunes our eps to the largest
    whose error on the exact reference's pixel sample is no worse than the peer's at its settings
    (:mod:`compare.bench.runs.matching`), and times that.
    """
    scene = Scene(target.n, default_camera(*size))
    ours_settings, matched = matched_settings(target, scene)
    sides = (("ours", target.ours, ours_settings), ("peer", target.peer, target.peer_settings))
    runs = {"ours": [], "peer": []}
    calls = {"ours": [], "peer": []}
    frames = {}
    kept = {}
    try:
        for side, method, settings in sides:
            kept[side] = renderers.open(method, target.n, **settings)
        for k in range(repeats + 1):
            for side, _, _ in sides:
                frames[side] = kept[side].render(scene.camera)
                if k:  # the first round is the warm-up (and the setup)
                    runs[side].append(frames[side].stats["render_s"])
                    calls[side].append(frames[side].stats["call_s"])
    finally:
        for renderer in kept.values():
            renderer.close()
    paired = np.asarray(runs["peer"]) / np.asarray(runs["ours"])
    ratio = spread(paired)
    errors = {side: error_of(frame, scene) for side, frame in frames.items()}
    held = no_worse(errors["ours"], errors["peer"]) if target.note else True
    return {"target": target.label, "ours": spread(runs["ours"]), "peer": spread(runs["peer"]),
            "ours_call": spread(calls["ours"]), "peer_call": spread(calls["peer"]),
            "ratio": ratio["median"], "ratio_interval": [ratio["min"], ratio["max"]], "paired_ratios": paired.tolist(),
            "goal": target.ratio, "errors": errors, "matched": matched, "ours_settings": ours_settings, "equal_error_held": bool(held), "note": target.note,
            "threads": {side: threads_of(method, frames[side]) for side, method, _ in sides},
            "size": list(size), "repeats": repeats}


def threads_of(method: str, frame):
    """The threads a frame says it ran on; for a GL method that does not say, its GL's (llvmpipe's threads)."""
    import os

    from renderers import gl
    from renderers.registry import GL_METHODS

    if frame.stats.get("threads"):
        return frame.stats["threads"]
    if method in GL_METHODS:
        name = gl.renderer_info()["GL_RENDERER"]
        return f"llvmpipe's {os.environ.get('LP_NUM_THREADS') or os.cpu_count()}" if "llvmpipe" in name else name
    return None


def run_floor(target: FloorTarget, size, repeats: int) -> dict:
    """Embree's native floors over trace's span at level n, alternating (``compare.bench.targets.trace_floor.measure``).

    A frame of each per round, one ratio (floor / ours) a round; the target is the floor on the rays ours casts
    (``fraction``), the floor on every camera ray beside it (``all_rays_fraction``), what the peers that cast
    every ray are measured against.
    """
    measured = trace_floor.measure(target.n, size, repeats)
    ours = {k: v / 1e3 for k, v in measured["render_ms"].items()}
    floor_s = measured["same_rays_floor_ms"]["median"] / 1e3
    return {"target": target.label, "goal": target.fraction, "n": target.n, "floor_s": floor_s, "ours": ours,
            "fraction": measured["fraction_of_same_rays_floor"],
            "fraction_interval": [measured["round_same_rays_fractions"]["min"],
                                  measured["round_same_rays_fractions"]["max"]],
            "beyond_floor_s": ours["median"] - floor_s, "same_rays": measured["same_rays"],
            "all_rays_floor_s": measured["floor_ms"]["median"] / 1e3, "all_rays_fraction": measured["fraction_of_floor"],
            "measured": measured}


def run_held(target: HeldTarget, size, repeats: int) -> dict:
    """``method`` kept for level n along an orbit: setup on later frames, and their call over their span.

    Each of ours kept for a level draws a moving camera; every frame after the first must run no setup and its
    whole call (``call_s``) stay within 1.2x its span, one ratio (call / span) a later frame.
    """
    cameras = orbit(repeats + 1, *size)
    with renderers.open(target.method, target.n) as kept:
        frames = [kept.render(camera).stats for camera in cameras]
    later = frames[1:]
    ratios = [f["call_s"] / f["render_s"] for f in later]
    overhead = spread(ratios)
    setups = sum(bool(f["setup_ran"]) for f in later)
    return {"target": target.label, "goal": target.ratio, "n": target.n, "method": target.method,
            "first_setup_ran": bool(frames[0]["setup_ran"]), "later_setups": setups, "later_frames": len(later),
            "call_over_span": overhead["median"], "call_over_span_interval": [overhead["min"], overhead["max"]],
            "call_over_span_values": ratios,
            "call": spread([f["call_s"] for f in later]), "span": spread([f["render_s"] for f in later])}


KINDS = ("pairs", "floor_targets", "held", "realtime", "ablations")


def run(targets=TARGETS, size=(600, 600), repeats: int = 7, progress=None, floor_targets=FLOOR_TARGETS,
        held_targets=HELD_TARGETS, realtime_targets=realtime.REALTIME_TARGETS, ablations=realtime.ABLATIONS) -> dict:
    """Every target's pair, the floor targets, the held-frame and real-time targets, the ablations, then the
    floors; the results record.

    OpenMP's threads are asked to sleep between frames before anything loads libgomp (Open3D's and the floor's
    pools): spinning, libgomp's default, they would take a core from whichever frame comes next, ours or a
    peer's (the record's ``omp_wait_policy`` says which held).
    """
    from renderers import gl

    from ...io import machine, now, versions
    from . import floors

    omp_wait_policy = floors.passive_openmp()

    def each(kind, chosen, measure):
        results = []
        for k, target in enumerate(chosen, 1):
            if progress:
                progress(f"[{kind} {k}/{len(chosen)}] {target.label} ...")
            try:  # the machine's state before and after, as the sweep records it
                results.append({"kind": kind, **observed(lambda: measure(target, size, repeats))})
            except Exception as error:  # noqa: BLE001  e.g. a peer not installed: its row says why, the rest run
                goal = {"floor": getattr(target, "fraction", None), "realtime": getattr(target, "fps", None),
                        "ablation": None}.get(kind, getattr(target, "ratio", None))
                results.append({"kind": kind, "target": target.label, "goal": goal,
                                "why": f"{NOT_MEASURED}: {type(error).__name__}: {str(error).splitlines()[0]}"})
            if progress:  # the verdict waits for the whole family (decide)
                progress(f"    {row(results[-1])['measured']}")
        return results

    record = {"pairs": each("pair", targets, run_pair), "floor_targets": each("floor", floor_targets, run_floor),
              "held": each("held", held_targets, run_held),
              "realtime": each("realtime", realtime_targets, realtime.run_realtime),
              "ablations": each("ablation", ablations, realtime.run_ablation)}
    decide([r for key in KINDS for r in record[key]])
    trace_levels = [r["measured"] for r in record["floor_targets"] if "measured" in r]
    if progress:
        progress("floors ...")
    import os

    cache = "off" if os.environ.get("MESA_SHADER_CACHE_DISABLE", "").lower() in ("1", "true", "yes") else "on"
    return {**record, "floors": floors_of(size, trace_levels=trace_levels), "machine": machine(), "rules": rules.identity(), "gl": gl.renderer_info(),
            "versions": versions(), "date": now(), "size": list(size), "repeats": repeats, "intervals": INTERVALS,
            "mesa_shader_cache": cache, "omp_wait_policy": omp_wait_policy}


def ratios_of(result) -> list | None:
    """The per-repeat ratios a target is decided on (None where the record kept none)."""
    kind = result.get("kind", "pair")
    if kind == "pair":
        return result.get("paired_ratios")
    if kind == "floor":  # records made before the same-rays floor decided on the floor over every ray
        measured = result.get("measured", {})
        return measured.get("round_same_rays_fraction_values", measured.get("round_fraction_values"))
    if kind == "realtime":
        return result.get("fps_values")
    if kind == "ablation":
        return result.get("paired_ratios")
    return result.get("call_over_span_values")


def decide(results) -> list[dict]:
    """Every result with a goal tested against it (:func:`compare.stats.against_goal`), the p-values
    Holm-adjusted over them all; each result gets ``decision`` (the test, ``p_holm`` and ``verdict``).

    A pair or the floor is met when its ratio is decided above its goal, missed when decided below (a pair at
    equal error is also missed when our error is worse); held frames are met when call / span is decided
    below 1.2x with no later setup, missed when decided above or with any; real-time frames are met when their
    rate (1 / the whole call) is decided above the goal; else "not decided". An ablation has no goal: its speed-up
    is reported with its interval ("no target").

    The figure is the geometric mean of its ratios with a Student t 95% interval, a two-sided t-test of the
    log ratios against the goal gives a p-value, Holm-adjusted over the record's targets; "met" or "missed"
    only where the adjusted p-value is at most ``rules.ALPHA`` (and on the side the goal asks for). The
    repeats are one process's: the interval speaks of this process's noise, not of process-to-process spread.
    """
    tested = [r for r in results if "why" not in r and r.get("goal") is not None and ratios_of(r)]
    found = [against_goal(ratios_of(r), r["goal"], rules.LEVEL) for r in tested]
    for result, test, p in zip(tested, found, holm([f["p"] for f in found]) if found else []):
        decided = p <= rules.ALPHA
        above, below = decided and test["ratio"] > result["goal"], decided and test["ratio"] < result["goal"]
        if result.get("kind") == "held":
            good, bad = below and not result["later_setups"], above or bool(result["later_setups"])
        else:
            good, bad = above and result.get("equal_error_held", True), below or not result.get("equal_error_held", True)
        result["decision"] = {**test, "p_holm": float(p),
                              "verdict": "met" if good else "missed" if bad else NOT_DECIDED}
    for result in (r for r in results if "why" not in r and r.get("goal") is None and ratios_of(r)):
        result["decision"] = {**against_goal(ratios_of(result), 1.0, rules.LEVEL), "p_holm": None, "verdict": "no target"}
    return results


def verdict(result) -> str:
    """met / missed / not decided / no target / not measured (the record :func:`decide` ran on)."""
    if "why" in result:
        return NOT_MEASURED
    if result.get("goal") is None:
        return "no target"
    if "decision" not in result:
        if result.get("kind") == "held" and result.get("later_setups"):
            return "missed"
        return f"{NOT_DECIDED} (no per-repeat ratios in this record)"
    return result["decision"]["verdict"]


def row(result) -> dict:
    """One result's row: the target, what was measured (figure [interval]), the goal, the verdict, details."""
    if "why" in result:
        return {"target": result["target"], "measured": result["why"], "goal": _goal(result), "verdict": NOT_MEASURED,
                "detail": ""}
    kind = result.get("kind", "pair")
    if kind == "pair":
        low, high = result["ratio_interval"]
        detail = (f"ours {1e3 * result['ours']['median']:.3g} ms, theirs {1e3 * result['peer']['median']:.3g} ms; "
                  f"threads {result['threads']['ours']} / {result['threads']['peer']}")
        if (result.get("machine_state") or {}).get("under_load"):
            detail += "; UNDER LOAD"
        if result["note"]:
            detail += f"; equal error {'held' if result['equal_error_held'] else 'NOT held'}"
            if result.get("matched"):
                detail += f" ({result['matched']['sentence']})"
        measured = _figure(result, result["ratio"], low, high, "x")
    elif kind == "floor":
        low, high = result["fraction_interval"]
        measured = _figure(result, result["fraction"], low, high, " of the floor")
        detail = (f"floor {1e3 * result['floor_s']:.3g} ms, ours {1e3 * result['ours']['median']:.3g} ms "
                  f"({1e3 * result['beyond_floor_s']:.3g} ms beyond it)")
        if "same_rays" in result:
            detail += (f"; on the {result['same_rays']:,} rays ours casts; the floor on every camera ray "
                       f"{1e3 * result['all_rays_floor_s']:.3g} ms, ours at {result['all_rays_fraction']:.2f} of it")
    elif kind == "realtime":
        low, high = min(result["fps_values"]), max(result["fps_values"])
        measured = _figure(result, float(np.median(result["fps_values"])), low, high, " fps")
        detail = (f"sustained {result['sustained_fps']:.3g} fps with colour ({result['span_fps']:.3g} by span) over "
                  f"{result['frames']} orbit frames at {result['size'][0]}x{result['size'][1]}; setup on "
                  f"{result['later_setups']} of them")
    elif kind == "ablation":
        low, high = min(result["paired_ratios"]), max(result["paired_ratios"])
        measured = _figure(result, float(np.median(result["paired_ratios"])), low, high, "x speed-up")
        detail = "; ".join(ablation_words(result))
    else:
        low, high = result["call_over_span_interval"]
        measured = (f"call {_figure(result, result['call_over_span'], low, high, 'x the span')}, setup on {result['later_setups']} of "
                    f"{result['later_frames']} later frames")
        detail = f"call {1e3 * result['call']['median']:.3g} ms, span {1e3 * result['span']['median']:.3g} ms"
    return {"target": result["target"], "measured": measured, "goal": _goal(result), "verdict": verdict(result),
            "detail": detail}


def ablation_words(result) -> tuple[str, str]:
    """An ablation's fps and span on and off, and whether its frames were the same, in words."""
    differs = result["frames"] - result["same_frames"]
    status = (f"status of up to {100 * result['status_differs_max']:.2g}% of pixels" if result["status_differs_max"]
              else "every status equal")
    same = (f"same frames on all {result['frames']}" if not differs else
            f"frames differ on {differs} of {result['frames']} ({status})")
    return (f"{result['fps_on']:.3g} fps on, {result['fps_off']:.3g} off; span {1e3 * result['span_on']['median']:.3g} "
            f"ms on, {1e3 * result['span_off']['median']:.3g} off", same)


def _figure(result, median: float, low: float, high: float, unit: str) -> str:
    """A target's figure: the geometric mean of its ratios with its t interval (and Holm p where it has a goal);
    a record without per-repeat ratios: its median with [min-max], said so."""
    test = result.get("decision")
    if test is None:
        return f"{median:.2f}{unit} [{low:.2f}-{high:.2f}] (median [min-max])"
    low, high = test["ratio_ci"]
    p = f", p(Holm) {test['p_holm']:.2g}" if test.get("p_holm") is not None else ""
    return f"{test['ratio']:.2f}{unit} [{low:.2f}-{high:.2f}]{p}"


def _goal(result) -> str:
    goal = result.get("goal")
    if goal is None:
        return "-"
    kind = result.get("kind", "pair")
    if kind == "floor":
        return f">= {goal} of the floor"
    if kind == "held":
        return f"no setup, call <= {goal}x span"
    if kind == "realtime":
        return f">= {goal:g} fps"
    return f">= {goal}x"


def table(record) -> list[dict]:
    """Every target's row (:func:`row`), pairs, floor, held and real-time frames, ablations, for
    :func:`compare.io.print_table`."""
    return [row(r) for r in decide([dict(r) for key in KINDS for r in record.get(key, [])])]


def floors_of(size, n_mesh: int = 8, n_march: int = 10, trace_levels=()) -> dict:
    """Each technique's floor (see :mod:`compare.bench.targets.floors`) and ours as a fraction of it.

    ``trace_levels``: the floor targets' measurements (``trace_floor.measure``), reused rather than measured twice.
    """
    from . import floors, march_floor, raster_floor

    out = {"gl_flops": floors.gl_flops(), "numpy_flops": floors.numpy_flops()}
    camera = default_camera(*size)
    with renderers.open("march", n_march) as kept:  # a kept frame of median span: no setup in it
        kept.render(camera)
        frames = sorted((kept.render(camera) for _ in range(5)), key=lambda f: f.stats["render_s"])
    frame = frames[len(frames) // 2]
    lanes = march_floor.divergent_floor(frame, n_march, out["gl_flops"]["flops_per_s"])
    out["march"] = {"n": n_march, "de_evals": frame.stats["de_evals"], **lanes}
    mesh_scene = Scene(n_mesh, default_camera(*size))
    ceiling = floors.raster_ceiling(mesh_scene)
    raster = renderers.render("raster", mesh_scene)
    out["raster"] = {"n": n_mesh, **ceiling, "draw_s": raster.stats["render_parts"]["draw_shade_s"],
                     "fraction_of_floor": ceiling["seconds"] / raster.stats["render_s"],
                     "same_triangles": raster_floor.measure(n_mesh, size)}
    if trace_levels:
        out["trace"] = {"n": trace_levels[0]["n"], "fraction_of_floor": trace_levels[0]["fraction_of_floor"],
                        "fraction_of_same_rays_floor": trace_levels[0]["fraction_of_same_rays_floor"],
                        "levels": list(trace_levels)}
    else:
        out["trace"] = trace_floor.run(size)  # at n = 8 and 10, alternating with the Embree floor
    out["trace"]["embreex_loop"] = floors.embree_rays(mesh_scene)  # what a Python caller of embreex gets
    return out


FLOOR_OF = {"march": "the lanes' floor: each block of rays marching in lock step as long as its slowest ray, at "
                      "the GLSL FMA peak (march_floor.py)",
            "raster": "the trivial pipeline drawing the triangles ours drew (raster_floor.py)",
            "trace": "Embree called natively on the rays ours casts (floor/embree_floor.c)"}
PLAIN_FLOOR_OF = {"march": "the arithmetic floor: the DE evaluations the rays need at the peak",
                  "raster": "the trivial pipeline drawing every triangle of the mesh",
                  "trace": "Embree called natively on every camera ray"}


def floor_fractions(floor: dict, name: str) -> tuple[float | None, float]:
    """One technique's fraction of its floor on the same work (None in records made before it) and of its plain
    floor (:data:`FLOOR_OF`, :data:`PLAIN_FLOOR_OF`)."""
    same = {"march": floor.get("fraction_of_divergent_floor"),
            "raster": (floor.get("same_triangles") or {}).get("fraction_of_floor"),
            "trace": floor.get("fraction_of_same_rays_floor")}[name]
    return same, floor["fraction_of_floor"]


def floor_rows(record) -> list[dict]:
    """Each technique against its floor on the same work and its plain floor, for :func:`compare.io.print_table`."""
    f = record["floors"]
    rows = []
    for name in ("march", "raster", "trace"):
        same, plain = floor_fractions(f[name], name)
        rows.append({"technique": name, "n": f[name]["n"],
                     "fraction of the floor on the same work": "-" if same is None else f"{same:.2f}",
                     "that floor": FLOOR_OF[name], "fraction of the plain floor": f"{plain:.2f}",
                     "plain floor": PLAIN_FLOOR_OF[name]})
    return rows
