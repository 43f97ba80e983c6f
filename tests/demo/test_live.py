"""The live marcher: its generated WebGL2 shaders, the lit view on the server, the browser's frame judged."""
from __future__ import annotations

import base64
import io
import json
import re

import numpy as np
import pytest

from compare import crosscheck
from compare import tolerances as tol
from compare.demo import live, params, webgl
from renderers import gl, render
from renderers.march import DEFAULTS, check_settings
from renderers.march import lit as march_lit
from renderers.registry import effect_support
from scenes import Camera, Scene, default_camera, lighting
from scenes.effects import Effects
from scenes.scene import BACKGROUND, LIGHT, UNRESOLVED_RGB

from .helpers import get_json, request

ALL_EFFECTS = Effects(lights=2, shadows="soft", ao=True, glow=True, orbit_trap=True, reflections=3, copies=4)
SOURCES = {"sierpinski": "scenes/glsl/sierpinski.glsl", "lighting": "scenes/glsl/lighting.glsl",
           "lit_scene": "renderers/glsl/lit_scene.glsl", "march_lit": "renderers/glsl/march_lit.comp"}


def project_file(relative: str) -> str:
    from importlib import resources

    package, _, rest = relative.partition("/")
    return resources.files(package).joinpath(rest).read_text()


# ---------------------------------------------------------------- the translation


def test_translation_is_glsl_es_300_without_what_webgl2_lacks():
    sources = webgl.live_sources(4, ALL_EFFECTS, ao_method="five-sample")
    for name in ("vertex", "march", "display"):
        text = sources[name]
        assert text.startswith("#version 300 es\nprecision highp float;\nprecision highp int;\n"), name
        code = re.sub(r"//[^\n]*", "", text)
        for absent in ("double", "dvec", " buffer ", "std430", "local_size", "gl_GlobalInvocationID", "ldexp",
                       "#ifdef PACKET", "atomicAdd"):
            assert absent not in code, (name, absent)
    march = sources["march"]
    assert march.count("void main()") == 1 and "void marchMain()" in march and "float g_planes[LIVE_PLANES];" in march
    assert re.search(r"void store\(int plane, int pixel, float value\) \{ g_planes\[plane\] = value; \}", march)
    assert march.count("void store(") == 1  # march_lit.comp's own, which wrote the buffer, is gone


def test_translation_refuses_what_it_cannot_translate():
    with pytest.raises(ValueError, match="no doubles"):
        webgl.to_glsl_es(gl.glsl("de_eval.comp", "float64"), "void store() {}")
    with pytest.raises(ValueError, match="storage buffers"):
        webgl.to_glsl_es(march_lit.shader_source(3, check_settings(), Effects()))
    with pytest.raises(ValueError, match="must define"):
        webgl.to_glsl_es(march_lit.shader_source(3, check_settings(), Effects()), "float nothing;")
    with pytest.raises(ValueError, match="atomicAdd"):
        webgl.to_glsl_es("#version 450\nvoid main() { atomicAdd(x, 1u); }")
    with pytest.raises(ValueError, match="#version"):
        webgl.to_glsl_es("void main() {}")
    with pytest.raises(ValueError, match="from 0 to 20"):
        webgl.live_sources(21)


@pytest.mark.parametrize("source", sorted(SOURCES))
def test_generated_shader_holds_each_function_of_the_project_source_verbatim(source):
    """Every function of the DE, lighting, lit scene and lit march the desktop runs is in the page's shader as written
    (march_lit.comp's main under its new name; store, which wrote the storage buffer, replaced)."""
    text = project_file(SOURCES[source])
    text = webgl._drop_group(text, "#ifdef PACKET")
    generated = webgl.live_sources(5, ALL_EFFECTS)["march"]
    spans = webgl._function_spans(text)
    assert len(spans) >= 3 if source != "lighting" else len(spans) == 4  # radianceAt, mixReflection, mixRefraction, dielectric
    for name, (start, end) in spans.items():
        body = text[start:end]
        if name == "store":
            continue
        if name == "main":
            body = body.replace("void main()", "void marchMain()").replace("gl_GlobalInvocationID", "liveInvocation()")
        assert body in generated, f"{name} of {SOURCES[source]} is not in the live shader as written"


