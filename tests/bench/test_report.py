"""The report: built from a small real sweep, every section present, with measured numbers."""
import json
import re
from concurrent.futures import ThreadPoolExecutor

import pytest

from compare.bench.effects import matrix as effects
from compare.bench.path import camera_path
from compare.bench.report import doc
from compare.bench.report import path as report_path
from compare.bench.report import writer as report
from compare.bench.runs import sweep
from compare.demo.animation import make_animation
from compare.stats import pareto

pytestmark = pytest.mark.gl  # raster and march render here (in this process or its children)


def spec(group, method, n, settings=None, size=(48, 48)):
    return {"group": group, "method": method, "n": n, "size": list(size), "settings": settings or {},
            "repeats": 2, "warmup": 0, "error_samples": 300}


def two_at_once(todo, announce):
    """The sweep's cases two at a time, one a core: the times of this sweep are not what is tested here, but what
    the report says of the records it is handed."""
    with ThreadPoolExecutor(2) as pool:
        yield from pool.map(lambda planned: sweep.run_record(*planned), todo)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    specs = [spec("cost", m, n) for m in ("raster", "trace") for n in (0, 2, 4, 6)]  # fits need a few levels
    specs += [spec("cost", "march", n) for n in (0, 2, 4, 6, 8)]
    specs += [spec("pareto", m, 3) for m in ("raster", "trace", "march")]
    specs += [spec("pareto", "march", 3, {"eps": 0.1}), spec("pareto", "march", 3, {"shape": "exact"}),
              spec("pareto", "raster", 3, {"supersample": 2})]
    specs += [spec("peers", "peer-numpy-march", 3), spec("peers", "peer-trimesh", 3), spec("peers", "peer-open3d", 3)]
    specs += [{**spec("matched", "march", n), "match": True} for n in (0, 6)]  # eps tuned to the error budget first
    records = sweep.sweep(root / "sweep", specs, progress=False, rounds=2, executor=two_at_once)
    path = camera_path.run(root / "path", camera_path.grid(methods=camera_path.OURS, levels=(2,), frames=3,
                                                           size=(24, 24)), rounds=2)
    machine = json.loads((root / "sweep" / sweep.MACHINE).read_text())
    out = root / "out"
    out.mkdir()
    record, frames = effects.run(n=2, size=(48, 48), repeats=1, copies=(1, 4), budget_size=(48, 48), progress=print,
                                 depths=(0, 1, 2), lens=((1, 2), 4), costs={"processes": 2, "repeats": 1, "warmup": 0},
                                 matching={"size": (32, 32), "reference_rays": 16, "counts": (1, 2), "repeats": 1})
    (root / "effects").mkdir()
    for name, write in effects.files(record, frames).items():
        write(root / "effects" / name)
    animation = root / "fold.gif"  # the report shows the demo's animation, handed over as a file
    make_animation(animation, n=1, size=(48, 48), frames_per_step=2, progress=None)
    report.build(records, machine, out, quick=True, animation=animation, effects_path=root / "effects" / "effects.json",
                 path_records=path)
    return out, records


