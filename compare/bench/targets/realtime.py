"""Seed 001's bar, "render this for a game 60 times every second", as targets of ``python -m compare bench``:
each of ours kept for level 8 draws an orbit at 600x600 with its colour (:class:`RealtimeTarget`,
:func:`run_realtime`), and every speed technique of ours is switched off in a twin renderer drawing the same
cameras alternately (:class:`Ablation`, :func:`run_ablation`): its gain in fps and span, and whether the frames
are the same. Reported, never asserted.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import renderers

from ...stats import spread
from .. import rules
from ..path.camera_path import orbit

FPS_GOAL, LEVEL, FRAMES = rules.REALTIME["fps"], rules.REALTIME["level"], rules.REALTIME["orbit_frames"]
# The Frame's arrays an ablation holds equal: what a user sees and what check judges.
FRAME_ARRAYS = ("color", "depth", "normal", "status")


@dataclass(frozen=True)
class RealtimeTarget:
    """``method`` kept for level n along an orbit: frames per second with colour (1 / the whole call) >= ``fps``."""

    method: str
    n: int = LEVEL
    fps: float = FPS_GOAL

    @property
    def label(self) -> str:
        return f"{self.method}: kept frames per second with colour at n = {self.n}"


@dataclass(frozen=True)
class Ablation:
    """One speed technique of ``method``: on with ``on`` (the defaults where it is kept), off with ``off`` (settings
    of the kept renderer). A technique built and not kept has its settings in ``on`` and none in ``off``."""

    method: str
    technique: str
    off: dict = field(default_factory=dict)
    n: int = LEVEL
    on: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        def words(settings):
            return ", ".join(f"{k}={v}" for k, v in settings.items()) or "the defaults"
        return f"{self.method} at n = {self.n}: {self.technique} (on: {words(self.on)}; off: {words(self.off)})"


REALTIME_TARGETS = tuple(RealtimeTarget(m) for m in renderers.OURS)
ABLATIONS = (
    Ablation("march", "4-ray packets", {"packet": 1}),
    Ablation("march", "a first stage, then the rays left marched densely", {"first_stage": 0}),
    Ablation("march", "over-relaxed steps", {"relax": 1.0}),
    Ablation("march", "rays start at the level-0 tetrahedron", {"bound": "sphere"}),
    Ablation("trace", "the hull's image row by row (against a test per ray)", {"early_outs": "rays"}),
    Ablation("trace", "rays outside the hull not cast", {"early_outs": "none"}),
    Ablation("trace", "the compiled kernel", {"cast": "embreex"}),
    Ablation("raster", "faces that cannot make a fragment left out on the host", {"host_culling": False}),
    Ablation("raster", "faces within 1/64 px of no pixel centre left out (where tetrahedra are under a pixel)",
             {"small_faces": False}, 10),
    Ablation("raster", "hidden subtrees left out by an occlusion test in waves (built, not kept)", {}, 8,
             {"occlusion": True}),
)


def run_realtime(target: RealtimeTarget, size, repeats: int, frames: int = FRAMES) -> dict:
    """``target.method`` kept for its level, an orbit of ``frames`` cameras after one warm-up frame (the setup).

    Each later frame's rate is 1 / its whole call (``call_s``, the colour image made inside it); the target is
    decided on those rates (:func:`compare.bench.targets.bench.decide`); ``sustained_fps`` is the frames over the
    sum of their calls, the camera path's figure. ``repeats`` is unused: the orbit's frames are the repeats.
    """
    del repeats
    cameras = orbit(frames, *size)
    with renderers.open(target.method, target.n) as kept:
        kept.render(cameras[0])  # the setup, not timed
        stats = [kept.render(camera).stats for camera in cameras]
    calls = [s["call_s"] for s in stats]
    spans = [s["render_s"] for s in stats]
    return {"target": target.label, "method": target.method, "n": target.n, "goal": target.fps,
            "fps_values": [1.0 / c for c in calls], "sustained_fps": len(calls) / float(np.sum(calls)),
            "span_fps": len(spans) / float(np.sum(spans)), "call": spread(calls), "span": spread(spans),
            "later_setups": int(sum(bool(s["setup_ran"]) for s in stats)), "frames": frames, "size": list(size)}


def same_frame(a, b) -> bool:
    """Whether two Frames hold the same :data:`FRAME_ARRAYS`, bit for bit."""
    return all(np.array_equal(getattr(a, name), getattr(b, name)) for name in FRAME_ARRAYS)


def run_ablation(ablation: Ablation, size, repeats: int, frames: int = FRAMES) -> dict:
    """The technique on (``ablation.on``) and off (``ablation.off``), two kept renderers drawing each orbit camera in
    turn.

    Per camera: both frames' whole calls and spans, their ratio (off / on: the technique's speed-up), and whether
    the frames are the same (:func:`same_frame`); where they differ, the share of pixels whose status differs.
    ``repeats`` is unused: the orbit's frames are the repeats.
    """
    del repeats
    cameras = orbit(frames, *size)
    times = {"on": {"call": [], "span": []}, "off": {"call": [], "span": []}}
    same, status_differs = [], []
    with renderers.open(ablation.method, ablation.n, **ablation.on) as on, \
            renderers.open(ablation.method, ablation.n, **ablation.off) as off:
        on.render(cameras[0])  # each builds its level
        off.render(cameras[0])
        for camera in cameras:
            frame = {"on": on.render(camera), "off": off.render(camera)}
            for side, f in frame.items():
                times[side]["call"].append(f.stats["call_s"])
                times[side]["span"].append(f.stats["render_s"])
            same.append(same_frame(frame["on"], frame["off"]))
            status_differs.append(float(np.mean(frame["on"].status != frame["off"].status)))
    ratios = (np.asarray(times["off"]["call"]) / np.asarray(times["on"]["call"])).tolist()
    fps = {side: len(t["call"]) / float(np.sum(t["call"])) for side, t in times.items()}
    return {"target": ablation.label, "method": ablation.method, "technique": ablation.technique,
            "on_settings": dict(ablation.on), "off_settings": dict(ablation.off), "n": ablation.n, "goal": None, "paired_ratios": ratios,
            "fps_on": fps["on"], "fps_off": fps["off"],
            "span_on": spread(times["on"]["span"]), "span_off": spread(times["off"]["span"]),
            "same_frames": int(sum(same)), "frames": frames, "status_differs_max": max(status_differs),
            "size": list(size)}
