"""The seeds' claims (compare.bench.claims.seeds, march_claims, cost_claims): the measurements at small
sizes, each judged by its claim's rule, and the sweep fits on synthetic records."""
import math

import numpy as np
import pytest

from compare.bench.claims import costs as cost_claims
from compare.bench.claims import march as march_claims
from compare.bench.claims import reference_ao
from compare.bench.claims import seeds as seed_claims
from compare.bench.claims.protocol import SEED_OUTCOMES, Measured
from scenes import Scene, default_camera


def _shape(claim, measured):
    """The claim's row of ``measured``: its rule's verdict, the seed's words and a figure."""
    assert isinstance(measured, Measured) and isinstance(measured.numbers, dict)
    row = claim.row(measured)
    assert row["verdict"] in SEED_OUTCOMES and row["verdict"] == claim.verdict(measured.numbers)
    assert isinstance(row["claim"], str) and row["claim"] and row["rule"]
    assert isinstance(row["figure"], str) and row["figure"]
    return row


# --- triangles ---------------------------------------------------------------

@pytest.mark.parametrize("n", [0, 1, 3, 6])
def test_triangle_counts_match_the_built_mesh(n):
    r = seed_claims.triangles(n)
    _shape(seed_claims.TRIANGLES, r)
    d = r.numbers
    assert d["tetrahedra"] == 4**n and d["triangles"] == 4 * 4**n
    assert d["mesh_faces"] == 4 * 4**n and d["mesh_vertices"] == 2 * 4**n + 2 and d["mesh_matches_counts"]


def test_ten_iterations_are_a_million_tetrahedra_not_triangles():
    r = seed_claims.triangles(10, build=False)  # counts only: the 4M-face build is exercised at small n above
    assert r.numbers["tetrahedra"] == 1_048_576
    assert r.numbers["triangles"] == 4_194_304
    assert _shape(seed_claims.TRIANGLES, r)["verdict"] == "holds in part"
    assert "1,048,576" in r.figure and "4,194,304" in r.figure


# --- DE bound ----------------------------------------------------------------

def test_de_bound_small():
    r = seed_claims.de_bound(n=3, samples=600)
    assert _shape(seed_claims.DE_BOUND, r)["verdict"] == "holds"
    assert r.numbers["over_estimates"] == 0
    assert r.numbers["overall"]["planes"]["max"] <= 1 + 1e-6


# --- AO ----------------------------------------------------------------------
# (the hemisphere sampler and the occlusion query are tested with them: tests/renderers/test_samplers.py, test_embree.py)

def test_ambient_occlusion_small(gl_context, tmp_path):
    plot = tmp_path / "ao.png"
    r = seed_claims.ambient_occlusion(n=3, size=(48, 48), rays_per_pixel=8, plot_path=plot)
    row = _shape(seed_claims.AMBIENT_OCCLUSION, r)
    d = r.numbers
    assert d["pixels_both_hit"] > 100
    assert 0.0 <= d["ao_min"] <= d["ao_mean"] <= 1.0
    for key in ("spearman_steps_vs_occlusion", "pearson_steps_vs_occlusion", "spearman_depth_vs_occlusion"):
        assert math.isfinite(d[key]) and -1 <= d[key] <= 1
    assert row["verdict"] == seed_claims.ao_verdict(d["spearman_steps_vs_occlusion"], d["spearman_depth_vs_occlusion"])
    assert plot.stat().st_size > 1000


