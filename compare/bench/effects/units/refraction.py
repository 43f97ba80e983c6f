"""Refraction: the image against the reference's refracted rays, rays and time by depth, and the claim that
refraction is done recursively."""
from __future__ import annotations

from .... import effects as judge
from .... import tolerances as tol
from ...claims.protocol import DOES_NOT_HOLD, HOLDS, IN_PART, Measured
from ..unit import Effect, Row, by_depth, cell, claim, exact_methods, image_error_text

NAME = "refraction"
ROWS = (Row("refraction:2", "refraction:2@1.5"),)
DEPTHS = tuple(range(7))


def passes(error: dict) -> bool:
    """An image error against the reference's refracted rays within ``REFRACTION_MEAN_ABS``,
    ``REFRACTION_ABOVE_8``."""
    return judge.image_passes(error, tol.REFRACTION_MEAN_ABS, tol.REFRACTION_ABOVE_8)


def depths(n: int = 6, size=(600, 600), repeats: int = 3, ior: float = 1.5, depths=DEPTHS, progress=print) -> list:
    """Rays (steps) and time against the refraction depth, for the techniques that refract."""
    return by_depth(lambda depth: f"refraction:{depth}@{ior}", n, size, repeats, depths, exact_methods(NAME), progress)


SEED_RECURSIVE = ("This is done recursively to allow for reflections, refractions, reflections of reflections and so on. "
                  "/ (seed 001) another common feature to include is refraction")
RECURSIVE_RULE = ("Holds when trace follows refracted rays recursively (its refraction rays grow with the depth up to "
                  "at least 2, depth 0 casts none) and the marcher matches trace's refraction image at depth 2 "
                  "(REFRACTION_MEAN_ABS, REFRACTION_ABOVE_8); in part when trace does and the marcher does not; does "
                  "not hold when trace does not.")


def recursive_verdict(trace_recurses: bool, march_matches: bool) -> str:
    """:data:`RECURSIVE_RULE`."""
    if not trace_recurses:
        return DOES_NOT_HOLD
    return HOLDS if march_matches else IN_PART


def recursive(record) -> Measured:
    rows = {(r["method"], r["depth"]): r for r in record["refraction"]}
    rays = [(rows[("trace", d)].get("rays_by_kind") or {}).get("refraction", 0) for d in sorted(
        d for m, d in rows if m == "trace")]
    recurses = len(rays) >= 3 and rays[0] == 0 and all(b > a for a, b in zip(rays[:3], rays[1:3]))
    march = cell(record, "refraction:2", "march")
    image = (march.get("error") or {}).get("image")
    matches = bool(image) and passes(image)
    raster = cell(record, "refraction:2", "raster")
    return Measured({"trace_recurses": recurses, "march_matches": matches},
                    f"trace refraction rays by depth {', '.join(f'{r:,}' for r in rays)}; march at depth 2 against "
                    f"trace: {image_error_text(march.get('error'))}; raster: {raster['kind']}")


RECURSIVE = claim("recursive", "000", SEED_RECURSIVE, RECURSIVE_RULE, recursive,
                  lambda d: recursive_verdict(d["trace_recurses"], d["march_matches"]))

UNIT = Effect(NAME, ROWS, claims=(RECURSIVE,))