def test_a_change_of_the_de_shows_up_in_the_page_shader(monkeypatch):
    # The page's shader is assembled by the project's loader from scenes/glsl/sierpinski.glsl:
    # change that file as the loader reads it, and the page's shader changes with it.
    read = gl._read

    def changed_read(name, folders, included_by):
        text = read(name, folders, included_by)
        if name == "sierpinski.glsl":
            assert "return (best - real(1)) * INV_SQRT3;" in text
            text = text.replace("return (best - real(1)) * INV_SQRT3;", "return (best - real(1.02)) * INV_SQRT3;")
        return text

    monkeypatch.setattr(gl, "_read", changed_read)
    webgl.live_sources.cache_clear()  # a server generates each variant once; this test changes the file under it
    try:
        generated = webgl.live_sources(4)["march"]
    finally:
        webgl.live_sources.cache_clear()
    assert "return (best - real(1.02)) * INV_SQRT3;" in generated
    assert "return (best - real(1)) * INV_SQRT3;" not in generated


def _number_list(text: str) -> list:
    """The numbers of a GLSL expression like ``vec3(0.1, 0.2, 0.3)`` (not the 3 of ``vec3``)."""
    return [float(v) for v in re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)?", text)]


def test_the_page_constants_equal_the_python_ones():
    effects = Effects(lights=3, shadows="hard", ao=True, glow=True, reflections=2, copies=9)
    s = check_settings(ao_method="five-sample", shape="exact")
    sources = webgl.live_sources(7, effects, shape="exact", ao_method="five-sample")
    defines = dict(re.findall(r"^#define (\w+) (.+)$", sources["march"], re.M))
    for name, value in march_lit._defines(7, s, effects).items():  # as the desktop marcher injects them
        assert defines[name] == str(value), name
    assert sources["defines"]["N_LEVEL"] == "7" and sources["defines"]["LIVE_BARE"] == 0
    assert _number_list(defines["LIVE_LIGHT"]) == list(LIGHT)
    assert _number_list(defines["LIVE_BACKGROUND"]) == list(BACKGROUND / 255.0)
    assert _number_list(defines["LIVE_UNRESOLVED"]) == list(UNRESOLVED_RGB / 255.0)
    assert _number_list(defines["LIVE_GLOW_RGB"]) == list(march_lit.GLOW_RGB)
    assert float(defines["LIVE_GLOW_WIDTH"]) == march_lit.GLOW_WIDTH
    assert int(defines["LIVE_PLANES"]) == len(march_lit.PLANES)
    from matplotlib import colormaps

    samples = colormaps["inferno"](np.linspace(0, 1, webgl.COLORMAP_SAMPLES))[:, :3].ravel()
    assert np.array_equal(_number_list(defines["LIVE_COLORMAP"])[1:], samples)  # [0] is the array size
    # The lighting constants are the desktop's (scenes.lighting.glsl_defines), injected the same way.
    for name, value in lighting.glsl_defines().items():
        assert defines[name] == str(value), name
    # webgl.TARGETS names march_lit's planes, each once (live.frag writes them in that order).
    flat = [name for target in webgl.TARGETS for name in target]
    assert len(flat) == len(set(flat)) and set(flat) <= set(march_lit.PLANES)
    config = live.config()
    camera = default_camera()
    assert config["defaults"] | {"eye": tuple(config["defaults"]["eye"]), "target": tuple(config["defaults"]["target"])} == {
        "n": params.DEFAULT_LEVEL, "eye": camera.eye, "target": camera.target, "fov": camera.fov,
        "eps": DEFAULTS["eps"], "max_steps": DEFAULTS["max_steps"], "shape": "planes", "ao_method": "steps"}
    assert config["targets"] == [list(t) for t in webgl.TARGETS] and config["limits"]["max_level"] == webgl.MAX_LEVEL


# ---------------------------------------------------------------- the posted frame at the door


