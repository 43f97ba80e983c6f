"""``python -m compare bench``: pairs of kept renderers alternating, the floor, held frames; every target a row
saying met / missed / not decided / no target / not measured with its figure and interval, decided by a
t-test against the goal Holm-corrected over the targets. No speed is asserted."""
import dataclasses
import re

import numpy as np
import pytest

from compare.bench.targets import bench as targets
from compare.bench.targets import floors, realtime

VERDICTS = ("met", "missed", "not decided", "no target", "not measured")


def test_no_worse_uses_the_peers_interval_and_depth():
    peer = {"mismatch_pct": 1.0, "mismatch_ci95": [0.7, 1.4], "depth_rel_p99": 1e-4}
    assert targets.no_worse({"mismatch_pct": 1.3, "depth_rel_p99": 1e-4}, peer)
    assert not targets.no_worse({"mismatch_pct": 1.5, "depth_rel_p99": 1e-5}, peer)
    assert not targets.no_worse({"mismatch_pct": 0.5, "depth_rel_p99": 2e-4}, peer)


def test_a_pair_alternates_kept_renderers_and_reports_its_paired_ratio(gl_context):
    target = targets.Target("march", "peer-numpy-march", 2, 1.5, note="at equal error")
    r = {"kind": "pair", **targets.run_pair(target, (24, 16), repeats=3)}
    assert r["repeats"] == 3 and len(r["paired_ratios"]) == 3
    assert r["ratio"] == pytest.approx(np.median(r["paired_ratios"]))
    assert r["ratio_interval"] == [min(r["paired_ratios"]), max(r["paired_ratios"])]
    assert set(r["errors"]) == {"ours", "peer"} and "mismatch_pct" in r["errors"]["ours"]
    # At equal error our eps was tuned to the peer's error first, and the timed frames used it.
    assert r["matched"]["parameter"] == "eps" and r["ours_settings"]["eps"] == r["matched"]["value"]
    (decided,) = targets.decide([r])
    assert decided["decision"]["ratio"] == pytest.approx(np.exp(np.log(r["paired_ratios"]).mean()))
    row = targets.row(decided)
    assert row["goal"] == ">= 1.5x" and row["verdict"] in ("met", "missed", "not decided")
    assert re.fullmatch(r"[0-9.]+x \[[0-9.]+-[0-9.]+\], p\(Holm\) \S+", row["measured"]) and "ours' eps tuned from" in row["detail"]
    # The same pair with no goal is reported alike, as "no target".
    free = {"kind": "pair", **targets.run_pair(targets.Target("march", "peer-numpy-march", 1, None), (8, 8), 1)}
    assert targets.row(free)["verdict"] == "no target" and targets.row(free)["goal"] == "-"


def _pair(ratios, goal=2.0, held=True):
    return {"kind": "pair", "target": f"t{ratios[0]}", "goal": goal, "paired_ratios": ratios, "equal_error_held": held}


def test_a_target_is_met_or_missed_only_where_the_corrected_test_decides():
    met, missed, unclear, worse = targets.decide([
        _pair([2.5, 2.6, 2.4, 2.55, 2.5]), _pair([1.5, 1.6, 1.55, 1.52, 1.5]), _pair([1.6, 2.5, 1.8, 2.4, 2.1]),
        _pair([2.5, 2.6, 2.4, 2.55, 2.5], held=False)])
    assert [d["decision"]["verdict"] for d in (met, missed, unclear, worse)] == ["met", "missed", "not decided", "missed"]
    # Holm over the four: the smallest p-value is multiplied by 4.
    smallest = min((met, missed, unclear, worse), key=lambda d: d["decision"]["p"])
    assert smallest["decision"]["p_holm"] == pytest.approx(min(1.0, 4 * smallest["decision"]["p"]))
    # Alone, a pair a corrected family leaves undecided can be decided: the family is what changes it.
    alone = targets.decide([_pair([2.2, 2.3, 2.25, 2.2, 2.3])])[0]["decision"]
    with_others = targets.decide([_pair([2.2, 2.3, 2.25, 2.2, 2.3])] + [_pair([1.9, 2.1, 2.0, 1.95, 2.05]) for _ in range(30)])
    assert alone["verdict"] == "met" and with_others[0]["decision"]["p_holm"] > alone["p_holm"]
    # Held frames: met below 1.2x with no later setup, missed with any.
    held = {"kind": "held", "target": "h", "goal": 1.2, "call_over_span_values": [1.0, 1.01, 1.0, 1.02], "later_setups": 0}
    assert targets.decide([held])[0]["decision"]["verdict"] == "met"
    assert targets.decide([{**held, "later_setups": 1}])[0]["decision"]["verdict"] == "missed"


