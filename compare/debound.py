"""How far below the true distance the DE stays: the library behind ``python -m compare de-bound``. A DE may
under-estimate but never over-estimate the distance to the set: :func:`sample_groups` draws points where a DE
is most likely to go wrong, :func:`de_ratios` holds both DE shapes against ``scenes.exact.distance`` there,
:func:`measure` turns that into one table and verdict.
"""
from __future__ import annotations

import numpy as np

from scenes import HIT, de
from scenes import exact as exact_distance

from . import tolerances as tol

OVER_ESTIMATE_REL = 1e-9  # DE - true beyond this relative part (plus DE_BOUND_ATOL) is an over-estimate
DE_SCALES = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


def unit_vectors(rng, count):
    v = rng.normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def sample_groups(n: int, count: int, seed: int = 0) -> dict:
    """Named (N, 3) point sets that probe the DE where it is most likely to go wrong."""
    from renderers import exact
    from scenes.sierpinski import EDGES, tetrahedra

    rng = np.random.default_rng(seed)
    groups = {"box": rng.uniform(-2, 2, size=(count, 3))}

    # Exact hits of random rays from a sphere of radius 4 towards the box.
    per_scale = max(1, count // len(DE_SCALES))
    origins = 4.0 * unit_vectors(rng, 4 * per_scale)
    directions = rng.uniform(-1, 1, size=origins.shape) - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    t, normal, status, _ = exact.intersect(origins, directions, n)
    hit = status == HIT
    surface = origins[hit] + t[hit, None] * directions[hit]
    normal = normal[hit]
    near = []
    for scale in DE_SCALES:
        pick = rng.integers(0, len(surface), per_scale)
        offset = normal[pick] + 0.5 * unit_vectors(rng, per_scale)
        near.append(surface[pick] + scale * offset)
    groups["near_surface"] = np.concatenate(near)

    vertices, corners = tetrahedra(n)
    pick = rng.integers(0, len(vertices), per_scale * len(DE_SCALES))
    jitter = np.repeat(np.array(DE_SCALES), per_scale)[:, None] * unit_vectors(rng, len(pick))
    groups["vertices"] = np.concatenate([vertices, vertices[pick] + jitter])

    tet = rng.integers(0, len(corners), count)
    edge = EDGES[rng.integers(0, 6, count)]
    a = vertices[corners[tet, edge[:, 0]]]
    b = vertices[corners[tet, edge[:, 1]]]
    on_edge = a + rng.uniform(0, 1, (count, 1)) * (b - a)
    scales = np.array(DE_SCALES)[rng.integers(0, len(DE_SCALES), count)]
    groups["edges"] = on_edge + scales[:, None] * unit_vectors(rng, count)

    planes = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        p = rng.uniform(-2, 2, size=(count // 3 + 1, 3))
        p[:, j] = -p[:, i]
        planes.append(p)
    groups["fold_planes"] = np.concatenate(planes)

    groups["far"] = unit_vectors(rng, count) * rng.uniform(500, 2000, (count, 1))
    return groups


def de_ratios(n: int, groups: dict, progress=None) -> dict:
    """Per group and shape: DE / exact distance over points with distance > 0 (``progress(text)`` before each group)."""
    out = {}
    for number, (name, points) in enumerate(groups.items(), 1):
        if progress:
            progress(f"group {number}/{len(groups)} ({name}): exact distance and DE at {len(points):,} points")
        true = exact_distance.distance(points, n)
        keep = true > 0
        out[name] = {"points": len(points), "skipped_zero": int((~keep).sum()), "ratios": {}, "excess": {}}
        for shape in de.SHAPES:
            d = de.distance(points[keep], n, shape=shape)
            out[name]["ratios"][shape] = d / true[keep]
            out[name]["excess"][shape] = d - true[keep]
            out[name].setdefault("true", true[keep])
    return out


def over_estimates(excess: np.ndarray, true: np.ndarray) -> np.ndarray:
    """DE - true beyond rounding: more than 1e-9 relative plus ``DE_BOUND_ATOL`` (1e-12) absolute.

    The absolute part matters only for points within ~1e-3 of the surface: at a
    true distance of 1e-9, one float64 ulp of a unit coordinate (1e-16) is
    already 1e-7 relative, so a relative test alone flags rounding.
    """
    return excess > OVER_ESTIMATE_REL * true + tol.DE_BOUND_ATOL


def ratio_stats(r: np.ndarray, excess: np.ndarray, true: np.ndarray) -> dict:
    """Count, min, median, max of DE / true; over-estimates, and ratios above 1 by rounding only.

    ``above_one_by_rounding + over_estimates`` is the number of ratios above 1.
    """
    if r.size == 0:
        return {"count": 0, "max": None, "min": None, "median": None, "over_estimates": 0,
                "above_one_by_rounding": 0, "max_excess": None}
    over = over_estimates(excess, true)
    return {"count": int(r.size), "max": float(r.max()), "min": float(r.min()), "median": float(np.median(r)),
            "over_estimates": int(over.sum()), "above_one_by_rounding": int(((r > 1) & ~over).sum()),
            "max_excess": float(excess.max())}



def check_fits(n: int) -> None:
    """Refuse, before any work, a level whose tetrahedra (every one is sampled) would not fit in memory.

    Bounded as the mesh methods are (``renderers.meshes.check_fits``): the
    sampling holds every level-n tetrahedron and the exact distance walks
    them, so its peak grows with 4**n like the mesh's (n = 48 was killed by
    the kernel at 24 GB). Raises ``renderers.meshes.MeshTooLarge``.
    """
    from renderers.meshes import check_fits as fits

    fits(n, instead=None, what=f"de-bound at n = {n} (sampling all {4**n:,} tetrahedra)")


def measure(n: int, samples: int, seed: int = 0, progress=None) -> dict:
    """DE / true distance per group and shape, overall, and the number of over-estimates.

    ``progress(text)``, when given, is called before each stage (sampling,
    then each group's exact distances) with what it does.

    Returns ``{"n", "samples", "seed", "groups", "overall", "over_estimates", "passed", "rows", "ratios"}``
    where ``rows`` is one table row per group and shape (and ``ALL``) and
    ``ratios`` every ratio per shape (for a histogram).
    """
    tell = progress or (lambda text: None)
    tell(f"sampling {samples:,} points a group about level {n}'s {4**n:,} tetrahedra")
    groups = sample_groups(n, samples, seed)
    measured = de_ratios(n, groups, tell)
    report = {"n": n, "samples": samples, "seed": seed, "groups": {}, "overall": {}, "rows": [], "ratios": {}}

    def row(group, shape, st, skipped):
        return {"group": group, "shape": shape, "points": st["count"], "skipped": skipped,
                "min": st["min"], "median": st["median"], "max": st["max"],
                "ratio>1_rounding": st["above_one_by_rounding"], "over_est": st["over_estimates"],
                "max_excess": st["max_excess"]}

    for name, m in measured.items():
        report["groups"][name] = {"points": m["points"], "skipped_zero": m["skipped_zero"]}
        for shape, r in m["ratios"].items():
            st = ratio_stats(r, m["excess"][shape], m.get("true", np.zeros(0)))
            report["groups"][name][shape] = st
            report["rows"].append(row(name, shape, st, m["skipped_zero"]))
    for shape in de.SHAPES:
        r = np.concatenate([m["ratios"][shape] for m in measured.values()])
        excess = np.concatenate([m["excess"][shape] for m in measured.values()])
        true = np.concatenate([m.get("true", np.zeros(0)) for m in measured.values()])
        report["ratios"][shape] = r
        st = ratio_stats(r, excess, true)
        report["overall"][shape] = st
        report["rows"].append(row("ALL", shape, st, sum(m["skipped_zero"] for m in measured.values())))
    report["over_estimates"] = sum(st["over_estimates"] for st in report["overall"].values())
    report["passed"] = report["over_estimates"] == 0
    return report


def march_steps(n: int, size: tuple) -> dict:
    """Mean steps per hit pixel and render time for each DE shape at the default view."""
    from renderers import march
    from scenes import HIT, UNRESOLVED, Scene, default_camera

    scene = Scene(n=n, camera=default_camera(*size))
    out = {}
    for shape in de.SHAPES:
        frame = march.render(scene, shape=shape)
        hit = frame.status == HIT
        out[shape] = {"mean_steps_per_hit": float(frame.steps[hit].mean()) if hit.any() else None,
                      "mean_steps_all": float(frame.steps.mean()), "hits": int(hit.sum()),
                      "unresolved": int((frame.status == UNRESOLVED).sum()),
                      "render_s": frame.stats["render_s"], "total_s": frame.stats["total_s"]}
    steps = {k: v["mean_steps_per_hit"] for k, v in out.items()}
    if None not in steps.values():
        out["fewer_steps"] = min(steps, key=steps.get)
    return out


def plot_ratio_histogram(ratios: dict, path) -> None:
    """Histogram of DE / true distance per shape (log counts), with 1 marked."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5), dpi=100)
    ax = fig.add_subplot()
    bins = np.linspace(0, 1.0 + 1e-6, 101)
    for shape, r in ratios.items():
        if r.size:
            ax.hist(np.clip(r, 0, None), bins=bins, histtype="step", log=True, label=f"{shape} ({r.size})")
    ax.axvline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("DE / true distance (all groups; < 0 clipped to 0)")
    ax.set_ylabel("count (log)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, format="png")