def frame_body(frame, scene: Scene, effects: Effects | None = None, counters: dict | None = None, **overrides) -> bytes:
    """A POST /api/check body of ``frame``'s arrays, as the page sends it."""
    cam = scene.camera
    planes = {"depth": base64.b64encode(frame.depth.astype("<f4").tobytes()).decode(),
              "status": base64.b64encode(frame.status.astype(np.uint8).tobytes()).decode(),
              "normal": base64.b64encode(frame.normal.astype("<f4").tobytes()).decode()}
    for name, array in (counters or {}).items():
        planes[name] = base64.b64encode(array.astype("<f4").tobytes()).decode()
    body = {"n": scene.n, "size": [cam.width, cam.height], "eye": list(cam.eye), "target": list(cam.target),
            "fov": cam.fov, "eps": DEFAULTS["eps"], "max_steps": DEFAULTS["max_steps"], "shape": "planes",
            "effects": None if effects is None else effects.describe(), "planes": planes, **overrides}
    return json.dumps(body).encode()


def small_frame(width=8, height=6):
    from renderers.frame import Frame

    depth = np.full((height, width), np.inf, np.float32)
    status = np.zeros((height, width), np.uint8)
    return Frame(method="x", color=np.zeros((height, width, 3), np.uint8), depth=depth,
                 normal=np.zeros((height, width, 3), np.float32), status=status)


SMALL_SCENE = Scene(n=2, camera=Camera(eye=(4.8, 1.3, 1.6), target=(0, 0, 0), width=8, height=6))


@pytest.mark.parametrize("mutate, parameter, words", [
    (lambda b: b"{not json", "body", "not JSON"),
    (lambda b: b"[1, 2]", "body", "JSON object"),
    (lambda b: b.replace(b'"n": 2', b'"n": 21'), "n", "from 0 to 20"),
    (lambda b: b.replace(b'"n": 2', b'"n": "two"'), "n", "must be a number"),
    (lambda b: b.replace(b'"size": [8, 6]', b'"size": [8000, 6]'), "size", "from 1 to 512"),
    (lambda b: b.replace(b'"size": [8, 6]', b'"size": [8, 5]'), "planes.depth", "expected"),
    (lambda b: b.replace(b'"fov": 40.0', b'"fov": 190'), "fov", "fov must be"),
    (lambda b: b.replace(b'"eye": [4.8, 1.3, 1.6]', b'"eye": [0, 0, 0]'), "eye", "eye equals target"),
    (lambda b: b.replace(b'"eye": [4.8, 1.3, 1.6]', b'"eye": [1, 2]'), "eye", "three numbers"),
    (lambda b: b.replace(b'"eps": 0.01', b'"eps": -1'), "settings", "eps must be"),
    (lambda b: b.replace(b'"max_steps": 512', b'"max_steps": 0'), "settings", "max_steps must be"),
    (lambda b: b.replace(b'"effects": null', b'"effects": "lasers"'), "effects", "unknown effect"),
    (lambda b: b.replace(b'"effects": null', b'"effects": "shadows"'), "planes.shadow_rays", "base64 string"),
    (lambda b: b.replace(b'"planes": {"depth": "', b'"planes": {"depth": "!!'), "planes.depth", "not base64"),
    (lambda b: b.replace(b'"shape": "planes"', b'"shape": "planes", "colour": 1'), "colour", "unknown field"),
])
def test_a_malformed_post_is_refused_naming_the_field(mutate, parameter, words):
    good = frame_body(small_frame(), SMALL_SCENE)
    live.parse_posted_frame(good)  # the unmutated body is fine
    with pytest.raises(params.BadParameter) as refusal:
        live.parse_posted_frame(mutate(good))
    assert refusal.value.parameter == parameter and words in str(refusal.value), str(refusal.value)
    assert "\n" not in str(refusal.value)


def test_a_hit_without_a_depth_is_refused_as_check_frame_refuses_it():
    frame = small_frame()
    frame.status[2, 3] = 1  # a hit, depth still +inf
    with pytest.raises(params.BadParameter, match="infinite at 1 hit pixels"):
        live.parse_posted_frame(frame_body(frame, SMALL_SCENE))
    counters = {"shadow_rays": np.full((6, 8), 0.5, np.float32), "mirror_rays": np.zeros((6, 8), np.float32)}
    with pytest.raises(params.BadParameter, match="whole numbers of rays"):
        live.parse_posted_frame(frame_body(small_frame(), SMALL_SCENE, Effects(shadows="hard"), counters))


