"""Every bad input is refused at the door: one line on stderr, exit code 2, no traceback, nothing written. One
table, one row per kind of bad input; ``{tmp}`` in an argument is the test's own temporary folder, which holds
a plain file ``afile`` and the npz and spec files the rows name.
"""
import io
import json
import os
import zipfile

import numpy as np
import pytest

from compare.checks import check
from compare.cli import main
from scenes import Camera, Scene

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
    (["render", "--fov", "1e-300"], "below float32's finest turn of a ray"),
    (["render", "--fov", "5e-324"], "below float32's finest turn of a ray"),
    (["render", "--method", "trace", "--size", "32x8000", "--fov", "0.05"], "pass a fov of at least"),
    (["check", "--fov", "1e-300"], "below float32's finest turn of a ray"),
    (["check", "--eye", "1,2,3", "--target", "1,2,3"], "eye equals target"),
    (["check", "--eye", "1e-12,5,0"], "parallel to the up axis"),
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
    (["render", "--method", "trace", "--size", "8192x8192", "--effects", "ao", "--ao-rays", "4096"], "sample rays a pixel"),
    (["render", "--method", "trace", "--size", "1024x1024", "--effects", "dof:0.5@5x256,ao,soft-shadows"],
     "could cast 34,359,738,368 rays"),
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
    (["check", "--frame", "{tmp}/afile"], "is not an .npz"),
    (["check", "--frame", "{tmp}/no_status.npz"], "no 'status' array"),
    (["check", "--frame", "{tmp}/nan_depth.npz"], "NaN at 1 hit pixels"),
    (["check", "--frame", "{tmp}/wrong_dtype.npz"], "status must be integers"),
    (["check", "--frame", "{tmp}/bad_status.npz"], "status holds [5]"),
    (["check", "--frame", "{tmp}/ok.npz", "--size", "32x32"], "is 16x12 but --size is 32x32"),
    (["check", "--frame", "{tmp}/ok.npz", "--against", "trace"], "leave out --against trace"),
    # hostile frames: refused from the file's kind, its zip directory and each array's header, before any load
    (["check", "--frame", "{tmp}/x.npy"], "is a single .npy array, not an .npz"),
    (["check", "--frame", "{tmp}/declares_1e12.npz"], "is 1000000x1000000 (1,000,000,000,000 values)"),
    (["check", "--frame", "{tmp}/side_10000.npz"], "is 10000x10000"),
    (["check", "--frame", "{tmp}/pipe"], "is a named pipe, not a file"),
    (["check", "--frame", "{tmp}"], "is a folder, not a file"),
    (["check", "--frame", "{tmp}/random_bytes.npz"], "is not an .npz (a zip of .npy arrays)"),
    (["check", "--frame", "{tmp}/objects.npz"], "holds Python objects, which are never loaded"),
    # a frame that carries its scene: flags left out take the file's, a flag given otherwise is refused
    (["check", "--frame", "{tmp}/with_scene.npz", "--n", "3"], "was rendered with --n 2 but --n 3 was given"),
    (["check", "--frame", "{tmp}/with_scene.npz", "--fov", "30"], "was rendered with --fov 40.0 but --fov 30.0"),
    (["check", "--frame", "{tmp}/with_scene.npz", "--eye", "4,1,1"], "was rendered with --eye 4.8,1.3,1.6 but"),
    (["check", "--frame", "{tmp}/with_scene.npz", "--size", "12x16"], "was rendered with --size 16x12 but"),
    (["check", "--frame", "{tmp}/lit.npz"], "rendered with --effects light,shadows, but check judges the bare"),
    # flags that do not apply to what was chosen (from each Setting's owner and effects)
    (["check", "--tolerances", "raster"], "pass --frame too, or leave --tolerances out"),
    (["check", "--frame", "{tmp}/ok.npz", "--eps", "0.1"], "--eps is a setting of march and does not apply to --frame"),
    (["render", "--method", "raster", "--eps", "0.1"], "--eps is a setting of march and does not apply to --method raster"),
    (["render", "--method", "march", "--near", "0.5"], "--near is a setting of raster and does not apply to --method march"),
    (["render", "--method", "trace", "--ao-rays", "8"], "--ao-rays applies only with --effects ao"),
    (["render", "--method", "trace", "--effects", "shadows", "--shadow-map", "128"], "--shadow-map is a setting of raster"),
    (["render", "--method", "raster", "--effects", "ao", "--ao-method", "steps"], "--ao-method is a setting of march"),
    (["render", "--method", "peer-trimesh", "--precision", "float64"], "does not apply to --method peer-trimesh"),
    (["render", "--method", "exact", "--effects", "shadows"], "exact cannot draw --effects light,shadows (exact draws"),
    # effects named twice, and no copies
    (["render", "--effects", "shadows,shadows"], "effect 'shadows' is named twice"),
    (["render", "--effects", "ao,ao"], "effect 'ao' is named twice"),
    (["render", "--effects", "repeat:0"], "copies must be a square number from 1"),
    # sizes, names and levels past what the machine holds
    (["render", "--method", "trace", "--size", "100000x1"], "at most 8192x8192 (each side)"),
    (["render", "--method", "march", "--size", "1x100000"], "at most 8192x8192 (each side)"),
    (["render", "--method", "raster", "--size", "100000x1", "--depth-format", "unorm24"], "at most 8192x8192"),
    (["render", "--out", "{tmp}/" + "a" * 300], "has a name of 300 bytes, past this file system's"),
    (["check", "--out", "{tmp}/" + "a" * 300 + "/x"], "has a name of 300 bytes"),
    (["mesh", "--n", "1", "--out", "{tmp}/" + "a" * 300 + ".ply"], "has a name of 304 bytes"),
    (["mesh", "--n", "48", "--out", "{tmp}/level.ply"], "GiB is available: use a smaller n"),
    (["de-bound", "--n", "48"], "de-bound at n = 48"),
    (["render", "--eye", ",".join(["1"] * 40_000)], "... (80,001 characters)"),
    # check --cameras: random cameras of our renderers against exact
    (["check", "--cameras", "0"], "--cameras must be from 1"),
    (["check", "--cameras", "x"], "--cameras must be a whole number"),
    (["check", "--cameras", "2", "--seed", "-1"], "--seed must be from 0"),
    (["check", "--seed", "3"], "pass --cameras too"),
    (["check", "--cameras", "2", "--eye", "1,2,3"], "leave out --eye"),
    (["check", "--cameras", "2", "--fov", "30", "--target", "0,0,0"], "leave out --target and --fov"),
    (["check", "--cameras", "2", "--frame", "{tmp}/ok.npz"], "leave out --frame"),
    (["check", "--cameras", "2", "--against", "trace"], "leave out --against trace"),
    (["check", "--cameras", "2", "--eps", "-1"], "--eps must be"),
    (["check", "--cameras", "2", "--n", "30"], "GiB"),
    # de-bound
    (["de-bound", "--seed", "-1"], "--seed must be from 0"),
    (["de-bound", "--samples", "x"], "whole number"),
    (["de-bound", "--n", "49"], "n must be from 0 to 48"),
    # report and sweep
    (["report", "--name", "../../escape"], "plain folder name"),
    (["report", "--name", ".hidden"], "plain folder name"),
    (["report", "--sweep", "{tmp}/no_sweep_here"], "holds no results.jsonl"),
    (["sweep", "--specs", "{tmp}/missing.json"], "missing.json: cannot read it (No such file"),
    (["sweep", "--specs", "{tmp}/unknown_key.json"], "has an unknown key 'eps'"),
    (["sweep", "--specs", "{tmp}/zero_repeats.json"], "'repeats' must be a whole number from 1 to 1000, got 0"),
    (["sweep", "--specs", "{tmp}/bad_size.json"], "'size' must be [width, height]"),
    (["sweep", "--specs", "{tmp}/bad_setting.json"], "eps must be a positive number"),
    (["sweep", "--specs", "{tmp}/bad_method.json"], "unknown method 'rasterize'"),
    (["sweep", "--specs", "{tmp}/empty.json"], "holds an empty list"),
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
    _hostile_frames(tmp, depth, status)
    return sorted(p.name for p in tmp.iterdir())


