"""What the render process runs (``worker.RenderProcess``): module-level functions of picklable requests, each
returning a :class:`~compare.demo.comparison.RenderResult` (its JSON record and PNGs) for the server to cache.
What they keep between jobs (the exact reference frames of recent views, and the renderers kept per method, level,
effects and settings: :mod:`compare.demo.kept`) lives in this process only.
"""
from __future__ import annotations

import functools
import time

from renderers.gl import GLUnavailable
from scenes import Scene

from .. import crosscheck
from ..io import jsonable
from . import images
from .cache import LRUCache
from .comparison import Comparison, RenderResult
from .live import PostedFrame, rays_of_counters
from .params import LitRequest

LIT_STAT_KEYS = ("setup_s", "render_s", "total_s", "call_s", "setup_ran", "rays", "rays_by_kind", "hits", "triangles",
                 "de_evals")


@functools.lru_cache(maxsize=1)
def _comparison() -> Comparison:
    # Its own result cache holds one entry; the server keeps the results it answers with.
    return Comparison(LRUCache(1), LRUCache(4))


def render_view(request) -> RenderResult:
    """``/api/render``: the method's frame of the bare view against the exact reference."""
    return _comparison().render(request)


def render_lit(request: LitRequest) -> RenderResult:
    """``/api/lit``: the method's frame of the lit view, with what it left out and why."""
    start = time.perf_counter()
    frame = _comparison().kept.render(request.view.method, request.scene(), request.settings())
    drawn, left_out = request.drawn()
    key = request.key()
    view = request.view
    record = jsonable({
        "method": view.method, "key": key,
        "scene": {"n": view.n, "size": [view.width, view.height], "eye": list(view.eye),
                  "target": list(view.target), "fov": view.fov},
        "effects": request.effects.describe(), "drawn": drawn.describe(), "left_out": left_out,
        "support": request.support(), "settings": request.settings(),
        "stats": {name: frame.stats.get(name) for name in LIT_STAT_KEYS},
        "timing": {"wall_s": time.perf_counter() - start},
        "images": {"color": f"/img/{key}/color.png"},
    })
    return RenderResult(record=record, images={"color": images.png_bytes(frame.color)})


@functools.lru_cache(maxsize=4)
def _reference(scene):
    return crosscheck.reference_for(scene)


def judge_frame(posted: PostedFrame) -> RenderResult:
    """``POST /api/check``: ``check --frame``'s verdict on the browser's frame, and its ray budget.

    The frame is held to the tolerances it names (march's for the live
    marcher's frame, raster's for the live raster's) against the
    exact reference of the scene its camera and n describe. With the lit
    view's counters, the budget is counted from them, and the server's own
    march of the same lit view counts its rays beside it.
    """
    start = time.perf_counter()
    scene = posted.scene()
    reference, sample = _reference(scene)
    # a raster frame is held to the sub-pixel grid of the browser's GL that drew it (SwiftShader: 4 bits); the
    # door takes subpixel_bits with raster tolerances alone
    result = crosscheck.check_frames({"browser": posted.frame}, reference, scene, sample, posted.settings,
                                     tolerances=posted.tolerances, subpixel_bits=posted.subpixel_bits)
    verdict, row = result["verdicts"]["browser"], result["rows"][0]
    pictures = {name.removeprefix("browser_"): rgb for name, rgb in result["pictures"].items()}
    encoded = {name: images.png_bytes(rgb) for name, rgb in pictures.items()}
    cam = posted.camera
    budget = None
    if posted.counters is not None:
        budget = {"effects": posted.effects.describe(),
                  "frame": rays_of_counters(cam.width, cam.height, posted.counters)}
        try:
            lit = _comparison().kept.render("march", Scene(n=posted.n, camera=cam, effects=posted.effects),
                                            {**posted.settings, "ao_method": posted.ao_method})
            budget["server_march"] = lit.stats["rays_by_kind"]
        except (ValueError, GLUnavailable) as error:  # e.g. past llvmpipe's loop budget, which the browser has not
            budget["server_march"] = None
            budget["server_march_refused"] = str(error).splitlines()[0]
    key = posted.key()
    record = jsonable({
        "key": key, "passed": verdict["passed"], "verdict": row["verdict"], "failures": verdict["failures"],
        "row": row, "tolerances": posted.tolerances, "reference": result["record"]["reference"],
        "scene": {"n": posted.n, "size": [cam.width, cam.height], "eye": list(cam.eye), "target": list(cam.target),
                  "fov": cam.fov}, "settings": posted.settings, "budget": budget,
        "timing": {"wall_s": time.perf_counter() - start},
        "images": {name: f"/img/{key}/{name}.png" for name in encoded},
    })
    return RenderResult(record=record, images=encoded)