# ---------------------------------------------------------------- the server


def test_post_check_refuses_bad_requests_with_one_line_of_json(server):
    good = frame_body(small_frame(), SMALL_SCENE)
    cases = [
        ("POST", "/api/check", good, {"Content-Type": "text/plain"}, 415),
        ("POST", "/api/check", b"{", {"Content-Type": "application/json"}, 400),
        ("POST", "/api/check", None, {"Content-Type": "application/json",
                                      "Content-Length": str(live.MAX_POST_BYTES + 1)}, 413),
        ("POST", "/api/render", good, {"Content-Type": "application/json"}, 405),
        ("GET", "/api/check", None, {}, 405),
    ]
    for method, path, body, headers, expected in cases:
        status, answer, _ = request(server, method, path, body, headers)
        assert status == expected, (method, path, status, answer[:200])
        error = json.loads(answer)["error"]
        assert error and "\n" not in error and "Traceback" not in error


def test_post_check_judges_a_frame_as_check_frame_does(server, gl_context):
    scene = Scene(n=4, camera=default_camera(128, 128))
    frame = render("march", scene)
    status, answer, _ = request(server, "POST", "/api/check", frame_body(frame, scene),
                                {"Content-Type": "application/json"}, timeout=300)
    record = json.loads(answer)
    assert status == 200 and record["verdict"] == "PASS" and record["tolerances"] == "march", record.get("failures")
    # The same verdict and counts as crosscheck.check_frames (python -m compare check --frame) on these arrays.
    yours = crosscheck.checks.frame_from_arrays({"depth": frame.depth, "status": frame.status, "normal": frame.normal},
                                                content=True)
    reference, sample = crosscheck.reference_for(scene)
    expected = crosscheck.check_frames({"browser": yours}, reference, scene, sample, tolerances="march")["rows"][0]
    for name in ("mismatch_px", "explained", "unexplained", "judged_px", "same_px", "edge_px", "bad_depth_px", "verdict"):
        assert record["row"][name] == expected[name], name
    assert record["row"]["judged_px"] > 1000
    for name in ("status", "status_unexplained"):
        code, png, headers = request(server, "GET", record["images"][name])
        assert code == 200 and png.startswith(b"\x89PNG")

    # The check can fail: the same frame with its hit depths 2% long is on no true surface.
    frame.depth[frame.status == 1] *= 1.02
    status, answer, _ = request(server, "POST", "/api/check", frame_body(frame, scene),
                                {"Content-Type": "application/json"}, timeout=300)
    record = json.loads(answer)
    assert status == 200 and record["verdict"] == "FAIL" and record["row"]["bad_depth_px"] > 1000


def test_lit_view_on_the_server_names_what_each_technique_leaves_out(server):
    query = "n=3&size=48x48&effects=soft-shadows,glow,reflections:1"
    answers = {m: get_json(server, f"/api/lit?method={m}&{query}") for m in ("raster", "trace", "march")}
    assert all(status == 200 for status, _ in answers.values()), answers
    for method, (_, record) in answers.items():
        support = effect_support(method)
        expected = {name: support[name][1] for name in ("soft-shadows", "glow", "reflections")
                    if support[name][0] in ("not built", "not possible")}
        assert record["left_out"] == expected, method
        assert record["support"]["glow"] == list(support["glow"])
        assert request(server, "GET", record["images"]["color"])[1].startswith(b"\x89PNG")
    assert set(answers["raster"][1]["left_out"]) == {"soft-shadows"}
    assert answers["trace"][1]["left_out"] == {} and answers["march"][1]["left_out"] == {}
    rays = answers["march"][1]["stats"]["rays_by_kind"]
    assert rays["primary"] == 48 * 48 and rays["shadow"] > 0 and rays["reflection"] > 0
    status, answer = get_json(server, "/api/lit?method=trace&n=11&size=48x48&effects=repeat:4")
    assert status == 400 and answer["parameter"] == "effects" and "copies" in answer["error"]
    status, answer = get_json(server, "/api/lit?method=march&n=3&effects=lasers")
    assert status == 400 and answer["parameter"] == "effects"


