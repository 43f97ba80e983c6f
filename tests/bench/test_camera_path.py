"""The camera-path benchmark: an orbit of frames through a kept renderer, runs in fresh processes under cold and
warm caches, pooled into totals, sustained fps and crossovers; the real-time claim read from it."""
import json
import math

import numpy as np
import pytest

from compare.bench.claims import costs as cost_claims
from compare.bench.claims.protocol import NOT_MEASURED, Inputs
from compare.bench.path import camera_path
from compare.bench.path import summary as path_summary
from scenes import default_camera


def test_the_orbit_is_a_full_turn_from_the_default_eye():
    cameras = camera_path.orbit(8, 30, 20)
    home = default_camera(30, 20)
    assert len(cameras) == 8 and np.allclose(cameras[0].eye, home.eye)
    radius = [math.hypot(c.eye[0], c.eye[2]) for c in cameras]
    assert np.allclose(radius, radius[0]) and all(c.eye[1] == home.eye[1] and c.size == (30, 20) for c in cameras)
    angles = np.unwrap([math.atan2(c.eye[2], c.eye[0]) for c in cameras])
    assert np.allclose(np.diff(angles), 2 * math.pi / 8)


def test_the_grids_hold_each_technique_level_and_label():
    full = camera_path.grid()
    assert {s["method"] for s in full} == set(camera_path.OURS + camera_path.KEPT_PEERS)
    assert {s["n"] for s in full} == set(range(6, 13)) and {s["frames"] for s in full} == {100}
    assert {s["label"] for s in full} == {"cold", "warm"} and len(full) == 7 * 7 * 2
    quick = camera_path.grid(quick=True, methods=("trace",), levels=(1,), frames=4, size=(8, 8))
    assert quick == [{"method": "trace", "n": 1, "size": [8, 8], "frames": 4, "label": label,
                      "budget_s": camera_path.QUICK["budget_s"]} for label in ("cold", "warm")]


def test_a_run_records_every_frame_and_stops_at_its_budget():
    spec = {"method": "trace", "n": 1, "size": [16, 16], "frames": 4, "label": "cold", "budget_s": 60}
    run = camera_path.run_path(spec)
    assert run["frames_done"] == 4 and not run["cut_short"] and run["renderer"] != "OneShot"
    assert run["frames"]["setup_ran"] == [True, False, False, False]  # trace keeps its level
    for key in ("call_s", "render_s", "setup_s", "setup_ran"):
        assert len(run["frames"][key]) == 4
    assert all(c >= r for c, r in zip(run["frames"]["call_s"], run["frames"]["render_s"]))
    assert run["frames"]["setup_ran"][0] and "mesh_build_s" in run["first_setup_parts"]
    cut = camera_path.run_path({**spec, "budget_s": 0})
    assert cut["cut_short"] and cut["frames_done"] == 1


def test_runs_go_in_fresh_processes_cold_and_warm_and_resume(tmp_path):
    specs = camera_path.grid(methods=("march", "trace"), levels=(1,), frames=3, size=(16, 16))
    records = camera_path.run(tmp_path, specs, rounds=1)
    assert sorted((r["spec"]["method"], r["spec"]["label"]) for r in records) == [
        ("march", "cold"), ("march", "warm"), ("trace", "cold"), ("trace", "warm")]
    assert all(r["ok"] and r["frames_done"] == 3 for r in records), records
    by_label = {r["spec"]["label"]: r for r in records if r["spec"]["method"] == "march"}
    assert by_label["cold"]["env"]["MESA_SHADER_CACHE_DISABLE"] == "true"
    assert by_label["warm"]["env"]["MESA_SHADER_CACHE_DISABLE"] == "false"
    assert by_label["warm"]["env"]["MESA_SHADER_CACHE_DIR"] == str(tmp_path / "caches" / "mesa")
    assert by_label["cold"]["env"]["DRJIT_CACHE_DIR"] != by_label["warm"]["env"]["DRJIT_CACHE_DIR"]
    lines = [json.loads(line) for line in (tmp_path / camera_path.RESULTS).read_text().splitlines()]
    primed = [r for r in lines if r.get("priming")]
    assert len(primed) == 2 and all(r["spec"]["frames"] == 1 and r["spec"]["label"] == "warm" for r in primed)
    assert any((tmp_path / "caches" / "mesa").iterdir())  # the warm runs' shader cache was filled
    again = camera_path.run(tmp_path, specs, rounds=1)
    assert len(again) == 4 and len((tmp_path / camera_path.RESULTS).read_text().splitlines()) == len(lines)


def synthetic(method, n, still, frame, rounds=3, frames=10, label="cold", renderer="Kept", span=0.5):
    """Runs whose first frame costs ``still`` (setup ``still - frame``) and each later one ``frame``, round r
    slower by r %."""
    return [{"ok": True, "round": r, "spec": {"method": method, "n": n, "size": [64, 64], "label": label,
                                               "frames": frames},
             "open_s": 0.0, "frames_done": frames, "renderer": renderer, "cut_short": False,
             "frames": {"call_s": [still * (1 + 0.01 * r)] + [frame * (1 + 0.01 * r)] * (frames - 1),
                        "render_s": [still * span] + [frame * span * (1 + 0.01 * r)] * (frames - 1),
                        "setup_s": [(still - frame) * (1 + 0.01 * r)] + [0.0] * (frames - 1),
                        "setup_ran": [True] + [False] * (frames - 1)}} for r in range(rounds)]


