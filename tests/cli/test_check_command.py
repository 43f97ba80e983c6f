"""``python -m compare check`` and ``de-bound``: verdicts, exit codes and the files they write."""
import json
import math

import numpy as np
import pytest

from compare.cli import main
from compare.stats import wilson

SIZE = "160x120"
CAMERAS = {"default": [], "high": ["--eye", "3,2.2,3.8"]}


def _check(tmp_path, *args):
    out = tmp_path / "check"
    code = main(["check", "--size", SIZE, *args, "--out", str(out)])
    return code, out


@pytest.mark.parametrize("n", [0, 4, 8])
@pytest.mark.parametrize("camera", sorted(CAMERAS))
def test_check_passes_at_defaults(tmp_path, gl_context, capsys, n, camera):
    code, out = _check(tmp_path, "--n", str(n), *CAMERAS[camera])
    printed = capsys.readouterr().out
    assert code == 0, printed
    record = json.loads((out / "check.json").read_text())
    assert record["passed"] is True and record["failed"] == []
    assert record["against"] == "exact" and record["reference"]["sampled"] is False
    assert record["settings"]["n"] == n and record["settings"]["size"] == [160, 120]
    assert set(record["methods"]) == {"raster", "trace", "march"}
    for method, result in record["methods"].items():
        assert result["passed"] is True and result["failures"] == []
        status = result["summary"]["status"]
        assert status["unexplained"] == 0
        assert status["pixels"] == 160 * 120
        assert result["row"]["verdict"] == "PASS"
        for name in ("status", "depth", "normal", "status_unexplained"):
            assert (out / f"{method}_{name}.png").stat().st_size > 0
    # trace is float32 ray/triangle against float64: no status differences off edges, tiny depth error
    trace = record["methods"]["trace"]["summary"]
    if trace["depth_judged"]["count"]:
        assert trace["depth_judged"]["rel_max"] < 1e-5
    assert "method" in printed and "mismatch_px" in printed and printed.count("PASS") == 3
    assert "all renderers within tolerance" in printed


def test_broken_march_fails_with_exit_1_and_maps(tmp_path, gl_context, capsys):
    code, out = _check(tmp_path, "--n", "4", "--eps", "20")
    printed = capsys.readouterr().out
    assert code == 1
    record = json.loads((out / "check.json").read_text())
    assert record["passed"] is False and record["failed"] == ["march"]
    march = record["methods"]["march"]
    assert march["summary"]["status"]["unexplained"] > 0
    assert any("no sub-pixel edge explains" in line for line in march["failures"])
    assert record["methods"]["raster"]["passed"] and record["methods"]["trace"]["passed"]
    assert record["settings"]["march"]["eps"] == 20
    assert "FAIL march" in printed and "FAILED: march" in printed
    from PIL import Image

    image = np.asarray(Image.open(out / "march_status_unexplained.png"))
    assert image.shape == (120, 160, 3)
    assert ((image == (255, 255, 255)).all(axis=-1)).sum() == march["summary"]["status"]["unexplained"]


def test_against_trace_does_not_judge_trace(tmp_path, gl_context, capsys):
    code, out = _check(tmp_path, "--n", "3", "--against", "trace")
    assert code == 0
    record = json.loads((out / "check.json").read_text())
    assert set(record["methods"]) == {"raster", "march"}
    assert record["reference"]["method"] == "trace"
    assert not (out / "trace_status.png").exists()
    rows = capsys.readouterr().out.splitlines()[2:4]
    assert [r.split()[:2] for r in rows] == [["raster", "trace"], ["march", "trace"]]  # no row judging trace