def _measured(floor_ms, render_ms):
    from compare.stats import spread

    """trace_floor.measure's record: the same-rays floor ``floor_ms``, the floor on every ray twice as long."""
    every = [2 * f for f in floor_ms]
    return {"n": 2, "same_rays_floor_ms": spread(floor_ms), "floor_ms": spread(every), "render_ms": spread(render_ms),
            "fraction_of_same_rays_floor": spread(floor_ms)["median"] / spread(render_ms)["median"],
            "round_same_rays_fractions": spread([f / r for f, r in zip(floor_ms, render_ms)]),
            "round_same_rays_fraction_values": [f / r for f, r in zip(floor_ms, render_ms)],
            "fraction_of_floor": spread(every)["median"] / spread(render_ms)["median"],
            "round_fraction_values": [f / r for f, r in zip(every, render_ms)], "same_rays": 12}


def test_the_floor_target_is_the_floors_median_over_ours(monkeypatch):
    from compare.bench.targets import trace_floor

    monkeypatch.setattr(trace_floor, "measure", lambda n, size, repeats: _measured([1.0, 1.0, 2.0], [2.0, 2.0, 2.0]))
    r = {"kind": "floor", **targets.run_floor(targets.FloorTarget(2), (16, 16), 3)}
    assert r["floor_s"] == pytest.approx(1e-3) and r["fraction"] == pytest.approx(0.5)
    assert r["fraction_interval"] == [0.5, 1.0]
    row = targets.row(targets.decide([r])[0])  # 0.5, 0.5, 1.0 against 0.7: three rounds this far apart decide nothing
    assert row["verdict"] == "not decided" and row["goal"] == ">= 0.7 of the floor" and "beyond it" in row["detail"]
    assert "on the 12 rays ours casts" in row["detail"] and "ours at 1.00 of it" in row["detail"]
    assert row["measured"].startswith(f"{np.exp(np.log([0.5, 0.5, 1.0]).mean()):.2f} of the floor [")
    monkeypatch.setattr(trace_floor, "measure", lambda n, size, repeats: _measured([1.0] * 5, [1.6, 1.62, 1.58, 1.61, 1.6]))
    r = targets.decide([{"kind": "floor", **targets.run_floor(targets.FloorTarget(2), (16, 16), 5)}])[0]
    assert r["decision"]["verdict"] == "missed"  # 0.62 a round, every round


def test_the_floor_target_measures_trace_against_the_native_floor():
    r = {"kind": "floor", **targets.run_floor(targets.FloorTarget(2), (24, 16), 2)}
    assert r["fraction"] == pytest.approx(r["measured"]["fraction_of_same_rays_floor"]) and r["fraction"] > 0
    assert r["all_rays_fraction"] == pytest.approx(r["measured"]["fraction_of_floor"])
    assert r["measured"]["cast_route"] == "compiled" and len(r["measured"]["round_fraction_values"]) == 2
    assert targets.row(targets.decide([r])[0])["verdict"] in VERDICTS


