"""March's two variants the seeds set against its default: fixed steps (``stepping="fixed"``: tiny steps draw
what sphere tracing draws, large ones step over the thin parts, seed 001's "step right over the edge") and the
min-of-N DE (``de="min-of-n"``: it equals the fold's value, so it draws the fold's frame, at 4**n work a DE
call). Small scenes only: nothing here times anything (the claims measure).
"""
import numpy as np
import pytest

from compare.cli import main
from renderers import check_feasible, exact, march
from renderers.frame import HIT, MISS, UNRESOLVED
from renderers.march import bare
from scenes import Scene, de, default_camera
from scenes.sierpinski import FACE_NORMALS, VERTICES


def small(n, width=64, height=48):
    return Scene(n, default_camera(width, height))


def assert_same_frame(a, b):
    for name in ("status", "steps", "depth", "normal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# --- settings ----------------------------------------------------------------

@pytest.mark.parametrize("settings, match", [
    ({"stepping": "tiny"}, "stepping must be one of"),
    ({"stepping": "fixed"}, r"needs fixed_step > 0"),
    ({"stepping": "fixed", "fixed_step": -0.1}, r"fixed_step must be a number >= 0"),
    ({"stepping": "fixed", "fixed_step": float("nan")}, "fixed_step must be a number"),
    ({"stepping": "fixed", "fixed_step": True}, "fixed_step must be a number"),
    ({"fixed_step": 0.01}, "pass stepping='fixed'"),
    ({"stepping": "fixed", "fixed_step": 0.01, "step_factor": 0.5}, "pass step_factor=1"),
    ({"stepping": "fixed", "fixed_step": 1e-9}, "pass fixed_step >="),
    ({"de": "sum"}, "de must be one of"),
    ({"de": "min-of-n", "shape": "exact"}, "pass shape='planes'"),
])
def test_bad_variant_settings_say_what_to_pass(settings, match):
    with pytest.raises(ValueError, match=match):
        march.check_settings(**settings)


def test_a_fixed_march_gets_the_steps_that_cross_the_bound_unless_told():
    s = march.check_settings(stepping="fixed", fixed_step=0.01)
    assert s["max_steps"] == march.fixed_max_steps(0.01) >= march.LONGEST_MARCH / 0.01
    assert march.check_settings(stepping="fixed", fixed_step=0.01, max_steps=9)["max_steps"] == 9
    assert march.check_settings(**s) == s  # settings round-trip (sweep records, the CLI's JSON)


def test_min_of_n_past_the_loop_budget_is_refused_before_any_work(gl_context):
    top = march.min_of_n_max_level()
    assert march.min_of_n_steps_per_pass(top) >= 1 > march.min_of_n_steps_per_pass(top + 1)
    with pytest.raises(ValueError, match=f"use n <= {top} or de='fold'"):
        check_feasible("march", small(top + 1), de="min-of-n")
    with pytest.raises(ValueError, match="loop budget"):
        march.render(small(top + 1), de="min-of-n")


@pytest.mark.parametrize("settings", [{"stepping": "fixed", "fixed_step": 0.01}, {"de": "min-of-n"}])
def test_the_variants_refuse_the_lit_scene(settings):
    from scenes import effects

    lit = Scene(2, default_camera(24, 16), effects=effects.parse("light"))
    with pytest.raises(ValueError, match="draws the bare scene only"):
        march.check_scene(lit, **settings)
    with pytest.raises(ValueError, match="drop the effects or these settings"):
        march.render(lit, **settings)


def test_the_default_shader_compiles_neither_variant():
    source = bare.shader_source(3, march.check_settings(), "first")
    assert "#define STEPPING_FIXED 0\n" in source and "#define DE_MIN_OF_N 0\n" in source
    # The min-of-N GLSL sits only inside #if DE_MIN_OF_N, which the preprocessor drops here.
    guarded = source.split("#if DE_MIN_OF_N\n", 1)[1].split("\n#endif", 1)[0]
    assert source.count("realP sdMinOfNP") == 1 and "realP sdMinOfNP" in guarded


# --- fixed steps -------------------------------------------------------------

def test_tiny_fixed_steps_draw_what_sphere_tracing_draws(gl_context):
    scene = small(3)
    sphere = march.render(scene)
    fixed = march.render(scene, stepping="fixed", fixed_step=1e-3)
    assert (fixed.status != UNRESOLVED).all()  # the default max_steps crosses the bound
    assert np.mean(fixed.status == sphere.status) >= 0.99
    reference = exact.render(scene)
    both = (fixed.status == HIT) & (reference.status == HIT)
    behind = fixed.depth[both].astype(np.float64) - reference.depth[both]
    threshold = 0.01 * scene.camera.pixel_angle * reference.depth[both]  # eps pixel footprints
    # The first sample within the hit threshold (or inside): in front of the surface by about
    # the threshold along the ray, as sphere tracing's hit is, and never a step behind it.
    assert np.mean(behind >= -4 * threshold) >= 0.98
    assert np.median(behind) <= 1e-3


def test_large_fixed_steps_step_over_thin_parts(gl_context):
    scene = small(5)
    reference = exact.render(scene)
    fixed = march.render(scene, stepping="fixed", fixed_step=0.1)
    stepped_over = (fixed.status == MISS) & (reference.status == HIT)
    assert stepped_over.sum() > 0.05 * (reference.status == HIT).sum()
    sphere = march.render(scene)
    assert ((sphere.status == MISS) & (reference.status == HIT)).sum() < stepped_over.sum() / 10


def test_fixed_steps_cost_what_their_length_says(gl_context):
    scene = small(4)
    coarse = march.render(scene, stepping="fixed", fixed_step=0.02)
    fine = march.render(scene, stepping="fixed", fixed_step=0.01)
    assert fine.steps.sum() > 1.5 * coarse.steps.sum()
    assert fine.stats["de_evals"] == fine.steps.sum() + (fine.status == HIT).sum()


def test_fixed_marches_split_into_stages_give_the_same_frame(gl_context, monkeypatch):
    scene = small(2, 37, 29)  # odd: packets overhang the edges
    whole = march.render(scene, stepping="fixed", fixed_step=0.01)
    monkeypatch.setattr(bare, "steps_per_pass", lambda n, shape="planes", packet=4: 7)
    staged = march.render(scene, stepping="fixed", fixed_step=0.01)
    assert staged.stats["passes"] > 1 and staged.stats["stages"] > 1
    assert_same_frame(whole, staged)


# --- the min-of-N DE ---------------------------------------------------------

def _points(seed):
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-6, 6, (1500, 3)), rng.uniform(-1.05, 1.05, (3000, 3))])


