"""The report's browser section (compare/bench/report/browser.py) and its reader: a sweep of the demo page read
through the guarded door, its lead in words from its own medians, its text free of the file's markup."""
import json

import pytest

from compare import inputs
from compare.bench.report import browser
from compare.bench.report.doc import Doc
from compare.bench.runs import record_files


def sweep(raster_ms, march_ms, renderer="ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader)",
          frames=3, **extra):
    runs = [{"technique": t, "n": n, "frame_ms": [ms * f for f in (0.9, 1.0, 1.2)][:frames],
             "triangles": 4 * 4**n if t == "raster" else None, "steps_per_pixel": 12.5 if t == "march" else None}
            for t, times in (("raster", raster_ms), ("march", march_ms)) for n, ms in enumerate(times)]
    return {"kind": "sierpinski-browser-sweep", "version": 1, "date": "2026-12-24T18:00:00Z", "user_agent": "Chrome",
            "renderer": renderer, "vendor": "Google Inc.", "size": [96, 96], "frames": frames, "timer": "frame",
            "runs": runs, **extra}


def text(records):
    doc = Doc()
    browser.section(doc, records)
    return doc.markdown()


def test_the_lead_is_read_off_the_medians_where_it_changes_or_that_it_never_does():
    assert browser.lead(sweep([1, 2, 8, 30], [5, 5, 6, 7])) == "raster faster from n = 0; march faster from n = 2"
    assert browser.lead(sweep([1, 2, 3], [5, 6, 7])) == "raster faster at every level both drew (n = 0-2)"
    assert browser.lead(sweep([9, 9], [1, 2])) == "march faster at every level both drew (n = 0-1)"
    assert browser.lead(sweep([1], [])) == "raster and march share no level"


def test_the_section_labels_the_device_and_shows_every_level_and_refusal():
    record = sweep([1, 2, 8], [5, 5, 6], refused=[{"technique": "raster", "n": 9, "reason": "past the buffer cap"}])
    out = text([record, sweep([1, 2, 3], [4, 4, 4], renderer="NVIDIA GeForce RTX 4090")])
    assert "Browser 1: ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader) (a CPU: software " \
           "WebGL)" in out
    assert "Browser 2: NVIDIA GeForce RTX 4090 (a GPU)" in out
    assert "Lead by median frame: raster faster from n = 0; march faster from n = 2." in out
    assert "| 2 | 8 [7.2-9.6] | 125 | 6 [5.4-7.2] | 167 | 64 | 12.5 |" in out
    assert "Refused by the browser: raster at n = 9 (past the buffer cap)." in out


def test_the_files_strings_carry_no_markup_into_the_report():
    hostile = sweep([1], [2], renderer="[click](javascript:alert(1)) | <script>`x`</script>\n# heading")
    out = text([hostile])
    assert "javascript:alert(1)" in out  # said, as text
    line = next(line for line in out.splitlines() if line.startswith("Browser 1"))
    assert not any(mark in line for mark in "[]|<>`#")
    assert len(browser.plain("x" * 500)) == 120


def test_the_reader_takes_a_sweep_and_refuses_one_that_lies(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(sweep([1, 2], [3, 4])))
    assert record_files.read_browser(path)["frames"] == 3
    for bad, words in (({**sweep([1], [2]), "frames": 2}, "holds 3 frame times where the sweep says 2 frames"),
                       ({**sweep([1], [2]), "timer": "clock"}, "'timer' must be one of \"frame\", \"gpu\", got \"clock\""),
                       ({**sweep([1], [2]), "extra": 1}, "has an unknown key 'extra'"),
                       ({**sweep([1], [2]), "runs": []}, "'runs'")):
        path.write_text(json.dumps(bad))
        with pytest.raises(inputs.InputError, match="^--browser .*sweep.json") as refused:
            record_files.read_browser(path)
        assert words in str(refused.value), str(refused.value)


def test_the_section_plots_fps_against_n(tmp_path):
    doc = Doc()
    browser.section(doc, [sweep([1, 2, 8], [5, 5, 6])], tmp_path)
    assert (tmp_path / "browser.png").stat().st_size > 1000 and "browser.png" in doc.markdown()
