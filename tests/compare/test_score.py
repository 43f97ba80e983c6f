"""compare.score: the one scorer, on synthetic frames whose answers are known, on a sampled reference
and on a pixel sample of the exact reference."""
import math

import numpy as np
import pytest

from compare.score import PixelSample, percent, score
from compare.stats import wilson
from scenes.status import HIT, MISS, UNRESOLVED


def disc(h=40, w=40, r=12.0):
    yy, xx = np.mgrid[:h, :w]
    return ((yy - h / 2) ** 2 + (xx - w / 2) ** 2 <= r * r).astype(np.uint8)


def arrays(status, depth_on_hit=4.0):
    return {"status": status, "depth": np.where(status == HIT, depth_on_hit, np.inf).astype(np.float32)}


def test_known_mismatch_edge_allowance_and_depth():
    ref = disc()
    status = np.roll(ref, 1, axis=1)  # a one-pixel shift: every mismatch on the edge
    status[2:4, 2:4] = HIT  # a 2x2 speck far from the disc: off the edge
    status[30, 5] = UNRESOLVED  # an undecided pixel on empty background: off the edge too
    frame = arrays(status, 5.0)  # every hit 1 unit too far: relative error 1/4
    got = score(frame, arrays(ref)).figures
    s = got["status"]
    shifted = int((np.roll(ref, 1, axis=1) != ref).sum())
    assert s["count"] == shifted + 4 + 1 and s["pixels"] == got["pixels"] == 40 * 40
    assert s["off_edge"] == 5 and s["edge_px"] == 1
    assert s["a_hit_b_miss"] == shifted // 2 + 4 and s["a_miss_b_hit"] == shifted // 2
    assert s["unresolved"] == s["frame_unresolved"] == 1
    assert s["percent"] == pytest.approx(100 * s["count"] / 1600)
    assert s["wilson95_percent"] == list(wilson(s["count"], 1600))
    d = got["depth"]
    assert d["count"] == int(((status == HIT) & (ref == HIT)).sum())
    for stat in ("median", "mean", "p99", "max"):
        assert d[f"abs_{stat}"] == 1.0 and d[f"rel_{stat}"] == 0.25
    # The interior leaves out the band around the reference's silhouette.
    assert 0 < got["depth_interior"]["count"] < d["count"]
    assert got["reference"] == "frame"


def test_a_wider_edge_allowance_forgives_a_two_pixel_shift():
    ref = disc()
    frame = arrays(np.roll(ref, 2, axis=0))
    assert score(frame, arrays(ref)).figures["status"]["off_edge"] > 0
    assert score(frame, arrays(ref), edge_px=2).figures["status"]["off_edge"] == 0


def test_wilson_interval_matches_published_values():
    # Newcombe (1998), Statistics in Medicine 17, table I, method 3 (Wilson score, no continuity correction).
    for (k, n), (low, high) in {(81, 263): (0.2553, 0.3662), (15, 148): (0.0624, 0.1605),
                                (0, 20): (0.0, 0.1611), (1, 29): (0.0061, 0.1718)}.items():
        got = wilson(k, n)
        assert got[0] / 100 == pytest.approx(low, abs=5e-5) and got[1] / 100 == pytest.approx(high, abs=5e-5)


