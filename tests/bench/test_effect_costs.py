"""The effects' extra costs in fresh processes: paired records from real children, and their summary."""
import numpy as np
import pytest

from compare.bench.effects import costs as effect_costs

CELLS = (("march", "light"), ("march", "ao"), ("trace", "light"), ("trace", "shadows"))


@pytest.mark.gl
def test_each_fresh_process_returns_paired_records():
    costs = effect_costs.run(n=0, size=(16, 16), processes=2, cells=CELLS, repeats=2, warmup=1,
                             progress=lambda line: None)
    assert [r["ok"] for r in costs["runs"]] == [True, True] and costs["failed"] == []
    for run in costs["runs"]:
        # Every cell of the process timed twice after its warm-up, the rounds drawn in a shuffled order.
        assert sorted(run["order"]) == [0, 0, 1, 1, 2, 2, 3, 3]
        assert all(len(c["render_s"]) == len(c["call_s"]) == 2 for c in run["cells"])
        assert all(c["call_s"][k] >= c["render_s"][k] > 0 for c in run["cells"] for k in range(2))
        assert "renderers.meshes._cached_arrays" in run["caches"]["cleared_after_every_render"]  # the level's mesh
        assert "under_load" in run["machine_state"]
    # The extra cost is the geometric mean of each process's own ratio of medians (an oracle from the raw runs).
    medians = {(c["method"], c["effect"]): [] for c in costs["runs"][0]["cells"]}
    for run in costs["runs"]:
        for c in run["cells"]:
            medians[(c["method"], c["effect"])].append(np.median(c["render_s"]))
    ao = effect_costs.extra(costs, "march", "ao")["render_s"]
    ratios = np.array(medians[("march", "ao")]) / np.array(medians[("march", "light")])
    assert ao["processes"] == 2 and ao["ratio"] == pytest.approx(np.exp(np.log(ratios).mean()))
    assert ao["ci"][0] < ao["ratio"] < ao["ci"][1] and isinstance(ao["covers_one"], bool)
    assert effect_costs.cell(costs, "trace", "shadows")["render_s"]["process_medians"] == \
        pytest.approx(medians[("trace", "shadows")])
    # Pairs whose cells were not run are absent, and asking for one says what to rerun.
    with pytest.raises(KeyError, match="rerun"):
        effect_costs.extra(costs, "march", "glow")


def test_a_failed_process_is_named_and_left_out():
    def run(ok, light, ao):
        cells = [{"method": "march", "effect": "light", "repeats": 2, "warmup": 1, "render_s": light, "call_s": light},
                 {"method": "march", "effect": "ao", "repeats": 2, "warmup": 1, "render_s": ao, "call_s": ao}]
        return {"ok": True, "cells": cells} if ok else {"ok": False, "error": "killed (out of memory?)"}

    found = effect_costs.summarise([run(True, [0.10, 0.12], [0.20, 0.22]), run(False, None, None),
                                    run(True, [0.20, 0.20], [0.40, 0.40])])
    assert found["failed"] == ["killed (out of memory?)"]
    ao = effect_costs.extra(found, "march", "ao")["render_s"]
    assert ao["processes"] == 2 and ao["ratio"] == pytest.approx(np.sqrt(0.21 / 0.11 * 2.0))
    assert effect_costs.share_text(ao).startswith("+") and "2 processes" in effect_costs.share_text(ao)


def test_the_slow_cell_is_timed_once_a_process_and_says_why():
    specs = {(s["method"], s["effect"]): s for s in effect_costs.cell_specs(repeats=2, warmup=1)}
    assert specs[("trace", "soft-shadows")]["repeats"] == 1 and specs[("march", "soft-shadows")]["repeats"] == 2
    # Its technique is warmed by trace's other cells (every warm-up runs before any timed render): none of its own.
    assert specs[("trace", "soft-shadows")]["warmup"] == 0
    assert all(s["warmup"] == 1 for key, s in specs.items() if key != ("trace", "soft-shadows"))
    assert "one timed render" in effect_costs.ONE_REPEAT[("trace", "soft-shadows")]
    # Alone in a process, nothing else warms its technique: it gets its own warm-up.
    [alone] = effect_costs.cell_specs(cells=(("trace", "soft-shadows"),), repeats=2, warmup=1)
    assert alone["warmup"] == 1 and alone["repeats"] == 1


@pytest.mark.gl
def test_span_parts_and_the_repetition_cells_come_from_the_fresh_processes():
    cells = (("trace", "light"), ("march", "repeat:1"), ("march", f"repeat:{effect_costs.MOST_COPIES}"))
    costs = effect_costs.run(n=0, size=(16, 16), processes=2, cells=cells, repeats=1, warmup=0,
                             progress=lambda line: None)
    trace = effect_costs.cell(costs, "trace", "light")
    assert {"secondary_s", "shade_s"} <= set(trace["parts_s"])
    # The share of chosen parts: the geometric mean of each process's own share (an oracle from the raw runs).
    shares = []
    for run in costs["runs"]:
        [parts] = next(c for c in run["cells"] if c["method"] == "trace")["render_parts"]
        shares.append((parts["secondary_s"] + parts["shade_s"]) / sum(parts.values()))
    share = effect_costs.part_share(trace, ("secondary_s", "shade_s"))
    assert share["processes"] == 2 and share["ratio"] == pytest.approx(np.exp(np.log(shares).mean()))
    with pytest.raises(KeyError, match="rerun"):
        effect_costs.part_share(trace, ("no_such_part",))
    modulo = effect_costs.extra(costs, "march", f"repeat:{effect_costs.MOST_COPIES}", "repeat:1")["render_s"]
    assert modulo["processes"] == 2 and modulo["ratio"] > 0