def test_live_shader_endpoint_refuses_bad_queries(server):
    for query, parameter in (("n=21", "n"), ("scene=dark", "scene"), ("scene=bare&effects=glow", "effects"),
                             ("scene=lit&effects=lasers", "effects"), ("ao_method=rays", "ao_method"),
                             ("shape=round", "shape"), ("colour=red", "colour")):
        status, answer = get_json(server, f"/api/live/shader?{query}")
        assert status == 400 and answer["parameter"] == parameter, (query, answer)
    status, answer = get_json(server, "/api/live/shader?n=20&scene=lit&effects=shadows")
    assert status == 200 and answer["defines"]["N_LEVEL"] == "20" and answer["defines"]["SHADOWS"] == "1"


# ---------------------------------------------------------------- the live page, in Chromium


@pytest.fixture
def live_page(server, browser):
    """The page with its live view in sight and its first shader compiled; skipped where WebGL2 cannot run."""
    host, port = server
    page = browser.new_page(viewport={"width": 1280, "height": 1000})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(f"http://{host}:{port}/")
    page.locator("#live").scroll_into_view_if_needed()
    page.wait_for_function("() => liveMarcher.state.current || document.getElementById('live-error').textContent",
                           timeout=60_000)
    reason = page.text_content("#live-error")
    if reason and ("WebGL2" in reason or "float targets" in reason):
        pytest.skip(f"this Chromium cannot run the live view: {reason}")
    assert reason == "", reason
    page.select_option("#live-size", "128x128")
    yield page
    assert errors == [], errors


def frames_drawn(page) -> int:
    return page.evaluate("liveMarcher.state.frames")


def settled(page, frames: int = 3) -> None:
    """Wait for the newest shader and then ``frames`` more frames drawn with it."""
    page.wait_for_function("() => document.getElementById('live-status').textContent === ''", timeout=60_000)
    start = frames_drawn(page)
    page.wait_for_function(f"() => liveMarcher.state.frames >= {start + frames}", timeout=60_000)


def canvas_pixels(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.locator("#live-canvas").screenshot())).convert("RGB")).astype(int)


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.abs(a - b).sum(axis=-1) > 24).mean())


def test_live_view_draws_frames_and_follows_n_and_shadows(live_page):
    page = live_page
    settled(page)
    first = frames_drawn(page)
    page.wait_for_timeout(1500)
    assert frames_drawn(page) > first  # the counter rises
    assert re.fullmatch(r"\d+(\.\d)? fps", page.text_content("#live-fps")), page.text_content("#live-fps")
    at_4 = canvas_pixels(page)
    page.fill("#live-n", "1")
    settled(page)
    assert changed_fraction(at_4, canvas_pixels(page)) > 0.02  # level 1's holes are not level 4's
    page.select_option("#live-scene", "lit")
    settled(page)
    unshadowed = canvas_pixels(page)
    page.select_option("#fx-shadows", "hard")
    settled(page)
    assert changed_fraction(unshadowed, canvas_pixels(page)) > 0.02  # the shadow falls on the ground
    page.select_option("#live-view", "steps")
    settled(page)
    steps = canvas_pixels(page)
    assert changed_fraction(unshadowed, steps) > 0.2 and steps.max() > 0

    # The uniforms the page sets are those scenes.Camera gives march_lit (eps in pixel footprints).
    state = page.evaluate("({u: liveMarcher.uniforms(), camera: liveMarcher.state.camera})")
    camera = Camera(eye=state["camera"]["eye"], target=state["camera"]["target"], fov=state["camera"]["fov"],
                    width=128, height=128)
    f, r, u = camera.basis()
    got = state["u"]
    for name, value in (("u_forward", f), ("u_right", r), ("u_up", u), ("u_eye", camera.eye)):
        assert np.allclose(got[name], value, rtol=0, atol=1e-15), name
    assert got["u_tan_half_fov"] == pytest.approx(camera.tan_half_fov, rel=1e-15)
    assert got["u_eps"] == pytest.approx(DEFAULTS["eps"] * camera.pixel_angle, rel=1e-15)
    assert got["u_size"] == [128, 128] and got["u_max_steps"] == DEFAULTS["max_steps"]