def _hostile_frames(tmp, depth, status):
    np.save(tmp / "x.npy", depth)
    for name, shape in (("declares_1e12", (10**6, 10**6)), ("side_10000", (10_000, 10_000))):
        header = io.BytesIO()  # a header alone: refused before numpy would allocate (or inflate) the array
        np.lib.format.write_array_header_1_0(header, {"descr": "<f4", "fortran_order": False, "shape": shape})
        with zipfile.ZipFile(tmp / f"{name}.npz", "w") as archive:
            archive.writestr("depth.npy", header.getvalue())
            archive.writestr("status.npy", header.getvalue())
    os.mkfifo(tmp / "pipe")
    (tmp / "random_bytes.npz").write_bytes(np.random.default_rng(0).bytes(4096))
    np.savez(tmp / "objects.npz", depth=np.array([None, 1], dtype=object), status=status)
    record = {"n": 2, "size": [16, 12], "eye": [4.8, 1.3, 1.6], "target": [0.0, 0.0, 0.0], "fov": 40.0, "effects": None}
    np.savez(tmp / "with_scene.npz", depth=depth, status=status, scene=np.array(json.dumps(record)))
    lit = {**record, "effects": "light,shadows"}
    np.savez(tmp / "lit.npz", depth=depth, status=status, scene=np.array(json.dumps(lit)))


