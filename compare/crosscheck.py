"""Judge frames against the exact reference: the library behind ``python -m compare check``. :func:`judge` holds
one frame against a reference with :func:`compare.checks.check`; :func:`check_frames` judges several and
gathers the table rows, the JSON record and the pictures a caller writes; images over ``SAMPLE_ABOVE`` pixels
are judged against a sampled reference (:func:`sampled_reference`).
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from renderers import exact
from renderers.frame import Frame

from . import checks, maps, metrics
from .io import machine, now, versions
from .score import score

SAMPLE_ABOVE = 250_000  # pixels: above this the exact reference is sampled
DEFAULT_SAMPLE = 20_000
# What a check costs, for the estimate before it starts (measured on a 2-core EPYC: the peak memory of
# `check --frame` on 1024x1024 and 2048x2048 frames was 320 and 942 MB, an 8192x8192 one took 12.6 GB and 175 s;
# the exact reference cast 9-25 us a ray at n = 6-14). Judging a frame holds about this much a pixel; each frame
# to judge adds its own arrays.
JUDGE_BYTES_PER_PIXEL = 200
FRAME_BYTES_PER_PIXEL = 40
JUDGE_PIXEL_S = 2.6e-6
EXACT_RAY_S = 25e-6


def estimate(camera, sample: int = DEFAULT_SAMPLE, frames: int = 1) -> dict:
    """``{"bytes", "seconds", "traced"}``: the peak memory of judging ``frames`` frames of ``camera``'s size, the
    seconds the exact reference and the judging take, and the pixels the reference traces (all, or the sample and
    its 3x3 neighbours)."""
    pixels = camera.width * camera.height
    traced = pixels if pixels <= SAMPLE_ABOVE else min(9 * sample, pixels)
    return {"bytes": pixels * (JUDGE_BYTES_PER_PIXEL + FRAME_BYTES_PER_PIXEL * frames),
            "seconds": traced * EXACT_RAY_S + frames * pixels * JUDGE_PIXEL_S, "traced": traced}


def sampled_reference(scene, count: int):
    """Exact reference at ``count`` sampled pixels plus their 3x3 neighbourhoods.

    Returns ``(reference, centre, traced)``: the Frame and two (H, W) bool masks.

    The exact reference is traced at ``count`` uniformly drawn pixels *and their 3x3 neighbourhoods* (so the
    edge and interior tests of ``check`` see real reference pixels around each sample). Outside that union the
    test frame is overwritten with the reference's (untraced, UNRESOLVED) pixels, so nothing there counts as
    agreement or disagreement: every judged pixel was really traced. Mismatch percentages and their 95% Wilson
    interval are over the sampled centre pixels only (they are independent and uniform; the neighbours are
    not). Image metrics (SSIM/PSNR/FLIP) are left out (None) in that mode: they would mostly compare the
    filled-in pixels.
    """
    cam = scene.camera
    count = min(count, cam.width * cam.height)
    rows, cols = exact.sample_pixels(cam, count)
    centre = np.zeros((cam.height, cam.width), dtype=bool)
    centre[rows, cols] = True
    traced = ndimage.binary_dilation(centre, structure=np.ones((3, 3), dtype=bool))
    tr, tc = np.nonzero(traced)
    return exact.render(scene, tr, tc), centre, traced


def reference_for(scene, sample: int = DEFAULT_SAMPLE):
    """The exact reference of ``scene``: whole when it has at most SAMPLE_ABOVE pixels, else sampled.

    Returns ``(reference, sample)`` where ``sample`` is None or ``(centre, traced)``.
    """
    cam = scene.camera
    if cam.width * cam.height > SAMPLE_ABOVE:
        reference, centre, traced = sampled_reference(scene, sample)
        return reference, (centre, traced)
    return exact.render(scene), None


def masked(frame, reference, traced):
    """``frame`` with the reference's pixels wherever the reference was not traced."""

    keep = traced
    pick = lambda a, b: np.where(keep[(...,) + (None,) * (a.ndim - 2)], a, b).astype(a.dtype)
    return Frame(method=frame.method, color=pick(frame.color, reference.color),
                 depth=pick(frame.depth, reference.depth), normal=pick(frame.normal, reference.normal),
                 status=pick(frame.status, reference.status), steps=frame.steps, stats=frame.stats)



