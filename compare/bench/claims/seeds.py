"""The seeds' claims that render or compute: the triangle count, the DE bound, AO from step counts, exponential
convergence. Each measuring function takes its sizes as parameters (the claim picks them from
``Inputs.quick``) and returns :class:`compare.bench.claims.protocol.Measured` figures for the claim's rule;
functions that take ``plot_path`` write a PNG there when it is given. The other families of claims are in the
sibling modules (:mod:`compare.bench.claims.registry` lists them).
"""
from __future__ import annotations

import numpy as np

from scenes.status import HIT, UNRESOLVED

from ...stats import correlation, linfit
from .protocol import DOES_NOT_HOLD, HOLDS, IN_PART, RENDERS, Claim, Measured, number
from .reference_ao import CREASE_AO_RADIUS, ao_map

SEED_AO = ("The nice thing about ray marching is that the surface complexity is usually proportional "
           "to the number of steps taken. This works great in practice, and it doesn't have any extra "
           "calculations.")
SEED_CONVERGENCE = ("This process repeats, until we're within a tolerance of the object and it converges "
                    "exponentially as we get closer.")
SEED_TRIANGLES = "After just ten iterations we're already rendering a million triangles."
SEED_DE_BOUND = ("the distance estimator doesn't have to be EXACTLY the distance to the object. It's really "
                 "only important that it not be MORE than the real distance.")
EPS_SWEEP = (1.0, 0.1, 0.01, 0.001, 1e-4)


# --------------------------------------------------------------------------
# the triangle count (seed 000)
# --------------------------------------------------------------------------

TRIANGLES_RULE = ("Holds when the level has a million triangles (within 10%); in part when the million is its "
                  "tetrahedra (within 10%) and the triangles are four times as many; does not hold when neither is.")


def triangles_verdict(tetrahedra: int, triangles: int) -> str:
    """:data:`TRIANGLES_RULE` on the level's counts."""
    def about(count):
        return abs(count - 1_000_000) <= 100_000

    return HOLDS if about(triangles) else IN_PART if about(tetrahedra) else DOES_NOT_HOLD


def triangles(n: int = 10, build: bool = True) -> Measured:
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
    return Measured({**details, "tetrahedra_over_million": tet / million, "triangles_over_million": tri / million,
                     "note": ("the 'million' is the tetrahedron count 4^10 = 1,048,576; the mesh has 4 triangles "
                              "each, 4,194,304 (4.2 million); the marcher draws none of them") if n == 10 else ""},
                    f"level {n}: {tet:,} tetrahedra, {tri:,} triangles")


TRIANGLES = Claim("triangles", "000", SEED_TRIANGLES, TRIANGLES_RULE, RENDERS, measure=lambda inputs: triangles(10),
                  judge=lambda d: triangles_verdict(d["tetrahedra"], d["triangles"]))


# --------------------------------------------------------------------------
# the DE bound (seed 000)
# --------------------------------------------------------------------------

DE_BOUND_RULE = ("Holds when no sampled point's DE exceeds its exact distance beyond float64 rounding "
                 "(DE_BOUND_ATOL); a single over-estimate and it does not hold.")


def de_bound_verdict(over_estimates: int) -> str:
    """:data:`DE_BOUND_RULE` on the count of over-estimates."""
    return HOLDS if over_estimates == 0 else DOES_NOT_HOLD


def de_bound(n: int = 6, samples: int = 20000, seed: int = 0) -> Measured:
    """DE / exact distance on compare.debound's point groups (near surface, vertices, edges, folds, box, far)."""
    from ... import debound

    measured = debound.measure(n, samples, seed)
    overall, groups = measured["overall"], measured["groups"]
    over = measured["over_estimates"]
    worst = max(overall[s]["max"] for s in overall if overall[s]["max"] is not None)
    return Measured({"n": n, "samples": samples, "seed": seed, "over_estimates": over, "overall": overall,
                     "groups": groups, "median_ratio_planes": overall["planes"]["median"],
                     "median_ratio_exact": overall["exact"]["median"]},
                    f"max DE/true = {worst:.12f} over {sum(overall[s]['count'] for s in overall):,} point-shape pairs; "
                    f"{over} over-estimates")


DE_BOUND = Claim("de_bound", "000", SEED_DE_BOUND, DE_BOUND_RULE, RENDERS,
                 measure=lambda inputs: de_bound(n=4, samples=4000) if inputs.quick else de_bound(n=6, samples=20000),
                 judge=lambda d: de_bound_verdict(d["over_estimates"]), outcomes=(HOLDS, DOES_NOT_HOLD))


# --------------------------------------------------------------------------
# ambient occlusion from step counts (seed 000)
# --------------------------------------------------------------------------

AO_RULE = ("The AO claim's rule: step count must track the reference occlusion better than depth alone does "
           "(``baseline``, the depth-occlusion rank correlation), with a large effect (Spearman rho >= 0.5, Cohen) "
           "to hold and a medium one (>= 0.3) to hold in part.")
# Cohen's conventions for a correlation: 0.5 is a large effect, 0.3 a medium one.
RHO_LARGE, RHO_MEDIUM = 0.5, 0.3


