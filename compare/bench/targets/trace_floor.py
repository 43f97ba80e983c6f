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
    """Floor and ours at level ``n``: ms (median, min, max) of each, the fraction of the floor and its
    per-round values (the verdict is :func:`compare.bench.targets.bench.decide`'s).

    The floor (:class:`compare.bench.targets.floors.EmbreeFloor`) is Embree called natively on the same camera
    rays, made where they are cast, with distance and primitive out; ours is a kept trace renderer's frame (a
    held level: no setup) with everything the Frame carries, colour included. Both run on the same threads, a
    frame of each per round after one warm-up frame each, so a slow moment of a shared machine lands on both;
    the fraction of the floor is the floor's median over ours, with the spread of the per-round ratios.
    """
    import renderers

    threads = threads or os.cpu_count()
    camera = default_camera(*size)
    floor = floors.EmbreeFloor(n)
    rounds = {"floor": [], "render": [], "call": []}
    with renderers.open("trace", n, threads=threads) as kept:
        kept.render(camera)  # builds the level
        floor.frame(camera, threads)  # starts OpenMP's threads
        for _ in range(repeats):
            rounds["floor"].append(floor.frame(camera, threads)["seconds"])
            frame = kept.render(camera)
            rounds["render"].append(frame.stats["render_s"])
            rounds["call"].append(frame.stats["call_s"])
    ms = {name: spread([1e3 * s for s in seconds]) for name, seconds in rounds.items()}
    fraction = ms["floor"]["median"] / ms["render"]["median"]
    per_round = [f / r for f, r in zip(rounds["floor"], rounds["render"])]
    return {"n": n, "threads": threads, "size": list(size), "repeats": repeats,
            **{f"{name}_ms": value for name, value in ms.items()},
            "fraction_of_floor": fraction,
            "round_fractions": spread(per_round), "round_fraction_values": per_round,
            "goal": GOAL, "cast_route": frame.stats["cast_route"],
            "omp_wait_policy": floor.omp_wait_policy,
            "render_parts": frame.stats["render_parts"], "rays_cast": frame.stats["rays_cast"]}


def run(size=(600, 600), repeats: int = 7, levels=LEVELS) -> dict:
    """:func:`measure` at each level; the record's ``n`` and ``fraction_of_floor`` are the first level's."""
    by_level = [measure(n, size, repeats) for n in levels]
    return {"n": by_level[0]["n"], "fraction_of_floor": by_level[0]["fraction_of_floor"], "levels": by_level}