def test_large_image_is_sampled_with_wilson_interval(tmp_path, gl_context, capsys):
    out = tmp_path / "big"
    code = main(["check", "--n", "3", "--size", "520x500", "--sample", "1500", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    record = json.loads((out / "check.json").read_text())
    assert record["reference"]["sampled"] is True
    assert record["reference"]["sample_pixels"] == 1500
    assert 1500 < record["reference"]["traced_pixels"] <= 9 * 1500
    for result in record["methods"].values():
        sample = result["summary"]["sample"]
        assert sample["pixels"] == 1500
        low, high = sample["wilson95_percent"]
        assert 0 <= low <= sample["percent"] <= high <= 100
        assert result["summary"]["image"] is None
    assert "ci95_hi_%" in printed and "sampled_px" in printed


def test_cameras_sweep_prints_rates_and_writes_every_camera(tmp_path, gl_context, capsys):
    out = tmp_path / "sweep"
    code = main(["check", "--cameras", "3", "--seed", "5", "--n", "3", "--size", "40x32", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    record = json.loads((out / "cameras.json").read_text())
    assert record["seed"] == 5 and record["count"] == 3 and len(record["cameras"]) == 3 and record["passed"] is True
    eyes = {tuple(c["scene"]["eye"]) for c in record["cameras"]}
    assert len(eyes) == 3  # three different cameras, each at the level and size given
    assert all(c["scene"]["n"] == 3 and c["scene"]["size"] == [40, 32] for c in record["cameras"])
    for method in ("raster", "trace", "march"):
        assert record["rates"][method] == {"passed": 3, "cameras": 3, "by_n": {"3": {"passed": 3, "cameras": 3}}}
    assert "rate_%" in printed and "all cameras within tolerance" in printed
    again = tmp_path / "again"
    assert main(["check", "--cameras", "3", "--seed", "5", "--n", "3", "--size", "40x32", "--out", str(again)]) == 0
    assert json.loads((again / "cameras.json").read_text())["cameras"] == record["cameras"]  # the seed draws the same


def test_cameras_sweep_fails_with_exit_1_and_the_worst_pixels(tmp_path, gl_context, capsys):
    out = tmp_path / "sweep"
    code = main(["check", "--cameras", "2", "--n", "4", "--size", "48x40", "--eps", "20", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 1
    record = json.loads((out / "cameras.json").read_text())
    assert record["passed"] is False and record["rates"]["march"]["passed"] == 0
    assert record["rates"]["raster"]["passed"] == record["rates"]["trace"]["passed"] == 2
    assert [c["camera"] for c in record["cameras"]] == [1, 2]
    worst = record["cameras"][0]["methods"]["march"]["worst"]
    assert worst and {w["kind"] for w in worst} <= {"status", "depth", "normal"}
    status = [w for w in worst if w["kind"] == "status"]
    assert status and float(status[0]["figure"]) > 0.03  # farther from any silhouette (inf: none within 2 px) than march resolves
    assert "FAIL camera 1 " in printed and "march pixel (row" in printed and "rerun it: python -m compare check" in printed
    assert "FAILED: 2 frames" in printed


def test_wilson_interval():
    assert wilson(0, 100)[0] == 0.0
    low, high = wilson(50, 100)
    assert math.isclose(low, 40.38, abs_tol=0.01) and math.isclose(high, 59.62, abs_tol=0.01)
    low, high = wilson(0, 20000)
    assert 0.018 < high < 0.0193  # about 3.84 / n, "rule of three"-like


@pytest.mark.parametrize("args, words", [
    (["check", "--sample", "0"], "--sample must be from 1 to"),
    (["check", "--against", "raster"], "invalid choice"),
    (["check", "--n", "-2"], "n must be from 0 to 48"),
    (["de-bound", "--samples", "x"], "whole number"),
    (["de-bound", "--n", "49"], "n must be from 0 to 48"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, args, words):
    out = tmp_path / "out"
    assert main([*args, "--out", str(out)]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("n", range(0, 7))
def test_de_bound_finds_no_over_estimates(tmp_path, capsys, n):
    out = tmp_path / "bound"
    assert main(["de-bound", "--n", str(n), "--samples", "2000", "--no-march", "--out", str(out)]) == 0
    report = json.loads((out / "de_bound.json").read_text())
    assert report["passed"] is True and report["over_estimates"] == 0
    assert set(report["groups"]) == {"box", "near_surface", "vertices", "edges", "fold_planes", "far"}
    for shape in ("planes", "exact"):
        overall = report["overall"][shape]
        assert overall["over_estimates"] == 0 and overall["count"] > 5000
        assert overall["max"] <= 1 + 1e-6 and overall["max_excess"] <= 1e-12
    # the exact shape is the true distance outside; planes only bound it
    assert report["overall"]["exact"]["min"] > 1 - 1e-6
    assert report["overall"]["planes"]["min"] < 0.9
    assert report["groups"]["vertices"]["skipped_zero"] >= 2 * 4**n + 2  # the vertices themselves
    assert (out / "de_bound.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "over-estimates: 0" in capsys.readouterr().out


def test_de_bound_march_comparison(tmp_path, gl_context, capsys):
    out = tmp_path / "bound"
    assert main(["de-bound", "--n", "3", "--samples", "600", "--march-size", "96x96", "--out", str(out)]) == 0
    march = json.loads((out / "de_bound.json").read_text())["march"]
    assert march["size"] == [96, 96]
    for shape in ("planes", "exact"):
        assert march[shape]["hits"] > 0 and march[shape]["mean_steps_per_hit"] >= 1
        assert march[shape]["render_s"] > 0
    assert march["fewer_steps"] in ("planes", "exact")
    assert "fewer steps per hit" in capsys.readouterr().out


def test_de_bound_catches_an_over_estimating_de(tmp_path, capsys, monkeypatch):
    from scenes import de

    honest = de.distance
    monkeypatch.setattr(de, "distance", lambda p, n, shape="planes": honest(p, n, shape) * 1.001 + 1e-9)
    out = tmp_path / "bound"
    assert main(["de-bound", "--n", "2", "--samples", "600", "--no-march", "--out", str(out)]) == 1
    report = json.loads((out / "de_bound.json").read_text())
    assert report["passed"] is False and report["overall"]["exact"]["over_estimates"] > 0
    assert "not a lower bound" in capsys.readouterr().out


def test_a_rendered_frame_carries_its_scene_and_passes_check_with_no_flags(tmp_path, gl_context, capsys):
    # The README's trial: render's picture camera, not check's, and no --n: the npz says both.
    frames = tmp_path / "r"
    assert main(["render", "--method", "trace", "--n", "3", "--size", "64x48", "--out", str(frames)]) == 0
    capsys.readouterr()
    out = tmp_path / "c"
    code = main(["check", "--frame", str(frames / "trace.npz"), "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    record = json.loads((out / "check.json").read_text())
    assert record["settings"]["n"] == 3 and record["settings"]["size"] == [64, 48]
    assert record["settings"]["eye"] == [2.7, 3.1, 3.9]  # scenes.view_camera's, from the file
    # The same frame held to the cross-check camera (flags given that agree pass; a frame without a scene
    # would be judged on the flags): a flag that disagrees is refused, not judged.
    assert main(["check", "--frame", str(frames / "trace.npz"), "--n", "3", "--size", "64x48", "--out", str(out)]) == 0
    assert main(["check", "--frame", str(frames / "trace.npz"), "--eye", "4.8,1.3,1.6", "--out", str(out)]) == 2


def test_a_frame_without_its_scene_is_judged_on_the_flags(tmp_path, gl_context, capsys):
    frames = tmp_path / "r"
    assert main(["render", "--method", "trace", "--n", "3", "--size", "64x48", "--out", str(frames)]) == 0
    bare = {k: v for k, v in np.load(frames / "trace.npz").items() if k not in ("scene", "method")}
    np.savez(tmp_path / "bare.npz", **bare)
    capsys.readouterr()
    flags = ["--n", "3", "--eye", "2.7,3.1,3.9", "--target", "0,-0.15,0", "--out", str(tmp_path / "c")]
    assert main(["check", "--frame", str(tmp_path / "bare.npz"), *flags]) == 0
    assert main(["check", "--frame", str(tmp_path / "bare.npz"), "--out", str(tmp_path / "c")]) == 1  # check's camera


def test_an_eye_on_a_vertex_renders_with_a_one_line_warning(tmp_path, capsys):
    assert main(["render", "--method", "trace", "--n", "1", "--size", "8x8", "--eye", "1,-1,-1",
                 "--out", str(tmp_path / "r")]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "on the surface of the level-1 solid" in warnings[0]
    assert main(["render", "--method", "trace", "--n", "2", "--size", "8x8", "--eye", "0.85,0.85,0.85",
                 "--out", str(tmp_path / "r")]) == 0
    assert "lies inside the level-2 solid" in capsys.readouterr().err
    assert main(["render", "--method", "trace", "--n", "1", "--size", "8x8", "--out", str(tmp_path / "r")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_slow_work_says_its_size_first_and_ticks_past_a_second(capsys):
    import time

    from compare.cli.args import Ticker
    from renderers.registry import work_estimate
    from scenes import Scene, view_camera
    from scenes.effects import parse

    scene = Scene(6, view_camera(300, 300), parse("ao"))
    said = work_estimate("trace", scene, ao_rays=4096)
    assert "16,384-triangle mesh" in said and "up to 368,640,000 sample rays (about 53 s" in said
    assert work_estimate("march", scene) == ""
    lens = Scene(2, view_camera(8192, 8192), parse("dof:0.1@5x256"))
    assert "256 lens samples a pixel (17,179,869,184 camera rays)" in work_estimate("march", lens)
    assert "(257 draws of the scene)" in work_estimate("raster", lens)
    assert "lens" not in work_estimate("raster", lens, dof_method="blur")
    with Ticker("the work", first_s=0.05, every_s=0.05):
        time.sleep(0.3)
    ticks = capsys.readouterr().err.splitlines()
    assert len(ticks) >= 2 and all("the work:" in t and "so far" in t for t in ticks)
    with Ticker("quick work"):
        pass
    assert capsys.readouterr().err == ""  # nothing for work under a second


def test_de_bound_says_each_stage(tmp_path, capsys):
    assert main(["de-bound", "--n", "2", "--samples", "300", "--no-march", "--out", str(tmp_path / "d")]) == 0
    err = capsys.readouterr().err
    assert "sampling 300 points a group about level 2's 16 tetrahedra" in err and "group 6/6 (far)" in err
