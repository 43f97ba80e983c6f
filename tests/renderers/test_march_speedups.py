"""The march's speed techniques keep its answers, and the plain peer is a fair yardstick: the tetrahedron bound,
over-relaxation, packets and stages, the DE-evaluation count and ``peer-glsl-march``, each held to what it
must not change. Nothing here times anything: speed is measured, and reported, by
``compare.bench.targets.march_speed_probe``.
"""
import numpy as np
import pytest

from compare.checks import check
from compare.metrics import status_mismatch
from renderers import exact, march, registry, render
from renderers.frame import HIT, MISS
from renderers.march import bare, common
from scenes import Camera, Scene, de, default_camera

CAMERAS = {
    "default": dict(eye=(4.8, 1.3, 1.6), target=(0.0, 0.0, 0.0), fov=40),
    "side": dict(eye=(-2.0, 0.55, 3.0), target=(0.0, 0.0, 0.0), fov=40),
    "below": dict(eye=(1.5, -2.45, 2.1), target=(0.0, 0.0, 0.0), fov=50),
    "close": dict(eye=(0.4, 0.9, 2.0), target=(0.1, 0.0, 0.0), fov=60),
}


def scene_for(n, camera, width=97, height=75):
    # Odd sizes: packets of 2x2 rays overhang the image's right and bottom edges.
    return Scene(n, Camera(width=width, height=height, **CAMERAS[camera]))


