"""The hard cases of compare/bench/claims/hardcases.py: each test holds one case's measured behaviour. All cases
run once, through the CLI (``hardcases --quick``), into a pytest temporary folder; the tests read the numbers
back from ``hardcases.json``. Each case also carries a verdict (its own rule over its numbers): the quick run
must judge every case "as expected", and every rule must be able to say "NOT as expected" when fed numbers
that break its expectation.
"""
import contextlib
import copy
import io
import json
import math
import re

import pytest

from compare import cli
from compare import tolerances as tol
from compare.bench.claims import hardcases
from compare.bench.claims import registry as claims
from compare.bench.claims.protocol import AS_EXPECTED, HARD_CASES_SECTION, NOT_AS_EXPECTED, Claim


@pytest.fixture(scope="module")
def run(gl_context, tmp_path_factory):
    out = tmp_path_factory.mktemp("hardcases") / "h"
    stderr = io.StringIO()  # run_all's progress lines, which carry the verdicts
    with contextlib.redirect_stderr(stderr):
        rc = cli.main(["hardcases", "--quick", "--out", str(out)])
    data = json.loads((out / "hardcases.json").read_text())
    return {"rc": rc, "out": out, "cases": {c["name"]: c for c in data["cases"]}, "quick": data["quick"],
            "code": data["machine"]["code"], "stderr": stderr.getvalue()}


def numbers(run, name):
    return run["cases"][name]["numbers"]


def test_cli_writes_json_index_and_pngs(run):
    assert run["rc"] == 0
    assert run["quick"] is True
    out = run["out"]
    assert (out / "index.md").is_file() and (out / "hardcases.json").is_file()
    names = [c["name"] for c in run["cases"].values()]
    assert len(names) == 10
    index = (out / "index.md").read_text()
    for k, name in enumerate(names, 1):
        assert (out / f"{k:02d}_{name}.png").is_file()
        assert f"{k:02d}_{name}.png" in index
    for case in run["cases"].values():
        assert case["claim"] and case["fix"] and case["figure"]
    assert not list(out.parent.glob(".h.*"))  # the scratch folder is gone


def test_cli_unknown_flag_is_usage_error(tmp_path, capsys):
    assert cli.main(["hardcases", "--bogus"]) == 2
    assert "error:" in capsys.readouterr().err


def test_grazing_mismatches_stay_on_the_in_plane_row(run):
    g = numbers(run, "grazing")
    assert g["centre_row_max_abs_d_dot_n"] < 1e-15  # the row really looks along the plane
    for method in ("raster", "trace", "march"):
        m = g[method]
        assert m["mismatch_centre_row_px"] > 0  # the plane is hard for every method
        assert m["mismatch_in_band_px"] >= m["mismatch_centre_row_px"]
        assert m["off_edge_px"] == 0
        # exact sees gaps in the row that raster and march fill
    assert g["raster"]["centre_row_hits"] > g["exact_centre_row_hits"]
    assert g["march"]["centre_row_hits"] > g["exact_centre_row_hits"]
    assert g["raster"]["unresolved_px"] == 0 and g["trace"]["unresolved_px"] == 0


def test_fold_plane_all_methods_pass(run):
    f = numbers(run, "fold_plane")
    assert f["eye"][0] + f["eye"][1] == 0
    for method in ("raster", "trace", "march"):
        assert f[method]["check_passed"], f[method]["failures"]
        assert f[method]["off_edge_px"] == 0


def test_inside_mesh_methods_see_exit_faces_march_reports_zero(run):
    i = numbers(run, "inside")
    pixels = i["size"][0] * i["size"][1]
    assert i["exact_hit_px"] == pixels and i["exact_depth_min"] > 0.1
    for method in ("raster", "trace"):
        assert i[method]["mismatch_px"] == 0
        assert i[method]["depth_rel_max"] < 1e-5
    m = i["march"]
    assert m["hit_px"] == pixels and m["depth_zero_px"] == pixels
    assert m["depth_max"] == 0.0 and m["steps_max"] == 1
    assert m["depth_rel_max"] == 1.0  # depth 0 against an exit face at t > 0


