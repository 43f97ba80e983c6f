"""The live pair: the rasterizer beside the live marcher in WebGL2, its instances held to the mesh, its frame judged
under raster's tolerances, and the browser sweep's JSON."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from compare.demo import limits, live, params, webgl
from scenes import sierpinski

from .helpers import drag, get_json
from .test_live import SMALL_SCENE, changed_fraction, frame_body, live_page, settled, small_frame

__all__ = ["live_page"]  # the fixture, shared with test_live

SWEEP_KEYS = {"kind", "version", "date", "user_agent", "renderer", "vendor", "size", "frames", "timer", "runs", "refused"}


def test_live_raster_endpoint_gives_the_mesh_constants_and_refuses_parameters(server):
    status, answer = get_json(server, "/api/live/raster")
    assert status == 200
    assert answer["tetrahedron"]["vertices"] == sierpinski.VERTICES.tolist()
    assert answer["tetrahedron"]["face_corners"] == sierpinski.FACE_CORNERS.tolist()
    assert answer["limits"] == {"bytes_per_instance": limits.LIVE_RASTER_BYTES_PER_INSTANCE,
                                "max_bytes": limits.LIVE_RASTER_MAX_BYTES, "max_level": webgl.raster_max_level()}
    assert 4 ** answer["limits"]["max_level"] * 16 <= limits.LIVE_RASTER_MAX_BYTES < 4 ** (answer["limits"]["max_level"] + 1) * 16
    for name in ("raster_vertex", "raster_fragment", "display", "diff", "vertex"):
        assert answer[name].startswith("#version 300 es\n"), name
    status, refusal = get_json(server, "/api/live/raster?n=3")
    assert status == 400 and refusal["parameter"] == "n" and "takes none" in refusal["error"]


@pytest.mark.parametrize("mutate, parameter, words", [
    (lambda b: b.replace(b'"shape": "planes"', b'"shape": "planes", "tolerances": "trace"'), "tolerances", "one of"),
    (lambda b: b.replace(b'"shape": "planes"', b'"shape": "planes", "tolerances": 3'), "tolerances", "one of"),
    (lambda b: b.replace(b'"effects": null', b'"effects": "shadows", "tolerances": "raster"'), "effects", "bare"),
    (lambda b: b.replace(b'"shape": "planes"', b'"shape": "planes", "subpixel_bits": 4'), "subpixel_bits", "with tolerances raster"),
    (lambda b: b.replace(b'"shape": "planes"', b'"shape": "planes", "tolerances": "raster", "subpixel_bits": 2'),
     "subpixel_bits", "from 4 to 16"),
])
def test_a_post_naming_bad_tolerances_is_refused_in_one_line(mutate, parameter, words):
    good = frame_body(small_frame(), SMALL_SCENE)
    assert live.parse_posted_frame(good.replace(b'"shape": "planes"', b'"shape": "planes", "tolerances": "raster"')
                                   ).tolerances == "raster"
    with pytest.raises(params.BadParameter) as refusal:
        live.parse_posted_frame(mutate(good))
    assert refusal.value.parameter == parameter and words in str(refusal.value) and "\n" not in str(refusal.value)


# ---------------------------------------------------------------- in Chromium


def canvas_pixels(page, canvas: str) -> np.ndarray:
    import io

    from PIL import Image

    shot = page.locator(f"#{canvas}").screenshot()
    return np.asarray(Image.open(io.BytesIO(shot)).convert("RGB")).astype(int)


@pytest.fixture
def pair_page(live_page):
    page = live_page
    page.wait_for_function("() => livePair.state.ready || document.getElementById('raster-error').textContent",
                           timeout=60_000)
    assert page.text_content("#raster-error") == ""
    page.locator("#live-canvas").scroll_into_view_if_needed()
    return page


def test_the_pages_instances_are_the_mesh_and_a_level_past_the_cap_is_refused(pair_page):
    page = pair_page
    for n in range(7):
        data = np.asarray(page.evaluate(f"Array.from(livePair.instances({n}))"), np.float32).reshape(-1, 4)
        # What the vertex shader computes: offset + scale * VERTICES[FACE_CORNERS[k]] for each instance, face, corner.
        corners = sierpinski.VERTICES[sierpinski.FACE_CORNERS].astype(np.float32)  # (4 faces, 3 corners, 3)
        drawn = data[:, None, None, :3] + data[:, None, None, 3:] * corners[None]
        vertices, faces = sierpinski.gpu_arrays(n)
        assert np.array_equal(drawn.reshape(-1, 3, 3), vertices[faces]), n  # the mesh's triangles, in its order
    top = webgl.raster_max_level()
    assert page.evaluate(f"livePair.refusalOf({top})") is None
    page.fill("#live-n", str(top + 1))
    page.dispatch_event("#live-n", "input")
    page.wait_for_function("() => document.getElementById('raster-error').textContent !== ''", timeout=30_000)
    reason = page.text_content("#raster-error")
    assert f"refuses n = {top + 1}" in reason and "LIVE_RASTER_MAX_BYTES" in reason
    assert page.text_content("#raster-drew") == "nothing drawn"


def test_dragging_either_picture_moves_both_and_each_shows_its_fps(pair_page):
    page = pair_page
    settled(page)
    page.wait_for_function("() => /fps$/.test(document.getElementById('raster-fps').textContent) && "
                           "document.getElementById('raster-fps').textContent !== '- fps'", timeout=30_000)
    before = {name: canvas_pixels(page, name) for name in ("live-canvas", "raster-canvas")}
    drag(page, "#raster-canvas", 60, 10, steps=4)
    settled(page)
    for name, pixels in before.items():
        assert changed_fraction(pixels, canvas_pixels(page, name)) > 0.02, name
    for meter in ("#live-fps", "#raster-fps"):
        assert re.fullmatch(r"\d+(\.\d)? fps", page.text_content(meter)), page.text_content(meter)
    assert re.fullmatch(r"[\d,]+ triangles( \(back faces culled\))?", page.text_content("#raster-drew"))
    assert "DE steps a pixel" in page.text_content("#live-drew")
    page.check("#pair-diff")
    settled(page)
    diff = canvas_pixels(page, "live-diff")
    grey = (np.abs(diff - 128).max(axis=-1) <= 2).mean()
    assert grey > 0.05  # both hit the tetrahedron over a good part of the view


def test_the_live_raster_frame_at_n_4_128_passes_check_under_raster_tolerances(pair_page):
    page = pair_page
    settled(page)
    page.click("#judge-raster")
    page.wait_for_function("() => !document.getElementById('judge-raster').disabled", timeout=300_000)
    assert page.text_content("#judge-status") == "", page.text_content("#judge-status")
    assert page.get_attribute("#verdict", "data-tolerances") == "raster"
    assert page.text_content("#verdict") == "PASS", page.text_content("#judge-failures")
    assert page.text_content("#judged-pixels") == "16,384"
    assert int(page.text_content("#judged-judged_px").replace(",", "")) > 1000
    # The edge allowance is the browser GL's own sub-pixel grid (SwiftShader's 4 bits, not the server's llvmpipe 8).
    assert page.evaluate("liveMarcher.state.gl.getParameter(liveMarcher.state.gl.SUBPIXEL_BITS)") >= 4


def test_the_browser_sweep_times_both_over_the_levels_and_offers_its_json(pair_page, tmp_path):
    page = pair_page
    levels = list(range(7))
    record = page.evaluate("(levels) => livePair.sweep({size: [96, 96], frames: 3, levels})", levels)
    with page.expect_download() as download:
        page.click("#sweep-download")
    saved = tmp_path / "browser_sweep.json"
    download.value.save_as(saved)
    offered = json.loads(saved.read_text())
    assert offered == record
    assert set(offered) == SWEEP_KEYS and offered["kind"] == "sierpinski-browser-sweep" and offered["version"] == 1
    assert offered["size"] == [96, 96] and offered["frames"] == 3 and offered["timer"] in ("gpu", "frame")
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z", offered["date"])
    assert offered["refused"] == []
    runs = {(run["technique"], run["n"]): run for run in offered["runs"]}
    assert sorted(runs) == sorted((t, n) for t in ("raster", "march") for n in levels)
    for (technique, n), run in runs.items():
        assert set(run) == {"technique", "n", "frame_ms", "triangles", "steps_per_pixel"}
        assert len(run["frame_ms"]) == 3 and all(ms > 0 for ms in run["frame_ms"]), run
        if technique == "raster":
            assert run["triangles"] == 4 * 4**n and run["steps_per_pixel"] is None
        else:
            assert run["triangles"] is None and run["steps_per_pixel"] > 0
    verdict = page.text_content("#sweep-verdict")
    assert verdict in ("raster faster at every level", "march faster at every level") or "crossover at n = " in verdict
    assert page.locator("#sweep-plot polyline").count() == 2
    caption = page.text_content("#pair-caption")
    assert "In this browser's sweep (96×96" in caption and "At the level shown (n = 4)" in caption
    # The file the page offered is what `report --browser` reads: through its door, into its section.
    from compare.bench.report import browser
    from compare.bench.report.doc import Doc
    from compare.bench.runs import record_files

    doc = Doc()
    browser.section(doc, [record_files.read_browser(saved)], tmp_path)
    assert "Browser 1: " in doc.markdown() and "| 6 | " in doc.markdown() and (tmp_path / "browser.png").is_file()

    # A refused level is recorded with its reason; hiding the tab stops a sweep cleanly.
    top = webgl.raster_max_level()
    assert page.evaluate(f"livePair.refusalOf({top + 1})") in page.evaluate(
        f"livePair.sweep({{size: [16, 16], frames: 1, levels: [{top + 1}]}}).then((r) => r.refused.map((x) => x.reason))")
    stopped = page.evaluate("""async () => {
        const running = livePair.sweep({size: [96, 96], frames: 3, levels: [0, 1, 2, 3]});
        Object.defineProperty(document, 'hidden', {value: true, configurable: true});
        document.dispatchEvent(new Event('visibilitychange'));
        const result = await running;
        delete document.hidden;
        return {result, status: document.getElementById('sweep-status').textContent}; }""")
    assert stopped["result"] is None and stopped["status"].startswith("stopped: the tab was hidden")