def assert_same_frame(a, b):
    for name in ("status", "steps", "depth", "normal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("n", [1, 4, 8])
def test_the_de_never_falls_below_the_level0_plane_bound(n):
    """What the tetrahedron bound rests on: DE_n >= DE_0 everywhere, so no point
    outside the level-0 tetrahedron pushed out by the hit threshold can be a hit."""
    rng = np.random.default_rng(n)
    points = np.concatenate([rng.uniform(-3, 3, (20000, 3)), rng.uniform(-1.1, 1.1, (20000, 3))])
    assert (de.distance(points, n) >= de.distance(points, 0) - 1e-12).all()
    glsl, _ = march.evaluate_de(points, n, precision="float64")
    assert (glsl >= de.distance(points, 0) - 1e-12).all()


@pytest.mark.parametrize("camera", CAMERAS)
@pytest.mark.parametrize("n", [0, 2, 5])
def test_rays_the_tetrahedron_turns_away_miss_the_exact_solid(gl_context, n, camera):
    """A ray the tetrahedron bound turns away (no step) misses the exact solid too, because the DE never falls
    below the level-0 plane bound.
    """
    scene = scene_for(n, camera)
    frame = march.render(scene)
    reference = exact.render(scene)
    skipped = (frame.steps == 0) & (frame.status == MISS)
    sphere = march.render(scene, bound="sphere")
    assert (skipped & (sphere.steps > 0)).any(), "the bound must turn away rays the circumsphere lets in"
    assert not (skipped & (reference.status == HIT)).any()
    # Nor can the circumsphere-bounded march hit along them: the faces are pushed out by
    # twice the largest hit threshold, and the DE is at least the level-0 plane bound.
    assert not (skipped & (sphere.status == HIT)).any()


@pytest.mark.parametrize("camera", CAMERAS)
@pytest.mark.parametrize("relax", [1.2, 1.5, 1.9])
def test_over_relaxation_never_steps_past_a_surface_the_plain_march_finds(gl_context, camera, relax):
    scene = scene_for(4, camera, 120, 90)
    reference = exact.render(scene)
    plain, relaxed = march.render(scene, relax=1.0), march.render(scene, relax=relax)
    slack = 50 * march.DEFAULTS["eps"] * scene.camera.pixel_angle  # march's depth tolerance, relative
    # Surfaces the plain march finds, where the exact solid is: the relaxed march stops there too.
    found = (plain.status == HIT) & (reference.status == HIT)
    with np.errstate(invalid="ignore"):  # inf - inf where both miss
        found &= np.abs(plain.depth - reference.depth) <= slack * reference.depth
    assert found.sum() > 500
    assert (relaxed.status[found] == HIT).all()
    assert (relaxed.depth[found] <= reference.depth[found] * (1 + slack)).all()
    assert check(relaxed, reference, scene)["passed"]


def test_a_step_factor_is_taken_as_given_never_relaxed(gl_context):
    scene = scene_for(3, "default")
    assert_same_frame(march.render(scene, step_factor=0.7, relax=1.5), march.render(scene, step_factor=0.7, relax=1.0))


@pytest.mark.parametrize("settings", [{}, {"precision": "float64"}, {"shape": "exact"}, {"max_steps": 5}])
def test_every_packet_size_gives_the_same_frame(gl_context, settings):
    """Packets change nothing: the same frame, bit for bit, whatever the packet size."""
    scene = scene_for(5, "close")
    frames = [march.render(scene, packet=p, **settings) for p in common.PACKETS]
    for frame in frames[1:]:
        assert_same_frame(frames[0], frame)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_stages_resume_each_ray_exactly(gl_context, monkeypatch, precision):
    """A march split into many stages (as the loop budget splits long ones) is the one-stage march."""
    scene = scene_for(6, "side")
    whole = march.render(scene, precision=precision, first_stage=0)
    assert whole.stats["stages"] == 1
    monkeypatch.setattr(bare, "steps_per_pass", lambda n, shape="planes", packet=4: 3)
    split = march.render(scene, precision=precision)
    assert split.stats["stages"] > 5 and split.stats["stage_rays"][0] > 0
    assert_same_frame(whole, split)


@pytest.mark.parametrize("n, first_stage", [(6, 32), (10, 32), (10, 4), (10, 1)])
def test_a_short_first_stage_is_the_one_stage_march(gl_context, n, first_stage):
    """The rays a short first stage lists go on densely to the same end: the one-stage frame, bit for bit."""
    scene = Scene(n, default_camera(160, 120))
    whole = march.render(scene, first_stage=0)
    short = march.render(scene, first_stage=first_stage)
    assert whole.stats["stages"] == 1 and short.stats["stages"] == 2 and short.stats["stage_rays"][0] > 0
    assert_same_frame(whole, short)


def test_de_evals_count_full_evaluations(gl_context):
    frame = march.render(scene_for(4, "below"))
    assert frame.stats["de_evals_kind"] == "full"
    assert frame.stats["de_evals"] == frame.steps.sum() + frame.hit.sum()  # + one normal per hit


@pytest.mark.parametrize("n", [8, 10])
def test_defaults_pass_check_at_high_levels(gl_context, n):
    scene = Scene(n, default_camera(160, 120))
    verdict = check(march.render(scene), exact.render(scene), scene)
    assert verdict["passed"], verdict["failures"]


def test_peer_glsl_march_is_in_the_registry(gl_context):
    assert "peer-glsl-march" in registry.PEERS and "peer-glsl-march" in registry.METHODS
    assert registry.PEER_OF["peer-glsl-march"] == "march"
    assert "peer-glsl-march" in registry.GL_METHODS
    assert registry.check_settings("peer-glsl-march") == {"eps": 0.01, "max_steps": 512}
    frame = render("peer-glsl-march", Scene(2, default_camera(32, 32)))
    assert frame.method == "peer-glsl-march" and frame.stats["start"] == "eye"
    for key in ("render_s", "render_parts", "setup_s", "de_evals", "rays", "span"):
        assert key in frame.stats
    assert np.isinf(frame.depth[frame.status == MISS]).all()


@pytest.mark.parametrize("bad, words", [({"eps": 0}, "eps must be"), ({"max_steps": 0}, "max_steps must be"),
                                        ({"max_steps": 2.5}, "max_steps must be"), ({"eps": float("nan")}, "eps must be")])
def test_peer_glsl_march_refuses_bad_settings(bad, words):
    with pytest.raises(ValueError, match=words):
        registry.check_settings("peer-glsl-march", **bad)


def test_peer_glsl_march_refuses_marches_over_the_loop_budget(gl_context):
    scene = Scene(20, default_camera(8, 8))
    with pytest.raises(ValueError, match="one pass"):
        registry.check_feasible("peer-glsl-march", scene, max_steps=4000)
    registry.check_feasible("peer-glsl-march", scene)  # the default fits


@pytest.mark.parametrize("n", [1, 3])
def test_peer_glsl_march_agrees_with_exact_within_its_tolerances(gl_context, n):
    """Status and depth within march's tolerances (same DE, same hit rule); normals are
    central differences, good off the edges, as a textbook tracer's are."""
    scene = Scene(n, default_camera(96, 96))
    reference = exact.render(scene)
    frame = render("peer-glsl-march", scene)
    summary = check(frame, reference, scene, tolerances="march")["summary"]
    assert summary["status"]["unexplained"] == 0
    assert summary["depth_judged"]["unexplained"] == 0 and summary["depth_judged"]["count"] > 500
    both = frame.hit & reference.hit
    angle = np.degrees(np.arccos(np.clip((frame.normal[both] * reference.normal[both]).sum(-1), -1, 1)))
    assert np.percentile(angle, 80) < 0.1  # degrees: float32 rounding of the differences (measured p90 0.03)
    ours = march.render(scene)
    assert status_mismatch(frame.status, ours.status)["off_edge"] == 0
