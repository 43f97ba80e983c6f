"""Every bad input is refused at the door: one line on stderr, exit code 2, no traceback, nothing written.

One table, one row per kind of bad input; ``{tmp}`` in an argument is the
test's own temporary folder, which holds a plain file ``afile`` and the npz and
spec files the rows name.
"""
import json

import numpy as np
import pytest

from compare.cli import main

BAD = [
    # the level, bounded before any arithmetic on it
    (["render", "--n", "-1"], "n must be from 0 to 48"),
    (["render", "--method", "raster", "--n", "600"], "n must be from 0 to 48"),
    (["render", "--method", "trace", "--n", "8000"], "n must be from 0 to 48"),
    (["render", "--n", "123456789012345678901234567"], "whole number"),
    (["render", "--n", "1.5"], "whole number"),
    (["render", "--method", "trace", "--n", "30"], "GiB"),
    (["render", "--method", "peer-trimesh", "--n", "25"], "GiB"),
    # the image and the camera
    (["render", "--size", "0x5"], "size must be positive"),
    (["render", "--size", "big"], "WIDTHxHEIGHT"),
    (["render", "--size", "-5x10"], "size must be positive"),
    (["render", "--size", "9000x9000"], "at most 8192x8192"),
    (["render", "--fov", "180"], "--fov must be"),
    (["render", "--fov", "0"], "--fov must be"),
    (["render", "--fov", "nan"], "--fov must be"),
    (["render", "--eye", "0,0,0", "--target", "0,0,0"], "eye equals target"),
    (["render", "--eye", "0,5,0"], "parallel to the up axis"),
    (["render", "--eye", "1,2"], "three numbers"),
    (["render", "--eye", "a,b,c"], "three numbers"),
    (["render", "--eye", "nan,1,1"], "three numbers"),
    (["render", "--target", "inf,0,0"], "three numbers"),
    (["render", "--method", "raster", "--eye", "1e300,1,1"], "within +-1e+06"),
    # methods and their settings
    (["render", "--method", "foo"], "invalid choice"),
    (["render", "--eps", "-1"], "--eps must be"),
    (["render", "--eps", "nan"], "--eps must be"),
    (["render", "--eps", "1e9"], "--eps must be"),
    (["render", "--max-steps", "0"], "--max-steps must be a whole number from 1"),
    (["render", "--max-steps", "2147483648"], "--max-steps must be a whole number from 1"),
    (["render", "--max-steps", "1.5"], "--max-steps must be a whole number"),
    (["render", "--step-factor", "0"], "--step-factor must be"),
    (["render", "--step-factor", "inf"], "--step-factor must be"),
    (["render", "--near", "1e30"], "--near must be"),
    (["render", "--near", "-1"], "--near must be"),
    (["render", "--method", "raster", "--near", "9"], "must be below far"),
    (["render", "--effects", "bogus"], "unknown effect 'bogus'"),
    (["render", "--effects", "reflections:7"], "reflection depth must be a whole number from 0 to 6"),
    (["render", "--effects", "reflections:x"], "needs a whole number"),
    (["render", "--method", "raster", "--effects", "soft-shadows"], "raster cannot draw soft-shadows"),
    (["render", "--method", "raster", "--effects", "refraction:2"], "raster cannot draw refraction"),
    (["render", "--effects", "dof:0.1"], "needs A@F"),
    (["render", "--effects", "refraction:2@0.5"], "ior must be a number in"),
    (["render", "--method", "peer-trimesh", "--effects", "shadows"], "draws the bare scene only"),
    (["render", "--effects", "repeat:5"], "square number"),
    (["render", "--method", "trace", "--n", "12", "--effects", "repeat:4096"], "copies of the level-12 mesh"),
    (["render", "--method", "raster", "--n", "9", "--effects", "repeat:4096"], "instanced copies of level 9"),
    (["render", "--method", "trace", "--size", "8192x8192", "--effects", "ao", "--ao-rays", "4096"], "sample rays a hit"),
    (["render", "--effects", "shadows,soft-shadows"], "not both"),
    (["render", "--effects", ""], "comma-separated list"),
    (["render", "--ao-rays", "0"], "--ao-rays"),
    (["render", "--precision", "float16"], "invalid choice"),
    (["render", "--depth-format", "unorm8"], "invalid choice"),
    # option spelling
    (["render", "--ey", "1,2,3"], "unrecognized arguments: --ey"),
    (["render", "--bogus"], "unrecognized arguments"),
    (["frobnicate"], "invalid choice"),
    # output folders, checked before any work
    (["render", "--out", ""], "must name a folder"),
    (["render", "--out", "{tmp}/afile"], "is a file"),
    (["render", "--out", "{tmp}/afile/sub"], "lies under the file"),
    (["render", "--out", "/proc/out"], "under /proc"),
    (["render", "--out", "/dev/null"], "under /proc, /sys or /dev"),
    (["check", "--out", "{tmp}/afile"], "is a file"),
    (["hardcases", "--out", "{tmp}/afile"], "is a file"),
    (["de-bound", "--out", "/proc/x"], "under /proc"),
    # check and your own frames
    (["check", "--sample", "0"], "--sample must be from 1"),
    (["check", "--against", "raster"], "invalid choice"),
    (["check", "--frame", "{tmp}/missing.npz"], "cannot read"),
    (["check", "--frame", "{tmp}/afile"], "cannot read"),
    (["check", "--frame", "{tmp}/no_status.npz"], "no 'status' array"),
    (["check", "--frame", "{tmp}/nan_depth.npz"], "NaN at 1 hit pixels"),
    (["check", "--frame", "{tmp}/wrong_dtype.npz"], "status must be integers"),
    (["check", "--frame", "{tmp}/bad_status.npz"], "status holds [5]"),
    (["check", "--frame", "{tmp}/ok.npz", "--size", "32x32"], "is 16x12 but --size is 32x32"),
    (["check", "--frame", "{tmp}/ok.npz", "--against", "trace"], "leave out --against trace"),
    # de-bound
    (["de-bound", "--seed", "-1"], "--seed must be from 0"),
    (["de-bound", "--samples", "x"], "whole number"),
    (["de-bound", "--n", "49"], "n must be from 0 to 48"),
    # report and sweep
    (["report", "--name", "../../escape"], "plain folder name"),
    (["report", "--name", ".hidden"], "plain folder name"),
    (["report", "--sweep", "{tmp}/no_sweep_here"], "holds no results.jsonl"),
    (["sweep", "--specs", "{tmp}/missing.json"], "cannot read specs"),
    (["sweep", "--specs", "{tmp}/unknown_key.json"], "unknown keys ['eps']"),
    (["sweep", "--specs", "{tmp}/zero_repeats.json"], "repeats must be a whole number from 1"),
    (["sweep", "--specs", "{tmp}/bad_size.json"], "size must be [width, height]"),
    (["sweep", "--specs", "{tmp}/bad_setting.json"], "eps must be a positive number"),
    (["sweep", "--specs", "{tmp}/bad_method.json"], "unknown method 'rasterize'"),
    (["sweep", "--specs", "{tmp}/empty.json"], "non-empty JSON list"),
    (["sweep", "--group", "bogus"], "unknown group"),
    (["report", "--path", "{tmp}/no_path_here"], "holds no results.jsonl"),
    # the camera path
    (["path", "--method", "peer-trimesh"], "invalid choice"),
    (["path", "--n", "49"], "n must be from 0 to 48"),
    (["path", "--frames", "0"], "--frames must be"),
    (["path", "--rounds", "0"], "--rounds must be"),
    (["path", "--out", "{tmp}/afile"], "is a file"),
    # mesh export
    (["mesh", "--n", "3", "--out", "{tmp}/level.txt"], "must end in one of"),
    (["mesh", "--n", "20", "--out", "{tmp}/big.ply"], "GiB"),
    (["mesh", "--n", "3", "--out", "{tmp}/afolder.ply"], "is a folder"),
]


