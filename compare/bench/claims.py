"""The seeds' claims, measured on this scene.

Each ``claim`` function returns ``{"claim", "verdict", "number", "details"}``:
the quoted seed text, "holds" / "holds in part" / "does not hold", the measured
figure in a few words, and the numbers behind it. Functions that take
``plot_path`` write a PNG there when it is given.

1. :func:`ambient_occlusion` - "the surface complexity is usually proportional
   to the number of steps taken": march steps against Embree hemisphere AO.
2. :func:`convergence` - "it converges exponentially as we get closer": the
   per-step DE ratio of a float64 sphere tracer, and steps vs log(1/eps).
3. :func:`triangles` - "after just ten iterations ... a million triangles".
4. :func:`de_bound` - "It's really only important that it not be MORE than the
   real distance": DE / exact distance.
5. the 360,000 + 180,000 + 140,000 = 680,000 ray budget: seed 001's scene is
   lit, so ``compare.bench.effects`` counts it and ``effect_claims`` judges it.
6. :func:`mesh_growth`, :func:`march_cost_vs_triangles`, :func:`crossover` -
   cost growth with n from sweep records (``compare.bench.sweep``).
7. speed claims read off the sweep: ray tracing slow, real time, better estimate.
8. :func:`fixed_step` and :func:`min_of_n`: the marches the seeds warn about.

The effects' claims (Lambert, lights, reflections, glow, soft shadows, AO's
cost, the modulo) live in ``compare.bench.effect_claims``.
"""
from __future__ import annotations

import numpy as np

from scenes.status import HIT, UNRESOLVED

from ..stats import correlation, linfit

SEED_AO = ("The nice thing about ray marching is that the surface complexity is usually proportional "
           "to the number of steps taken. This works great in practice, and it doesn't have any extra "
           "calculations.")
SEED_CONVERGENCE = ("This process repeats, until we're within a tolerance of the object and it converges "
                    "exponentially as we get closer.")
SEED_TRIANGLES = "After just ten iterations we're already rendering a million triangles."
SEED_DE_BOUND = ("the distance estimator doesn't have to be EXACTLY the distance to the object. It's really "
                 "only important that it not be MORE than the real distance.")
SEED_MARCH_COST = ("Notice that the mirrors can take a single object and appear to split it into multiple pieces. "
                   "[...] That completes one iteration. [...] After just ten iterations we're already rendering a "
                   "million triangles. [the marcher folds n times instead of drawing 4^n pieces]")

AO_RADIUS = 0.25  # a quarter of the object's size (edge 2.83, circumradius 1.73): local creases, not the whole solid
EPS_SWEEP = (1.0, 0.1, 0.01, 0.001, 1e-4)
MESH_METHODS = ("raster", "trace")
TIMING_KEYS = ("setup_s", "render_s", "total_s")


# Cohen's conventions for a correlation: 0.5 is a large effect, 0.3 a medium one.
RHO_LARGE, RHO_MEDIUM = 0.5, 0.3


def ao_verdict(rho: float, baseline: float = float("-inf")) -> str:
    """The AO claim's rule: step count must track the reference occlusion better than depth alone does
    (``baseline``, the depth-occlusion rank correlation), with a large effect (Spearman rho >= 0.5,
    Cohen) to hold and a medium one (>= 0.3) to hold in part."""
    if not np.isfinite(rho) or rho <= baseline:
        return "does not hold"
    if rho >= RHO_LARGE:
        return "holds"
    if rho >= RHO_MEDIUM:
        return "holds in part"
    return "does not hold"


# --------------------------------------------------------------------------
# 1. ambient occlusion vs steps
# --------------------------------------------------------------------------

def cosine_hemisphere(normals: np.ndarray, count: int, rng) -> np.ndarray:
    """``count`` cosine-weighted unit directions about each normal: (N, count, 3) float64 (trace's own sampler)."""
    from renderers.trace_lit import cosine_hemisphere as sample

    return sample(np.asarray(normals, dtype=np.float64), count, rng)


def occluded(embree_scene, origins, directions, max_dist: float, threads: int | None = None) -> np.ndarray:
    """Any-hit queries of unit rays limited to ``max_dist``; bool per ray."""
    from renderers.trace import cast

    return cast(embree_scene, origins, directions, threads, occluded=True, max_dist=max_dist)["blocked"]


