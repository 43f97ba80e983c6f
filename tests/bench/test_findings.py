"""Every finding sentence read off its table: the report's findings regenerated from small synthetic pooled
records, each sentence checked against the verdicts it cites. Each contradiction a finding could make is a case here:
"does not move with the image size" while one size differs, "at matched error" while errors differ (now: one error budget, tuned eps),
"faster" without a test that decides it."""
from __future__ import annotations

import re

import numpy as np

from compare.bench.report import costs, verdicts
from compare.bench.report import writer as report

BUDGET = {"mismatch_pct": 0.25, "depth_rel_p99": 0.01}


def case(method, n, seconds, group="cost", size=(600, 600), settings=None, processes=10, spread=0.04, error=0.0,
         match=None):
    """A pooled record as sweep.aggregate makes it: ``processes`` process medians spread evenly within +-spread."""
    def timing(v):
        medians = list(v * (1 + spread * np.linspace(-1, 1, processes)))
        return {"median": v, "center": v, "min": min(medians), "max": max(medians), "ci95": [v * 0.98, v * 1.02],
                "process_medians": medians, "between_cv": spread / 2, "within_cv": 0.01}

    return {"ok": True, "spec": {"method": method, "n": n, "size": list(size), "settings": settings or {},
                                 "group": group, **({"match": match} if match else {})},
            "timing": {"render_s": timing(seconds), "setup_s": timing(seconds / 2), "total_s": timing(1.5 * seconds)},
            "rounds": processes, "triangles": 0 if method == "march" else 4 * 4**n, "error": {"mismatch_pct": error},
            "steps": {"mean_per_hit": 12.0}}


def sweep_records(processes=10, raster_at_1200=None, matched=((0, 0.5, 0.2), (8, 0.002, 0.25))):
    """Levels 0..8 at 600x600 and 6, 8 at 1200x1200; march ~flat, raster and trace growing with n."""
    recs = []
    for size, levels, group in (((600, 600), range(9), "cost"), ((1200, 1200), (6, 8), "resolution")):
        for n in levels:
            scale = 4 if size[0] == 1200 else 1
            recs.append(case("march", n, 0.02 * scale * (1 + 0.05 * n), group, size, processes=processes,
                             error=0.025 * (n + 1)))
            raster = 0.001 * scale * 4 ** (n / 2)
            if size[0] == 1200 and raster_at_1200 is not None and n in raster_at_1200:
                raster = raster_at_1200[n]
            recs.append(case("raster", n, raster, group, size, processes=processes))
            recs.append(case("trace", n, 0.05 * scale, group, size, processes=processes))
    recs.append(case("peer-trimesh", 8, 0.1, "peers", processes=processes))
    recs.append(case("peer-pyrender", 8, 0.2, "peers", processes=processes))
    for n, eps, error in matched:  # march at one error budget: its own eps at each level
        recs.append(case("march", n, 0.02 * (1 + 0.1 * n), "matched", settings={"eps": eps}, processes=processes,
                         error=error, match={**BUDGET, "tuned_from": 0.01, "reached": True}))
    return recs


def cited(sentence):
    """``{verdict: levels}`` as a sentence states them: 'march faster at n = 3, 4; not decided at n = 5'."""
    return {word: [int(v) for v in levels.split(", ")]
            for word, levels in re.findall(r"(march faster|march slower|not decided) at n = ([\d, ]+\d)", sentence)}


def test_each_crossover_sentence_states_the_verdicts_of_its_table():
    recs = sweep_records()
    decided = verdicts.of(recs)
    found = report.findings(recs)
    for (sentence, _), key in zip(found[:2], ("total_s", "render_s")):
        for method, part in zip(costs.OUR_MESH_METHODS, sentence.split(": ", 1)[1].split("; march against ")):
            table = costs.crossover(recs, method, key, decisions=decided)
            expected = {w: costs.levels_with(table, w) for w in set(table["verdicts"])}
            assert cited(part) == expected, (method, key, part)


def test_a_size_that_differs_is_a_move_never_does_not_move():
    # At 1200x1200 raster is made faster than march at n = 8 where at 600x600 it is slower.
    recs = sweep_records(raster_at_1200={8: 0.0001})
    by_size = costs.crossover_by_size(recs, decisions=verdicts.of(recs))
    assert by_size[(600, 600)]["raster"]["verdicts"][-1] == "march faster"
    assert by_size[(1200, 1200)]["raster"]["verdicts"][-1] == "march slower"
    sentence = report.size_sentence(by_size)
    assert "move with the image size" in sentence and "do not move" not in sentence
    assert "raster at n = 8 (600x600: march faster, 1200x1200: march slower)" in sentence