def judge(frame, reference, scene, sample=None, tolerances=None, subpixel_bits=None) -> dict:
    """:func:`compare.checks.check` plus, when ``sample`` = (centre, traced), the sampled figures."""
    judged = frame if sample is None else masked(frame, reference, sample[1])
    verdict = checks.check(judged, reference, scene, tolerances=tolerances, traced=None if sample is None else sample[1],
                           subpixel_bits=subpixel_bits)
    if "status" not in verdict["summary"]:
        return verdict
    summary = verdict["summary"]
    if sample is None:
        summary["image"] = metrics.image_similarity(frame.color, reference.color)
        summary["image"].pop("flip_map", None)
    else:
        centre, traced = sample
        status = score(frame, reference, judged=centre, traced=traced).figures["status"]
        summary["image"] = None
        summary["sample"] = {
            "pixels": status["pixels"], "traced_pixels": int(traced.sum()), "mismatches": status["count"],
            "percent": status["percent"], "wilson95_percent": status["wilson95_percent"],
            "unexplained_at_samples": int((verdict["maps"]["status_unexplained"] & centre).sum()),
        }
    return verdict


def verdict_row(method, verdict, frame) -> dict:
    """One table row of a verdict; its counts add up.

    ``mismatch_px = explained + unexplained`` (over every judged pixel: all of
    them, or the traced ones of a sampled reference); ``judged_px`` (both hit)
    ``= same_px + edge_px + bad_depth_px``. With a sampled reference the
    mismatch percentage and its interval are over ``sampled_px`` centres.
    """
    s = verdict["summary"]
    row = {"method": method, "vs": s.get("vs")}
    status, depth = s.get("status"), s.get("depth_judged")
    if status is None:  # the frame could not be compared at all
        return row | {"verdict": "FAIL"}
    normal, image, sample = s.get("normal_judged") or {}, s.get("image") or {}, s.get("sample")
    if sample:
        row.update({"traced_px": sample["traced_pixels"], "sampled_px": sample["pixels"],
                    "sample_mismatch_%": sample["percent"], "ci95_lo_%": sample["wilson95_percent"][0],
                    "ci95_hi_%": sample["wilson95_percent"][1]})
    else:
        row.update({"mismatch_%": status["percent"]})
    row.update({
        "mismatch_px": status["count"], "explained": status["explained_subpixel"], "unexplained": status["unexplained"],
        "judged_px": depth["count"], "same_px": depth["same_surface"], "edge_px": depth["subpixel_edge"],
        "bad_depth_px": depth["unexplained"], "depth_rel_max": depth["rel_max"], "depth_limit": depth["limit_rel"],
        "normal_deg_max": normal.get("deg_max"),
        "ssim": image.get("ssim"), "psnr": image.get("psnr"), "flip": image.get("flip_mean"),
        "time_s": frame.stats.get("total_s"),
        "verdict": "PASS" if verdict["passed"] else "FAIL",
    })
    return row