def ao_map(scene, rays_per_pixel: int = 64, radius: float | None = None, seed: int = 0, frame=None):
    """Reference ambient occlusion of ``scene`` from Embree: (H, W) fraction unoccluded, nan off the object.

    Returns ``(ao, frame)`` where ``frame`` is the trace Frame whose hits were shaded.
    """
    from renderers import trace
    from renderers.meshes import gpu_mesh
    from renderers.trace_lit import SECONDARY_OFFSET

    radius = AO_RADIUS if radius is None else float(radius)
    frame = trace.render(scene) if frame is None else frame
    cam = scene.camera
    hit = (frame.status == HIT).ravel()
    dirs = cam.directions().reshape(-1, 3)[hit]
    t = frame.depth.ravel()[hit].astype(np.float64)
    normal = frame.normal.reshape(-1, 3)[hit].astype(np.float64)
    points = np.asarray(cam.eye) + dirs * t[:, None]
    start = points + normal * (SECONDARY_OFFSET * np.maximum(t, 1.0))[:, None]
    rng = np.random.default_rng(seed)
    vertices, faces, _ = gpu_mesh(scene.n)
    embree_scene = trace.build(vertices, faces)[0]
    ao = np.full(hit.shape, np.nan)
    values = np.empty(len(t))
    batch = max(1, (1 << 20) // rays_per_pixel)  # ~1M rays per batch
    for b in range(0, len(t), batch):
        sl = slice(b, b + batch)
        d = cosine_hemisphere(normal[sl], rays_per_pixel, rng).reshape(-1, 3)
        o = np.repeat(start[sl], rays_per_pixel, axis=0)
        blocked = occluded(embree_scene, o, d, radius).reshape(-1, rays_per_pixel)
        values[sl] = 1.0 - blocked.mean(axis=1)
    ao[hit] = values
    return ao.reshape(frame.status.shape), frame


def ambient_occlusion(n: int = 6, size=(200, 200), rays_per_pixel: int = 64, radius: float | None = None,
                      seed: int = 0, plot_path=None) -> dict:
    """March steps per pixel against reference AO (Embree hemisphere rays), on pixels both hit."""
    from renderers import march
    from scenes import Scene, default_camera

    radius = AO_RADIUS if radius is None else float(radius)
    scene = Scene(n, default_camera(*size))
    ao, traced = ao_map(scene, rays_per_pixel, radius, seed)
    marched = march.render(scene)
    both = (traced.status == HIT) & (marched.status == HIT)
    steps = marched.steps[both].astype(np.float64)
    occ = 1.0 - ao[both]
    depth = marched.depth[both].astype(np.float64)
    c_ao = correlation(steps, occ)
    c_depth_occ = correlation(depth, occ)
    c_depth_steps = correlation(depth, steps)
    # Partial rank correlation of steps and occlusion with depth held fixed.
    rs, ro, rd = c_ao["spearman"], c_depth_occ["spearman"], c_depth_steps["spearman"]
    partial = (rs - ro * rd) / np.sqrt(max(1e-300, (1 - ro**2) * (1 - rd**2)))
    # Within-face-orientation correlation: the view shows faces of a few orientations.
    from scenes.sierpinski import FACE_NORMALS

    face = np.argmax(marched.normal[both] @ FACE_NORMALS.T, axis=1)
    by_face = {}
    for k in np.unique(face):
        m = face == k
        if m.sum() >= 30:
            by_face[int(k)] = {"pixels": int(m.sum()), **correlation(steps[m], occ[m])}
    rho = c_ao["spearman"]
    details = {
        "n": n, "size": list(size), "rays_per_pixel": rays_per_pixel, "radius": radius, "seed": seed,
        "pixels_both_hit": int(both.sum()), "trace_hits": int((traced.status == HIT).sum()),
        "march_hits": int((marched.status == HIT).sum()),
        "spearman_steps_vs_occlusion": rho, "pearson_steps_vs_occlusion": c_ao["pearson"],
        "spearman_depth_vs_occlusion": ro, "pearson_depth_vs_occlusion": c_depth_occ["pearson"],
        "spearman_depth_vs_steps": rd,
        "partial_spearman_steps_vs_occlusion_given_depth": float(partial),
        "by_face_orientation": by_face,
        "ao_mean": float(np.mean(ao[both])), "ao_min": float(np.min(ao[both])) if both.any() else None,
        "steps_mean": float(steps.mean()) if steps.size else None,
        "steps_max": int(steps.max()) if steps.size else None,
    }
    if plot_path is not None:
        _plot_ao(plot_path, ao, marched.steps, marched.status, steps, occ, rho)
    return {
        "claim": SEED_AO,
        "verdict": ao_verdict(rho, ro),
        "number": f"Spearman rho(steps, 1-AO) = {rho:.2f} (depth baseline rho = {ro:.2f}) over {int(both.sum())} pixels",
        "details": details,
    }


def _plot_ao(path, ao, steps_img, status, steps, occ, rho):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 4.5), dpi=100)
    a, b, c = fig.subplots(1, 3)
    a.set_facecolor("navy")
    im = a.imshow(ao, cmap="gray", vmin=0, vmax=1)
    a.set_title("reference AO (Embree, fraction unoccluded)")
    fig.colorbar(im, ax=a, fraction=0.046)
    s = np.where(status == HIT, steps_img, np.nan).astype(float)
    b.set_facecolor("navy")
    im = b.imshow(s, cmap="magma", vmax=np.nanpercentile(s, 99) if np.isfinite(s).any() else None)
    b.set_title("march steps (hit pixels)")
    fig.colorbar(im, ax=b, fraction=0.046)
    jitter = np.random.default_rng(0).uniform(-0.3, 0.3, len(steps))
    c.scatter(steps + jitter, occ, s=2, alpha=0.3)
    c.set_xlabel("march steps")
    c.set_ylabel("1 - AO")
    c.set_title(f"Spearman rho = {rho:.2f}")
    for ax in (a, b):
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, format="png")


# --------------------------------------------------------------------------
# 2. convergence
# --------------------------------------------------------------------------

def sphere_trace64(scene, rows, cols, eps: float = 0.01, max_steps: int = 512, shape: str = "planes") -> dict:
    """The peer numpy sphere tracer (``renderers.peers.numpy_march.sphere_trace``) on chosen pixels, every DE value kept.

    Returns ``d`` (rays, max_steps) with nan after the last step, ``steps``,
    ``status`` (0/1/2), ``t`` (+inf where not hit) and ``dirs``.
    """
    from renderers.peers.numpy_march import sphere_trace

    cam = scene.camera
    dirs = cam.directions(np.asarray(rows), np.asarray(cols)).reshape(-1, 3)
    eye = np.asarray(cam.eye, dtype=np.float64)
    out = sphere_trace(eye, dirs, scene.n, eps * cam.pixel_angle, max_steps, shape=shape, record=True)
    return {**out, "dirs": dirs}


