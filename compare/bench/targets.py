"""``python -m compare bench``: ours against every peer, back to back on one scene, against the targets.

Each pair renders alternately (ours, theirs, ours, ...) in one process, so a
slow minute of a shared machine lands on both; a ratio is the peer's median
span over ours. Each target names the speed-up the project aims for (issue
"every technique at its best"); met or not is printed with the number.
Timings are reported, never asserted.
"""
from __future__ import annotations

from dataclasses import dataclass, field


from renderers import render
from scenes import Scene, default_camera

from ..stats import spread


@dataclass(frozen=True)
class Target:
    ours: str
    peer: str
    n: int
    ratio: float  # peer / ours, on the timed span (render_s)
    peer_settings: dict = field(default_factory=dict)
    note: str = ""

    @property
    def label(self) -> str:
        settings = ", ".join(f"{k}={v}" for k, v in self.peer_settings.items())
        return f"{self.ours} vs {self.peer}{f' ({settings})' if settings else ''} at n = {self.n}"


TARGETS = (
    Target("march", "peer-glsl-march", 10, 2.0, note="at equal error"),
    Target("march", "peer-glsl-march", 20, 3.0, note="at equal error"),
    Target("raster", "peer-pyrender", 8, 1.5, {"multisample": False}),
    Target("raster", "peer-pyrender", 10, 1.5, {"multisample": False}),
    Target("raster", "peer-pyrender", 8, 2.5),
    Target("raster", "peer-pyrender", 10, 2.5),
    Target("trace", "peer-trimesh", 8, 1.8),
)
QUICK_TARGETS = tuple(t for t in TARGETS if t.n == 8 or t.ours == "march" and t.n == 10)


def error_of(frame, scene, samples: int = 4000) -> dict:
    """Status mismatch % and depth error p99 against the exact reference on a pixel sample."""
    from .case import error_against_exact

    e = error_against_exact(frame, scene, samples)
    return {"mismatch_pct": e["mismatch_pct"], "mismatch_ci95": e["mismatch_pct_ci95"], "depth_rel_p99": e["depth_rel_p99"]}


def no_worse(ours: dict, peer: dict) -> bool:
    """Our error is no worse than the peer's: mismatch within the peer's 95% Wilson interval or below,
    depth error p99 at most the peer's (the same pixel sample for both)."""
    if ours["mismatch_pct"] > peer["mismatch_ci95"][1]:
        return False
    return peer["depth_rel_p99"] is None or (ours["depth_rel_p99"] is not None
                                             and ours["depth_rel_p99"] <= peer["depth_rel_p99"])


def run_pair(target: Target, size, repeats: int) -> dict:
    """Alternate ours and the peer ``repeats`` times (after one warm-up each); spans, ratio and errors."""
    scene = Scene(target.n, default_camera(*size))
    runs = {"ours": [], "peer": []}
    frames = {}
    for k in range(repeats + 1):
        for side, method, settings in (("ours", target.ours, {}), ("peer", target.peer, target.peer_settings)):
            frames[side] = render(method, scene, **settings)
            if k:  # the first round is the warm-up
                runs[side].append(frames[side].stats["render_s"])
    ours, peer = spread(runs["ours"]), spread(runs["peer"])
    ratio = peer["median"] / ours["median"]
    errors = {side: error_of(frame, scene) for side, frame in frames.items()}
    held = no_worse(errors["ours"], errors["peer"]) if target.note else True
    return {"target": target.label, "ours": ours, "peer": peer, "ratio": ratio, "goal": target.ratio,
            "met": bool(ratio >= target.ratio and held), "errors": errors, "equal_error_held": bool(held),
            "note": target.note, "size": list(size), "repeats": repeats}


def floors_of(size, n_mesh: int = 8, n_march: int = 10) -> dict:
    """Each technique's floor (see :mod:`compare.bench.floors`) and ours as a fraction of it."""
    from . import floors, trace_floor

    out = {"gl_flops": floors.gl_flops(), "numpy_flops": floors.numpy_flops()}
    march_scene = Scene(n_march, default_camera(*size))
    frame = render("march", march_scene)
    steps = int(frame.steps.sum())
    floor_s = floors.march_floor(frame.stats["de_evals"], n_march, steps, out["gl_flops"]["flops_per_s"])
    out["march"] = {"n": n_march, "de_evals": frame.stats["de_evals"], "floor_s": floor_s,
                    "render_s": frame.stats["render_s"], "fraction_of_floor": floor_s / frame.stats["render_s"]}
    mesh_scene = Scene(n_mesh, default_camera(*size))
    ceiling = floors.raster_ceiling(mesh_scene)
    raster = render("raster", mesh_scene)
    out["raster"] = {"n": n_mesh, **ceiling, "draw_s": raster.stats["render_parts"]["draw_shade_s"],
                     "fraction_of_floor": ceiling["seconds"] / raster.stats["render_s"]}
    out["trace"] = trace_floor.run(size)  # at n = 8 and 10, alternating with the Embree floor
    out["trace"]["embreex_loop"] = floors.embree_rays(mesh_scene)  # what a Python caller of embreex gets
    return out


def run(targets=TARGETS, size=(600, 600), repeats: int = 7, progress=None) -> dict:
    """Every target's pair, then the floors; returns the results record (JSON-ready through compare.io)."""
    from renderers import gl

    from ..io import machine, now, versions

    results = []
    for k, target in enumerate(targets, 1):
        if progress:
            progress(f"[{k}/{len(targets)}] {target.label} ...")
        results.append(run_pair(target, size, repeats))
        if progress:
            r = results[-1]
            progress(f"    ratio {r['ratio']:.2f}x (goal {r['goal']}x): {'met' if r['met'] else 'NOT met'}")
    if progress:
        progress("floors ...")
    return {"pairs": results, "floors": floors_of(size), "machine": machine(), "gl": gl.renderer_info(),
            "versions": versions(), "date": now(), "size": list(size), "repeats": repeats}


def table(record) -> list[dict]:
    """One row per target for :func:`compare.io.print_table`."""
    return [{"target": r["target"], "ours_ms": 1e3 * r["ours"]["median"], "peer_ms": 1e3 * r["peer"]["median"],
             "ratio": r["ratio"], "goal": r["goal"], "equal_error": r["equal_error_held"] if r["note"] else None,
             "met": "met" if r["met"] else "NOT met"} for r in record["pairs"]]


def floor_rows(record) -> list[dict]:
    f = record["floors"]
    return [{"technique": name, "n": f[name]["n"], "fraction_of_floor": f[name]["fraction_of_floor"],
             "floor_from": {"march": f"GLSL FMA peak {f['gl_flops']['flops_per_s'] / 1e9:.1f} GFLOP/s",
                            "raster": f"trivial pipeline {f['raster']['triangles_per_s'] / 1e6:.1f} M tri/s",
                            "trace": "Embree called natively on the same rays (floor/embree_floor.c)"}[name]}
            for name in ("march", "raster", "trace")]