def test_every_section_is_there_with_pictures(built):
    out, _ = built
    text = (out / "README.md").read_text()
    for heading in ("The three techniques side by side", "Cost against n", "Speed against error",
                    "Peers, side by side in the same run", report_path.SECTION, "Effects, technique by technique",
                    "The seeds' claims, measured", "Machine"):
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
    assert re.search(r"March against trace(, faster from n = \d+ on)?: .*\(total\)", text)
    # Each cost row's median and interval appear as measured, from the pooled rounds.
    pooled = sweep.aggregate(records)
    march_n8 = next(r for r in pooled if r["spec"]["method"] == "march" and r["spec"]["n"] == 8)
    assert doc.timing_cell(march_n8) in text and march_n8["rounds"] == 2
    # Peers are compared with ours as ratios with their interval, a verdict from the corrected test and what differs;
    # two processes a case decide nothing.
    assert re.search(r"\| peer-numpy-march \| default \| march \| .* \| [0-9.]+x \[[0-9.]+-[0-9.]+\] \| "
                     r"not decided \|.*float64 numpy", text)
    assert "ours faster" not in text and "rules.toml`, sha256 `" in text
    # A claim that could not be measured would say so; these all were.
    assert "not measured" not in text
    # March's cost against n at one error: each matched level's tuned eps and its own recorded error, in a table.
    assert "### March at one error budget" in text and "Marching cost against n at one error: " in text
    matched = sorted((r for r in pooled if r["spec"]["group"] == "matched"), key=lambda r: r["spec"]["n"])
    assert [r["spec"]["n"] for r in matched] == [0, 6] and all(r["spec"]["settings"]["eps"] > 0 for r in matched)
    for r in matched:
        assert re.search(rf"\| {r['spec']['n']} \| {r['spec']['settings']['eps']:.3g} \(0.01\) \| ", text)
    assert "beat the default" in text or "nothing beats the default" in text
    assert "The timed span (`render_s`), the same words for every method and peer" in text
    assert "Code: one version, `" in text and "sweep runs, 12 camera-path runs, the effects record, this run's renders" in text
    # The effects' extra costs come from their fresh processes, each with its interval and its processes; the
    # matrix's times say they are one process's.
    assert "### Extra costs, timed in fresh processes" in text and ", one process (" in text
    time = r"[0-9.e+]+ m?s \[[0-9.e+]+-[0-9.e+]+\]"  # ms, or s past one second (a loaded machine's)
    assert re.search(rf"\| march \| ao \| light \| {time} \| {time} \| "
                     r"[-+][0-9.e+]+% \[[-+][0-9.e+]+% to [-+][0-9.e+]+%\] \| 2 \|", text)
    assert re.search(r"march ao: .* light-only; extra [-+][0-9.]+% \[.*\], 2 processes", text)
    # Soft shadows and AO at matched error: trace's rays tuned to march's error, in a table and a finding.
    assert "### Soft shadows and AO at matched error" in text
    assert re.search(r"\| soft-shadows \| 32x32, n = 2 \| trace x16 \| ", text)
    assert re.search(r"soft-shadows at n = 2, 32x32, against trace with 16 rays, .*(matches it with shadow_rays = |never)",
                     text)
    # The stronger peers sit in the peer table with what differs; the real-time claim is judged on the path.
    if "peer-open3d" in {r["spec"]["method"] for r in records if r.get("ok")}:
        assert re.search(r"\| peer-open3d \| default \| trace \| .* \| [0-9.]+x .*RaycastingScene", text)
    assert "sustaining 60 fps with colour on the camera path" in text
    assert "path_fps.png" in text and re.search(r"march vs raster at n = 2 \((cold|warm)\): F = 1: ", text)
    assert "which it plots" not in text and "What is plotted: the timed span" in text


def test_rounds_are_pooled_with_a_t_interval_over_processes():
    runs = [{"case_id": "a", "round": r, "ok": True, "spec": {"method": "march"},
             "timing": {"render_s": {"median": m, "min": m, "max": m}}, "samples": {"render_s": [m, m]}}
            for r, m in enumerate((1.0, 2.0, 3.0))]
    (pooled,) = sweep.aggregate(runs)
    t = pooled["timing"]["render_s"]
    assert pooled["rounds"] == 3 and t["median"] == 2.0 and t["min"] == 1.0 and t["max"] == 3.0
    # The geometric mean of the three process medians, inside its t interval (2 degrees of freedom: wide).
    assert t["center"] == pytest.approx(6 ** (1 / 3)) and t["ci95"][0] < 1.0 < 3.0 < t["ci95"][1]
    assert t["process_medians"] == [1.0, 2.0, 3.0] and t["between_cv"] > 0.3 and t["within_cv"] == 0
    assert sweep.aggregate(runs[:1])[0]["timing"]["render_s"]["ci95"] is None  # one process: no interval
    assert doc.timing_cell(sweep.aggregate(runs[:1])[0], "render_s") == "1e+03 ms (min-max 1e+03-1e+03)"