def convergence_verdict(fraction_shrinking: float, r2: float, measured_per_decade: float = float("nan"),
                        predicted_per_decade: float = float("nan")) -> str:
    """The convergence claim's rule. Exponential convergence means the DE shrinks by a steady factor
    each step near the surface, so (a) >= 90% of the last steps shrink it, (b) steps grow linearly in
    log(1/eps) (R^2 >= 0.95), and (c) the slope is what the measured ratio predicts, ln 10 / -ln(ratio)
    steps a decade, within a factor 2 (the ratio varies ray to ray). All three: holds; (a) and (b)
    without (c), or either of (a) and (b) half-met (>= 50% shrinking, R^2 >= 0.9): holds in part."""
    geometric = fraction_shrinking >= 0.9 and r2 >= 0.95
    predicted = (np.isfinite(measured_per_decade) and np.isfinite(predicted_per_decade) and predicted_per_decade > 0
                 and 0.5 <= measured_per_decade / predicted_per_decade <= 2.0)
    if geometric and predicted:
        return "holds"
    if geometric or fraction_shrinking >= 0.5 or r2 >= 0.9:
        return "holds in part"
    return "does not hold"


def convergence(n: int = 8, size=(200, 200), plot_path=None, stride: int = 2, last: int = 5,
                eps_values=EPS_SWEEP) -> dict:
    """Per-step DE ratio near the hit (float64 tracer), and march steps per hit vs log10(1/eps)."""
    from renderers import march
    from scenes import Scene, de, default_camera

    scene = Scene(n, default_camera(*size))
    rows, cols = np.meshgrid(np.arange(0, size[1], stride), np.arange(0, size[0], stride), indexing="ij")
    traced = sphere_trace64(scene, rows.ravel(), cols.ravel(), eps=0.01)
    hit = traced["status"] == HIT
    d = traced["d"][hit]
    steps = traced["steps"][hit]
    # Ratios d_{k+1}/d_k over the last ``last`` steps of each hit ray.
    finals, per_ray_median, predicted = [], [], []
    points = np.asarray(scene.camera.eye) + traced["dirs"][hit] * traced["t"][hit, None]
    normals = de.normal(points, n)
    cos = np.abs(np.einsum("ij,ij->i", normals, traced["dirs"][hit]))
    for i in range(len(d)):
        seq = d[i, : steps[i]]
        tail = seq[max(0, len(seq) - last - 1):]
        if len(tail) < 3:
            continue
        r = tail[1:] / tail[:-1]
        finals.append(r)
        per_ray_median.append(np.median(r))
        predicted.append(1.0 - cos[i])  # plane approached at angle: d_{k+1} = d_k (1 - |cos|)
    ratios = np.concatenate(finals) if finals else np.zeros(0)
    per_ray_median = np.asarray(per_ray_median)
    predicted = np.asarray(predicted)
    spread_rel = np.array([np.ptp(r) / max(np.mean(r), 1e-300) for r in finals]) if finals else np.zeros(0)

    # Steps per hit vs log10(1/eps) with the GLSL marcher, on pixels hit at every eps.
    frames = [march.render(scene, eps=e) for e in eps_values]
    common = np.logical_and.reduce([f.status == HIT for f in frames])
    mean_steps = [float(f.steps[common].mean()) if common.any() else float("nan") for f in frames]
    x = np.log10(1.0 / np.asarray(eps_values, dtype=np.float64))
    fit = linfit(x, mean_steps)
    # The per-decade step count a constant ratio rho predicts: ln(10) / -ln(rho).
    valid = (per_ray_median > 0) & (per_ray_median < 1)
    pred_per_decade = float(np.mean(np.log(10.0) / -np.log(per_ray_median[valid]))) if valid.any() else float("nan")
    in_unit = float(np.mean((ratios > 0) & (ratios < 1))) if ratios.size else float("nan")
    med = float(np.median(ratios)) if ratios.size else float("nan")
    monotone = float(np.mean([np.all((r > 0) & (r < 1)) for r in finals])) if finals else float("nan")
    constant = float(np.mean(spread_rel < 1e-6)) if spread_rel.size else float("nan")
    details = {
        "n": n, "size": list(size), "stride": stride, "last_steps": last,
        "rays": int(len(traced["status"])), "hit_rays": int(hit.sum()), "rays_with_ratios": len(finals),
        "ratio_median": med,
        "ratio_p10": float(np.percentile(ratios, 10)) if ratios.size else None,
        "ratio_p90": float(np.percentile(ratios, 90)) if ratios.size else None,
        "ratio_max": float(ratios.max()) if ratios.size else None,
        "fraction_ratios_in_0_1": in_unit,
        "fraction_rays_tail_decreasing": monotone,
        "fraction_rays_tail_constant_ratio_1e-6": constant,
        "tail_ratio_relative_spread_median": float(np.median(spread_rel)) if spread_rel.size else None,
        "ratio_vs_plane_prediction": {
            "median_abs_error": float(np.median(np.abs(per_ray_median - predicted))) if len(predicted) else None,
            **correlation(per_ray_median, predicted),
        },
        "mean_steps_per_hit_float64": float(steps.mean()) if steps.size else None,
        "eps": list(eps_values), "log10_inv_eps": x.tolist(), "mean_steps_per_hit_march": mean_steps,
        "steps_increment_per_decade": np.diff(mean_steps).tolist(),
        "unresolved_by_eps": [int((f.status == UNRESOLVED).sum()) for f in frames],
        "common_hit_pixels": int(common.sum()),
        "steps_per_decade": fit["slope"], "fit_r2": fit["r2"], "fit_intercept": fit["intercept"],
        "steps_per_decade_predicted_from_ratio": pred_per_decade,
    }
    if plot_path is not None:
        _plot_convergence(plot_path, d, steps, x, mean_steps, fit)
    return {
        "claim": SEED_CONVERGENCE,
        "verdict": convergence_verdict(in_unit, fit["r2"], fit["slope"], pred_per_decade),
        "number": (f"d_(k+1)/d_k = {med:.2f} (median) over the last {last} steps; "
                   f"{fit['slope']:.1f} steps per decade of eps, R^2 = {fit['r2']:.3f}"),
        "details": details,
    }