def test_claim_rules_give_each_outcome():
    assert [seed_claims.ao_verdict(rho, 0.1) for rho in (0.7, 0.35, 0.2, float("nan"))] == [
        "holds", "holds in part", "does not hold", "does not hold"]
    assert seed_claims.ao_verdict(0.7, baseline=0.8) == "does not hold"  # depth alone explains it better
    assert [seed_claims.convergence_verdict(f, r2, m, p) for f, r2, m, p in (
        (0.95, 0.99, 3.0, 3.1), (0.95, 0.99, 5.5, 2.0), (0.95, 0.5, 3, 3), (0.2, 0.92, 3, 3), (0.2, 0.3, 3, 3))] == [
        "holds", "holds in part", "holds in part", "holds in part", "does not hold"]
    assert [seed_claims.triangles_verdict(t, 4 * t) for t in (1_048_576, 300_000)] == ["holds in part", "does not hold"]
    assert seed_claims.triangles_verdict(250_000, 1_000_000) == "holds"
    assert [seed_claims.de_bound_verdict(k) for k in (0, 1)] == ["holds", "does not hold"]


def test_ao_map_range_and_mask():
    scene = Scene(2, default_camera(40, 40))
    ao, frame = reference_ao.ao_map(scene, rays_per_pixel=8)
    hit = frame.status == 1
    assert np.isnan(ao[~hit]).all()
    assert ((ao[hit] >= 0) & (ao[hit] <= 1)).all()
    # 8 rays: AO is a multiple of 1/8.
    assert np.allclose(ao[hit] * 8, np.round(ao[hit] * 8))


# --- convergence -------------------------------------------------------------

def test_the_float64_tracer_records_a_constant_ratio_on_a_plane():
    from renderers.peers.numpy_march import sphere_trace

    cam = default_camera(32, 32)
    out = sphere_trace(np.asarray(cam.eye, dtype=np.float64), cam.directions(np.array([16]), np.array([16])), 0,
                       0.01 * cam.pixel_angle, 512, record=True)  # what the convergence claim traces
    assert out["status"][0] == 1
    seq = out["d"][0, : out["steps"][0]]
    assert np.isnan(out["d"][0, out["steps"][0]:]).all()
    r = seq[1:] / seq[:-1]
    assert ((r > 0) & (r < 1)).all()
    # Level 0 at the image centre: a single face, approached geometrically at a constant ratio.
    assert np.ptp(r[-3:]) < 1e-9


def test_convergence_small(gl_context, tmp_path):
    plot = tmp_path / "conv.png"
    r = seed_claims.convergence(n=3, size=(48, 48), stride=2, eps_values=(1.0, 0.1, 0.01), plot_path=plot)
    row = _shape(seed_claims.CONVERGENCE, r)
    d = r.numbers
    assert d["hit_rays"] > 20
    assert 0 < d["ratio_median"] < 1
    assert d["fraction_ratios_in_0_1"] > 0.8
    assert d["steps_per_decade"] > 0 and 0 <= d["fit_r2"] <= 1
    steps = d["mean_steps_per_hit_march"]
    assert steps == sorted(steps)  # smaller eps, more steps
    assert row["verdict"] == seed_claims.convergence_verdict(d["fraction_ratios_in_0_1"], d["fit_r2"],
                                                             d["steps_per_decade"],
                                                             d["steps_per_decade_predicted_from_ratio"])
    assert plot.stat().st_size > 1000


# --- costs from pooled sweep records (synthetic) --------------------------------

def _record(method, n, seconds, setup=None, group="cost", settings=None, ok=True, noise=0.05):
    setup = seconds / 2 if setup is None else setup

    def timing(v):  # ten processes spread evenly over +-noise, as the sweep pools them
        medians = [v * (1 + noise * k / 4.5) for k in np.arange(-4.5, 5)]
        return {"median": v, "center": v, "min": v * (1 - noise), "max": v * (1 + noise),
                "ci95": [v * (1 - noise / 3), v * (1 + noise / 3)], "process_medians": medians}

    return {"spec": {"method": method, "n": n, "size": [600, 600], "settings": settings or {}, "group": group},
            "ok": ok, "timing": {"render_s": timing(seconds), "setup_s": timing(setup),
                                 "total_s": timing(seconds + setup)},
            "triangles": 0 if method == "march" else 4 * 4**n, "scene_bytes": 0, "peak_rss_bytes": 0, "de_evals": 0}