def test_pareto_front_is_the_non_dominated_set():
    points = [(1.0, 5.0), (2.0, 1.0), (3.0, 3.0), (0.5, 9.0), (2.5, 0.5)]
    assert sorted(pareto(points)) == [0, 1, 3, 4]


def test_bench_results_of_several_machines_sit_side_by_side():
    def bench(card, ratio):
        pair = {"kind": "pair", "target": "trace vs peer-open3d at n = 8", "goal": 2.0, "ratio": ratio,
                "ratio_interval": [ratio - 0.1, ratio + 0.1], "note": "", "equal_error_held": True,
                "paired_ratios": [ratio * f for f in (0.95, 1.0, 1.05, 1.0, 0.98, 1.02, 1.0)],
                "ours": {"median": 0.01}, "peer": {"median": 0.01 * ratio}, "threads": {"ours": 2, "peer": 2}}
        floor = {"kind": "floor", "target": "trace vs Embree's native floor at n = 8", "goal": 0.7, "met": None,
                 "why": "floor: not measured (needs the native floor, floors.embree_native)"}
        floors = {t: {"fraction_of_floor": 0.5, "n": 8} for t in ("march", "raster", "trace")}
        return {"pairs": [pair], "floor_targets": [floor], "held": [], "floors": floors, "gl": {"GL_RENDERER": card},
                "machine": {"cpu": "x"}, "date": "today", "size": [600, 600], "repeats": 7}

    document = doc.Doc()
    report.bench_section(document, [bench("llvmpipe", 1.2), bench("NVIDIA H100", 2.4)])
    text = document.markdown()
    assert "1: llvmpipe / x" in text and "2: NVIDIA H100 / x" in text
    # Each machine's targets decided on its own ratios: a t-test against the goal, Holm over its targets.
    assert re.search(r"\| trace vs peer-open3d at n = 8 \| >= 2.0x \| 1.20x \[1.1[0-9]-1.2[0-9]\], p\(Holm\) \S+: missed "
                     r"\| 2.40x \[2.3[0-9]-2.4[0-9]\], p\(Holm\) \S+: met \|", text)
    assert "| trace vs Embree's native floor at n = 8 | >= 0.7 of the floor | floor: not measured" in text
    assert "Speed notes" not in text  # records without ablations
    assert "machine 1: none recorded" in text  # these records keep no yardstick


def test_the_speed_notes_tabulate_each_ablation_and_say_when_its_frames_differ():
    def ablation(technique, ratio, same):
        return {"kind": "ablation", "target": f"march at n = 8: {technique} (off: x=1)", "goal": None,
                "paired_ratios": [ratio * f for f in (0.97, 1.0, 1.03)], "fps_on": 30.0, "fps_off": 30.0 / ratio,
                "span_on": {"median": 0.02}, "span_off": {"median": 0.02 * ratio}, "same_frames": same, "frames": 3,
                "status_differs_max": 0.0 if same == 3 else 0.001}
    failed = {"kind": "ablation", "target": "trace at n = 8: the kernel (off: cast=embreex)", "goal": None,
              "why": "not measured: RuntimeError: no compiler"}
    record = {"pairs": [], "floor_targets": [], "held": [], "floors": {}, "gl": {"GL_RENDERER": "llvmpipe"},
              "machine": {"cpu": "x"}, "date": "today", "size": [600, 600], "repeats": 7,
              "ablations": [ablation("packets", 1.5, 3), ablation("relaxed steps", 1.2, 1), failed]}
    document = doc.Doc()
    report.ablation_notes(document, [record])
    text = document.markdown()
    assert "Speed notes: each technique on and off" in text
    assert re.search(r"\| 1 \| march at n = 8: packets \(off: x=1\) \| 1.50x speed-up \[[0-9.]+-[0-9.]+\] \| "
                     r"30 fps on, 20 off; span 20 ms on, 30 off \| same frames on all 3 \|", text)
    assert "frames differ on 2 of 3 (status of up to 0.1% of pixels)" in text
    assert "| trace at n = 8: the kernel (off: cast=embreex) | not measured: RuntimeError: no compiler |" in text
