"""The report: built from a small real sweep, every section present, with measured numbers."""
import json
import re

import pytest

from compare.bench import report, sweep
from compare.stats import pareto


def spec(group, method, n, settings=None, size=(48, 48)):
    return {"group": group, "method": method, "n": n, "size": list(size), "settings": settings or {},
            "repeats": 2, "warmup": 0, "error_samples": 300}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    specs = [spec("cost", m, n) for m in ("raster", "trace") for n in range(0, 7)]
    specs += [spec("cost", "march", n) for n in range(0, 9)]
    specs += [spec("pareto", m, 3) for m in ("raster", "trace", "march")]
    specs += [spec("pareto", "march", 3, {"eps": 0.1}), spec("pareto", "raster", 3, {"supersample": 2})]
    specs += [spec("budget", "trace", 3, {"shadows": True, "bounces": 1})]
    specs += [spec("peers", "peer-numpy-march", 3), spec("peers", "peer-trimesh", 3)]
    records = sweep.sweep(root / "sweep", specs, progress=False)
    machine = json.loads((root / "sweep" / sweep.MACHINE).read_text())
    out = root / "out"
    out.mkdir()
    report.build(records, machine, out, quick=True)
    return out, records


def test_every_section_is_there_with_pictures(built):
    out, _ = built
    text = (out / "README.md").read_text()
    for heading in ("The three techniques side by side", "Cost against n", "Speed against error",
                    "Peers, side by side in the same run", "The seeds' claims, measured", "Machine"):
        assert f"## {heading}" in text, heading
    for picture in re.findall(r"!\[[^]]*\]\(([^)]+)\)", text):
        assert (out / picture).stat().st_size > 1000, picture
    html = (out / "index.html").read_text()
    tables = len(re.findall(r"^\|---", text, re.M))
    assert tables >= 6 and html.count("<table>") == tables
    assert sum(p.stat().st_size for p in out.iterdir()) < 5 * 2**20


def test_numbers_come_from_the_records(built):
    out, records = built
    text = (out / "README.md").read_text()
    # The tenth-level triangle count, counted, and the crossover sentence.
    assert "4,194,304 triangles" in text
    assert "Crossover, total time (median)" in text
    # Each cost row's median appears as measured.
    march_n8 = next(r for r in records if r["spec"]["method"] == "march" and r["spec"]["n"] == 8)
    assert report.timing_cell(march_n8) in text
    # Peers are compared with ours as ratios.
    assert re.search(r"\| peer-numpy-march \| default \| march \| .* \| [0-9.]+x \|", text)
    # A claim that could not be measured would say so; these all were.
    assert "not measured" not in text
    assert "march's default is" in text and "At equal error and at equal render time" in text


def test_pareto_front_is_the_non_dominated_set():
    points = [(1.0, 5.0), (2.0, 1.0), (3.0, 3.0), (0.5, 9.0), (2.5, 0.5)]
    assert sorted(pareto(points)) == [0, 1, 3, 4]
