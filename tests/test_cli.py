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