def _synthetic():
    recs = []
    for n in range(0, 10):
        recs.append(_record("raster", n, 1e-3 + 2e-6 * 4**n, setup=1e-7 * 4**n))
        recs.append(_record("trace", n, 3e-6 * 4**n))
    for n in range(0, 17):
        recs.append(_record("march", n, 0.05 + 0.004 * n, setup=0.02))
    # Noise the fits must ignore: failed cases and other groups.
    recs.append(_record("trace", 9, 1e3, ok=False))
    recs.append(_record("march", 8, 1e3, group="pareto", settings={"eps": 1.0}))
    for n, eps in ((0, 0.4), (12, 0.001)):  # march at one error budget, each level at its own eps
        r = _record("march", n, 0.05 + 0.004 * n, setup=0.02, group="matched", settings={"eps": eps})
        r["spec"]["match"] = {"mismatch_pct": 0.25, "depth_rel_p99": 0.01, "tuned_from": 0.01, "reached": True}
        r["error"] = {"mismatch_pct": 0.225, "depth_rel_p99": 0.005, "samples": 4000}
        recs.append(r)
    return recs


def test_cost_fit_separates_fixed_cost_and_cost_per_triangle():
    from compare.bench.report import costs

    f = costs.fits(_synthetic())
    raster = f["raster"]["render_s"]
    assert raster["per"] == "triangle"
    assert raster["fixed_s"] == pytest.approx(1e-3, rel=1e-6) and raster["rate_s"] == pytest.approx(2e-6 / 4, rel=1e-6)
    # every level but the highest carries the fit; the highest is held out, and the exact model predicts it
    assert raster["max_abs_residual"] < 1e-9 and [r["n"] for r in raster["residuals"]] == list(range(9))
    assert raster["held_out"]["n"] == 9 and abs(raster["held_out"]["rel"]) < 1e-9
    march = f["march"]["render_s"]
    assert march["per"] == "level" and march["rate_s"] == pytest.approx(0.004) and march["fixed_s"] == pytest.approx(0.05)


def test_no_fit_is_drawn_through_fewer_levels_than_the_rules_ask_for():
    from compare.bench import rules
    from compare.bench.report import costs

    rows = [{"n": n, "median": 1e-3 + 5e-7 * 4 * 4**n, "triangles": 4 * 4**n} for n in range(rules.FIT_MIN_LEVELS)]
    found = costs.fit(rows, "triangle")
    assert not found["residuals"] and found["held_out"] is None and "held out" in found["reason"]
    assert costs.fit(rows + [{"n": 9, "median": 1e-3 + 5e-7 * 4 * 4**9, "triangles": 4 * 4**9}], "triangle")["residuals"]
    # A wrong model is caught by the held-out level: a mesh whose cost jumps at its last level misses the prediction.
    jumped = rows + [{"n": 9, "median": 10 * (1e-3 + 5e-7 * 4 * 4**9), "triangles": 4 * 4**9}]
    assert costs.fit(jumped, "triangle")["held_out"]["rel"] > 0.8


def _crossover(recs, method, key="total_s"):
    from compare.bench.report import costs, verdicts

    return costs.crossover(recs, method, key, decisions=verdicts.of(recs))


