"""compare.bench.runs.case's memory fields: the scene's bytes from the frame, apart from the process's peak above its floor."""
from compare.bench.report import writer as report
from compare.bench.runs import case


def test_a_case_records_the_frames_scene_memory_and_its_sum_apart_from_the_image():
    stats = {"scene_memory": {"vertex buffer": 48, "index buffer": 48}, "image_memory": {"colour texture": 256}}
    got = case.scene_memory(stats)
    assert got["scene_memory_bytes"] == 96 and got["image_memory_bytes"] == 256
    assert "GL objects" in got["memory_source"]


def test_a_method_that_measures_nothing_records_none_and_says_so():
    got = case.scene_memory({"scene_bytes": 4096})  # a peer's frame: scene_bytes only
    assert got["scene_memory"] is None and got["scene_memory_bytes"] is None
    assert got["memory_source"] == "not reported by this method"


def test_the_report_reads_the_process_peak_under_its_new_name_and_its_old_one():
    assert report.process_peak_above_floor({"process_peak_above_floor_bytes": 7}) == 7
    assert report.process_peak_above_floor({"scene_peak_bytes": 5}) == 5