def _plot_convergence(path, d, steps, x, mean_steps, fit, rays: int = 30):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.5), dpi=100)
    a, b = fig.subplots(1, 2)
    pick = np.linspace(0, len(d) - 1, min(rays, len(d))).astype(int) if len(d) else []
    for i in pick:
        seq = d[i, : steps[i]]
        a.plot(np.arange(len(seq)) - len(seq) + 1, np.log10(np.maximum(seq, 1e-300)), lw=0.8)
    a.set_xlabel("step k (0 = hit)")
    a.set_ylabel("log10 DE")
    a.set_title("DE along hit rays (float64 tracer)")
    b.plot(x, mean_steps, "o")
    xx = np.linspace(min(x), max(x), 10)
    b.plot(xx, fit["slope"] * xx + fit["intercept"], "-",
           label=f"{fit['slope']:.1f} steps/decade, R^2 {fit['r2']:.3f}")
    b.set_xlabel("log10(1/eps)")
    b.set_ylabel("mean march steps per hit")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, format="png")


# --------------------------------------------------------------------------
# 3. triangles
# --------------------------------------------------------------------------

def triangles_verdict(tetrahedra: int, triangles: int) -> str:
    """Holds when the level has a million triangles (within 10%); in part when the million is its
    tetrahedra (within 10%) and the triangles are four times as many; does not hold when neither is."""
    def about(count):
        return abs(count - 1_000_000) <= 100_000

    return "holds" if about(triangles) else "holds in part" if about(tetrahedra) else "does not hold"


def triangles(n: int = 10, build: bool = True) -> dict:
    """Exact counts at level n; with ``build`` (n <= 10), the real mesh's face count too."""
    from scenes.sierpinski import counts

    c = counts(n)
    details = {"n": n, **c}
    if build and n <= 10:
        from renderers.meshes import gpu_mesh

        vertices, faces, build_s = gpu_mesh(n)
        details.update({"mesh_faces": int(len(faces)), "mesh_vertices": int(len(vertices)),
                        "mesh_build_s": build_s, "mesh_matches_counts": len(faces) == c["triangles"]})
        if n == 10:
            gpu_mesh.cache_clear()  # 4M faces: do not keep 100 MB alive
    million = 1_000_000
    tet, tri = c["tetrahedra"], c["triangles"]
    verdict = triangles_verdict(tet, tri)
    return {
        "claim": SEED_TRIANGLES,
        "verdict": verdict,
        "number": f"level {n}: {tet:,} tetrahedra, {tri:,} triangles",
        "details": {**details, "tetrahedra_over_million": tet / million, "triangles_over_million": tri / million,
                    "note": ("the 'million' is the tetrahedron count 4^10 = 1,048,576; the mesh has 4 triangles "
                             "each, 4,194,304 (4.2 million); the marcher draws none of them") if n == 10 else ""},
    }


# --------------------------------------------------------------------------
# 4. DE bound
# --------------------------------------------------------------------------

def de_bound_verdict(over_estimates: int) -> str:
    """Holds when no sampled point's DE exceeds its exact distance beyond float64 rounding (DE_BOUND_ATOL);
    a single over-estimate and it does not hold."""
    return "holds" if over_estimates == 0 else "does not hold"


def de_bound(n: int = 6, samples: int = 20000, seed: int = 0) -> dict:
    """DE / exact distance on compare.debound's point groups (near surface, vertices, edges, folds, box, far)."""
    from .. import debound

    measured = debound.measure(n, samples, seed)
    overall, groups = measured["overall"], measured["groups"]
    over = measured["over_estimates"]
    worst = max(overall[s]["max"] for s in overall if overall[s]["max"] is not None)
    return {
        "claim": SEED_DE_BOUND,
        "verdict": de_bound_verdict(over),
        "number": (f"max DE/true = {worst:.12f} over {sum(overall[s]['count'] for s in overall):,} point-shape pairs; "
                   f"{over} over-estimates"),
        "details": {"n": n, "samples": samples, "seed": seed, "over_estimates": over, "overall": overall,
                    "groups": groups, "median_ratio_planes": overall["planes"]["median"],
                    "median_ratio_exact": overall["exact"]["median"]},
    }


# --------------------------------------------------------------------------
# 5. ray budget: seed 001's scene is lit, so it is counted by the effects
#    benchmark (compare.bench.effects.ray_budget, judged in effect_claims)
# --------------------------------------------------------------------------

# --------------------------------------------------------------------------
# 6. march cost against n, from pooled sweep records
# --------------------------------------------------------------------------

def resolved_levels(size, eps: float = 0.01) -> int:
    """The last level whose leaf edge (2 sqrt(2) / 2^n) is still longer than march's hit threshold
    (eps pixel footprints at the default eye's distance): past it the marcher draws the set
    thickened by eps, so its error grows with n and costs across n are no longer at matched error."""
    from scenes import default_camera

    cam = default_camera(*size)
    threshold = eps * cam.pixel_angle * float(np.linalg.norm(cam.eye))
    return next(n for n in range(60) if 2 * np.sqrt(2) / 2.0 ** (n + 1) < threshold)


def march_cost_verdict(flat: bool, march_growth: float, mesh_growth: float) -> str:
    """The rule: holds when march's render time at the top matched level is indistinguishable from
    the lowest (intervals overlap); in part when it grows, but by less than the square root of the
    mesh's per-level growth (a cost in the fold count n grows by a constant per level, one in the
    triangle count 4x per level); does not hold otherwise."""
    if flat:
        return "holds"
    if np.isfinite(march_growth) and np.isfinite(mesh_growth) and march_growth < np.sqrt(mesh_growth):
        return "holds in part"
    return "does not hold"


