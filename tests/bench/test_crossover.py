"""The answer's grid, its path totals, its decision map and the sentences read off it."""
from __future__ import annotations

import re

import numpy as np
import pytest

from compare.bench import rules
from compare.bench.path import crossover
from compare.io import code_identity
from compare.stats import FASTER, SLOWER
from renderers.registry import OURS

SIZE = [600, 600]


def run_record(method, n, first, later, label="cold", size=SIZE, process=0, spread=0.02, eps=None):
    """A camera-path run as camera_path.run_path records it (round ``process``): an open of 0, then a first call and
    later calls, all scaled by one log-normal factor of sd ``spread``, drawn for this run alone."""
    seed = [OURS.index(method), n, process, label == "warm"]
    wobble = float(np.exp(spread * np.random.default_rng(seed).standard_normal()))
    calls = [first * wobble] + [later * wobble] * 5
    return {"ok": True, "round": process, "renderer": f"{method}-kept", "open_s": 0.0,
            "spec": {"group": crossover.GROUP, "method": method, "n": n, "size": list(size), "label": label,
                     "frames": 6, "settings": {} if eps is None else {"eps": eps}},
            "frames": {"call_s": calls, "setup_s": [first * 0.9 * wobble] + [0.0] * 5}}


def scenario(raster=None, processes=rules.CROSSOVER["processes"], spread=0.02):
    """Levels 0-10: march 0.5 s to set up, 20 ms a frame; trace 50 ms and 10 ms; raster 10 ms and 10 ms x 2^(n - 6)."""
    raster = raster or {}
    records = []
    for n in (0, 2, 4, 6, 8, 9, 10):
        for k in range(processes):
            records.append(run_record("march", n, 0.5, 0.02, process=k, spread=spread, eps=0.01))
            records.append(run_record("trace", n, 0.05, 0.01, process=k, spread=spread))
            first, later = raster.get(n, (0.01, 0.01 * 2.0 ** (n - 6)))
            records.append(run_record("raster", n, first, later, process=k, spread=spread))
    return records


def one_map(records):
    [decision] = crossover.maps(crossover.summarise(records))
    return decision


def test_the_grid_is_every_technique_through_the_crossover_levels_and_march_beyond():
    specs = crossover.grid()
    ours = {(s["method"], s["n"], tuple(s["size"]), s["label"]) for s in specs}
    for n in rules.CROSSOVER["levels"]:
        for method in OURS:
            assert {(method, n, tuple(rules.CROSSOVER["size"]), label) for label in ("cold", "warm")} <= ours
    assert {s["n"] for s in specs if s["method"] == "march"} >= set(rules.CROSSOVER["march_levels"])
    assert max(s["n"] for s in specs if s["method"] != "march") == max(rules.CROSSOVER["levels"])
    large = {s["n"] for s in specs if s["size"] == rules.CROSSOVER["large_size"]}
    assert large == set(rules.CROSSOVER["large_levels"])
    assert all(s["match"] is True for s in specs if s["method"] == "march")
    assert not any("match" in s for s in specs if s["method"] != "march")
    code = code_identity()  # once: each case's id is its spec's and this code's
    assert len({crossover.camera_path.sweeps.case_id(s, code) for s in specs}) == len(specs)
    assert crossover.design()["processes"] == rules.CROSSOVER["processes"] >= 5


def test_a_path_costs_the_open_the_first_call_and_the_later_calls_at_their_median():
    record = {"open_s": 0.1, "frames": {"call_s": [0.5, 0.01, 0.03, 0.02]}}
    assert crossover.path_total(record, 1) == pytest.approx(0.6)
    assert crossover.path_total(record, 10) == pytest.approx(0.6 + 9 * 0.02)
    assert crossover.path_total(record, 1000) == pytest.approx(0.6 + 999 * 0.02)


def test_the_map_names_the_technique_decided_fastest_in_each_cell():
    decision = one_map(scenario())
    # F = 1: trace's 50 ms still frame beats march's 0.5 s; raster's 10 ms beats both at every level.
    assert all(decision["cells"][(n, 1)]["fastest"] == "raster" for n in decision["levels"])
    # F = 1000: raster's later frame passes trace's 10 ms between n = 4 and 8; at n = 6 both draw in 10 ms (a tie).
    assert decision["cells"][(4, 1000)]["fastest"] == "raster"
    assert decision["cells"][(10, 1000)]["fastest"] == "trace"
    tie = decision["cells"][(6, 1000)]
    assert tie["fastest"] is None and tie["why"] == crossover.WITHIN_MARGIN
    assert crossover.fastest_words(decision, 1) == "raster fastest at every level measured, n = 0-10"
    assert tie["contenders"] == ["raster", "trace"]
    assert crossover.fastest_words(decision, 1000) == (
        f"raster fastest at n = 0-4; {' or '.join(tie['contenders'])} (not decided between them: within the margin) "
        f"at n = 6; trace fastest at n = 8-10")


def test_noise_is_said_as_too_noisy_never_as_a_lead():
    decision = one_map(scenario(raster={n: (0.05, 0.01) for n in (0, 2, 4, 6, 8, 9, 10)}, spread=0.6))
    cell = decision["cells"][(4, 1000)]
    assert cell["fastest"] is None and cell["why"] == crossover.TOO_NOISY
    assert "not decided (too noisy)" in crossover.fastest_words(decision, 1000)