def test_the_summary_pools_rounds_as_processes():
    from scipy.stats import gmean

    (s,) = path_summary.summarise(synthetic("march", 5, still=1.0, frame=0.01))
    slower = 1 + 0.01 * np.arange(3)  # round r's factor
    assert s["rounds"] == 3 and s["later_setups"] == 0 and s["later_frames"] == 27
    assert s["total"][1]["center"] == pytest.approx(gmean(slower))
    assert s["total"][10]["center"] == pytest.approx(gmean(slower * (1 + 9 * 0.01)))
    assert 100 not in s["total"]  # ten frames run: the 100-frame path is not measured
    assert s["fps_call"]["center"] == pytest.approx(gmean(1 / (0.01 * slower))) and s["fps_call"]["frames"] == 27
    assert s["fps_span"]["center"] == pytest.approx(gmean(1 / (0.005 * slower)))
    low, high = s["fps_call"]["ci95"]
    assert low < s["fps_call"]["center"] < high and s["setup"]["center"] == pytest.approx(gmean(0.99 * slower))
    row = path_summary.rows([s])[0]
    assert row["later setups"] == "0/27" and row["F=100"] == "-" and "[" in row["fps with colour (calls)"]


def test_the_crossover_is_where_the_lead_changes_decided_as_one_family():
    summaries = path_summary.summarise(synthetic("march", 5, still=1.0, frame=0.01, rounds=10)
                                       + synthetic("raster", 5, still=0.1, frame=0.1, rounds=10))
    (c,) = path_summary.crossovers(summaries)
    # march: 1.0 + 0.01 (F - 1); raster: 0.1 + 0.1 (F - 1) (each x the round's factor): equal at F - 1 = 10
    assert c["a"] == "march" and c["b"] == "raster" and c["still"] == "slower" and c["flips_at"] == 11
    # At F = 10 march's total is 1.09 against raster's 1.0: 9% apart, inside the 10% margin, so not decided.
    assert c["verdicts"] == {1: "slower", 10: "not decided"}
    # Two tests in the family: Holm doubles the smaller p-value.
    smaller = min(c["tests"].values(), key=lambda t: t["p_difference"])
    assert smaller["p_holm"] == pytest.approx(2 * smaller["p_difference"])
    assert "the lead changes from F = 11 on" in path_summary.crossover_sentence(c)
    assert "p(Holm)" in path_summary.crossover_sentence(c)
    (ahead,) = path_summary.crossovers(path_summary.summarise(synthetic("march", 5, 0.1, 0.01, rounds=10)
                                                              + synthetic("raster", 5, 1.0, 0.1, rounds=10)))
    assert ahead["flips_at"] is None and ahead["still"] == "faster"


def test_three_rounds_decide_nothing():
    # A rank test on 3 against 3 rounds cannot reach p <= 0.05 (its smallest two-sided p is 0.1), however far apart.
    (c,) = path_summary.crossovers(path_summary.summarise(synthetic("march", 5, 1.0, 0.01)
                                                          + synthetic("raster", 5, 0.1, 0.1)))
    assert set(c["verdicts"].values()) == {"not decided"} and c["still"] == "not decided"
    assert "F = 1: not decided" in path_summary.crossover_sentence(c)


def test_the_real_time_claim_reads_sustained_path_fps_or_says_not_measured():
    claim = cost_claims.REAL_TIME
    assert claim.run(Inputs())["verdict"] == NOT_MEASURED and "python -m compare path" in claim.run(Inputs())["figure"]
    runs = (synthetic("raster", 6, 0.5, 0.01) + synthetic("raster", 8, 0.5, 0.05)
            + synthetic("trace", 6, 0.5, 0.02) + synthetic("march", 6, 0.5, 0.03) + synthetic("march", 8, 0.5, 0.001)
            + synthetic("raster", 9, 0.5, 0.001, label="warm"))  # warm runs do not count
    found = claim.run(Inputs(path=path_summary.summarise(runs)))
    tops = found["numbers"]["top_60fps_at_largest"]
    assert tops == {"raster": 6, "trace": None, "march": 8}  # raster at n = 8: 20 fps
    assert found["verdict"] == "holds in part" and "march to n = 8" in found["figure"]


def test_real_time_is_met_or_missed_only_where_the_whole_interval_is_on_one_side(monkeypatch):
    from compare.bench import rules

    monkeypatch.setitem(rules.REALTIME, "size", [64, 64])
    runs = (synthetic("raster", 8, 0.5, 0.01) + synthetic("trace", 8, 0.5, 0.02) + synthetic("march", 8, 0.5, 1 / 60)
            + synthetic("march", 6, 0.5, 0.001) + synthetic("trace", 8, 0.5, 0.001, label="warm"))
    found = {r["method"]: r for r in path_summary.realtime(path_summary.summarise(runs))}
    assert set(found) == {"raster", "trace", "march"}  # n = 8, cold: the other level and label are not judged
    assert found["raster"]["verdict"] == "met" and found["trace"]["verdict"] == "missed"  # 100 and 50 fps
    assert found["march"]["verdict"] == "not decided"  # 60 fps, slowed 0-2% by the round: its interval holds 60
    assert found["raster"]["fps with colour"].startswith("99") and found["raster"]["goal"] == ">= 60 fps"


def test_the_path_command_prints_every_case_and_its_crossovers(tmp_path, capsys):
    from compare.cli import main

    argv = ["path", "--method", "trace", "--method", "raster", "--n", "1", "--frames", "2", "--size", "16x16",
            "--rounds", "1", "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "an orbit of 2 frames at 16x16, 1 rounds" in out and "fps with colour (calls)" in out
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["raster"], ["trace"])
            and line.split()[2:3] in (["cold"], ["warm"])]
    assert sorted((r[0], r[2]) for r in rows) == [("raster", "cold"), ("raster", "warm"), ("trace", "cold"),
                                                  ("trace", "warm")]
    assert "raster vs trace at n = 1 (cold): F = 1: " in out and (tmp_path / camera_path.RESULTS).is_file()