def test_far_away_float32_origins_break_trace_and_march(run):
    far = numbers(run, "far_away")
    near_, away = far["1000"], far["100000"]
    # At 1e3 float32 still places the object: march f32 matches f64 pixel for pixel.
    assert near_["march_f32"]["mismatch_px"] == near_["march_f64"]["mismatch_px"]
    # At 1e5 the float32 eye is off by ~0.008 units.
    assert away["march_f32"]["unresolved_px"] > 0
    assert away["march_f64"]["unresolved_px"] == 0
    assert away["march_f32"]["mismatch_px"] > 10 * max(1, away["march_f64"]["mismatch_px"])
    assert away["march_f32"]["mismatch_%"] > 5
    assert away["trace"]["mismatch_px"] > near_["trace"]["mismatch_px"]
    assert away["raster"]["mismatch_px"] <= 2  # relative-to-eye matrix in float64, rounded once


def test_touch_points(run):
    t = numbers(run, "touch_points")
    rays = [k for k in t if k.startswith("v")]
    assert len(rays) == 6
    back = t["distance_to_point"]
    for key in rays:
        row = t[key]
        assert row["de_at_point_f32"] == 0.0
        assert row["march"]["at_touch"]  # the marcher always stops at the point
        for method in ("exact", "trace", "raster", "march"):
            assert row[method]["status"] == 1
            # each method reports either the touching point or the next surface behind it
            got = row[method]["t"]
            assert abs(got - back) < 1e-3 or abs(got - row["exact_t_after_touch"]) < 1e-3, (key, method, got)
        if row["direction_exact_in_float64"]:
            assert row["exact"]["at_touch"]
            assert row["exact_t_after_touch"] == pytest.approx(back + 2.0)  # the opposite touch point
    assert t["rays_stopping_at_touch_point"]["march"] == 6
    # exact directions always touch; a rounded (tilted) one touches or not by its last bit
    assert t["rays_stopping_at_touch_point"]["exact"] >= sum(t[k]["direction_exact_in_float64"] for k in rays)


def test_high_n(run):
    h = numbers(run, "high_n")
    scan = h["scan"]
    assert [r["n"] for r in scan] == sorted(r["n"] for r in scan) and scan[-1]["n"] >= 24
    # Two marchers whose rounding differs may stop one step apart; a step near the surface is within
    # march's own depth tolerance (MARCH_DEPTH_FOOTPRINTS eps footprints at t <= |eye| + sqrt(3),
    # under 1.5 |eye| for this camera), which is what float32 must stay within.
    depth_bound = tol.MARCH_DEPTH_FOOTPRINTS * h["hit_threshold_units_at_origin"] * 1.5
    for r in scan:
        # float32 folds never part from float64 at the default eps: rounding << hit threshold
        assert r["f32_vs_f64_%"] <= 0.1
        assert r["f32_vs_f64_depth_abs_max"] < depth_bound
        assert r["f32_unresolved_px"] == 0
    assert h["first_n_march_f32_deviates_from_f64"] is None
    # ... which the figure says in words, never as "n=None"
    headline = run["cases"]["high_n"]["figure"]
    assert "None" not in headline and f"never (n <= {scan[-1]['n']})" in headline
    # the eps-thickened dust departs from exact more and more with n
    assert scan[-1]["f32_vs_exact_%"] > scan[0]["f32_vs_exact_%"]
    assert scan[-1]["exact_hit_%_sampled"] < scan[0]["exact_hit_%_sampled"]
    # derived from the case's own image size and eye: the first level whose leaf edge 2*sqrt(2)/2^n
    # is shorter than the hit threshold (eps pixel footprints at the eye's distance from the origin)
    k = h["first_n_leaf_edge_below_hit_threshold"]
    edge = lambda n: 2 * math.sqrt(2) / 2.0**n  # noqa: E731
    assert edge(k) < h["hit_threshold_units_at_origin"] <= edge(k - 1)
    mesh = h["mesh"]
    # float32 facts, the same for every image and eye: 24 significant bits
    assert mesh["first_n_edge_below_float32_spacing_at_1"] == 25
    assert mesh["first_n_vertices_merge_computed"] == mesh["first_n_vertices_merge_measured"] == 26
    for c in mesh["collisions"]:
        assert c["distinct_float64"] == c["vertices"]
        assert (c["merged"] > 0) == (c["n"] >= 26)