def test_held_frames_count_setups_and_the_call_over_the_span():
    one_shot = {"kind": "held", **targets.run_held(targets.HeldTarget("trace", 2), (16, 16), 3)}
    # The verdict is read off the counts: no setup after the first frame and the call within 1.2x the span.
    assert one_shot["later_frames"] == 3 and one_shot["first_setup_ran"]
    assert len(one_shot["call_over_span_values"]) == 3
    row = targets.row(targets.decide([one_shot])[0])
    assert row["verdict"] in ("met", "missed", "not decided") and f"setup on {one_shot['later_setups']} of 3 later frames" in row["measured"]
    pytest.importorskip("open3d", exc_type=ImportError)
    kept = targets.run_held(targets.HeldTarget("peer-open3d", 2), (16, 16), 3)
    assert kept["later_setups"] == 0 and kept["first_setup_ran"]


def test_every_kind_of_target_is_a_row_and_a_failure_says_why(monkeypatch):
    from compare.bench.targets import trace_floor

    monkeypatch.setattr(targets, "floors_of", lambda size, trace_levels=(): {})
    monkeypatch.setattr(trace_floor, "measure", lambda *a: (_ for _ in ()).throw(RuntimeError("no C compiler")))
    missing = targets.Target("trace", "peer-trimesh", 1, 1.8)
    monkeypatch.setattr(targets, "run_pair", lambda *a: (_ for _ in ()).throw(RuntimeError("peer not here")))
    ablation = realtime.Ablation("trace", "the compiled kernel", {"cast": "embreex"}, 1)
    record = targets.run([missing], (8, 8), 1, floor_targets=[targets.FloorTarget(1)],
                         held_targets=[targets.HeldTarget("trace", 1)],
                         realtime_targets=[realtime.RealtimeTarget("trace", 1)], ablations=[ablation])
    rows = targets.table(record)
    assert [r["target"] for r in rows] == [missing.label, "trace vs Embree's native floor on the same rays at n = 1",
                                            "trace: frames after the first of a held level at n = 1",
                                            "trace: kept frames per second with colour at n = 1", ablation.label]
    assert rows[3]["goal"] == ">= 60 fps" and rows[4]["verdict"] == "no target"
    assert rows[0]["verdict"] == "not measured" and "RuntimeError: peer not here" in rows[0]["measured"]
    assert rows[1]["verdict"] == "not measured" and "RuntimeError: no C compiler" in rows[1]["measured"]
    assert all(r["verdict"] in VERDICTS and r["measured"] for r in rows)
    assert "paired ratios" in record["intervals"] and "Holm" in record["intervals"]


def test_real_time_frames_are_decided_on_their_rates_and_say_their_sustained_fps():
    r = {"kind": "realtime", **realtime.run_realtime(realtime.RealtimeTarget("march", 2), (24, 16), 1, frames=4)}
    assert len(r["fps_values"]) == 4 and r["later_setups"] == 0
    assert r["sustained_fps"] == pytest.approx(4 / sum(1 / f for f in r["fps_values"]))
    (decided,) = targets.decide([r])
    assert decided["decision"]["ratio"] == pytest.approx(np.exp(np.log(r["fps_values"]).mean()))
    slow = targets.decide([{**r, "fps_values": [30.0, 31.0, 29.5, 30.2, 30.8]}])[0]
    assert slow["decision"]["verdict"] == "missed"
    fast = targets.decide([{**r, "fps_values": [90.0, 91.0, 89.5, 90.2, 90.8]}])[0]
    assert fast["decision"]["verdict"] == "met" and targets.row(fast)["measured"].startswith("90")


def test_an_ablation_times_both_sides_on_the_same_cameras_and_says_whether_the_frames_are_the_same():
    ablation = realtime.Ablation("march", "4-ray packets", {"packet": 1}, 2)
    r = {"kind": "ablation", **realtime.run_ablation(ablation, (24, 16), 1, frames=3)}
    assert len(r["paired_ratios"]) == 3 and r["same_frames"] == 3  # packets march the same rays
    row = targets.row(targets.decide([r])[0])
    assert row["verdict"] == "no target" and "same frames on all 3" in row["detail"]
    assert "frames differ on 2 of 3" in targets.row(targets.decide([{**r, "same_frames": 1}])[0])["detail"]


