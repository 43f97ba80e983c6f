"""``python -m compare bench``: pairs rendered alternately, ratios against targets, floors; no speed asserted."""
import numpy as np
import pytest

from compare.bench import floors, targets


def test_no_worse_uses_the_peers_interval_and_depth():
    peer = {"mismatch_pct": 1.0, "mismatch_ci95": [0.7, 1.4], "depth_rel_p99": 1e-4}
    assert targets.no_worse({"mismatch_pct": 1.3, "depth_rel_p99": 1e-4}, peer)
    assert not targets.no_worse({"mismatch_pct": 1.5, "depth_rel_p99": 1e-5}, peer)
    assert not targets.no_worse({"mismatch_pct": 0.5, "depth_rel_p99": 2e-4}, peer)


def test_a_pair_alternates_and_reports_its_ratio_and_goal(gl_context):
    target = targets.Target("march", "peer-numpy-march", 2, 1.5, note="at equal error")
    r = targets.run_pair(target, (24, 16), repeats=2)
    assert r["repeats"] == 2 and r["ours"]["min"] <= r["ours"]["median"] <= r["ours"]["max"]
    assert r["ratio"] == pytest.approx(r["peer"]["median"] / r["ours"]["median"])
    assert r["met"] == (r["ratio"] >= 1.5 and r["equal_error_held"])
    assert set(r["errors"]) == {"ours", "peer"} and "mismatch_pct" in r["errors"]["ours"]
    row = targets.table({"pairs": [r]})[0]
    assert row["goal"] == 1.5 and row["met"] in ("met", "NOT met")


def test_floors_are_positive_throughputs(gl_context):
    from scenes import Scene, default_camera

    assert floors.gl_flops(size=(32, 32), iterations=64, repeats=1)["flops_per_s"] > 0
    assert floors.numpy_flops(side=64, repeats=1)["flops_per_s"] > 0
    scene = Scene(3, default_camera(32, 32))
    assert floors.raster_ceiling(scene, repeats=1)["triangles"] == 4 * 4**3
    assert floors.embree_rays(scene, repeats=1)["rays"] == 32 * 32
    # The march floor counts every DE evaluation's folds: more folds, more time.
    assert floors.march_floor(1000, 10, 900, 1e9) > floors.march_floor(1000, 5, 900, 1e9) > 0


def test_every_target_names_a_registered_pair():
    from renderers import METHODS

    for t in targets.TARGETS:
        assert t.ours in METHODS and t.peer in METHODS and t.ratio > 1
    assert {t.label for t in targets.QUICK_TARGETS} <= {t.label for t in targets.TARGETS}


def test_the_embree_floor_casts_the_cameras_rays():
    from compare import tolerances as tol
    from renderers import render
    from scenes import Scene, default_camera

    scene = Scene(3, default_camera(40, 30))
    floor = floors.embree_native(scene, threads=2, repeats=2)
    assert floor["rays"] == 40 * 30 and floor["min_ms"] <= floor["median_ms"] <= floor["max_ms"]
    # Its rays are the camera's, made in float32: they hit where trace's do but at edges, at the same distance.
    frame = render("trace", scene)
    hits = floors.EmbreeFloor(3).frame(scene.camera, 2)
    hit = frame.hit.reshape(-1)
    assert hit.any() and np.sum((hits["prim"] >= 0) != hit) <= tol.EDGE_MISMATCH_FRACTION * hit.size
    both = (hits["prim"] >= 0) & hit
    assert np.allclose(hits["tfar"][both], frame.depth.reshape(-1)[both], rtol=tol.TRACE_DEPTH_REL, atol=0)


def test_trace_against_its_floor_reports_the_fraction_and_the_goal():
    from compare.bench import trace_floor

    r = trace_floor.measure(2, size=(24, 16), repeats=2)
    assert r["fraction_of_floor"] == pytest.approx(r["floor_ms"]["median"] / r["render_ms"]["median"])
    assert r["met"] == (r["fraction_of_floor"] >= trace_floor.GOAL) and r["cast_route"] == "compiled"
    row = trace_floor.rows({"levels": [r]})[0]
    assert row["met"] in ("met", "NOT met") and "n = 2" in row["target"]