def check_frames(frames: dict, reference, scene, sample=None, settings=None, tolerances=None,
                 subpixel_bits=None) -> dict:
    """Judge every frame in ``frames`` against ``reference``.

    Returns ``{"passed", "failed", "verdicts", "rows", "record", "pictures"}``:
    ``record`` is the JSON-ready account (``check.json``), ``pictures`` the
    ``{"<method>_<map>": (H, W, 3) uint8}`` to write.
    """
    verdicts, rows, pictures = {}, [], {}
    for method, frame in frames.items():
        verdict = judge(frame, reference, scene, sample, tolerances, subpixel_bits)
        verdicts[method] = verdict
        rows.append(verdict_row(method, verdict, frame))
        if "status_unexplained" not in verdict["maps"]:
            continue  # nothing to draw: the frame could not be compared
        shown = frame if sample is None else masked(frame, reference, sample[1])
        for name, rgb in maps.diff_maps(shown, reference).items():
            pictures[f"{method}_{name}"] = rgb
        pictures[f"{method}_status_unexplained"] = maps.unexplained_map(
            shown, reference, verdict["maps"]["status_unexplained"], None if sample is None else sample[1])
    failed = [m for m, v in verdicts.items() if not v["passed"]]
    cam = scene.camera
    record = {
        "passed": not failed,
        "failed": failed,
        "reference": {"method": reference.method, "sampled": sample is not None,
                      "sample_pixels": int(sample[0].sum()) if sample else None,
                      "traced_pixels": int(sample[1].sum()) if sample else None},
        "settings": {"n": scene.n, "size": [cam.width, cam.height], "eye": list(cam.eye),
                     "target": list(cam.target), "fov": cam.fov, **(settings or {})},
        "methods": {m: {"passed": v["passed"], "failures": v["failures"], "summary": v["summary"],
                        "stats": {k: x for k, x in frames[m].stats.items() if k != "settings"},
                        "row": r}
                    for (m, v), r in zip(verdicts.items(), rows)},
        "versions": versions(),
        "machine": machine(),
        "date": now(),
    }
    return {"passed": not failed, "failed": failed, "verdicts": verdicts, "rows": rows,
            "record": record, "pictures": pictures}


def worst_pixels(verdict, scene) -> list[dict]:
    """The worst pixel of each kind of failure in ``verdict`` (from :func:`compare.checks.check`).

    One dict per kind, ``{"kind", "pixel": [row, col], "figure", "text"}``:
    an unexplained status mismatch farthest from any silhouette (``figure``:
    that distance in pixels, inf beyond ``EDGE_SEARCH_PX``), the depth off by
    most (relative), the normal off by most (degrees). Failures with no map
    (a frame that could not be compared) give ``pixel`` None.
    """
    from . import coverage

    maps, worst = verdict["maps"], []
    status = maps.get("status_unexplained")
    if status is not None and status.any():
        rows, cols = np.nonzero(status)
        far = coverage.silhouette_distance(scene, rows, cols, EDGE_SEARCH_PX)
        at = int(np.argmax(far))
        where = (f"no silhouette within {EDGE_SEARCH_PX:g} px" if not np.isfinite(far[at])
                 else f"the nearest silhouette {far[at]:.3g} px away")
        rule = verdict["summary"]["tolerance"]
        unit = "px" if rule["edge_on"] == "image plane" else "pixel angles"
        worst.append({"kind": "status", "pixel": [int(rows[at]), int(cols[at])], "figure": float(far[at]),
                      "text": f"status differs with {where} (the method places edges within "
                              f"{rule['edge_px']:.2g} {unit})"})
    for kind, key, figure, text in (("depth", "depth_unexplained", "depth_rel", "depth off by {:.3g} relative"),
                                    ("normal", "normal_unexplained", "normal_deg", "normal off by {:.3g} deg")):
        bad = maps.get(key)
        if bad is None or not bad.any():
            continue
        values = np.where(bad, np.nan_to_num(maps[figure], nan=np.inf), -np.inf)
        at = np.unravel_index(int(np.argmax(values)), bad.shape)
        worst.append({"kind": kind, "pixel": [int(at[0]), int(at[1])], "figure": float(values[at]),
                      "text": text.format(float(values[at]))})
    if not verdict["passed"] and not worst:
        worst = [{"kind": "frame", "pixel": None, "figure": None, "text": line} for line in verdict["failures"]]
    return worst


# How far from a pixel a failure report looks for the nearest silhouette.
EDGE_SEARCH_PX = 2.0


def load_frame(path) -> Frame:
    """Your renderer's ``.npz`` (``depth``, ``status``, optional ``normal``, ``color``) as a Frame.

    ValueError naming what is wrong when it is not a regular file, not an npz
    of plain arrays within the size cap, misses a key, has a wrong shape or
    dtype, or holds a hit without a finite, non-negative depth
    (:func:`compare.npz.read_frame`, which also returns the scene it carries).
    """
    from .npz import read_frame

    return read_frame(path)[0]
