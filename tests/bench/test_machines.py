"""A report of several machines: runs split by machine before pooling, nothing compared across machines. The runs
here are made up (no renders: the split, the pooling and the sections are what is tested); the report's
renders, claims and effects are stubbed so that each build takes a second.
"""
import copy
import re

import pytest

from compare import stats
from compare.bench.report import costs, doc, verdicts
from compare.bench.report import effects as report_effects
from compare.bench.report import writer as report
from compare.bench.runs import machines, sweep
from compare.io import code_identity

ROUNDS = 10  # the sweep's default processes: fewer decide nothing


def runs(march_times: float = 1.0, label=None) -> list[dict]:
    """ROUNDS rounds of raster, trace and march at n = 0..3 and a numpy-march peer at n = 3, timed like a machine where
    march's times are ``march_times`` ours; named as a worker labelled ``label`` names its runs (None: local)."""
    out, code = [], code_identity()  # once: each case's id is its spec's and this code's
    base = {"raster": lambda n: 2e-3 * 4.0 ** n / 8, "trace": lambda n: 3e-3 * 4.0 ** n / 8,
            "march": lambda n: 4e-3 * (1 + 0.1 * n) * march_times, "peer-numpy-march": lambda n: 0.5}
    cases = [("cost", m, n) for m in ("raster", "trace", "march") for n in range(4)] + [("peers", "peer-numpy-march", 3)]
    for r in range(ROUNDS):
        for group, method, n in cases:
            spec = {"group": group, "method": method, "n": n, "size": [32, 32], "settings": {}, "repeats": 3,
                    "warmup": 0}
            samples = {}
            for key, part in (("setup_s", 0.5), ("render_s", 1.0), ("total_s", 1.5)):
                samples[key] = [part * base[method](n) * (1 + 0.01 * (k + r)) for k in range(3)]
            run = {"case_id": sweep.case_id(spec, code), "round": r, "spec": spec, "ok": True,
                   "timing": {k: {"median": sorted(v)[1], "min": min(v), "max": max(v)} for k, v in samples.items()},
                   "samples": samples, "triangles": 0 if method == "march" else 4 * 4 ** n, "scene_bytes": 100 * 4 ** n,
                   "scene_peak_bytes": 1000, "baseline_rss_bytes": 10 ** 8, "de_evals": 1000,
                   "steps": {"histogram": [5, 3, 2]} if method == "march" else None}
            if r == 0:
                run["error"] = {"mismatch_pct": 0.5, "coverage_mae": 0.01, "depth_rel_p99": 1e-4}
            if label:
                run["machine"] = {"label": label, "cpu": f"{label} CPU", "cores": 64, "gl": {"GL_RENDERER": f"{label} GL"},
                                  "gpus": [f"{label} GPU"]}
            out.append(run)
    return out


@pytest.fixture(autouse=True)
def quick_intervals(monkeypatch):
    """Every interval the range of its samples: the bootstrap's thousand resamples per figure would make each
    pooling take seconds here, and what is tested is which runs are pooled, not how an interval is drawn."""
    def sample_range(groups, resamples=1000, seed=0, level=0.95):
        values = [v for g in groups for v in g]
        return min(values), max(values)

    monkeypatch.setattr(stats, "bootstrap_median_ci", sample_range)


@pytest.fixture
def quick_build(monkeypatch, tmp_path):
    """report.build with its renders, claims and effects stubbed: the README text of a set of runs."""
    def showcase(n, size, out_dir):
        (out_dir / "images.png").write_bytes(b"png")
        return {}

    monkeypatch.setattr(report, "showcase", showcase)
    monkeypatch.setattr(report, "claims_section", lambda *args, **kwargs: None)
    monkeypatch.setattr(report_effects, "obtain", lambda *args, **kwargs: None)
    monkeypatch.setattr(report_effects, "findings", lambda record: [])
    monkeypatch.setattr(report_effects, "section", lambda document, record: None)
    animation = tmp_path / "fold.gif"
    animation.write_bytes(b"GIF89a")
    made = iter(range(100))

    def build(raw):
        out = tmp_path / f"report-{next(made)}"
        out.mkdir()
        report.build(raw, {"cpu": "here CPU", "cores": 2, "date": "today"}, out, quick=True, animation=animation,
                     mixed=True)
        return out, (out / "README.md").read_text()
    return build


def without_machines(text: str) -> str:
    """The README less the machines section, its finding and the sentence counting the runs of each code version."""
    text = re.sub(rf"## {machines.SECTION}\n.*?\n(?=## Machine\n)", "", text, flags=re.S)
    text = re.sub(r"^- On machine \d .*\n", "", text, flags=re.M)
    return re.sub(r"^Code: .*\n", "", text, flags=re.M)