def test_crossover_needs_a_corrected_test():
    from compare.bench.report import costs

    recs = _synthetic()
    c = _crossover(recs, "trace")
    # march total 0.07 + 0.004 n against trace 4.5e-6 * 4^n (ten processes within 5%): separated from n = 8 on.
    assert c["crossover_n"] == 8 and c["levels"] == list(range(10))
    assert "from n = 8 on" in costs.sentence(c, "trace")
    # Spread trace's processes at n = 8 over march's: that level is not decided, the crossover moves up.
    march8 = next(r for r in recs if r["spec"]["method"] == "march" and r["spec"]["n"] == 8)
    mixed = [0.5 * v for v in march8["timing"]["total_s"]["process_medians"][::2]] + [
        2 * v for v in march8["timing"]["total_s"]["process_medians"][1::2]]
    wide = [dict(r, timing={**r["timing"], "total_s": {**r["timing"]["total_s"], "process_medians": mixed}})
            if r["spec"]["method"] == "trace" and r["spec"]["n"] == 8 else r for r in recs]
    c = _crossover(wide, "trace")
    assert c["verdicts"][8] == "not decided" and c["crossover_n"] == 9
    assert "not decided at n = 8" in costs.sentence(c, "trace")
    # The mesh always faster: no crossover.
    only_small = [r for r in recs if r["spec"]["method"] == "march" or r["spec"]["n"] <= 6]
    assert _crossover(only_small, "trace")["crossover_n"] is None
    # Three processes a side: no corrected test can decide, so nothing is called faster.
    few = [dict(r, timing={k: {**t, "process_medians": t["process_medians"][:3]} for k, t in r["timing"].items()})
           for r in recs]
    assert set(_crossover(few, "trace")["verdicts"]) == {"not decided"}


def test_march_cost_claim_rule_gives_each_outcome():
    assert cost_claims.march_cost_verdict(True, True, False, 1.5, 4.0) == "holds"
    assert cost_claims.march_cost_verdict(True, False, True, 1.2, 4.0) == "holds in part"
    assert cost_claims.march_cost_verdict(True, False, True, 3.0, 4.0) == "does not hold"
    # Neither equivalent nor decided slower: noise is no support either way.
    assert cost_claims.march_cost_verdict(True, False, False, 1.0, 4.0) == "not decided"
    # A level whose error misses the budget: the levels are not compared at one error, nothing is decided.
    assert cost_claims.march_cost_verdict(False, True, False, 1.5, 4.0) == "not decided"
    r = cost_claims.march_cost_vs_triangles(_synthetic())
    # 0.05 + 0.004 n at the matched levels 0 and 12 grows x1.06 a level (decided slower), far below sqrt(4): in part.
    assert _shape(cost_claims.MARCH_COST, r)["verdict"] == "holds in part"
    assert r.numbers["levels"] == [0, 12] and r.numbers["within_budget"]
    assert [e["eps"] for e in r.numbers["ends"]] == [0.4, 0.001]


def test_speed_claim_rules_give_each_outcome():
    assert [cost_claims.ray_tracing_slow_verdict(s, v) for s, v in (
        (["slower", "slower"], "slower"), (["slower", "slower"], "faster"), (["faster", "slower"], "slower"),
        (["slower", "not decided"], "slower"), (["slower", "slower"], "not decided"))] == [
        "holds", "holds in part", "does not hold", "not decided", "not decided"]
    assert [cost_claims.real_time_verdict(r, o) for r, o in ((8, [6, None]), (4, [6, 2]), (None, [6, 3]))] == [
        "holds", "holds in part", "does not hold"]
    assert [cost_claims.better_estimate_verdict(f, t) for f, t in ((True, "faster"), (True, "slower"),
                                                                   (True, "not decided"), (False, "faster"))] == [
        "holds", "holds in part", "not decided", "does not hold"]


def test_speed_claims_read_the_synthetic_sweep():
    recs = _synthetic()
    slow = cost_claims.ray_tracing_slow(recs)
    # n = 9: trace total 3e-6*4^9*1.5 = 1.18 s is the slowest; its render 0.79 s is slower than march's 0.086 s.
    assert slow.numbers["n"] == 9 and _shape(cost_claims.RAY_TRACING_SLOW, slow)["verdict"] == "holds"
    # The real-time claim is judged on the camera path (tests/bench/test_camera_path.py), not on these spans.
    assert cost_claims.REAL_TIME.source == "camera-path record"


# --- fixed steps and min-of-N (seed 000, seed 001) ---------------------------

