"""March's arithmetic floor with the SIMD lanes' divergence counted.

The plain floor (:func:`compare.bench.targets.floors.march_floor`) prices the DE evaluations the rays need.
llvmpipe does more: it runs a compute shader's invocations 8 to a 256-bit vector, and a vector's loop runs
until its slowest lane is done, the finished lanes masked but still computing. In the first stage of
``renderers/glsl/march.frag`` a vector is one block of the image (``renderers.march.bare.lane_block``: 8x4
pixels with packets of 4), so the lanes' work is, over the blocks, the block's most steps times its pixels.
:func:`divergent_floor` prices that, beside the plain floor and the parts of the frame's span it can see.
"""
from __future__ import annotations

import numpy as np

from renderers.frame import HIT
from renderers.march.bare import lane_block, stage_caps

from .floors import FLOPS_PER_FOLD, FLOPS_PER_STEP, FLOPS_PER_TETRA, march_floor


def block_max(values: np.ndarray, block: tuple[int, int]) -> np.ndarray:
    """The most of ``values`` (H, W) in each ``block`` (across, down) of pixels tiling it from the top left.

    Blocks at the right and bottom edges that the image cuts short hold only its pixels (the pad is 0: an
    idle lane). Returns (ceil(H / down), ceil(W / across)).
    """
    across, down = block
    h, w = values.shape
    padded = np.zeros((-(-h // down) * down, -(-w // across) * across), dtype=values.dtype)
    padded[:h, :w] = values
    return padded.reshape(padded.shape[0] // down, down, padded.shape[1] // across, across).max(axis=(1, 3))


def lane_work(steps: np.ndarray, hits: np.ndarray, block: tuple[int, int], first: int = 0) -> dict:
    """The lane-steps and lane-normals a march of ``steps`` costs in vectors of ``block``.

    Every lane of a block (a cut-short block's too: its vector is as wide) steps as often as the block's
    most; the normal evaluation runs in every lane of a block with a hit. With a first stage of ``first``
    steps (0: one stage), the first stage's blocks step at most ``first`` times, and the rays it leaves
    marching go on listed densely, a vector of as many lanes taking them in the blocks' order (as the
    invocations append them, near enough) for the rest of their steps.
    """
    lanes = block[0] * block[1]
    steps = steps.astype(np.int64)
    first = first or int(steps.max(initial=0))
    ended = hits & (steps <= first)
    lane_steps = int(block_max(np.minimum(steps, first), block).sum()) * lanes
    lane_normals = int(block_max(ended.astype(np.int64), block).sum()) * lanes
    listed = _block_order(steps, block) > first
    if listed.any():
        rest = _block_order(steps, block)[listed] - first
        rest_hits = _block_order(hits, block)[listed]
        vectors = -(-rest.size // lanes)
        padded = np.zeros((2, vectors * lanes), dtype=np.int64)
        padded[0, :rest.size], padded[1, :rest.size] = rest, rest_hits
        lane_steps += int(padded[0].reshape(vectors, lanes).max(axis=1).sum()) * lanes
        lane_normals += int(padded[1].reshape(vectors, lanes).max(axis=1).sum()) * lanes
    useful = int(steps.sum())
    return {"lane_steps": lane_steps, "lane_normals": lane_normals, "useful_steps": useful,
            "lane_efficiency": useful / lane_steps if lane_steps else 1.0, "lanes": lanes,
            "blocks": int(block_max(steps, block).size), "listed_rays": int(listed.sum())}


def _block_order(values: np.ndarray, block: tuple[int, int]) -> np.ndarray:
    """``values`` (H, W) flattened block by block (row-major blocks, row-major inside each), the pad dropped."""
    across, down = block
    h, w = values.shape
    rows, cols = np.divmod(np.arange(h * w), w)
    key = ((rows // down) * -(-w // across) + cols // across) * (across * down) + (rows % down) * across + cols % across
    return values.reshape(-1)[np.argsort(key, kind="stable")]


def divergent_floor(frame, n: int, peak_flops: float) -> dict:
    """March's floor with the lanes' divergence counted, and how the frame's span compares.

    Parameters
    ----------
    frame : renderers.frame.Frame
        A bare ``march`` frame (its ``steps``, ``status`` and ``stats``).
    n : int
        Its level (each DE evaluation folds ``n`` times).
    peak_flops : float
        The GL's float32 peak (:func:`compare.bench.targets.floors.gl_flops`).

    Returns
    -------
    dict
        ``floor_s``: the DE evaluations the rays need at the peak; ``divergent_floor_s``: the evaluations
        the lanes run (:func:`lane_work`) at the peak; ``lane_efficiency``: useful steps / lane-steps;
        ``fraction_of_floor`` and ``fraction_of_divergent_floor``: each floor over ``render_s``;
        ``march_s``, ``readback_s``, ``convert_s``: the span's parts; ``beyond_lanes_s``: the march part
        less the divergent floor (set-up, bounds, stores, lists, dispatch); ``stages``: the march's stages;
        ``listed_rays``: the rays the first stage left to the dense list (:func:`lane_work`).
    """
    stats = frame.stats
    de_flops = n * FLOPS_PER_FOLD + FLOPS_PER_TETRA
    steps = np.asarray(frame.steps)
    settings = stats["settings"]
    first = stage_caps(n, settings)[0] if stats["stages"] > 1 else 0
    work = lane_work(steps, np.asarray(frame.status) == HIT, lane_block(settings["packet"]), first)
    floor_s = march_floor(stats["de_evals"], n, int(steps.sum()), peak_flops)
    # Whole flops as march_floor counts them (python ints), so equal work gives the equal float.
    divergent_s = ((work["lane_steps"] + work["lane_normals"]) * de_flops + work["lane_steps"] * FLOPS_PER_STEP) / peak_flops
    parts = stats["render_parts"]
    march_s = parts.get("march_shade_s", 0.0)
    return {"floor_s": floor_s, "divergent_floor_s": divergent_s, "lane_efficiency": work["lane_efficiency"],
            "fraction_of_floor": floor_s / stats["render_s"],
            "fraction_of_divergent_floor": divergent_s / stats["render_s"],
            "render_s": stats["render_s"], "march_s": march_s, "readback_s": parts.get("readback_s", 0.0),
            "convert_s": parts.get("convert_s", 0.0), "beyond_lanes_s": march_s - divergent_s,
            "setup_s": stats["setup_s"], "stages": stats["stages"], **work}