def march_cost_vs_triangles(records) -> dict:
    """Does march's cost grow with the mesh's triangle count? Render against render, at matched error."""
    from ..stats import compare_intervals
    from . import costs

    rows = costs.series(records, "march", "render_s")
    if len(rows) < 2:
        raise LookupError("fewer than two march levels in the cost group")
    top = min(resolved_levels(rows[0]["size"]), rows[-1]["n"])
    matched = [row for row in rows if row["n"] <= top]
    low, high = matched[0], matched[-1]
    flat = compare_intervals(high["ci95"], low["ci95"]) == "indistinguishable"
    span = max(1, high["n"] - low["n"])
    march_growth = (high["median"] / low["median"]) ** (1 / span)
    mesh = {}
    for method in costs.MESH_METHODS:
        mrows = costs.series(records, method, "render_s")
        if len(mrows) >= 2:  # the fitted fixed + per-triangle cost's factor at its last level
            mesh[method] = costs.growth_at(costs.fit(mrows, "triangle"), mrows[-1]["n"])
    mesh_growth = min(mesh.values()) if mesh else float("nan")
    totals = {row["n"]: row["median"] for row in costs.series(records, "march", "total_s")}
    return {
        "claim": SEED_MARCH_COST,
        "verdict": march_cost_verdict(flat, march_growth, mesh_growth),
        "number": (f"march render x{high['median'] / low['median']:.2f} from n = {low['n']} to {high['n']} "
                   f"(x{march_growth:.3f} per level{', indistinguishable' if flat else ''}; levels past "
                   f"{top} are not at matched error); mesh render x" + "/".join(f"{g:.2f}" for g in mesh.values())
                   + " a level at its last level (fitted)"),
        "details": {"matched_levels": [row["n"] for row in matched], "resolved_levels": top,
                    "march_render": {row["n"]: row["median"] for row in rows}, "march_total": totals,
                    "march_growth_per_level": march_growth, "mesh_render_growth_last_level": mesh, "flat": flat},
    }


# --------------------------------------------------------------------------
# 7. speed claims read off the pooled sweep (seed 000, seed 001)
# --------------------------------------------------------------------------

SEED_RT_SLOW = ("since every pixel has to trace so many paths and test intersection so many objects, it's very slow.")
SEED_REAL_TIME = ("GPUs are heavily optimized for this which is why you'll generally see this used in video games "
                  "[...] This allows games to run in real-time. / Imagine trying to render this for a game 60 times "
                  "every second.")
SEED_BETTER_ESTIMATE = "obviously the better the estimate, the less marches it'll take. And the faster it can render."
FRAME_BUDGET_S = 1 / 60


def ray_tracing_slow_verdict(slowest_total: bool, render_verdict: str) -> str:
    """The rule: holds when trace is the slowest of the three on total time at the top level and its render
    is slower than march's (disjoint intervals); in part when it is slowest only because of its setup (the
    BVH), its render being faster or indistinguishable; does not hold when it is not the slowest on total."""
    if not slowest_total:
        return "does not hold"
    return "holds" if render_verdict == "slower" else "holds in part"


def ray_tracing_slow(records) -> dict:
    """Is ray tracing the slow one? Render and setup apart, at the highest level all three measured."""
    from ..stats import compare_intervals
    from . import costs

    series = {m: {row["n"]: row for row in costs.series(records, m, "total_s")} for m in ("raster", "trace", "march")}
    renders = {m: {row["n"]: row for row in costs.series(records, m, "render_s")} for m in ("raster", "trace", "march")}
    common = sorted(set.intersection(*(set(v) for v in series.values())))
    if not common:
        raise LookupError("no level measured by all three in the cost group")
    n = common[-1]
    totals = {m: series[m][n] for m in series}
    slowest = all(compare_intervals(totals["trace"]["ci95"], totals[m]["ci95"]) == "slower" for m in ("raster", "march"))
    render_verdict = compare_intervals(renders["trace"][n]["ci95"], renders["march"][n]["ci95"])
    setup_share = 1 - renders["trace"][n]["median"] / totals["trace"]["median"]
    return {
        "claim": SEED_RT_SLOW,
        "verdict": ray_tracing_slow_verdict(slowest, render_verdict),
        "number": (f"at n = {n}: trace total {totals['trace']['median'] * 1e3:.4g} ms ({100 * setup_share:.0f}% setup: "
                   f"copy + BVH), render {renders['trace'][n]['median'] * 1e3:.3g} ms against march's "
                   f"{renders['march'][n]['median'] * 1e3:.3g} ms ({render_verdict}) and raster's "
                   f"{renders['raster'][n]['median'] * 1e3:.3g} ms; on total, "
                   + "; ".join(costs.sentence(costs.crossover(records, m, "total_s"), m) for m in costs.MESH_METHODS)),
        "details": {"n": n, "trace_slowest_on_total": slowest, "trace_render_vs_march": render_verdict,
                    "trace_setup_share": setup_share},
    }


def sixty_fps_levels(records) -> dict:
    """Per image size and technique, the highest level whose render span fits a 60 fps frame (1/60 s)."""
    from . import costs

    out = {}
    for group in ("cost", "resolution"):
        sizes = {tuple(r["spec"]["size"]) for r in records if r.get("ok") and r["spec"]["group"] == group}
        for size in sizes:
            for m in ("raster", "trace", "march"):
                rows = costs.series(records, m, "render_s", group, size)
                if rows:
                    fits = [row["n"] for row in rows if row["ci95"][1] <= FRAME_BUDGET_S]
                    out.setdefault(size, {})[m] = {"levels": [row["n"] for row in rows],
                                                   "fps": {row["n"]: 1 / row["median"] for row in rows},
                                                   "top_60fps": max(fits) if fits else None}
    return out