def test_fewer_processes_than_the_design_decide_nothing_and_say_so():
    decision = one_map(scenario(processes=rules.CROSSOVER["processes"] - 1))
    assert all(cell["fastest"] is None and cell["why"] == crossover.TOO_FEW for cell in decision["cells"].values())
    assert crossover.fastest_words(decision, 1) == "not decided (too few processes) at n = 0-10"


def cited(sentence):
    """``{(F, n): words}`` as a pair sentence states them, read back with its ratios."""
    out = {}
    for frames, body in re.findall(r"F = ([\d, ]+?): (.+?) \(\w+/\w+ ", sentence):
        for words, span in re.findall(r"((?:\w+ )?(?:faster|slower)|not decided \([a-z ]+\)) at "
                                      r"(?:every level measured, )?n = (\d+(?:-\d+)?)", body):
            for F in frames.split(", "):
                out[(int(F), span)] = words
    return out


def table_words(decision, a, b):
    """The same, from the tests of the map: each run of levels with one verdict, by F."""
    out = {}
    for F in decision["frames"]:
        verdicts = [crossover._pair_verdict(decision, a, b, n, F) for n in decision["levels"]]
        k = 0
        while k < len(verdicts):
            j = k
            while j + 1 < len(verdicts) and verdicts[j + 1] == verdicts[k]:
                j += 1
            lo, hi = decision["levels"][k], decision["levels"][j]
            word = verdicts[k]
            out[(F, str(lo) if lo == hi else f"{lo}-{hi}")] = {FASTER: f"{a} faster", SLOWER: f"{a} slower"}.get(
                word, word)
            k = j + 1
    return out


def test_every_pair_sentence_states_the_verdicts_of_its_map():
    decision = one_map(scenario())
    sentences = crossover.findings([decision])
    assert len(sentences) == len(crossover.PAIRS)
    for (a, b), sentence in zip(crossover.PAIRS, sentences):
        assert sentence.startswith(f"{a} against {b}, 600x600, cold caches: ")
        assert cited(sentence) == table_words(decision, a, b), sentence
        assert "not decided faster" not in sentence and "not faster" not in sentence


def test_the_sentence_check_fails_when_a_sentence_and_its_map_disagree():
    decision = one_map(scenario())
    sentence = crossover.pair_sentence(decision, "raster", "trace")
    # Flip one test's verdict after the sentence was written: the check must see it.
    test = next(t for t in decision["tests"] if (t["a"], t["b"], t["n"], t["F"]) == ("raster", "trace", 0, 1))
    test["verdict"] = SLOWER if test["verdict"] == FASTER else FASTER
    assert cited(sentence) != table_words(decision, "raster", "trace")


def test_the_answer_box_says_who_is_fastest_cold_still_and_warm_animated():
    cold = scenario()
    warm = [{**r, "spec": {**r["spec"], "label": "warm"}} for r in scenario()]
    maps = crossover.maps(crossover.summarise(cold + warm))
    lines = crossover.answer(maps)
    tie = next(d for d in maps if d["label"] == "warm")["cells"][(6, 100)]["contenders"]
    assert lines == ["A still frame, caches cold (a first run), 600x600: raster fastest at every level measured, "
                     "n = 0-10.",
                     "An animation of 100 frames, caches warm (any later run), 600x600: raster fastest at n = 0-4; "
                     f"{' or '.join(tie)} (not decided between them: within the margin) at n = 6; trace fastest at "
                     "n = 8-10."]


@pytest.mark.gl
def test_a_run_draws_with_its_settings_and_records_them(tmp_path, gl_context):
    from compare.bench.path import camera_path

    spec = {"group": crossover.GROUP, "method": "march", "n": 1, "size": [24, 24], "frames": 3, "label": "cold",
            "budget_s": 30.0, "settings": {"eps": 0.05}}
    records = camera_path.run(tmp_path, [spec], rounds=2)
    assert [r["ok"] for r in records] == [True, True], records
    [summary] = crossover.summarise(records)
    assert summary["eps"] == 0.05 and summary["rounds"] == 2 and set(summary["total"]) == set(crossover.FRAMES)
    bad = camera_path.run(tmp_path / "bad", [{**spec, "settings": {"eps": -1.0}}], rounds=1)
    assert not bad[0]["ok"] and "eps" in bad[0]["error"]


def test_a_march_level_whose_tuning_missed_the_budget_is_said_so(tmp_path):
    from compare.bench.report import crossover as report_crossover
    from compare.bench.report.doc import Doc

    records = scenario()
    for r in records:
        if r["spec"]["method"] == "march":
            r["spec"]["match"] = {"reached": r["spec"]["n"] != 10}
    records += [run_record("march", 16, 0.5, 0.03, process=k, eps=1e-4) for k in range(rules.CROSSOVER["processes"])]
    for r in records[-rules.CROSSOVER["processes"]:]:
        r["spec"]["match"] = {"reached": False}
    doc = Doc()
    decisions = report_crossover.section(doc, records, tmp_path, agreement="Do they draw the same? ...")
    report_crossover.detail_section(doc, decisions)
    text = doc.markdown()
    assert "not at n = 10 (600x600) of the maps; not at n = 16 (600x600), march-only levels" in text
    assert text.count("(budget not reached)") == 2  # n = 10 and 16 (this scenario is cold only)
    assert "Not within the error budget: march at n = 10" in text
    assert "- Do they draw the same? ...; march's eps missed its error budget at n = 10 (600x600)." in text
