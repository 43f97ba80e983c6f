"""trace against Embree's floor: our kept renderer's frame and the floor's C loop, alternating on one scene
(:func:`measure`). Reported by ``python -m compare bench``, never asserted.
"""
from __future__ import annotations

import os

from scenes import default_camera

from ...stats import spread
from . import floors

# trace's target: its frame at least this fraction of the floor's speed.
GOAL = 0.7
LEVELS = (8, 10)


def measure(n: int, size=(600, 600), repeats: int = 7, threads: int | None = None) -> dict:
    """The two floors and ours at level ``n``: ms (median, min, max) of each, the fraction of each floor and
    the per-round values (the verdict is :func:`compare.bench.targets.bench.decide`'s).

    The floor (:class:`compare.bench.targets.floors.EmbreeFloor`) is Embree called natively on every camera
    ray, made where it is cast, with distance and primitive out (``floor_ms``, ``fraction_of_floor``). The
    same-rays floor is that loop on exactly the rays ours hands to Embree: the kernel's float32 directions,
    only those its tile and hull early-outs leave (``same_rays`` of them), in its tile order, asked of it once
    before the rounds (``same_rays_floor_ms``, ``fraction_of_same_rays_floor``: what ours pays beyond Embree on
    its own work). Ours is a kept trace renderer's frame (a held level: no setup) with everything the Frame
    carries, colour included. All run on the same threads, one frame of each per round after a warm-up frame
    each, so a slow moment of a shared machine lands on all three; a fraction is that floor's median over
    ours, with the spread of the per-round ratios.
    """
    import renderers

    threads = threads or os.cpu_count()
    camera = default_camera(*size)
    floor = floors.EmbreeFloor(n)
    rays = floor.rays_of(camera, threads)
    rounds = {"floor": [], "same_rays_floor": [], "render": [], "call": []}
    with renderers.open("trace", n, threads=threads) as kept:
        kept.render(camera)  # builds the level
        floor.frame(camera, threads)  # starts OpenMP's threads
        floor.cast(rays, threads)
        for _ in range(repeats):
            rounds["floor"].append(floor.frame(camera, threads)["seconds"])
            rounds["same_rays_floor"].append(floor.cast(rays, threads)["seconds"])
            frame = kept.render(camera)
            rounds["render"].append(frame.stats["render_s"])
            rounds["call"].append(frame.stats["call_s"])
    ms = {name: spread([1e3 * s for s in seconds]) for name, seconds in rounds.items()}
    fraction = ms["floor"]["median"] / ms["render"]["median"]
    per_round = [f / r for f, r in zip(rounds["floor"], rounds["render"])]
    same_per_round = [f / r for f, r in zip(rounds["same_rays_floor"], rounds["render"])]
    return {"n": n, "threads": threads, "size": list(size), "repeats": repeats,
            **{f"{name}_ms": value for name, value in ms.items()},
            "fraction_of_floor": fraction,
            "round_fractions": spread(per_round), "round_fraction_values": per_round,
            "fraction_of_same_rays_floor": ms["same_rays_floor"]["median"] / ms["render"]["median"],
            "round_same_rays_fractions": spread(same_per_round), "round_same_rays_fraction_values": same_per_round,
            "same_rays": len(rays["pixels"]),
            "goal": GOAL, "cast_route": frame.stats["cast_route"],
            "omp_wait_policy": floor.omp_wait_policy,
            "render_parts": frame.stats["render_parts"], "rays_cast": frame.stats["rays_cast"]}


def run(size=(600, 600), repeats: int = 7, levels=LEVELS) -> dict:
    """:func:`measure` at each level; the record's ``n`` and fractions of each floor are the first level's."""
    by_level = [measure(n, size, repeats) for n in levels]
    return {"n": by_level[0]["n"], "fraction_of_floor": by_level[0]["fraction_of_floor"],
            "fraction_of_same_rays_floor": by_level[0]["fraction_of_same_rays_floor"], "levels": by_level}
