"""The command line: outputs, vector parsing, and one-line refusals that write nothing."""
import json
import subprocess
import sys

import numpy as np
import pytest

from compare.cli import main


def test_render_all_writes_png_npz_json(tmp_path, gl_context, capsys):
    out = tmp_path / "frames"
    assert main(["render", "--method", "all", "--n", "3", "--size", "64x48", "--eye", "-2,0.5,3", "--out", str(out)]) == 0
    for method in ("raster", "trace", "march"):
        record = json.loads((out / f"{method}.json").read_text())
        for key in ("setup_s", "render_s", "readback_s", "total_s", "triangles", "rays", "de_evals", "scene_bytes"):
            assert key in record, key
        assert record["settings"]["eye"] == [-2.0, 0.5, 3.0]
        assert record["versions"]["numpy"] == np.__version__
        assert record["gl_renderer"]
        arrays = np.load(out / f"{method}.npz")
        assert arrays["depth"].shape == (48, 64) and arrays["normal"].shape == (48, 64, 3)
        assert ("steps" in arrays) == (method == "march")
        assert (out / f"{method}.png").stat().st_size > 0
    assert json.loads((out / "raster.json").read_text())["triangles"] == 4 * 4**3
    assert json.loads((out / "trace.json").read_text())["rays"] == 64 * 48


@pytest.mark.parametrize(
    "args, words",
    [
        (["--n", "-1"], "n must be from 0 to 48"),
        (["--size", "0x5"], "size"),
        (["--size", "big"], "WIDTHxHEIGHT"),
        (["--fov", "180"], "fov"),
        (["--fov", "0"], "fov"),
        (["--eye", "0,0,0", "--target", "0,0,0"], "eye equals target"),
        (["--eye", "0,5,0"], "parallel to the up axis"),
        (["--eye", "1,2"], "three numbers"),
        (["--eye", "a,b,c"], "three numbers"),
        (["--method", "foo"], "invalid choice"),
        (["--method", "trace", "--n", "30"], "GiB"),
        (["--method", "march", "--n", "99"], "n must be from 0 to 48"),
        (["--eps", "-1"], "eps"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, words):
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "compare", "render", *args, "--out", str(out)], capture_output=True, text=True
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no scratch folder left behind either


def test_missing_egl_is_reported_with_the_package_to_install(tmp_path, monkeypatch, capsys):
    from renderers import gl

    def no_context():
        raise gl.GLUnavailable(f"no OpenGL 4.5 context through EGL (eglGetDisplay failed): {gl.INSTALL_HINT}")

    monkeypatch.setattr(gl, "context", no_context)
    assert main(["render", "--method", "march", "--n", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "apt-get install libegl1" in err[0]
    assert not (tmp_path / "o").exists()


def test_render_folder_holds_one_run_only(tmp_path, gl_context, capsys):
    out = tmp_path / "frames"
    assert main(["render", "--method", "all", "--n", "2", "--size", "24x16", "--out", str(out)]) == 0
    assert main(["render", "--method", "march", "--n", "3", "--size", "24x16", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["march.json", "march.npz", "march.png"]
    assert json.loads((out / "march.json").read_text())["settings"]["n"] == 3


def test_scene_bytes_grow_with_the_mesh_for_both_mesh_methods(gl_context):
    from renderers import render
    from scenes import Scene, default_camera
    from scenes.sierpinski import mesh_bytes

    for n in range(4):
        scene = Scene(n, default_camera(8, 8))
        for method in ("raster", "trace"):
            assert render(method, scene).stats["scene_bytes"] == mesh_bytes(n)


def test_mesh_export_writes_the_level_for_blender(tmp_path, capsys):
    import trimesh

    for suffix in ("ply", "obj", "glb"):
        path = tmp_path / f"level.{suffix}"
        assert main(["mesh", "--n", "2", "--out", str(path)]) == 0
        loaded = trimesh.load(path, force="mesh", process=False)
        assert len(loaded.faces) == 4 * 4**2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["level.glb", "level.obj", "level.ply"]


def test_check_frame_passes_a_rendered_npz_and_fails_a_perturbed_one(tmp_path, gl_context, capsys):
    frames = tmp_path / "frames"
    # render's default view is the picture view; check judges on the cross-check camera unless told
    assert main(["render", "--method", "trace", "--n", "4", "--size", "64x48", "--eye", "4.8,1.3,1.6",
                 "--target", "0,0,0", "--out", str(frames)]) == 0
    assert main(["check", "--frame", str(frames / "trace.npz"), "--n", "4", "--out", str(tmp_path / "ok")]) == 0
    record = json.loads((tmp_path / "ok" / "check.json").read_text())
    assert record["passed"] and record["methods"]["yours"]["summary"]["depth_judged"]["count"] > 100
    arrays = dict(np.load(frames / "trace.npz"))
    arrays["depth"] = arrays["depth"] * np.float32(1.001)
    np.savez(tmp_path / "bent.npz", **arrays)
    assert main(["check", "--frame", str(tmp_path / "bent.npz"), "--n", "4", "--out", str(tmp_path / "bent")]) == 1
    assert "FAIL yours" in capsys.readouterr().out
    # raster's npz is held to raster's tolerances when asked
    assert main(["render", "--method", "raster", "--n", "4", "--size", "64x48", "--eye", "4.8,1.3,1.6", "--target", "0,0,0", "--out", str(frames)]) == 0
    assert main(["check", "--frame", str(frames / "raster.npz"), "--tolerances", "raster", "--n", "4",
                 "--out", str(tmp_path / "r")]) == 0