def real_time_verdict(raster_top, others_top) -> str:
    """The rule, at the largest size measured: rasterization is the real-time technique when it renders the
    highest level within 1/60 s (its interval's top inside); in part when it reaches 60 fps at some level
    but another technique reaches a higher one; does not hold when it never does."""
    if raster_top is None:
        return "does not hold"
    return "holds" if all(o is None or raster_top >= o for o in others_top) else "holds in part"


def real_time(records) -> dict:
    """Frames per second of each technique by level and size, on this machine, against 60."""
    levels = sixty_fps_levels(records)
    if not levels:
        raise LookupError("no cost or resolution cases")
    largest = max(levels, key=lambda s: s[0] * s[1])
    tops = {m: levels[largest].get(m, {}).get("top_60fps") for m in ("raster", "trace", "march")}
    words = "; ".join(f"{w}x{h}: " + ", ".join(f"{m} to n = {v['top_60fps']}" if v["top_60fps"] is not None
                                              else f"{m} never" for m, v in found.items())
                      for (w, h), found in sorted(levels.items(), key=lambda kv: kv[0][0] * kv[0][1]))
    return {
        "claim": SEED_REAL_TIME,
        "verdict": real_time_verdict(tops["raster"], [tops["trace"], tops["march"]]),
        "number": f"highest level within 1/60 s of render, on this machine: {words}",
        "details": {f"{w}x{h}": v for (w, h), v in levels.items()},
    }


def better_estimate_verdict(fewer_steps: bool, time_verdict: str) -> str:
    """The rule: holds when the exact tetrahedron distance takes fewer steps per hit than the plane bound and
    renders faster (disjoint intervals); in part when it takes fewer steps but is not faster (each exact
    evaluation costs more); does not hold when it does not take fewer steps."""
    if not fewer_steps:
        return "does not hold"
    return "holds" if time_verdict == "faster" else "holds in part"


def better_estimate(records) -> dict:
    """The plane bound against the exact tetrahedron distance: steps per hit and render time (pareto group)."""
    from ..stats import compare_intervals

    marches = [r for r in records if r.get("ok") and r["spec"]["method"] == "march" and r["spec"]["group"] == "pareto"]
    plain = next((r for r in marches if not r["spec"]["settings"]), None)
    exact = next((r for r in marches if r["spec"]["settings"] == {"shape": "exact"}), None)
    if plain is None or exact is None:
        raise LookupError("no march default and shape=exact pair in the pareto group")
    steps = {k: r["steps"]["mean_per_hit"] for k, r in (("planes", plain), ("exact", exact))}
    t = {k: r["timing"]["render_s"] for k, r in (("planes", plain), ("exact", exact))}
    verdict = compare_intervals(t["exact"].get("ci95", [t["exact"]["min"], t["exact"]["max"]]),
                                t["planes"].get("ci95", [t["planes"]["min"], t["planes"]["max"]]))
    return {
        "claim": SEED_BETTER_ESTIMATE,
        "verdict": better_estimate_verdict(steps["exact"] < steps["planes"], verdict),
        "number": (f"n = {plain['spec']['n']}: exact distance {steps['exact']:.1f} steps per hit, {t['exact']['median'] * 1e3:.3g} ms; "
                   f"plane bound {steps['planes']:.1f} steps, {t['planes']['median'] * 1e3:.3g} ms ({verdict})"),
        "details": {"steps_per_hit": steps, "render_s": {k: v["median"] for k, v in t.items()}, "time": verdict},
    }


# --------------------------------------------------------------------------
# 8. fixed steps against sphere tracing (seed 000, seed 001)
# --------------------------------------------------------------------------

SEED_FIXED_STEP = ("If the march is too big we'll overshoot, so it needs to be small. But when it's small, it has to "
                   "march so many times that the algorithm becomes completely inefficient and useless. / You can try "
                   "making the step-size larger so you'll have to take less of them, but then you can step right over "
                   "the edge of an object without even realizing it.")
# "Completely inefficient": an order of magnitude more work than sphere tracing for the same picture.
INEFFICIENT_FACTOR = 10.0
FIXED_STEP_RULE = ("holds when, against the exact reference, fixed steps at sphere tracing's mean steps per pixel "
                   "make a larger error (status or depth) AND fixed steps small enough for sphere tracing's error "
                   f"take at least {INEFFICIENT_FACTOR:g}x its steps and its render time; holds in part when only "
                   "the first half is met, or fixed steps need more steps (but under "
                   f"{INEFFICIENT_FACTOR:g}x) at equal error; does not hold when fixed steps are no worse at equal "
                   "cost and no costlier at equal error")


def fixed_step_verdict(worse_at_equal_cost: bool, steps_ratio: float, time_ratio: float) -> str:
    """The fixed-step rule (:data:`FIXED_STEP_RULE`): ``steps_ratio`` and ``time_ratio`` are fixed steps'
    mean steps and render time over sphere tracing's at equal error (lower bounds where no fixed step
    tried reached it); ``worse_at_equal_cost``: its error at sphere tracing's mean steps is larger."""
    costly = np.isfinite(steps_ratio) and np.isfinite(time_ratio) and min(steps_ratio, time_ratio) >= INEFFICIENT_FACTOR
    if worse_at_equal_cost and costly:
        return "holds"
    if worse_at_equal_cost or (np.isfinite(steps_ratio) and steps_ratio > 1):
        return "holds in part"
    return "does not hold"


def _no_worse(error: dict, target: dict) -> bool:
    """Error at most the target's on both measures; status within one pixel counts as a tie."""
    return error["mismatch_px"] <= target["mismatch_px"] + 1 and error["depth"] <= target["depth"]