def ao_verdict(rho: float, baseline: float = float("-inf")) -> str:
    """:data:`AO_RULE`: ``rho`` the steps-occlusion rank correlation, ``baseline`` the depth-occlusion one."""
    if not np.isfinite(rho) or rho <= baseline:
        return DOES_NOT_HOLD
    if rho >= RHO_LARGE:
        return HOLDS
    if rho >= RHO_MEDIUM:
        return IN_PART
    return DOES_NOT_HOLD


def ambient_occlusion(n: int = 6, size=(200, 200), rays_per_pixel: int = 64, radius: float | None = None,
                      seed: int = 0, plot_path=None) -> Measured:
    """March steps per pixel against reference AO (:func:`compare.bench.claims.reference_ao.ao_map`), on pixels both hit."""
    from renderers import march
    from scenes import Scene, default_camera

    radius = CREASE_AO_RADIUS if radius is None else float(radius)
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
    return Measured(details, f"Spearman rho(steps, 1-AO) = {rho:.2f} (depth baseline rho = {ro:.2f}) over "
                             f"{int(both.sum())} pixels")


AMBIENT_OCCLUSION = Claim(
    "ambient_occlusion", "000", SEED_AO, AO_RULE, RENDERS,
    measure=lambda inputs: ambient_occlusion(n=4 if inputs.quick else 6, size=(120, 120) if inputs.quick else (200, 200),
                                             rays_per_pixel=16 if inputs.quick else 64, plot_path=inputs.picture("ao.png")),
    judge=lambda d: ao_verdict(number(d["spearman_steps_vs_occlusion"]), number(d["spearman_depth_vs_occlusion"])))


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
# exponential convergence (seed 000)
# --------------------------------------------------------------------------

CONVERGENCE_RULE = ("The convergence claim's rule. Exponential convergence means the DE shrinks by a steady factor "
                    "each step near the surface, so (a) >= 90% of the last steps shrink it, (b) steps grow linearly "
                    "in log(1/eps) (R^2 >= 0.95), and (c) the slope is what the measured ratio predicts, ln 10 / "
                    "-ln(ratio) steps a decade, within a factor 2 (the ratio varies ray to ray). All three: holds; "
                    "(a) and (b) without (c), or either of (a) and (b) half-met (>= 50% shrinking, R^2 >= 0.9): "
                    "holds in part.")


def convergence_verdict(fraction_shrinking: float, r2: float, measured_per_decade: float = float("nan"),
                        predicted_per_decade: float = float("nan")) -> str:
    """:data:`CONVERGENCE_RULE`: (a) ``fraction_shrinking``, (b) ``r2``, (c) the measured and predicted
    steps per decade of eps."""
    geometric = fraction_shrinking >= 0.9 and r2 >= 0.95
    predicted = (np.isfinite(measured_per_decade) and np.isfinite(predicted_per_decade) and predicted_per_decade > 0
                 and 0.5 <= measured_per_decade / predicted_per_decade <= 2.0)
    if geometric and predicted:
        return HOLDS
    if geometric or fraction_shrinking >= 0.5 or r2 >= 0.9:
        return IN_PART
    return DOES_NOT_HOLD


def convergence(n: int = 8, size=(200, 200), plot_path=None, stride: int = 2, last: int = 5,
                eps_values=EPS_SWEEP) -> Measured:
    """Per-step DE ratio near the hit (the float64 numpy peer's tracer), and march steps per hit vs log10(1/eps)."""
    from renderers import march
    from renderers.peers.numpy_march import sphere_trace
    from scenes import Scene, de, default_camera

    scene = Scene(n, default_camera(*size))
    rows, cols = np.meshgrid(np.arange(0, size[1], stride), np.arange(0, size[0], stride), indexing="ij")
    cam = scene.camera
    dirs = cam.directions(rows.ravel(), cols.ravel()).reshape(-1, 3)
    # The numpy peer traces in float64 with march's rules and keeps every DE value along each ray.
    traced = sphere_trace(np.asarray(cam.eye, dtype=np.float64), dirs, n, 0.01 * cam.pixel_angle, 512, record=True)
    hit = traced["status"] == HIT
    d = traced["d"][hit]
    steps = traced["steps"][hit]
    # Ratios d_{k+1}/d_k over the last ``last`` steps of each hit ray.
    finals, per_ray_median, predicted = [], [], []
    points = np.asarray(cam.eye) + dirs[hit] * traced["t"][hit, None]
    normals = de.normal(points, n)
    cos = np.abs(np.einsum("ij,ij->i", normals, dirs[hit]))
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
    return Measured(details, f"d_(k+1)/d_k = {med:.2f} (median) over the last {last} steps; "
                             f"{fit['slope']:.1f} steps per decade of eps, R^2 = {fit['r2']:.3f}")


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


CONVERGENCE = Claim(
    "convergence", "000", SEED_CONVERGENCE, CONVERGENCE_RULE, RENDERS,
    measure=lambda inputs: convergence(n=4 if inputs.quick else 8, plot_path=inputs.picture("convergence.png")),
    judge=lambda d: convergence_verdict(number(d["fraction_ratios_in_0_1"]), number(d["fit_r2"]),
                                        number(d["steps_per_decade"]), number(d["steps_per_decade_predicted_from_ratio"])))
