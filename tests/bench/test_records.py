"""The record types (compare/bench/runs/records.py): each refuses at the door what its readers cannot take, and
takes every record the toolkit wrote, the committed report's included."""
import gzip
import json
from pathlib import Path

import pytest

from compare import inputs
from compare.bench.runs import sweep
from compare.bench.runs.records import (BenchRecord, CaseSpec, EffectsRecord, MachineRecord, RunRecord,
                                       TuningEntry)

REPORT = Path(__file__).resolve().parents[2] / "reports" / "default"
RUN = {"case_id": "x", "spec": {"method": "march", "n": 1}, "round": 0, "ok": True}


@pytest.mark.parametrize("kind, value, words", [
    (RunRecord, {"spec": RUN["spec"]}, "has no 'case_id'"),
    (RunRecord, {**RUN, "spec": "march"}, "'spec' must be an object, got a string"),
    (RunRecord, {**RUN, "spec": {"n": 1}}, "'spec' has no 'method'"),
    (RunRecord, {**RUN, "spec": {"method": "march", "n": "1"}}, "'spec.n' must be a number, got a string"),
    (RunRecord, {**RUN, "round": "1"}, "'round' must be a number, got a string"),
    (RunRecord, {**RUN, "ok": 1}, "'ok' must be true or false, got 1"),
    (RunRecord, {**RUN, "priming": None}, "'priming' must be true or false, got null"),
    (BenchRecord, {"pairs": {}, "floors": {}, "machine": {}, "gl": {}}, "'pairs' must be a list, got an object"),
    (BenchRecord, {"pairs": [], "floors": {}, "machine": {}}, "has no 'gl'"),
    (EffectsRecord, {"matrix": [], "n": 2}, "has no 'repetition'"),
    (EffectsRecord, {**json.loads((REPORT / "effects.json").read_text()), "n": "2"}, "'n' must be a number, got a string"),
    (MachineRecord, {"cpu": "x"}, "has no 'cores'"),
    (MachineRecord, {"cpu": "x", "cores": True}, "'cores' must be a number, got true"),
    (TuningEntry, {"key": "k", "tuned": []}, "'tuned' must be an object, got a list"),
    (CaseSpec, [], "must be an object, got a list"),
    (CaseSpec, {"method": "march", "n": 1, "eps": 0.1}, "has an unknown key 'eps' (it holds method, n, group"),
    (CaseSpec, {"method": "march", "n": 1, "size": [8, 0]}, "each side from 1 to 8192 pixels, like [600, 600], got [8, 0]"),
    (CaseSpec, {"method": "march", "n": 1, "size": [8, 8, 8]}, "'size' must be [width, height]"),
    (CaseSpec, {"method": "march", "n": 1, "repeats": 0}, "'repeats' must be a whole number from 1 to 1000, got 0"),
    (CaseSpec, {"method": "march", "n": 1, "camera": {"up": [0, 1, 0]}}, "'camera' has an unknown key 'up' (it holds eye, target, fov)"),
    (CaseSpec, {"method": "march", "n": 1, "camera": {"eye": [1, "2", 3]}}, "'camera.eye[1]' must be a number, got a string"),
    (CaseSpec, {"method": "march", "n": 1, "camera": {"fov": None}}, "'camera.fov' must be a number, got null"),
    (CaseSpec, {"method": "march", "n": 2.5}, "'n' must be a whole number, got 2.5"),
])
def test_a_type_refuses_what_its_readers_cannot_take(kind, value, words):
    with pytest.raises(inputs.InputError) as refused:
        inputs.typed(value, kind, "the record f.json line 2", "pass the file the toolkit wrote")
    line = str(refused.value)
    assert line.startswith("the record f.json line 2") and line.endswith(": pass the file the toolkit wrote")
    assert words in line and "\n" not in line


def test_the_records_the_toolkit_wrote_pass():
    with gzip.open(REPORT / "results.jsonl.gz") as lines:
        runs = [json.loads(line) for line in lines] + [json.loads(line) for line in open(REPORT / "path.jsonl")]
    for record in runs:
        inputs.typed(record, RunRecord, "results", "fix")
    inputs.typed(json.loads((REPORT / "bench.json").read_text()), BenchRecord, "bench", "fix")
    inputs.typed(json.loads((REPORT / "machine.json").read_text()), MachineRecord, "machine", "fix")
    inputs.typed(json.loads((REPORT / "effects.json").read_text()), EffectsRecord, "effects", "fix")
    for line in open(REPORT / "error_budget.jsonl"):
        inputs.typed(json.loads(line), TuningEntry, "tuning", "fix")
    assert len(runs) > 100
    assert all(inputs.typed(s, CaseSpec, "spec", "fix") for s in (*sweep.grid(quick=True), *sweep.grid()))


def test_a_spec_filled_in_keeps_its_values_and_its_id():
    filled = inputs.typed({"method": "trace", "n": 3, "camera": {"eye": [3, 2, 4]}, "match": None,
                           "settings": {"threads": 1}}, CaseSpec, "spec", "fix").filled()
    assert filled == {"method": "trace", "n": 3, "group": "custom", "size": [600, 600], "settings": {"threads": 1},
                      "repeats": 3, "warmup": 1, "camera": {"eye": [3, 2, 4]}, "error": True, "warm": False}
    assert type(filled["camera"]["eye"][0]) is int  # 3 stays 3: the id hashes the spec's JSON
    assert sweep.spec_id(sweep.check_spec({"method": "trace", "n": 3})) == "1ead4672de8eb61b"
