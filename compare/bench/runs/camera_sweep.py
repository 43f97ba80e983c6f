"""Every method checked on random cameras: the sweep behind ``python -m compare check --cameras K --seed S``.
Cameras come from :mod:`compare.cameras` (:func:`draw`); each camera's exact reference is rendered once and each
method's frame judged by ``compare.checks.check`` (:func:`check_camera`).
"""
from __future__ import annotations

import time

import numpy as np

from renderers import OURS, check_feasible, render
from scenes.status import HIT

from ... import cameras, crosscheck
from ...io import machine, now, versions


def draw(count: int, seed: int, levels=cameras.LEVELS, side=cameras.SIDE, size=None):
    """``count`` scenes from the distribution, and how many degenerate draws were replaced.

    numpy's generator seeded with ``seed`` feeds the distribution's uniform numbers; a degenerate draw (the view
    along the up axis) is drawn again and counted."""
    rng = np.random.default_rng(seed)
    scenes, redrawn = [], 0
    while len(scenes) < count:
        scene = cameras.scene_from_draws(rng.random(cameras.DRAWS), levels=levels, side=side, size=size)
        if scene is None:
            redrawn += 1
        else:
            scenes.append(scene)
    return scenes, redrawn


def describe_scene(scene) -> dict:
    cam = scene.camera
    return {"n": scene.n, "size": [cam.width, cam.height], "eye": list(cam.eye), "target": list(cam.target),
            "fov": cam.fov}


def check_camera(scene, methods=OURS, settings=None, sample=crosscheck.DEFAULT_SAMPLE) -> dict:
    """One camera: ``{"scene", "judged", "methods": {m: {"passed", "failures", "worst"} or {"not_run"}}}``.

    Each method is judged at its defaults (or ``settings[method]``). A method that cannot run the camera here (a
    mesh past this machine's memory) is recorded as not run, never as a pass; a camera whose exact reference sees
    nothing is not judged (the check would fail it: nothing to compare) and :func:`rates` leaves it out."""
    from renderers.gl import GLUnavailable
    from renderers.meshes import MeshTooLarge

    settings = settings or {}
    reference, sampled = crosscheck.reference_for(scene, sample)
    judged = bool((reference.status == HIT).any())
    results = {}
    for method in methods:
        try:
            check_feasible(method, scene, **settings.get(method, {}))
        except (MeshTooLarge, GLUnavailable, ValueError) as error:
            results[method] = {"not_run": str(error)}
            continue
        frame = render(method, scene, **settings.get(method, {}))
        verdict = crosscheck.judge(frame, reference, scene, sampled)
        results[method] = {"passed": verdict["passed"], "failures": verdict["failures"],
                           "worst": crosscheck.worst_pixels(verdict, scene) if not verdict["passed"] else []}
    return {"scene": describe_scene(scene), "judged": judged, "methods": results}


def rates(records, methods=OURS) -> dict:
    """Pass counts per method, overall and per n, over the judged cameras where the method ran."""
    out = {}
    for method in methods:
        ran = [r for r in records if r["judged"] and "passed" in r["methods"].get(method, {})]
        by_n = {}
        for r in ran:
            n = by_n.setdefault(r["scene"]["n"], [0, 0])
            n[0] += r["methods"][method]["passed"]
            n[1] += 1
        out[method] = {"passed": sum(r["methods"][method]["passed"] for r in ran), "cameras": len(ran),
                       "by_n": {n: {"passed": p, "cameras": c} for n, (p, c) in sorted(by_n.items())}}
    return out


def sweep(count: int, seed: int, methods=OURS, settings=None, n=None, size=None, sample=crosscheck.DEFAULT_SAMPLE,
          progress=None) -> dict:
    """Check ``methods`` on ``count`` random cameras drawn with ``seed``; ``n`` and ``size`` fix those instead.

    ``progress(number, record, seconds)`` is called after each camera (numbered
    from 1, as in the record). Returns the JSON-ready record: the distribution,
    every camera's results, the rates.
    """
    levels = cameras.LEVELS if n is None else (n, n)
    scenes, redrawn = draw(count, seed, levels=levels, size=size)
    records = []
    for number, scene in enumerate(scenes, start=1):
        start = time.perf_counter()
        records.append({"camera": number, **check_camera(scene, methods, settings, sample)})
        if progress:
            progress(number, records[-1], time.perf_counter() - start)
    return {"seed": seed, "count": count, "redrawn_degenerate": redrawn,
            "distribution": cameras.describe(levels=levels) + ("" if size is None else f"; size fixed at {size[0]}x{size[1]}"),
            "settings": settings or {}, "cameras": records, "rates": rates(records, methods),
            "passed": all(r["methods"][m].get("passed", True) for r in records if r["judged"] for m in methods),
            "versions": versions(), "machine": machine(), "date": now()}