LIVE_VARIANTS = ["scene=bare&n=0", "scene=bare&n=20", "scene=bare&n=4&shape=exact", "scene=lit&n=4&effects=light",
                 "scene=lit&n=4&effects=shadows,lights:4", "scene=lit&n=4&effects=soft-shadows",
                 "scene=lit&n=4&effects=ao", "scene=lit&n=4&effects=ao&ao_method=five-sample",
                 "scene=lit&n=4&effects=glow", "scene=lit&n=4&effects=orbit-trap",
                 "scene=lit&n=4&effects=reflections:6", "scene=lit&n=20&effects=repeat:4096",
                 f"scene=lit&n=6&effects={ALL_EFFECTS.describe()}&ao_method=five-sample"]


def test_every_generated_shader_compiles_and_links_in_the_browser(live_page):
    failures = live_page.evaluate("""async (queries) => {
        const failed = {};
        for (const query of queries) {
            const response = await fetch(`/api/live/shader?${query}`);
            try { liveMarcher.build(await response.json()); } catch (error) { failed[query] = error.message; }
        }
        return failed; }""", LIVE_VARIANTS)
    assert failures == {}


def page_count(page, element: str) -> int:
    return int(page.text_content(element).replace(",", ""))


def judged(page) -> dict:
    page.click("#judge")
    page.wait_for_function("() => !document.getElementById('judge').disabled", timeout=300_000)
    assert page.text_content("#judge-status") == "", page.text_content("#judge-status")
    return {name: page.text_content(f"#judged-{name}") for name in
            ("pixels", "mismatch_px", "explained", "unexplained", "judged_px", "same_px", "edge_px", "bad_depth_px")}


def test_the_browsers_frame_at_n_4_128_passes_check_and_its_ray_budget_is_the_servers(live_page):
    page = live_page
    page.select_option("#live-scene", "lit")
    page.select_option("#fx-shadows", "hard")
    page.fill("#fx-reflections", "2")
    page.dispatch_event("#fx-reflections", "change")
    settled(page)
    counts = judged(page)
    assert page.text_content("#verdict") == "PASS", page.text_content("#judge-failures")
    assert counts["pixels"] == "16,384" and counts["unexplained"] == "0" and counts["bad_depth_px"] == "0"
    assert int(counts["judged_px"].replace(",", "")) > 1000  # the tetrahedron covers some 18% of the view
    assert page.evaluate("document.getElementById('img-judge-status').naturalWidth") == 128

    shown = {kind: page_count(page, f"#budget-{kind}") for kind in ("primary", "shadow", "reflection")}
    server_count = json.loads(page.get_attribute("#server-budget-frame", "data-counts"))
    assert shown == server_count  # the numbers on the page are the server's count of the posted counters
    assert shown["primary"] == 128 * 128 and shown["shadow"] > 0 and shown["reflection"] > 0
    assert page_count(page, "#budget-total") == sum(shown.values())
    # And the server's own march of the same lit view (llvmpipe) counts the same rays, within the edge pixels
    # where the two float32 runs of the same shader may round a grazing ray the other way.
    march = json.loads(page.get_attribute("#server-budget-march", "data-counts"))
    for kind, value in shown.items():
        assert abs(value - march[kind]) <= tol.EDGE_MISMATCH_FRACTION * march[kind], (kind, value, march[kind])


def test_a_shader_with_a_wrong_de_constant_fails_the_posted_frame_check(live_page):
    page = live_page
    settled(page)
    tampered = page.evaluate("""async () => {
        const sources = await (await fetch('/api/live/shader?scene=bare&n=4')).json();
        const wrong = sources.march.replace('return (best - real(1)) * INV_SQRT3;', 'return (best - real(1.02)) * INV_SQRT3;');
        if (wrong === sources.march) return false;
        liveMarcher.useSources({ ...sources, march: wrong });
        return true; }""")
    assert tampered
    settled(page)
    counts = judged(page)
    assert page.text_content("#verdict") == "FAIL"
    assert int(counts["unexplained"].replace(",", "")) + int(counts["bad_depth_px"].replace(",", "")) > 100