def test_fixed_step_rule_gives_each_outcome():
    big = 2 * march_claims.INEFFICIENT_FACTOR
    assert [march_claims.fixed_step_verdict(w, s, t) for w, s, t in (
        (True, big, big),                              # worse at equal cost, an order costlier at equal error
        (True, 2.0, 2.0),                              # worse at equal cost only
        (False, big, 0.5 * march_claims.INEFFICIENT_FACTOR),  # costlier at equal error, not worse at equal cost
        (False, 1.0, 1.0),                             # no worse and no costlier
        (False, float("nan"), float("nan")),
    )] == ["holds", "holds in part", "holds in part", "does not hold", "does not hold"]


def test_min_of_n_rule_gives_each_outcome():
    fast, slow = 1.5 * march_claims.MIN_OF_N_GROWTH, 0.5 * march_claims.MIN_OF_N_GROWTH
    assert [march_claims.min_of_n_verdict(g, s) for g, s in ((fast, True), (fast, False), (slow, True), (slow, False),
                                                             (float("nan"), False))] == [
        "holds", "holds in part", "holds in part", "does not hold", "does not hold"]


def test_fixed_step_claim_small(gl_context):
    r = march_claims.fixed_step(n=3, size=(48, 40), smallest=2e-3, repeats=1)
    row = _shape(march_claims.FIXED_STEP, r)
    assert row["rule"] == march_claims.FIXED_STEP_RULE
    d = r.numbers
    steps = [row["mean_steps"] for row in d["sweep"]]
    assert steps == sorted(steps) and d["sweep"][-1]["fixed_step"] >= 2e-3  # halving steps: more of them
    # At sphere tracing's cost the fixed step lies inside the sweep, and its steps are near sphere tracing's.
    assert d["sweep"][-1]["fixed_step"] <= d["equal_cost"]["fixed_step"] <= d["sweep"][0]["fixed_step"]
    assert d["equal_cost"]["mean_steps"] == pytest.approx(d["sphere"]["mean_steps"], rel=0.5)
    assert row["verdict"] == march_claims.fixed_step_verdict(d["worse_at_equal_cost"], d["steps_ratio_at_equal_error"],
                                                             d["time_ratio_at_equal_error"])


def test_min_of_n_claim_small(gl_context):
    r = march_claims.min_of_n(levels=(0, 1, 2, 3), size=(96, 80), budget=1 << 16, repeats=1)
    row = _shape(march_claims.MIN_OF_N, r)
    assert row["rule"] == march_claims.MIN_OF_N_RULE
    rows = r.numbers["levels"]
    assert [row["n"] for row in rows] == [0, 1, 2, 3]
    assert not rows[0]["sampled"] and rows[-1]["sampled"]  # 96x80 x 64 tetrahedra is past the budget
    for row in rows:
        w, h = row["sample_size"]
        assert w <= 96 and h <= 80 and (w * h * 4 ** row["n"] <= 1 << 16 or march_claims.min_sample_side() in (w, h))
        assert row["same_status_sampled"] >= 0.99  # the same DE values: the same picture
    assert _shape(march_claims.MIN_OF_N, r)["verdict"] == march_claims.min_of_n_verdict(
        r.numbers["growth_per_level"], r.numbers["slower_than_trace_at_top"])


def test_min_of_n_samples_fewer_rays_as_the_tetrahedra_multiply():
    assert march_claims.sample_size((200, 100), 0, 1 << 22) == (200, 100)
    w, h = march_claims.sample_size((200, 100), 5, 1 << 24)
    assert w / h == pytest.approx(2, rel=0.05) and w * h * 4**5 <= 1 << 24 and w < 200
    low = march_claims.min_sample_side()
    assert march_claims.sample_size((200, 100), 9, 1) == (low, low)  # enough work groups for every core
    assert march_claims.sample_size((low // 2, low // 2), 9, 1) == (low // 2, low // 2)  # never above the size asked
