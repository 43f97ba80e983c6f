"""One error budget for march at every level: eps tuned to the loosest within it, on the case's own error pixels."""
import json

import pytest

from compare.bench import rules
from compare.bench.runs import case, error_budget, sweep

pytestmark = pytest.mark.gl  # march renders here


def test_the_budget_is_the_rules_file_and_counts_whole_pixels():
    assert error_budget.budget() == {"mismatch_pct": rules.BUDGET_MISMATCH_PCT,
                                     "depth_rel_p99": rules.BUDGET_DEPTH_REL_P99}
    assert error_budget.target(4000)["count"] == int(rules.BUDGET_MISMATCH_PCT / 100 * 4000)
    limits = {"mismatch_pct": 0.25, "depth_rel_p99": 0.01}
    assert error_budget.within({"mismatch_pct": 0.25, "depth_rel_p99": 0.01}, limits)
    assert error_budget.within({"mismatch_pct": 0.1, "depth_rel_p99": None}, limits)  # no pixel hit by both
    for missed in ({"mismatch_pct": 0.275, "depth_rel_p99": 0.0}, {"mismatch_pct": 0.0, "depth_rel_p99": 0.02},
                   {"mismatch_pct": None}, None):
        assert not error_budget.within(missed, limits)


def _error_at(n, size, eps, samples):
    """The case's own error (compare.bench.runs.case), a render at ``eps``: no code shared with the tuning's loop."""
    from renderers import render
    from scenes import Scene, default_camera

    scene = Scene(n, default_camera(*size))
    return case.error_against_exact(render("march", scene, eps=eps), scene, samples)


def test_the_tuned_eps_is_within_the_budget_on_the_case_s_pixels_and_a_looser_one_is_not(gl_context, monkeypatch):
    # A looser budget than the rules' so that a small image has pixels to spare: 2% of 400 sampled pixels.
    monkeypatch.setattr(rules, "BUDGET_MISMATCH_PCT", 2.0)
    n, size, samples = 6, (64, 64), 400
    tuned = error_budget.tune(n, size, samples)
    assert tuned["reached"] and tuned["value"] != tuned["start"]
    limits = error_budget.budget()
    assert error_budget.within(_error_at(n, size, tuned["value"], samples), limits)
    # The bisection's boundary: the smallest eps it tried that missed lies within a few percent above.
    missed = min(t["eps"] for t in tuned["tried"] if t["count"] > error_budget.target(samples)["count"]
                 or t["depth_rel_p99"] > limits["depth_rel_p99"])
    assert tuned["value"] < missed <= tuned["value"] * 1.05
    assert not error_budget.within(_error_at(n, size, missed, samples), limits)


def test_resolve_tunes_once_and_a_resumed_sweep_finds_the_same_cases(gl_context, tmp_path, monkeypatch):
    spec = {"group": "matched", "method": "march", "n": 3, "size": [48, 48], "settings": {}, "repeats": 1,
            "warmup": 0, "error_samples": 200, "match": True}
    other = {**spec, "group": "cost", "match": None}
    first = error_budget.resolve([spec, other], tmp_path, progress=None)
    assert first[1] is other and first[0]["settings"]["eps"] > 0
    assert first[0]["match"] == {**error_budget.budget(), "tuned_from": 0.01, "reached": True}
    kept = [json.loads(line) for line in (tmp_path / error_budget.TUNED).read_text().splitlines()]
    assert len(kept) == 1 and kept[0]["tuned"]["value"] == first[0]["settings"]["eps"]
    monkeypatch.setattr(error_budget, "tune", lambda *a, **k: pytest.fail("tuned again"))
    again = error_budget.resolve([spec, other], tmp_path, progress=None)
    assert sweep.case_id(again[0]) == sweep.case_id(first[0])
    assert error_budget.resolve(again, tmp_path, progress=None) == again  # a resolved spec stays as it is
    # Under another version of the code the tuning is the code's own to make; with mixed, the kept one stands.
    monkeypatch.setattr(error_budget, "code_version", lambda code: "another-version")
    reused = error_budget.resolve([spec], tmp_path, progress=None, mixed=True)
    assert reused[0]["settings"]["eps"] == first[0]["settings"]["eps"]
    with pytest.raises(pytest.fail.Exception, match="tuned again"):
        error_budget.resolve([spec], tmp_path, progress=None)


def test_a_matched_spec_of_another_method_or_with_its_own_eps_is_refused(tmp_path):
    for bad in ({"method": "trace", "n": 3, "size": [8, 8], "settings": {}, "match": True},
                {"method": "march", "n": 3, "size": [8, 8], "settings": {"eps": 0.1}, "match": True}):
        with pytest.raises(ValueError, match="cannot be matched"):
            error_budget.resolve([bad], tmp_path, progress=None)
    assert not (tmp_path / error_budget.TUNED).exists()
