"""Sweeps: one process per case, one JSON line per finished case, resumable after SIGKILL."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from compare.bench.runs import sweep
from compare.io import code_identity
from renderers import PEERS

pytestmark = pytest.mark.gl  # raster and march render here (in this process or its children)


def tiny_specs(count=4):
    return [{"group": "custom", "method": "march", "n": n, "size": [24, 16], "settings": {}, "repeats": 1,
             "warmup": 0, "error_samples": 50} for n in range(count)]


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_cases_run_in_their_own_process_and_record_what_was_asked(tmp_path):
    records = sweep.sweep(tmp_path, tiny_specs(2), progress=False, rounds=1)
    assert sorted(r["spec"]["n"] for r in records) == [0, 1]
    for r in records:
        assert r["ok"], r
        assert r["case_id"] == sweep.case_id(r["spec"])
        assert set(r["timing"]) == {"setup_s", "render_s", "readback_s", "total_s", "call_s"}
        # The whole call as a user times it holds the span and the setup.
        assert all(c >= t for c, t in zip(r["samples"]["call_s"], r["samples"]["total_s"]))
        assert r["warm"] is False and "renderers.meshes.gpu_mesh" not in r["caches"]["kept"]
        assert r["timing"]["render_s"]["min"] <= r["timing"]["render_s"]["median"] <= r["timing"]["render_s"]["max"]
        assert r["rays"] == 24 * 16 and r["error"]["samples"] == 50
        assert sum(r["steps"]["histogram"]) == 24 * 16
    machine = json.loads((tmp_path / sweep.MACHINE).read_text())
    assert machine["cores"] == os.cpu_count() and machine["versions"]["numpy"]
    # Running again finds everything done and runs nothing.
    again = sweep.sweep(tmp_path, tiny_specs(2), progress=False, rounds=1)
    assert len(lines(tmp_path / sweep.RESULTS)) == 2 and len(again) == 2


def test_rounds_run_every_case_once_each_in_shuffled_order(tmp_path):
    specs = tiny_specs(4)
    plan = sweep.schedule(specs, 3)
    assert len(plan) == 12 and [r for _, r in plan] == [0] * 4 + [1] * 4 + [2] * 4
    orders = [[s["n"] for s, r in plan if r == k] for k in range(3)]
    assert all(sorted(o) == [0, 1, 2, 3] for o in orders) and len({tuple(o) for o in orders}) > 1
    records = sweep.sweep(tmp_path, specs[:2], progress=False, rounds=2)
    assert sorted((r["spec"]["n"], r["round"]) for r in records) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert all(("error" in r) == (r["round"] == 0) for r in records)  # the error is measured once
    pooled = sweep.aggregate(records)
    assert len(pooled) == 2 and all(p["rounds"] == 2 and len(p["samples"]["render_s"]) == 2 for p in pooled)


def test_a_crashing_case_is_recorded_as_failed_and_not_retried(tmp_path):
    bad = [{"group": "custom", "method": "march", "n": 1, "size": [8, 8], "settings": {"eps": -1}, "repeats": 1}]
    records = sweep.sweep(tmp_path, bad, progress=False, rounds=1)
    assert not records[0]["ok"] and "eps" in records[0]["error"]
    assert len(sweep.sweep(tmp_path, bad, progress=False, rounds=1)) == 1


def test_a_half_written_last_line_is_cut_off(tmp_path):
    path = tmp_path / sweep.RESULTS
    spec = {"method": "march", "n": 1}
    path.write_text(json.dumps({"case_id": "a", "spec": spec, "ok": True}) + "\n" + '{"case_id": "b", "ok": tr')
    assert [r["case_id"] for r in sweep.load(tmp_path)] == ["a"]
    assert path.read_text().endswith("\n")


def test_sigkill_mid_sweep_resumes_without_losing_or_duplicating(tmp_path):
    specs = tiny_specs(5)
    (tmp_path / "specs.json").write_text(json.dumps(specs))
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "compare", "sweep", "--specs", str(tmp_path / "specs.json"), "--out", str(out),
               "--rounds", "1"]
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    results = out / sweep.RESULTS
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (results.exists() and len(lines(results)) >= 2):
        time.sleep(0.05)
    os.killpg(child.pid, signal.SIGKILL)  # the sweep and the case it is running
    child.wait()
    finished = len(lines(results))
    assert 2 <= finished < len(specs), "the kill must land mid-sweep"
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    ids = [r["case_id"] for r in lines(results)]
    expected = sweep.read_specs(tmp_path / "specs.json")  # the specs with their defaults filled in
    assert sorted(ids) == sorted(sweep.case_id(s) for s in expected)  # none lost, none twice
    assert all(r["ok"] for r in lines(results))


def test_bad_specs_file_is_one_line_exit_2(tmp_path):
    (tmp_path / "specs.json").write_text("{not json")
    done = subprocess.run([sys.executable, "-m", "compare", "sweep", "--specs", str(tmp_path / "specs.json"),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_default_grids_cover_what_the_report_needs():
    full, default, quick = sweep.grid(kind="full"), sweep.grid(), sweep.grid(quick=True)
    code = code_identity()  # once: each case's id is its spec's and this code's
    assert max(s["n"] for s in full if s["method"] == "march") == 24
    assert max(s["n"] for s in full if s["method"] in ("raster", "trace")) == 10
    assert {s["size"][0] for s in full if s["group"] == "cost"} == {600}
    for grid in (full, quick):
        assert {s["group"] for s in grid} == {"cost", "pareto", "resolution", "peers", "matched"}
    # the main command's: the other sizes are the crossover grid's (compare/bench/path/crossover.py)
    assert {s["group"] for s in default} == {"cost", "pareto", "peers", "matched"}
    for grid in (full, default, quick):
        # the march-cost claim's levels, each to be tuned to the error budget: march only, no eps of their own
        matched = [s for s in grid if s["group"] == "matched"]
        assert len(matched) >= 2 and all(s["match"] is True and s["method"] == "march" and not s["settings"]
                                         for s in matched)
        assert len({sweep.case_id(s, code) for s in grid}) == len(grid)
    # every peer stands in the full grid's peers group, beside ours at the same level
    assert set(PEERS) <= {s["method"] for s in full if s["group"] == "peers"}
    # The main command's grid: a subset of the full one (what it leaves out is said), every level measured by all
    # three (so each crossover level is a comparison), the claims' pairs (march default and shape=exact) present.
    assert {sweep.spec_id(s) for s in default} - {sweep.spec_id(s) for s in full} == set()
    levels = {m: {s["n"] for s in default if s["group"] == "cost" and s["method"] == m} for m in ("raster", "trace")}
    assert levels["raster"] == levels["trace"] <= {s["n"] for s in default if s["method"] == "march"}
    # march's default at the pareto level is the cost group's case, beside shape=exact
    assert any(s["method"] == "march" and s["n"] == sweep.DEFAULT_PARETO_N and not s["settings"]
               for s in default if s["group"] == "cost")
    assert {frozenset(s["settings"].items()) for s in default if s["group"] == "pareto"} == {
        frozenset({("shape", "exact")})}
    # pyrender single-sampled, as ours draws
    assert {(s["method"], frozenset(s["settings"].items())) for s in default if s["group"] == "peers"} == {
        ("peer-trimesh", frozenset()), ("peer-pyrender", frozenset({("multisample", False)}))}
    assert sweep.ROUNDS >= 10 and sweep.QUICK_ROUNDS < sweep.ROUNDS


def test_failed_cases_make_the_sweep_exit_1_with_their_ids(tmp_path, capsys, monkeypatch):
    from compare.cli import main

    specs = tmp_path / "specs.json"
    specs.write_text(json.dumps([{"method": "march", "n": 1, "size": [8, 8], "repeats": 1, "warmup": 0,
                                  "error_samples": 10},
                                 {"method": "trace", "n": 2, "size": [8, 8], "repeats": 1, "warmup": 0}]))
    # valid at the door, but Embree breaks in the case's own process: that case fails, the other runs
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "embreex.py").write_text('raise ImportError("embreex broken for this test")\n')
    monkeypatch.setenv("PYTHONPATH", str(broken))
    code = main(["sweep", "--specs", str(specs), "--out", str(tmp_path / "out"), "--rounds", "2"])
    records = sweep.aggregate(sweep.load(tmp_path / "out"))
    failed = [r for r in records if not r["ok"]]
    err = capsys.readouterr().err
    assert code == 1
    assert [r["spec"]["method"] for r in failed] == ["trace"] and "embreex broken" in failed[0]["error"]
    assert failed[0]["case_id"] in err


def test_a_spec_is_checked_field_by_field():
    good = sweep.check_spec({"method": "trace", "n": 3})
    assert good["size"] == [600, 600] and good["settings"] == {} and good["repeats"] == 3
    assert "match" not in good and sweep.check_spec({"method": "march", "n": 3, "match": True})["match"] is True
    for bad, words in (({"method": "trace"}, "has no 'n'"),
                       ({"method": "trace", "n": 3, "eye": [1, 2, 3]}, "has an unknown key 'eye'"),
                       ({"method": "trace", "n": 3, "warmup": -1}, "'warmup' must be a whole number from 0 to 100, got -1"),
                       ({"method": "trace", "n": 3, "camera": {"eye": [0, 5, 0]}}, "parallel to the up axis"),
                       ({"method": "trace", "n": 3, "settings": {"ao_rays": 0}}, "ao_rays"),
                       ({"method": "trace", "n": 3, "match": True}, "use method march"),
                       ({"method": "march", "n": 3, "match": True, "settings": {"eps": 0.1}}, "no eps in settings"),
                       ({"method": "march", "n": 3, "match": "yes"}, "'match' must be true or false or null, got a string")):
        with pytest.raises(ValueError, match=words):
            sweep.check_spec(bad)


def test_a_case_clears_every_cache_between_repeats_or_says_it_is_warm(tmp_path, monkeypatch, gl_context):
    from compare.bench.runs import case
    from renderers import meshes
    from renderers.trace import kernel

    meshes.gpu_mesh(2), kernel.loaded()
    scratch = tmp_path / "kernels"
    scratch.mkdir()
    (scratch / "kernel.bin").write_bytes(b"x")
    monkeypatch.setenv(case.SCRATCH_CACHES, str(scratch))
    cleared = case.clear_caches()
    assert meshes._cached_arrays.cache_info().currsize == 0 and kernel.loaded.cache_info().currsize == 0
    assert {"renderers.meshes._cached_arrays", "renderers.trace.kernel.loaded"} <= set(cleared)
    assert not any(name in cleared for name in case.PROCESS_HANDLES)  # the process's handles stay
    assert gl_context is not None and list(scratch.iterdir()) == [] and f"on-disk cache {scratch}" in cleared

    spec = {"method": "raster", "n": 2, "size": [16, 16], "repeats": 2, "warmup": 1, "error": False}
    cold, warm = case.run_case(spec), case.run_case({**spec, "warm": True})
    assert cold["warm"] is False and "renderers.meshes._cached_arrays" in cold["caches"]["cleared_between_repeats"]
    assert warm["warm"] is True and warm["caches"]["cleared_between_repeats"] == []
    assert "call_s" in cold["timing"] and "whole renderers.render call" in cold["call"]