def _fixtures(tmp):
    (tmp / "afile").write_text("not a folder")
    (tmp / "afolder.ply").mkdir()
    status = np.zeros((12, 16), np.uint8)
    status[5, 7] = 1
    depth = np.where(status == 1, 5.0, np.inf).astype(np.float32)
    np.savez(tmp / "ok.npz", depth=depth, status=status)
    np.savez(tmp / "no_status.npz", depth=depth)
    np.savez(tmp / "nan_depth.npz", depth=np.where(status == 1, np.nan, np.inf).astype(np.float32), status=status)
    np.savez(tmp / "wrong_dtype.npz", depth=depth, status=status.astype(np.float32))
    np.savez(tmp / "bad_status.npz", depth=depth, status=np.where(status == 1, 5, 0).astype(np.uint8))
    good = {"method": "march", "n": 2, "size": [16, 16], "repeats": 1}
    specs = {"unknown_key": [{**good, "eps": 0.1}], "zero_repeats": [{**good, "repeats": 0}],
             "bad_size": [{**good, "size": "abc"}], "bad_setting": [{**good, "settings": {"eps": -1}}],
             "bad_method": [{**good, "method": "rasterize"}], "empty": []}
    for name, spec in specs.items():
        (tmp / f"{name}.json").write_text(json.dumps(spec))
    return sorted(p.name for p in tmp.iterdir())


def test_the_table_holds_at_least_forty_kinds():
    assert len(BAD) >= 40


@pytest.mark.parametrize("argv, words", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, monkeypatch, capsys, gl_context, argv, words):
    before = _fixtures(tmp_path)
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)  # default output folders would land here
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    if "--out" not in argv and argv[0] in ("render", "check", "de-bound", "hardcases"):
        argv += ["--out", str(tmp_path / "out")]
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err
    assert "Traceback" not in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(before + ["cwd"])  # nothing new beside the inputs
    assert list(work.iterdir()) == []