def test_eps_tiny_gives_unresolved_never_misses(run):
    e = numbers(run, "eps_tiny")
    tiny, default = e["eps_1e-6"], e["eps_default"]
    assert tiny["unresolved_px"] > 0
    assert e["unresolved_where_exact_misses"] == 0
    assert e["unresolved_where_exact_hits"] == tiny["unresolved_px"]
    # tiny eps loses no hits: no pixel exact hits comes back a miss
    assert tiny["miss_where_ref_hits"] == 0
    assert tiny["miss_where_ref_hits"] <= default["miss_where_ref_hits"]
    # and where it does resolve a hit its depth is float32-exact
    assert tiny["depth_rel_max"] < 1e-5 < default["depth_rel_max"]


def test_step_factor_over_one_overshoots(run):
    s = numbers(run, "step_over")
    one, two = s["step_1"], s["step_2"]
    assert two["mismatch_px"] > 2 * one["mismatch_px"]
    assert two["miss_where_ref_hits"] > one["miss_where_ref_hits"]  # holes
    assert two["depth_rel_p99"] > one["depth_rel_p99"]
    assert two["mean_steps"] < s["step_1.5"]["mean_steps"] < one["mean_steps"]


def test_step_factor_under_one_costs_steps(run):
    s = numbers(run, "step_under")
    assert s["step_1"]["mean_steps"] < s["step_0.8"]["mean_steps"] < s["step_0.5"]["mean_steps"]
    assert s["step_0.5"]["steps_ratio"] > 1.5
    for key in ("step_0.8", "step_0.5"):
        assert s[key]["mismatch_px"] <= s["step_1"]["mismatch_px"] + 10  # the picture barely changes
        assert s[key]["time_ratio"] > 0  # reported, not judged: a real ratio of two measured times


def test_near_plane_wrecks_unorm24_not_float32(run):
    r = numbers(run, "near_plane")
    default, f32, u24 = r["unorm24_near_default"], r["float32_near_1e-06"], r["unorm24_near_1e-06"]
    assert u24["depth_rel_p99"] > 1000 * default["depth_rel_p99"]
    assert u24["depth_rel_p99"] > 1e-2
    assert u24["depth_quantum"] > 1.0 > r["unorm24_near_0.0001"]["depth_quantum"] > 1e-3
    assert f32["depth_rel_p99"] < 1e-5 and f32["depth_quantum"] < 1e-6
    assert r["float32_near_0.0001"]["depth_rel_p99"] < 1e-5
    assert u24["miss_where_ref_hits"] > r["unorm24_near_0.0001"]["miss_where_ref_hits"]


# --------------------------------------------------------------------------
# verdicts
# --------------------------------------------------------------------------

def test_every_case_has_a_rule_and_a_verdict(run):
    assert [c.name for c in hardcases.CASES] == list(run["cases"])
    assert claims.REGISTRY.in_section(HARD_CASES_SECTION) == hardcases.CASES  # the command ran the registry's
    assert run["code"]["sources_sha256"]  # the record says which code ran it
    index = (run["out"] / "index.md").read_text()
    assert "| verdict |" in index
    for case in hardcases.CASES:
        row = run["cases"][case.name]
        assert isinstance(case, Claim) and row["command"] == "python -m compare hardcases"
        assert row["rule"] == case.rule and len(row["rule"]) > 20
        assert row["verdict"] in (AS_EXPECTED, NOT_AS_EXPECTED)
        # the verdict is a function of the stored numbers: re-judging hardcases.json agrees
        assert case.verdict(row["numbers"]) == row["verdict"]
        assert f"| {case.name} | {row['verdict']} |" in index
        assert re.search(rf"\] {case.name} \.\.\. [\d.]+ s, {row['verdict']}: ", run["stderr"])  # the progress line