def _best_render(scene, repeats: int, **settings):
    """March ``scene`` ``repeats`` times and keep the fastest frame (the frames are identical)."""
    from renderers import march

    frames = [march.render(scene, **settings) for _ in range(max(1, repeats))]
    return min(frames, key=lambda f: f.stats["render_s"])


def _march_row(frame, reference, **extra) -> dict:
    """One march's cost and its error against the exact reference, as the fixed-step claim reports it:
    status mismatch, median relative depth error where both hit, and ``missed`` (reference hits the
    frame misses: surfaces stepped over)."""
    from ..score import score

    figures = score(frame, reference).figures
    status = figures["status"]
    return {**extra, "mean_steps": float(frame.steps.mean()), "max_steps_used": int(frame.steps.max()),
            "render_s": frame.stats["render_s"], "passes": frame.stats["passes"],
            "mismatch_px": status["count"], "status_pct": status["percent"], "depth": figures["depth"]["rel_median"],
            "missed": status["a_miss_b_hit"]}


def _step_at_cost(rows, steps: float) -> float:
    """The fixed step whose mean steps per pixel would equal ``steps``: log-log interpolation in the sweep."""
    h = np.log([r["fixed_step"] for r in rows])
    s = np.log([r["mean_steps"] for r in rows])
    order = np.argsort(s)
    return float(np.exp(np.interp(np.log(steps), s[order], h[order])))


def fixed_step(n: int = 6, size=(200, 200), smallest: float = 1e-4, repeats: int = 3) -> dict:
    """Fixed-step marching against sphere tracing on one scene, both judged against ``renderers.exact``.

    The fixed step halves from a quarter of the longest march down to ``smallest`` (world units);
    the first (largest) step whose error is no worse than sphere tracing's (status within one pixel,
    median relative depth no larger) gives the steps and render time at equal error, and a fixed
    step interpolated to sphere tracing's mean steps per pixel gives the error at equal cost.
    """
    from renderers import exact, march
    from scenes import Scene, default_camera

    scene = Scene(n, default_camera(*size))
    reference = exact.render(scene)
    sphere = _march_row(_best_render(scene, repeats), reference, fixed_step=None)
    sweep, h = [], march.LONGEST_MARCH / 4
    while h >= smallest:
        sweep.append(_march_row(march.render(scene, stepping="fixed", fixed_step=h), reference, fixed_step=h))
        h /= 2
    equal = next((r for r in sweep if _no_worse(r, sphere)), None)
    reached = equal is not None
    if reached:  # retime it as sphere tracing was timed
        equal = _march_row(_best_render(scene, repeats, stepping="fixed", fixed_step=equal["fixed_step"]), reference,
                           fixed_step=equal["fixed_step"])
    else:  # the smallest step tried bounds the cost from below
        equal = sweep[-1]
    h_cost = _step_at_cost(sweep, sphere["mean_steps"])
    at_cost = _march_row(march.render(scene, stepping="fixed", fixed_step=h_cost), reference, fixed_step=h_cost)
    worse = not _no_worse(at_cost, sphere)
    steps_ratio = equal["mean_steps"] / sphere["mean_steps"]
    time_ratio = equal["render_s"] / sphere["render_s"]
    at_least = "" if reached else "at least "
    return {
        "claim": SEED_FIXED_STEP,
        "verdict": fixed_step_verdict(worse, steps_ratio, time_ratio),
        "rule": FIXED_STEP_RULE,
        "number": (f"n = {n}, {size[0]}x{size[1]}: sphere tracing {sphere['mean_steps']:.2f} steps a pixel, "
                   f"{sphere['render_s'] * 1e3:.3g} ms, {sphere['status_pct']:.2f}% status / {sphere['depth']:.2g} "
                   f"depth error; fixed steps reach that error at step {equal['fixed_step']:.3g} with {at_least}"
                   f"{steps_ratio:.1f}x the steps and {time_ratio:.1f}x the time; at equal steps (step "
                   f"{h_cost:.3g}) they make {at_cost['status_pct']:.2f}% status / {at_cost['depth']:.2g} depth "
                   f"error and miss {at_cost['missed']} hit pixels"),
        "details": {"n": n, "size": list(size), "sphere": sphere, "sweep": sweep, "equal_error": equal,
                    "equal_error_reached": reached, "equal_cost": at_cost, "worse_at_equal_cost": worse,
                    "steps_ratio_at_equal_error": steps_ratio, "time_ratio_at_equal_error": time_ratio,
                    "smallest_step": smallest, "repeats": repeats},
    }


# --------------------------------------------------------------------------
# 9. the minimum of 4**n distance estimators (seed 000)
# --------------------------------------------------------------------------

SEED_MIN_OF_N = ("So one way to build up the scene with a million objects, is just to take the minimum of a million "
                 "distance estimators. But that's just as slow as ray-tracing, so we haven't really gained any "
                 "advantages yet.")
# A cost in the tetrahedron count grows 4x a level; 2x (the geometric middle of 1x and 4x) or more reads as that.
MIN_OF_N_GROWTH = 2.0
MIN_OF_N_RULE = ("holds when min-of-N's frame time grows at least 2x a level over its top levels (a cost in the "
                 "4**n tetrahedra: 4x a level; the fold's n folds: nearly flat) AND at the top level measured it "
                 "is at least trace's (Embree) render time at the same level and size; holds in part when only one "
                 "is met; does not hold when neither is")


def min_of_n_verdict(growth_per_level: float, slower_than_trace: bool) -> str:
    """The min-of-N rule (:data:`MIN_OF_N_RULE`): ``growth_per_level`` fitted over its top levels,
    ``slower_than_trace`` at the top level measured."""
    grows = np.isfinite(growth_per_level) and growth_per_level >= MIN_OF_N_GROWTH
    if grows and slower_than_trace:
        return "holds"
    if grows or slower_than_trace:
        return "holds in part"
    return "does not hold"