def test_one_machine_passes_the_split_unchanged_and_gets_no_machines_section(quick_build):
    ours = runs()
    machine = {"cpu": "here"}
    (group,) = machines.split(ours, machine).values()
    assert group["machine"] is machine and group["runs"] == ours
    out, text = quick_build(ours)
    assert machines.SECTION not in text and not (out / "machines.png").exists()
    assert "## Cost against n" in text and "here CPU (2 cores)" in text


def test_two_machines_never_mix_and_sit_side_by_side(quick_build):
    ours, theirs = runs(), runs(march_times=1000.0, label="box-b")
    _, alone = quick_build(ours)
    out, text = quick_build(ours + theirs)
    # Every section of the first machine reads as it did without the second (box-b leaks into none).
    assert machines.SECTION in text and without_machines(text) == without_machines(alone)
    assert (out / "machines.png").stat().st_size > 1000
    section = text[text.index(f"## {machines.SECTION}"):]
    # Each machine's figures are its own runs pooled; the pool of both appears nowhere.
    mine, yours = machines.pooled(machines.split(ours + theirs, {})).values()
    both = sweep.aggregate(ours + theirs)

    def march(pooled, n=3):
        return next(r for r in pooled if r["spec"]["method"] == "march" and r["spec"]["n"] == n)
    assert march(both)["rounds"] == 2 * ROUNDS and doc.timing_cell(march(both), "render_s") not in text
    for pooled in (mine, yours):
        assert march(pooled)["rounds"] == ROUNDS and doc.timing_cell(march(pooled), "render_s") in section
    # Crossovers inside each machine: here march overtakes the mesh; on box-b, 1000x slower, it never does.
    rows = machines.crossover_rows({"here": mine, "box-b": yours})
    for (name, key, *sentences), pooled in zip(rows, (mine, mine, yours, yours)):
        assert sentences == [costs.sentence(costs.crossover(pooled, m, key, decisions=verdicts.of(pooled)), m)
                             for m in costs.OUR_MESH_METHODS]
    assert all("from n =" in s for row in rows[:2] for s in row[2:])
    assert all(s.startswith("march against ") and "faster from" not in s for row in rows[2:] for s in row[2:])
    assert "- On machine 2 (box-b), on total time: march against raster: " in text
    assert f"| machine 2 (box-b) | box-b CPU | 64 | box-b GL | box-b GPU | {13 * ROUNDS} / 0 |" in section
    # The peer's ratio sits with the machine it ran on, against that machine's march.
    for name, pooled in (("machine 1", mine), ("machine 2", yours)):
        peer = next(r for r in pooled if r["spec"]["method"] == "peer-numpy-march")
        ratio = peer["timing"]["render_s"]["median"] / march(pooled, 3)["timing"]["render_s"]["median"]
        assert re.search(rf"\| {name} \([^)]*\) \| peer-numpy-march \| default \| march \| .* \| {ratio:.2f}x \|",
                         section)


def test_a_worker_only_sweep_is_reported_as_that_worker_s_machine(quick_build):
    theirs = runs(label="box-b")
    groups = machines.split(theirs, {"cpu": "client CPU", "date": "today"})
    assert list(groups) == ["box-b"] and groups["box-b"]["machine"]["cpu"] == "box-b CPU"
    assert groups["box-b"]["machine"]["date"] == "today"
    _, text = quick_build(copy.deepcopy(theirs))
    assert machines.SECTION not in text and "box-b CPU (64 cores)" in text


def test_another_machine_s_sweep_folder_joins_under_its_own_name(tmp_path):
    import json

    folder = tmp_path / "lab-box"
    folder.mkdir()
    (folder / sweep.MACHINE).write_text(json.dumps({"cpu": "lab CPU", "cores": 8, "date": "then", "code": {}}))
    local, worker = runs()[:2], runs(label="box-b")[:1]
    for run in local + worker:
        sweep.append_record(folder / sweep.RESULTS, run)
    loaded = machines.load_folder(folder)
    assert [machines.label_of(r) for r in loaded] == [str(folder), str(folder), "box-b"]
    assert loaded[0]["machine"] == {"cpu": "lab CPU", "cores": 8, "label": str(folder)}
    groups = machines.split(runs() + loaded, {"cpu": "here"})
    assert list(groups) == [machines.LOCAL, str(folder), "box-b"]
    assert groups[str(folder)]["runs"] == loaded[:2] and groups[machines.LOCAL]["machine"] == {"cpu": "here"}