def test_every_verdict_is_as_expected_in_the_quick_run(run):
    wrong = {name: c["rule"] for name, c in run["cases"].items() if c["verdict"] != AS_EXPECTED}
    assert not wrong, wrong


def _set(path, value):
    """A change to a copy of a case's numbers: ``path`` is the key chain, ``value`` a constant or ``f(numbers)``."""
    def change(numbers):
        target = numbers
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value(numbers) if callable(value) else value
    return change


# For every case, numbers that break its expectation (one figure changed).
BREAKS = [
    ("grazing", "march fills no hole", _set(("march", "centre_row_hits"), lambda g: g["exact_centre_row_hits"])),
    ("grazing", "a mismatch off the edges", _set(("trace", "off_edge_px"), 1)),
    ("fold_plane", "trace fails the check", _set(("trace", "check_passed"), False)),
    ("inside", "march finds an exit face", _set(("march", "depth_zero_px"), lambda i: i["march"]["depth_zero_px"] - 1)),
    ("inside", "raster depth unmeasured (nan)", _set(("raster", "depth_rel_max"), None)),
    ("far_away", "float32 march resolves at 1e5", _set(("100000", "march_f32", "unresolved_px"), 0)),
    ("touch_points", "march passes a touch point", _set(("v0v2", "march", "at_touch"), False)),
    ("touch_points", "trace misses a ray", _set(("v1v2", "trace", "t"), "inf")),
    ("high_n", "float32 march parts from float64", _set(("first_n_march_f32_deviates_from_f64",), 20)),
    ("high_n", "vertices merge early", _set(("mesh", "first_n_vertices_merge_measured"), 24)),
    ("eps_tiny", "tiny eps loses hits", _set(("eps_1e-6", "miss_where_ref_hits"), 3)),
    ("step_over", "x2 no worse than x1", _set(("step_2", "mismatch_px"), lambda s: s["step_1"]["mismatch_px"])),
    ("step_under", "x0.5 changes the picture",
     _set(("step_0.5", "mismatch_px"), lambda s: s["step_1"]["mismatch_px"] + 50)),
    ("near_plane", "float32 reversed-Z suffers too", _set(("float32_near_1e-06", "depth_rel_p99"), 0.1)),
]


def test_every_case_has_a_breaking_example():
    assert {name for name, _, _ in BREAKS} == {c.name for c in hardcases.CASES}


@pytest.mark.parametrize("name, why, change", BREAKS, ids=[f"{n}: {w}" for n, w, _ in BREAKS])
def test_rule_fails_on_numbers_that_break_it(run, name, why, change):
    case = next(c for c in hardcases.CASES if c.name == name)
    numbers = run["cases"][name]["numbers"]
    assert case.verdict(numbers) == AS_EXPECTED
    broken = copy.deepcopy(numbers)
    change(broken)
    assert case.verdict(broken) == NOT_AS_EXPECTED, why
    assert case.verdict(numbers) == AS_EXPECTED  # the rule judged the copy, not the stored numbers


def test_index_marks_a_broken_expectation():
    row = {"name": "x", "verdict": NOT_AS_EXPECTED, "figure": "h", "fix": "f", "claim": "w", "rule": "r"}
    index = hardcases._index([row])
    assert "| 1 | x | **NOT as expected** | h | f | - |" in index
    assert "*Rule*: r. *Verdict*: NOT as expected." in index


def test_first_n_words():
    assert hardcases._first_n(8, 24) == "from n=8"
    assert hardcases._first_n(None, 24) == "never (n <= 24)"