def test_sampled_reference_counts_the_centres_and_ignores_what_was_not_traced():
    ref = disc()
    centre = np.zeros(ref.shape, bool)
    centre[5, 5] = centre[20, 20] = centre[20, 8] = True  # background, inside, on the silhouette
    traced = np.zeros(ref.shape, bool)
    for r, c in zip(*np.nonzero(centre)):
        traced[r - 1:r + 2, c - 1:c + 2] = True
    sampled = np.where(traced, ref, UNRESOLVED).astype(np.uint8)  # the reference where traced only
    status = ref.copy()
    status[~traced] = 1 - status[~traced]  # wrong everywhere untraced: must not count
    status[20, 20] = MISS  # wrong at one centre
    figures = score(arrays(status), arrays(sampled), judged=centre, traced=traced).figures
    s = figures["status"]
    assert figures["reference"] == "sampled frame" and figures["pixels"] == s["pixels"] == 3
    assert s["count"] == 1 and s["a_miss_b_hit"] == 1 and s["percent"] == pytest.approx(100 / 3)
    assert s["wilson95_percent"] == list(wilson(1, 3))
    assert s["off_edge"] == 1  # the disc's inside all around it: no boundary to move
    assert figures["depth"]["count"] == 1  # the centre on the silhouette (inside, x = 8): both hit


def test_pixel_sample_has_no_edge_allowance_and_scores_its_own_pixels():
    ref = disc()
    rows, cols = np.array([20, 20, 5, 0]), np.array([20, 21, 5, 0])
    depth = np.where(ref == HIT, 4.0, np.inf)[rows, cols]
    sample = PixelSample(rows, cols, ref[rows, cols], depth)
    status = ref.copy()
    status[20, 21] = MISS
    status[0, 0] = HIT
    figures = score(arrays(status, 4.5), sample).figures
    s = figures["status"]
    assert figures["reference"] == "pixel sample" and s["pixels"] == 4
    assert s["count"] == 2 and s["a_miss_b_hit"] == 1 and s["a_hit_b_miss"] == 1
    assert s["off_edge"] is None and s["edge_px"] is None and figures["depth_interior"] is None
    assert figures["depth"]["count"] == 1 and figures["depth"]["rel_max"] == 0.125
    with pytest.raises(ValueError, match="PixelSample"):
        score(arrays(status), sample, judged=np.ones(ref.shape, bool))


def test_exact_pixel_sample_agrees_with_the_whole_exact_reference():
    from renderers import exact
    from scenes import Scene, default_camera

    scene = Scene(2, default_camera(32, 24))
    whole = exact.render(scene)
    sample = PixelSample.exact(scene, 10_000)  # more than the image: every pixel, once
    assert len(sample.rows) == 32 * 24
    frame = arrays(np.roll(whole.status, 1, axis=1))
    at_pixels = score(frame, sample).figures["status"]
    assert at_pixels["count"] == score(frame, whole).figures["status"]["count"] > 0


def test_nothing_judged_is_nan_not_zero():
    ref = disc()
    figures = score(arrays(ref), arrays(ref), judged=np.zeros(ref.shape, bool)).figures
    assert figures["status"]["count"] == 0 and math.isnan(figures["status"]["percent"])
    assert all(math.isnan(v) for v in figures["status"]["wilson95_percent"])
    assert math.isnan(percent(0, 0)) and percent(1, 4) == 25.0


def test_bad_input_names_the_fix():
    with pytest.raises(ValueError, match="same camera size"):
        score(arrays(disc(8, 8, 3)), arrays(disc(8, 9, 3)))
    with pytest.raises(ValueError, match="boolean"):
        score(arrays(disc()), arrays(disc()), judged=np.ones((40, 40)))


def test_a_sampled_reference_has_an_interior_away_from_its_edges():
    # Its untraced pixels hold no surface: a centre deep inside the disc is interior, one on the rim is not.
    ref = disc()
    centre = np.zeros(ref.shape, bool)
    centre[20, 20] = centre[20, 8] = True
    traced = np.zeros(ref.shape, bool)
    for r, c in zip(*np.nonzero(centre)):
        traced[r - 1:r + 2, c - 1:c + 2] = True
    sampled = np.where(traced, ref, UNRESOLVED).astype(np.uint8)
    figures = score(arrays(ref, 4.5), arrays(sampled), judged=centre, traced=traced).figures
    assert figures["depth"]["count"] == 2 and figures["depth_interior"]["count"] == 1
    assert figures["depth_interior"]["rel_max"] == 0.125