def test_the_table_holds_at_least_forty_kinds():
    assert len(BAD) >= 40


# The library's doors: each a ValueError that names what to pass.
LIBRARY_BAD = [
    ("camera fov as text", lambda: Camera(eye=(4, 1, 1), target=(0, 0, 0), fov="40"), "fov must be a number"),
    ("camera fov 1e-300", lambda: Camera(eye=(4, 1, 1), target=(0, 0, 0), fov=1e-300), "finest turn of a ray"),
    ("camera fov 5e-324", lambda: Camera(eye=(4, 1, 1), target=(0, 0, 0), fov=5e-324), "finest turn of a ray"),
    ("camera eye on target", lambda: Camera(eye=(1, 2, 3), target=(1, 2, 3)), "eye equals target"),
    ("camera along up", lambda: Camera(eye=(0, 4, 0), target=(0, -1, 0)), "parallel to the up axis"),
    ("camera width as text", lambda: Camera(eye=(4, 1, 1), target=(0, 0, 0), width="600"), "width must be"),
    ("check(None)", lambda: check(None, _frame(16, 12), _scene(16, 12)), "frame must be a renderers.Frame"),
    ("check a None reference", lambda: check(_frame(16, 12), None, _scene(16, 12)), "reference must be"),
    ("check another size", lambda: check(_frame(16, 12), _frame(16, 12), _scene(32, 32)),
     "is 16x12 but the scene's camera is 32x32"),
    ("check without a scene", lambda: check(_frame(16, 12), _frame(16, 12), None), "scene must be a scenes.Scene"),
]


def _scene(width, height):
    return Scene(1, Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), width=width, height=height))


def _frame(width, height):
    status = np.zeros((height, width), np.uint8)
    return {"depth": np.full((height, width), np.inf, np.float32), "status": status}


@pytest.mark.parametrize("call, words", [row[1:] for row in LIBRARY_BAD], ids=[row[0] for row in LIBRARY_BAD])
def test_library_refuses_with_a_value_error_naming_the_fix(call, words):
    with pytest.raises(ValueError, match=words):
        call()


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
    assert "Traceback" not in err[0] and "allow_pickle" not in err[0]
    assert len(err[0]) < 600, "an error echoes what was typed cropped"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(before + ["cwd"])  # nothing new beside the inputs
    assert list(work.iterdir()) == []
