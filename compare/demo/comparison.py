"""What one render request computes: the method's frame against the exact reference (:class:`Comparison`), as PNGs
and figures. It runs on the render worker's thread (it draws with GL), through the renderers the demo keeps
(:mod:`compare.demo.kept`): moving the camera over a level it holds builds nothing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from ..crosscheck import reference_for
from ..io import jsonable
from ..score import score
from . import images
from .cache import LRUCache
from .kept import KeptRenderers
from .params import ViewRequest

STAT_KEYS = ("setup_s", "render_s", "readback_s", "total_s", "call_s", "setup_ran", "triangles", "rays", "de_evals")


@dataclass
class RenderResult:
    """A finished render: the JSON record the API answers and its PNG images by name."""

    record: dict
    images: dict

    @property
    def size(self) -> int:
        """Bytes held, for the cache's byte bound."""
        return sum(len(png) for png in self.images.values())


def error_figures(frame, reference, sample=None) -> dict:
    """Status mismatch and depth error of ``frame`` against the exact ``reference``.

    Parameters
    ----------
    frame, reference : Frame
    sample : (centre, traced) of (H, W) bool, optional
        A sampled reference (``compare.crosscheck.reference_for``): counts are
        over the sampled centre pixels only, and untraced pixels take the
        reference's status so that they neither agree nor disagree.

    Returns
    -------
    dict
        ``judged_px``, ``status_mismatch_px`` and ``_percent``,
        ``off_edge_px`` (mismatches no one-pixel silhouette shift explains),
        ``unresolved_px``, ``depth_compared_px`` (both hit), ``depth_abs_max``,
        ``depth_rel_max`` and ``depth_rel_mean``, and ``depth_interior_px`` and
        ``depth_interior_rel_max`` over those pixels away from the reference's
        silhouettes and creases (nan when nothing was compared).
    """
    centre, traced = (None, None) if sample is None else sample
    figures = score(frame, reference, judged=centre, traced=traced).figures
    status, depth, interior = figures["status"], figures["depth"], figures["depth_interior"]
    return {
        "judged_px": figures["pixels"],
        "status_mismatch_px": status["count"],
        "status_mismatch_percent": status["percent"],
        "off_edge_px": status["off_edge"],
        "unresolved_px": status["frame_unresolved"],
        "depth_compared_px": depth["count"],
        "depth_abs_max": depth["abs_max"],
        "depth_rel_max": depth["rel_max"],
        "depth_rel_mean": depth["rel_mean"],
        "depth_interior_px": interior["count"],
        "depth_interior_rel_max": interior["rel_max"],
    }


class Comparison:
    """Render requests and compare them with the exact reference, keeping recent results.

    The exact reference depends on the scene alone, so it is computed once per view and shared by the three
    methods; above ``compare.crosscheck.SAMPLE_ABOVE`` pixels it is traced at sampled pixels only
    (``reference_for``), and the figures then count those pixels only.


    Parameters
    ----------
    results : LRUCache
        Where finished :class:`RenderResult` go, keyed by ``request.key()``.
        The render stores its result itself, so a client that gave up
        waiting still leaves it for the next identical request.
    references : LRUCache
        Exact reference frames by ``request.scene_key()``.
    kept : KeptRenderers, optional
        The renderers kept per (method, n, effects, settings) that draw each
        request (a new one, bounded as :mod:`compare.demo.kept` says, by default).
    """

    def __init__(self, results: LRUCache, references: LRUCache, kept: KeptRenderers | None = None):
        self.results = results
        self.references = references
        self.kept = kept if kept is not None else KeptRenderers()

    def reference(self, request: ViewRequest, scene):
        """``(reference, sample, seconds)`` for the request's scene, computed once per view."""
        cached = self.references.get(request.scene_key())
        if cached is not None:
            return (*cached, 0.0)
        start = time.perf_counter()
        reference, sample = reference_for(scene)
        seconds = time.perf_counter() - start
        self.references.put(request.scene_key(), (reference, sample))
        return reference, sample, seconds

    def render(self, request: ViewRequest) -> RenderResult:
        """Render ``request``, compare it, encode its images and cache the result."""
        start = time.perf_counter()
        scene = request.scene()
        frame = self.kept.render(request.method, scene, request.settings())
        reference, sample, reference_s = self.reference(request, scene)
        compare_start = time.perf_counter()
        figures = error_figures(frame, reference, sample)
        pictures = {"color": frame.color,
                    "diff": images.status_difference(frame, reference, None if sample is None else sample[1])}
        if frame.steps is not None:
            pictures["steps"] = images.steps_heatmap(frame.steps, request.settings()["max_steps"])
        encoded = {name: images.png_bytes(rgb) for name, rgb in pictures.items()}
        key = request.key()
        record = jsonable({
            "method": request.method,
            "key": key,
            "scene": {"n": request.n, "size": [request.width, request.height], "eye": list(request.eye),
                      "target": list(request.target), "fov": request.fov},
            "settings": request.settings(),
            "stats": {name: frame.stats.get(name) for name in STAT_KEYS},
            "errors": {"reference": "exact" if sample is None else "exact, sampled", **figures},
            "steps_max": int(frame.steps.max()) if frame.steps is not None else None,
            "timing": {"reference_s": reference_s, "compare_s": time.perf_counter() - compare_start,
                       "wall_s": time.perf_counter() - start},
            "images": {name: f"/img/{key}/{name}.png" for name in encoded},
        })
        result = RenderResult(record=record, images=encoded)
        self.results.put(key, result, size=result.size)
        return result
