"""compare.metrics (and compare.score.compare_frames over it) on synthetic arrays whose answers are known in advance."""
import json
import math

import numpy as np
import pytest
from PIL import Image

from compare import io as cio
from compare import maps as cmaps
from compare import metrics as m
from compare import score as sc
from renderers.frame import HIT, MISS, UNRESOLVED, Frame


def disc(h=64, w=64, cy=32.0, cx=32.0, r=20.0):
    yy, xx = np.mgrid[:h, :w]
    return ((yy - cy) ** 2 + (xx - cx) ** 2 <= r * r).astype(np.uint8)


def rotation(axis, deg):
    """Rodrigues rotation matrix, float64."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    t = math.radians(deg)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(t) * kx + (1 - math.cos(t)) * kx @ kx


def frame(status, depth=None, normal=None, color=None, method="test"):
    h, w = status.shape
    hit = status == HIT
    if depth is None:
        depth = np.where(hit, 5.0, np.inf).astype(np.float32)
    if normal is None:
        normal = np.zeros((h, w, 3), np.float32)
        normal[hit] = (0, 0, 1)
    if color is None:
        color = np.where(hit[..., None], 200, 0).astype(np.uint8).repeat(3, -1)
    return Frame(method, color, depth, normal, status.astype(np.uint8))


# --- status -----------------------------------------------------------------

@pytest.mark.parametrize("dy,dx", [(0, 1), (1, 0), (1, 1), (-1, 0)])
def test_disc_shifted_one_pixel_mismatches_only_on_edge(dy, dx):
    a = disc()
    b = np.roll(a, (dy, dx), axis=(0, 1))
    r = m.status_mismatch(a, b)
    assert r["count"] > 0
    assert r["off_edge"] == 0
    assert not r["off_edge_map"].any()
    assert r["count"] == r["a_hit_b_miss"] + r["a_miss_b_hit"]
    assert r["a_hit_b_miss"] == int(((a == 1) & (b == 0)).sum())
    assert r["pixels"] == a.size
    np.testing.assert_array_equal(r["map"], a != b)


def test_two_pixel_shift_is_off_edge_at_one_but_not_at_two():
    a = disc()
    b = np.roll(a, 2, axis=1)
    assert m.status_mismatch(a, b, edge_px=1)["off_edge"] > 0
    assert m.status_mismatch(a, b, edge_px=2)["off_edge"] == 0


def test_isolated_blob_is_off_edge():
    a = disc()
    b = a.copy()
    b[2:5, 55:58] = HIT  # 3x3 speck far from the disc
    r = m.status_mismatch(a, b)
    assert r["count"] == 9
    assert r["a_miss_b_hit"] == 9
    assert r["off_edge"] == 9
    assert r["off_edge_map"][2:5, 55:58].all()


def test_single_pixel_speck_is_off_edge():
    # A lone pixel is its own boundary; it must still count as off edge.
    a = np.zeros((9, 9), np.uint8)
    b = a.copy()
    b[4, 4] = HIT
    assert m.status_mismatch(a, b)["off_edge"] == 1


def test_hole_inside_disc_is_off_edge_but_shift_plus_hole_separates():
    a = disc()
    b = np.roll(a, 1, axis=1)
    b[30:33, 30:33] = MISS  # hole in the middle of the reference
    r = m.status_mismatch(a, b)
    assert r["off_edge"] == 9
    assert r["count"] > 9


def test_unresolved_on_silhouette_is_edge_but_on_face_is_not():
    ref = disc()
    test = ref.copy()
    test[32, 12] = UNRESOLVED  # on the disc's left rim
    test[32, 32] = UNRESOLVED  # in the middle of the face
    test[2, 2] = UNRESOLVED  # in the background
    r = m.status_mismatch(test, ref)
    assert r["unresolved"] == r["count"] == 3
    assert r["off_edge"] == 2
    assert not r["off_edge_map"][32, 12]
    # and the same with the roles swapped
    assert m.status_mismatch(ref, test)["off_edge"] == 2


def test_edge_px_zero_counts_everything_off_edge():
    a = disc()
    b = np.roll(a, 1, axis=1)
    r = m.status_mismatch(a, b, edge_px=0)
    assert r["off_edge"] == r["count"] > 0


def test_unresolved_counted_separately():
    a = np.zeros((5, 5), np.uint8)
    b = a.copy()
    b[1, 1] = UNRESOLVED
    a[3, 3] = HIT
    r = m.status_mismatch(a, b)
    assert r["count"] == 2
    assert r["unresolved"] == 1
    assert r["a_hit_b_miss"] == 1
    assert r["a_miss_b_hit"] == 0


def test_identical_status_has_no_mismatch():
    a = disc()
    r = m.status_mismatch(a, a.copy())
    assert r["count"] == r["off_edge"] == 0


def test_bool_masks_accepted():
    a = disc().astype(bool)
    r = m.status_mismatch(a, np.roll(a, 1, axis=0))
    assert r["count"] > 0 and r["off_edge"] == 0


# --- depth ------------------------------------------------------------------

def test_depth_known_offset_exact():
    a = np.full((8, 10), 4.0, np.float32)
    b = a.copy()
    a[:, :5] += 0.25  # half the pixels off by 0.25: exactly representable
    a[0, 0] = b[0, 0] = np.inf  # miss in both: not compared
    b[1, 1] = np.inf  # miss in one: not compared
    r = m.depth_error(a, b)
    assert r["count"] == 80 - 2
    assert r["abs_max"] == 0.25
    n_off = 8 * 5 - 2
    assert r["abs_mean"] == pytest.approx(0.25 * n_off / 78, rel=1e-12)
    assert r["rel_max"] == 0.25 / 4.0
    assert r["abs_p99"] == 0.25
    assert np.isnan(r["map"][0, 0]) and np.isnan(r["map"][1, 1])
    assert r["map"][3, 7] == 0.0 and r["map"][3, 2] == 0.25


def test_depth_mask_and_relative_uses_reference():
    a = np.array([[3.0, 2.0]])
    b = np.array([[2.0, 1.0]])
    r = m.depth_error(a, b, mask=np.array([[True, False]]))
    assert r["count"] == 1
    assert r["abs_max"] == 1.0
    assert r["rel_max"] == 0.5  # |3-2| / 2, the reference


def test_depth_nothing_to_compare_is_nan_not_zero():
    a = np.full((3, 3), np.inf)
    r = m.depth_error(a, a)
    assert r["count"] == 0
    assert np.isnan(r["abs_max"]) and np.isnan(r["rel_mean"])


# --- normals ----------------------------------------------------------------

@pytest.mark.parametrize("deg", [1e-3, 0.5, 37.0, 90.0, 179.9])
def test_normals_rotated_by_known_angle(deg):
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 7, 3))
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    # rotate each normal about an axis perpendicular to it
    perp = np.cross(a, rng.normal(size=3))
    b = np.empty_like(a)
    for idx in np.ndindex(a.shape[:2]):
        b[idx] = rotation(perp[idx], deg) @ a[idx]
    r = m.normal_error(a, b)
    assert r["count"] == 42
    assert abs(r["deg_max"] - deg) < 1e-4
    assert abs(r["deg_mean"] - deg) < 1e-4
    assert np.nanmax(np.abs(r["map"] - deg)) < 1e-3  # map is float32


def test_normal_float32_small_angle_not_swallowed_by_acos():
    a = np.zeros((1, 1, 3), np.float32)
    a[..., 2] = 1
    b = (rotation((1, 0, 0), 0.01) @ a[0, 0].astype(float)).astype(np.float32)[None, None]
    deg = m.normal_error(a, b)["deg_max"]
    assert abs(deg - 0.01) < 1e-4


def test_zero_normals_are_skipped():
    a = np.zeros((2, 2, 3))
    a[0, 0] = (0, 0, 1)
    b = a.copy()
    b[0, 0] = (0, 0, 2)  # not unit, same direction
    r = m.normal_error(a, b)
    assert r["count"] == 1
    assert r["deg_max"] == 0.0
    assert np.isnan(r["map"][1, 1])


# --- images -----------------------------------------------------------------

def test_identical_images_ssim_one_psnr_inf():
    img = np.random.default_rng(0).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    r = m.image_similarity(img, img.copy())
    assert r["ssim"] == pytest.approx(1.0)
    assert r["psnr"] == math.inf
    assert r["flip_mean"] == pytest.approx(0.0, abs=1e-6)  # FLIP is a dependency: it must have run


def test_different_images_lower_ssim_finite_psnr():
    img = np.random.default_rng(0).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    other = img.copy()
    other[8:24, 8:24] = 255 - other[8:24, 8:24]
    r = m.image_similarity(other, img)
    assert r["ssim"] < 0.9
    assert 0 < r["psnr"] < 40
    assert r["flip_mean"] > 0.01
    assert r["flip_map"].shape == (32, 32)


def test_flip_off_leaves_no_flip_figures():
    img = np.zeros((8, 8, 3), np.uint8)
    r = m.image_similarity(img, img, flip=False)
    assert r["flip_mean"] is None and "flip_map" not in r


@pytest.mark.parametrize("shape", [(1, 1), (2, 5), (3, 3), (6, 40), (7, 7)])
def test_small_images_do_not_crash_ssim(shape):
    rng = np.random.default_rng(2)
    a = rng.integers(0, 256, shape + (3,), dtype=np.uint8)
    b = a.copy()
    b[0, 0] = 255 - b[0, 0]
    r = m.image_similarity(a, b)
    assert r["ssim_win"] % 2 == 1 and r["ssim_win"] <= min(shape)
    assert -1 <= r["ssim"] < 1
    assert math.isfinite(r["psnr"])
    assert m.image_similarity(a, a)["ssim"] == pytest.approx(1.0)


# --- validation -------------------------------------------------------------

@pytest.mark.parametrize("call,match", [
    (lambda: m.status_mismatch(np.zeros((4, 4)), np.zeros((4, 5))), "same camera size"),
    (lambda: m.status_mismatch(np.zeros((4, 4, 1)), np.zeros((4, 4))), r"\(H, W\)"),
    (lambda: m.status_mismatch(np.full((2, 2), 7), np.zeros((2, 2))), "0 \\(miss\\)"),
    (lambda: m.status_mismatch(np.zeros((2, 2)), np.zeros((2, 2)), edge_px=-1), "non-negative"),
    (lambda: m.depth_error(np.zeros((3, 3)), np.zeros((3, 3)), mask=np.ones((3, 3))), "boolean"),
    (lambda: m.depth_error(np.zeros((3, 3)), np.zeros((3, 3)), mask=np.ones(9, bool)), "one flag"),
    (lambda: m.normal_error(np.zeros((3, 3)), np.zeros((3, 3))), r"\(H, W, 3\)"),
    (lambda: m.image_similarity(np.zeros((4, 4, 3)), np.zeros((4, 4, 3))), "astype\\(np.uint8\\)"),
    (lambda: m.image_similarity(np.zeros((4, 4, 4), np.uint8), np.zeros((4, 4, 4), np.uint8)),
     r"\(H, W, 3\)"),
    (lambda: m.depth_error(np.zeros((0, 3)), np.zeros((0, 3))), "empty"),
    (lambda: sc.compare_frames({"depth": np.zeros((2, 2))}, {"depth": np.zeros((2, 2))}), "status"),
])
def test_bad_input_raises_helpful_valueerror(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# --- frames -----------------------------------------------------------------

def test_compare_frames_on_frames():
    st = disc(32, 32, 16, 16, 10)
    ref = frame(st, method="trace")  # depth 5 on hits
    test = frame(np.roll(st, 1, axis=1), method="raster")
    test.depth[test.status == HIT] = 5.125
    summary, maps = sc.compare_frames(test, ref)
    assert summary["method"] == "raster" and summary["vs"] == "trace"
    assert summary["shape"] == [32, 32]
    assert summary["status"]["count"] > 0 and summary["status"]["off_edge"] == 0
    assert summary["depth"]["abs_max"] == 0.125
    assert summary["normal"]["deg_max"] == 0.0
    assert 0 < summary["image"]["ssim"] < 1
    assert not any(isinstance(v, np.ndarray) for s in summary.values()
                   if isinstance(s, dict) for v in s.values())
    assert maps["status"].shape == (32, 32) and maps["status"].dtype == bool
    assert np.isnan(maps["depth_abs"][0, 0])  # miss in both
    # round-trips through strict JSON
    text = json.dumps(cio.jsonable(summary), allow_nan=False)
    assert json.loads(text)["depth"]["abs_max"] == 0.125


def test_compare_frames_accepts_dict_without_normal_or_color():
    st = disc(16, 16, 8, 8, 5)
    d = np.where(st == HIT, 3.0, np.inf)
    summary, maps = sc.compare_frames({"depth": d, "status": st}, {"depth": d, "status": st})
    assert summary["status"]["count"] == 0
    assert summary["depth"]["abs_max"] == 0.0
    assert summary["normal"] is None and summary["image"] is None
    assert "normal_deg" not in maps


def test_identical_frames_psnr_inf_jsonable():
    f = frame(disc(16, 16, 8, 8, 5))
    summary, _ = sc.compare_frames(f, f)
    assert summary["image"]["psnr"] == math.inf
    js = json.loads(json.dumps(cio.jsonable(summary), allow_nan=False))
    assert js["image"]["psnr"] == "inf" and float(js["image"]["psnr"]) == math.inf


def test_jsonable_convention():
    out = cio.jsonable({"a": np.float32(1.5), "b": np.int64(3), "c": float("nan"),
                      "d": -np.inf, "e": (np.bool_(True), None)})
    assert out == {"a": 1.5, "b": 3, "c": None, "d": "-inf", "e": [True, None]}
    assert type(out["b"]) is int
    with pytest.raises(TypeError, match="maps"):
        cio.jsonable({"map": np.zeros(3)})


# --- pictures and tables ----------------------------------------------------

def test_diff_maps_colours():
    ref = np.zeros((6, 6), np.uint8)
    test = ref.copy()
    ref[0, 0] = test[0, 0] = HIT
    test[1, 1] = HIT
    ref[2, 2] = HIT
    test[3, 3] = UNRESOLVED
    maps = cmaps.diff_maps(frame(test), frame(ref))
    s = maps["status"]
    assert tuple(s[0, 0]) == (128, 128, 128)
    assert tuple(s[5, 5]) == (0, 0, 0)
    assert s[1, 1, 0] > 200 and s[1, 1, 2] < 100  # red: test-only hit
    assert s[2, 2, 2] > 200 and s[2, 2, 0] < 100  # blue: reference-only hit
    assert tuple(s[3, 3]) == (230, 0, 230)
    for key in ("depth", "normal"):
        assert maps[key].shape == (6, 6, 3) and maps[key].dtype == np.uint8
        assert tuple(maps[key][5, 5]) == (0, 0, 0)  # not compared: black
        assert tuple(maps[key][0, 0]) != (0, 0, 0)  # compared, zero error: bottom colour


def test_depth_heatmap_is_log_scaled_and_ordered():
    st = np.ones((1, 3), np.uint8)
    ref = frame(st)
    test = frame(st)
    test.depth[0] = 5.0 + np.array([0.0, 1e-3, 10.0], np.float32)
    rgb = cmaps.diff_maps(test, ref)["depth"][0].astype(int)
    assert tuple(rgb[0]) != tuple(rgb[1]) != tuple(rgb[2])
    # 1e-3 sits half-way through the log range (1e-6 .. 1): viridis middle is teal-green
    assert rgb[1, 1] > rgb[1, 0] and rgb[1, 1] > 100
    assert rgb[2, 0] > 200 and rgb[2, 1] > 200  # clipped to the top: yellow


def test_write_maps_and_plot_map(tmp_path):
    st = disc(16, 16, 8, 8, 5)
    maps = cmaps.diff_maps(frame(np.roll(st, 1, 1)), frame(st))
    paths = cmaps.write_maps(maps, tmp_path / "out", prefix="raster_vs_trace")
    assert [p.name for p in paths] == [f"raster_vs_trace_{k}.png" for k in maps]
    with Image.open(paths[0]) as im:
        back = np.asarray(im)
    np.testing.assert_array_equal(back, maps["status"])
    with pytest.raises(ValueError, match="uint8"):
        cmaps.write_maps({"bad": np.zeros((2, 2))}, tmp_path)

    _, raw = sc.compare_frames(frame(st), frame(st))
    raw["depth_abs"][8, 8] = 1e-3
    png = cmaps.plot_map(raw["depth_abs"], tmp_path / "depth.png", title="raster vs trace",
                     label="|depth error| (scene units)")
    with Image.open(png) as im:
        assert im.size[0] > 100


def test_format_table():
    rows = [{"method": "raster", "vs": "trace", "mismatch_px": 12, "depth_abs_max": 1.23456e-6},
            {"method": "march", "vs": "trace", "mismatch_px": 3, "psnr": math.inf}]
    text = cio.format_table(rows)
    lines = text.splitlines()
    assert len(lines) == 4
    assert lines[0].split() == ["method", "vs", "mismatch_px", "depth_abs_max", "psnr"]
    assert "1.235e-06" in lines[2] and "inf" in lines[3]
    assert lines[3].split()[3] == "-"  # missing cell
    assert cio.format_table([]) == ""
    with pytest.raises(ValueError, match="dicts"):
        cio.format_table([1, 2])


def test_print_table_plain_when_not_a_terminal(capsys):
    rows = [{"method": "raster", "mismatch_px": 1}]
    cio.print_table(rows)
    assert capsys.readouterr().out.strip() == cio.format_table(rows)


def test_summary_row_feeds_table():
    st = disc(16, 16, 8, 8, 5)
    summary, _ = sc.compare_frames(frame(np.roll(st, 1, 1), method="raster"), frame(st, method="trace"))
    row = sc.summary_row(summary)
    assert row["method"] == "raster" and row["vs"] == "trace"
    assert row["mismatch_px"] == summary["status"]["count"] > 0
    assert "raster" in cio.format_table([row])