@pytest.mark.parametrize("n", [0, 1, 2, 4])
def test_the_min_of_n_plane_bounds_equal_the_folding_de(n):
    """The folds land each point on the tetrahedron of smallest plane bound, so the two
    DEs are one value (what the seed's "minimum of a million" costs, the fold gets in n steps)."""
    points = _points(n)
    np.testing.assert_allclose(de.distance_min_of_n(points, n), de.distance(points, n), rtol=0, atol=1e-12)
    assert de.distance_min_of_n(points.reshape(3, -1, 3), n).shape == (3, len(points) // 3)


def test_tetrahedron_centres_place_the_level_n_tetrahedra():
    from scenes.sierpinski import tetrahedra

    vertices, corners = tetrahedra(2)
    centres = de.tetrahedron_centres(2)
    # Corner k of each is its centre plus the level-0 corner k scaled by 2**-n.
    np.testing.assert_array_equal(vertices[corners], centres[:, None, :] + 0.25 * VERTICES[None])


@pytest.mark.parametrize("precision, tol", [("float64", 1e-12), ("float32", 1e-6)])
@pytest.mark.parametrize("n", [0, 2, 3])
def test_glsl_min_of_n_twin_agrees_with_numpy(gl_context, n, precision, tol):
    points = _points(10 + n)
    d_glsl, n_glsl = march.evaluate_min_of_n(points, n, precision)
    d_np, _, face = de.nearest_tetrahedron(points, n)
    np.testing.assert_allclose(d_glsl, d_np, rtol=0, atol=tol * max(1.0, np.abs(d_np).max()))
    same_normal = np.all(np.abs(n_glsl - FACE_NORMALS[face]) < 1e-5, axis=1)
    assert same_normal.mean() >= (1.0 if precision == "float64" else 0.99)  # float32 ties may pick another face


@pytest.mark.parametrize("n", [0, 2, 4])
def test_min_of_n_frames_agree_with_the_folds(gl_context, n):
    scene = small(n)
    fold = march.render(scene)
    mins = march.render(scene, de="min-of-n")
    assert np.mean(fold.status == mins.status) >= 0.999
    both = (fold.status == HIT) & (mins.status == HIT)
    np.testing.assert_allclose(mins.depth[both], fold.depth[both], rtol=1e-4)
    assert np.mean(np.all(np.abs(mins.normal[both] - fold.normal[both]) < 1e-4, axis=-1)) >= 0.99
    assert mins.stats["de_evals_kind"] == "min-of-n" and mins.stats["scene_bytes"] == 16 * 4**n


def test_min_of_n_marches_split_into_stages_give_the_same_frame(gl_context, monkeypatch):
    scene = small(3, 37, 29)
    whole = march.render(scene, de="min-of-n")
    monkeypatch.setattr(bare, "min_of_n_steps_per_pass", lambda n: 2)
    staged = march.render(scene, de="min-of-n")
    assert staged.stats["stages"] > 1
    assert_same_frame(whole, staged)


# --- the command line --------------------------------------------------------

def test_render_takes_the_variants(gl_context, tmp_path, capsys):
    out = tmp_path / "fixed"
    assert main(["render", "--method", "march", "--n", "2", "--size", "24x16", "--stepping", "fixed",
                 "--fixed-step", "0.05", "--de", "min-of-n", "--out", str(out)]) == 0
    import json

    settings = json.loads((out / "march.json").read_text())["settings"]
    assert settings["stepping"] == "fixed" and settings["fixed_step"] == 0.05 and settings["de"] == "min-of-n"


@pytest.mark.parametrize("argv, match", [
    (["--stepping", "fixed"], "fixed_step > 0"),
    (["--fixed-step", "0.1"], "stepping='fixed'"),
    (["--de", "min-of-n", "--n", str(march.min_of_n_max_level() + 1)], "loop budget"),
])
def test_render_refuses_bad_variants_in_one_line(tmp_path, capsys, argv, match):
    assert main(["render", "--method", "march", "--size", "24x16", *argv, "--out", str(tmp_path / "o")]) == 2
    assert match in capsys.readouterr().err