def min_sample_side() -> int:
    """Pixels a side of the smallest sampled image: 4 x 4 of march's work groups. llvmpipe runs a
    work group on one thread, so fewer would leave cores idle and inflate the time per ray."""
    from renderers import march

    packet_w, packet_h = march.PACKET_SHAPE[march.DEFAULTS["packet"]]
    return 4 * max(march.GROUP_SHAPE[0] * packet_w, march.GROUP_SHAPE[1] * packet_h)


def sample_size(size, n: int, budget: int) -> tuple[int, int]:
    """The image size min-of-N marches at level ``n``: ``size`` scaled down (aspect kept, not below
    :func:`min_sample_side` unless ``size`` is) until pixels times 4**n tetrahedra is within ``budget``."""
    w, h = size
    scale = min(1.0, np.sqrt(budget / (w * h * 4.0**n)))
    low = min_sample_side()
    # Rounded down: within the budget.
    return max(min(w, low), int(w * scale)), max(min(h, low), int(h * scale))


def _per_ray(frame) -> dict:
    s = frame.stats
    return {"render_s": s["render_s"], "rays": s["rays"], "s_per_ray": s["render_s"] / s["rays"],
            "de_evals": s["de_evals"], "s_per_de": s["render_s"] / max(1, s["de_evals"]),
            "mean_steps": float(frame.steps.mean())}


def _min_of_n_level(n: int, size, budget: int, repeats: int) -> dict:
    """One level: fold and trace at ``size``; min-of-N and the fold at the sampled size, per ray."""
    from renderers import trace
    from scenes import Scene, default_camera

    full = Scene(n, default_camera(*size))
    sampled = sample_size(size, n, budget)
    small = Scene(n, default_camera(*sampled))
    # The same hit threshold in world units as at full size: eps is in pixel footprints.
    eps = 0.01 * small.camera.height / full.camera.height
    fold_small = _best_render(small, repeats, eps=eps)
    mins = _best_render(small, repeats, eps=eps, de="min-of-n")
    fold_full = _best_render(full, repeats)
    traced = min((trace.render(full) for _ in range(max(1, repeats))), key=lambda f: f.stats["render_s"])
    pixels = size[0] * size[1]
    row = {"n": n, "tetrahedra": 4**n, "sample_size": list(sampled), "sampled": list(sampled) != list(size),
           "fold": {**_per_ray(fold_full)}, "fold_sampled": _per_ray(fold_small), "min_of_n": _per_ray(mins),
           "trace": {"render_s": traced.stats["render_s"], "setup_s": traced.stats["setup_s"]},
           "same_status_sampled": float(np.mean(fold_small.status == mins.status))}
    # Per ray at the sampled size times the full frame's rays (same view, same world hit threshold).
    row["min_of_n_frame_s"] = row["min_of_n"]["s_per_ray"] * pixels
    row["min_over_fold_per_ray"] = row["min_of_n"]["s_per_ray"] / row["fold_sampled"]["s_per_ray"]
    row["min_over_fold_per_de"] = row["min_of_n"]["s_per_de"] / row["fold_sampled"]["s_per_de"]
    row["min_over_trace"] = row["min_of_n_frame_s"] / row["trace"]["render_s"]
    return row


def min_of_n(levels=(0, 1, 2, 3, 4, 5), size=(200, 200), budget: int = 1 << 24, repeats: int = 3) -> dict:
    """Min-of-N against the fold (same DE values) and against trace, by level.

    Min-of-N marches a smaller image of the same view where ``size`` times 4**n would pass
    ``budget`` ray-tetrahedron pairs (:func:`sample_size`), with the hit threshold kept in world
    units; its frame time is its time per ray times the full frame's rays (``min_of_n_frame_s``).
    Levels past ``renderers.march.min_of_n_max_level()`` are refused by the marcher.
    """
    from ..stats import linfit

    rows = [_min_of_n_level(n, size, budget, repeats) for n in levels]
    top = rows[-3:]  # where the 4**n loop outweighs the fixed costs
    fit = linfit([r["n"] for r in top], np.log([r["min_of_n_frame_s"] for r in top]))
    growth = float(np.exp(fit["slope"]))
    last = rows[-1]
    slower = last["min_of_n_frame_s"] >= last["trace"]["render_s"]
    crossover = next((r["n"] for r in rows if r["min_of_n_frame_s"] >= r["trace"]["render_s"]), None)
    fold_fit = linfit([r["n"] for r in top], np.log([r["fold"]["render_s"] for r in top]))
    return {
        "claim": SEED_MIN_OF_N,
        "verdict": min_of_n_verdict(growth, slower),
        "rule": MIN_OF_N_RULE,
        "number": (f"{size[0]}x{size[1]}, n = {last['n']}: min-of-N {last['min_of_n_frame_s'] * 1e3:.4g} ms a frame "
                   f"({'extrapolated from ' + 'x'.join(map(str, last['sample_size'])) if last['sampled'] else 'measured'}), "
                   f"fold {last['fold']['render_s'] * 1e3:.3g} ms, trace render {last['trace']['render_s'] * 1e3:.3g} ms; "
                   f"min-of-N x{growth:.2f} a level (fold x{np.exp(fold_fit['slope']):.2f}); "
                   + (f"at least trace's from n = {crossover}" if crossover is not None else "never as slow as trace")),
        "details": {"size": list(size), "budget": budget, "repeats": repeats, "levels": rows,
                    "growth_per_level": growth, "fit_levels": [r["n"] for r in top], "fit_r2": fit["r2"],
                    "fold_growth_per_level": float(np.exp(fold_fit["slope"])), "slower_than_trace_at_top": slower,
                    "crossover_level": crossover,
                    "extrapolation": "min_of_n_frame_s = seconds per ray at sample_size x the full frame's rays"},
    }