def test_does_not_move_only_when_every_common_level_is_decided_alike():
    recs = sweep_records(raster_at_1200={6: 0.001 * 4 * 4**3, 8: 0.001 * 4 * 4**4})
    by_size = costs.crossover_by_size(recs, decisions=verdicts.of(recs))
    sentence = report.size_sentence(by_size)
    same = all(len({by_size[s][m]["verdicts"][by_size[s][m]["levels"].index(n)] for s in by_size}) == 1
               for m in costs.OUR_MESH_METHODS for n in (6, 8))
    assert same and "do not move" in sentence and "(n = 6, 8)" in sentence
    # The same records with three processes a case: nothing is decided, so neither "moves" nor "does not move".
    few = sweep_records(processes=3)
    sentence = report.size_sentence(costs.crossover_by_size(few, decisions=verdicts.of(few)))
    assert "is not decided" in sentence and "do not move" not in sentence


def test_faster_needs_the_corrected_test():
    few = sweep_records(processes=3)  # three processes a side: the smallest rank-test p is 0.1
    sentences = " ".join(s for s, _ in report.findings(few))
    assert "march faster" not in sentences and "ours is faster" not in sentences and "theirs is faster" not in sentences
    assert set(cited(sentences)) == {"not decided"}
    many = sweep_records()
    peers = next(s for s, _ in report.findings(many) if s.startswith("Against the peers"))
    assert "peer-trimesh" in peers and "ours is faster" in peers and "p(Holm)" in peers


def _march_cost_sentence(recs):
    return next((s for s, _ in report.findings(recs) if s.startswith("Marching cost")), None)


def test_march_cost_is_read_at_one_error_budget_never_across_differing_errors():
    # Both levels within the budget: the sentence names each level's eps and error, and no miss.
    sentence = _march_cost_sentence(sweep_records())
    assert "at one error budget (mismatch <= 0.25% of the sampled pixels, depth p99 <= 0.01 against exact" in sentence
    assert "n = 0 at eps 0.5 (mismatch 0.2%)" in sentence and "n = 8 at eps 0.002 (mismatch 0.25%)" in sentence
    assert "NOT within" not in sentence and "verdict: not decided" not in sentence  # ten processes: decided
    # The top level's error over the budget (its eps was not small enough): said, and nothing is decided.
    missed = _march_cost_sentence(sweep_records(matched=((0, 0.5, 0.2), (8, 0.002, 0.5))))
    assert "n = 8 at eps 0.002 (mismatch 0.5%, NOT within the budget)" in missed
    assert missed.endswith("verdict: not decided.")
    # The default-eps cases (errors 0.025% -> 0.225% here) are never read as the claim's: without the matched
    # group there is no march-cost finding at all.
    assert _march_cost_sentence(sweep_records(matched=())) is None


def test_every_comparison_the_report_reads_is_in_the_family():
    recs = sweep_records()
    decided = verdicts.of(recs)
    assert decided.size == len(verdicts.pairs(recs)) and decided is verdicts.of(recs)
    march8 = next(r for r in recs if r["spec"]["method"] == "march" and r["spec"]["n"] == 8
                  and r["spec"]["group"] == "cost")
    trace8 = next(r for r in recs if r["spec"]["method"] == "trace" and r["spec"]["n"] == 8
                  and r["spec"]["group"] == "cost")
    one_way, other_way = decided.get(march8, trace8, "render_s"), decided.get(trace8, march8, "render_s")
    assert one_way["p_holm"] == other_way["p_holm"] and abs(one_way["ratio"] * other_way["ratio"] - 1) < 1e-12
    assert {one_way["verdict"], other_way["verdict"]} == {"faster", "slower"}
    peer = next(r for r in recs if r["spec"]["method"] == "peer-trimesh")
    try:
        decided.get(peer, march8, "render_s")  # not a comparison of the report
    except KeyError:
        pass
    else:
        raise AssertionError("a comparison outside the family must not get a verdict")


def test_the_records_order_never_changes_a_sentence():
    """The sweep runs its cases in a shuffled order: findings from the same records in another order read alike."""
    recs = sweep_records()
    assert [s for s, _ in report.findings(recs)] == [s for s, _ in report.findings(recs[::-1])]
    peers = next(s for s, _ in report.findings(recs) if s.startswith("Against the peers"))
    assert peers.index("peer-pyrender") < peers.index("peer-trimesh")