def test_same_frame_sees_one_changed_value():
    import renderers
    from scenes import Scene, default_camera

    frame = renderers.render("march", Scene(2, default_camera(16, 12)))
    assert realtime.same_frame(frame, frame)
    for name in realtime.FRAME_ARRAYS:
        other = dataclasses.replace(frame, **{name: getattr(frame, name).copy()})
        changed = getattr(other, name)
        changed.flat[5] = changed.flat[5] + 1 if np.isfinite(changed.flat[5]) else 0  # a miss's depth is inf
        assert not realtime.same_frame(frame, other), name


def test_every_target_names_a_registered_pair_and_the_issues_targets_are_there():
    from renderers import METHODS, OURS

    for t in targets.TARGETS:
        assert t.ours in METHODS and t.peer in METHODS and (t.ratio is None or t.ratio > 1)
    assert {t.label for t in targets.QUICK_TARGETS} <= {t.label for t in targets.TARGETS}
    goals = {(t.ours, t.peer, t.n, tuple(t.ours_settings.items())): t.ratio for t in targets.TARGETS}
    for n in (8, 10):
        assert goals[("trace", "peer-open3d", n, ())] == 2.0 and goals[("raster", "peer-pyrender", n, ())] == 2.5
    assert goals[("march", "peer-glsl-march", 10, ())] == goals[("march", "peer-glsl-march", 10, (("eps", 0.5),))] == 2.0
    assert {t.n for t in targets.FLOOR_TARGETS} == {8, 10} and all(t.fraction == 0.7 for t in targets.FLOOR_TARGETS)
    assert {t.method for t in targets.HELD_TARGETS} == set(OURS) and all(t.ratio == 1.2 for t in targets.HELD_TARGETS)
    for peer in ("peer-mitsuba", "peer-numba-march", "peer-vtk"):  # the stronger peers join, reported
        assert any(t.peer == peer for t in targets.TARGETS)


def test_each_floor_row_gives_the_same_work_and_the_plain_floor_and_old_records_say_so():
    record = {"floors": {"march": {"n": 10, "fraction_of_floor": 0.2, "fraction_of_divergent_floor": 0.5},
                         "raster": {"n": 8, "fraction_of_floor": 0.3, "same_triangles": {"fraction_of_floor": 0.6}},
                         "trace": {"n": 8, "fraction_of_floor": 1.1, "fraction_of_same_rays_floor": 0.75}}}
    rows = {r["technique"]: r for r in targets.floor_rows(record)}
    assert [rows[t]["fraction of the floor on the same work"] for t in ("march", "raster", "trace")] == ["0.50", "0.60", "0.75"]
    assert [rows[t]["fraction of the plain floor"] for t in ("march", "raster", "trace")] == ["0.20", "0.30", "1.10"]
    old = {"floors": {t: {"n": 8, "fraction_of_floor": 0.5} for t in ("march", "raster", "trace")}}
    assert {r["fraction of the floor on the same work"] for r in targets.floor_rows(old)} == {"-"}


def test_floors_are_positive_throughputs(gl_context):
    from scenes import Scene, default_camera

    assert floors.gl_flops(size=(32, 32), iterations=64, repeats=1)["flops_per_s"] > 0
    assert floors.numpy_flops(side=64, repeats=1)["flops_per_s"] > 0
    scene = Scene(3, default_camera(32, 32))
    assert floors.raster_ceiling(scene, repeats=1)["triangles"] == 4 * 4**3
    assert floors.embree_rays(scene, repeats=1)["rays"] == 32 * 32
    # The march floor counts every DE evaluation's folds: more folds, more time.
    assert floors.march_floor(1000, 10, 900, 1e9) > floors.march_floor(1000, 5, 900, 1e9) > 0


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
    from compare.bench.targets import trace_floor

    r = trace_floor.measure(2, size=(24, 16), repeats=2)
    assert r["fraction_of_floor"] == pytest.approx(r["floor_ms"]["median"] / r["render_ms"]["median"])
    assert r["goal"] == trace_floor.GOAL and r["cast_route"] == "compiled" and "met" not in r  # decided by targets
    assert len(r["round_fraction_values"]) == 2
