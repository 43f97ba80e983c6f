"""renderers.registry: one table, one call, refusals that say what to do, and each method's effects and settings."""
import pytest

from renderers import METHODS, OURS, PEERS, Frame, registry, render
from renderers.meshes import MeshTooLarge
from renderers.settings import Setting, validate
from scenes import Scene, default_camera
from scenes.effects import NAMES, Effects, parse


def small(n=1, effects=None):
    return Scene(n, default_camera(12, 10), effects)


def test_every_method_has_a_module_and_ours_are_packages():
    assert METHODS == OURS + ("exact",) + PEERS
    for method in METHODS:
        module = registry.module(method)
        assert callable(module.render) and callable(module.check_settings)
    for method in OURS:
        assert registry.module(method).__name__ == f"renderers.{method}"
        assert hasattr(registry.module(method), "__path__")  # a package: bare, lit, common


def test_each_technique_is_one_record_and_shows_the_face_it_declares():
    names = [t.name for t in registry.TECHNIQUES]
    assert len(set(names)) == len(names) and tuple(names) == METHODS
    for technique in registry.TECHNIQUES:
        assert isinstance(registry.module(technique.name), registry.TechniqueModule), technique.name
        assert (technique.kind == "peer") == (technique.peer_of is not None) == bool(technique.differs)
        assert technique.peer_of in (None, *OURS)
        assert (technique.name in registry.MESH_METHODS) == technique.mesh
        assert (technique.name in registry.GL_METHODS) == technique.gl
        assert hasattr(registry.module(technique.name), "open") == technique.kept, technique.name


def test_the_settings_a_record_names_are_its_own_and_what_it_says_of_them():
    for technique in registry.TECHNIQUES:
        declared = {s.name: s for s in registry.declaration(technique.name)}
        assert technique.tolerance in registry.TOLERANCE_KINDS, technique.name
        assert technique.cost_per == ("triangle" if technique.mesh else "level")
        if technique.budget_setting:
            assert technique.budget_setting in declared, technique.name
        if technique.multisample:  # on by default, and off is a setting the peer takes
            assert declared[technique.multisample].default is True, technique.name
            registry.check_settings(technique.name, **{technique.multisample: False})
        if technique.ours_beside:
            registry.check_settings(technique.peer_of, **technique.ours_beside)
    assert registry.technique("march").budget_setting == "eps"
    with pytest.raises(ValueError, match="unknown method 'marcher': use one of raster"):
        registry.technique("marcher")


@pytest.mark.parametrize("method", ["trace", "exact", "peer-numpy-march"])
def test_what_open_returns_is_a_kept_renderer(method):
    with registry.open(method, n=1) as kept:
        assert isinstance(kept, registry.KeptRenderer)
        assert kept.render(default_camera(12, 10)).status.shape == (10, 12)


def test_render_dispatches_to_the_method_and_checks_the_scene():
    frame = render("exact", small())
    assert isinstance(frame, Frame) and frame.method == "exact" and frame.status.shape == (10, 12)
    # the one-shot call's call_s is the whole call, open to close: past the span and setup inside it
    assert frame.stats["call_s"] >= frame.stats["setup_s"] + frame.stats["render_s"] > 0
    with pytest.raises(ValueError, match="scene must be a scenes.Scene, got str"):
        render("exact", "a scene")
    assert list(registry.render_each(["exact", "peer-numpy-march"], small())) == ["exact", "peer-numpy-march"]


def test_unknown_methods_and_settings_are_refused_naming_the_choices():
    with pytest.raises(ValueError, match="unknown method 'rasterize': use one of raster, trace, march, exact, peer-"):
        render("rasterize", small())
    with pytest.raises(ValueError, match="^trace has no such setting 'rays': use threads, ao_rays, shadow_rays, seed, cast, early_outs$"):
        registry.check_settings("trace", rays=3)
    with pytest.raises(ValueError, match="^exact has no such setting 'eps': use none$"):
        registry.check_settings("exact", eps=0.1)
    with pytest.raises(ValueError, match="^ao_rays must be a whole number from 1 to 4,096"):
        registry.check_settings("trace", ao_rays=0)


@pytest.mark.parametrize("method", METHODS)
def test_each_declaration_is_unique_and_its_defaults_pass_its_own_check(method):
    declaration = registry.declaration(method)
    assert all(isinstance(s, Setting) for s in declaration)
    names = [s.name for s in declaration]
    assert len(names) == len(set(names))
    defaults = {s.name: s.default for s in declaration}
    assert validate(declaration, defaults, method) == defaults
    checked = registry.check_settings(method)
    assert set(checked) == set(names)
    for setting in declaration:
        assert not setting.effects or set(setting.effects) <= set(NAMES), setting


def test_ours_share_no_setting_name():
    # The command line gives each setting one flag, for the technique that declares it.
    names = [s.name for method in OURS for s in registry.declaration(method)]
    assert len(names) == len(set(names))


@pytest.mark.parametrize("method", METHODS)
def test_the_effect_tables_name_every_effect_with_a_known_kind(method):
    table = registry.effect_support(method)
    assert set(table) == set(NAMES)
    for kind, how in table.values():
        assert kind in registry.EFFECT_KINDS and how
    if method not in OURS:
        assert {kind for kind, _ in table.values()} == {"not possible"}


@pytest.mark.parametrize("method", OURS)
def test_each_cell_of_ours_is_labelled_as_its_reason_says(method):
    for name, (kind, how) in registry.effect_support(method).items():
        # a reason that names a way (an approximation that exists, a pass that is not built) is not "not possible"
        if kind == "not possible":
            assert not any(word in how for word in ("not built", "approximation", "PCF", "the usual")), (name, how)
        # "not built" names the way that exists ("the usual ...", "... is the rasterizer's way") and what it costs
        if kind == "not built":
            assert any(word in how for word in ("the usual", "'s way")), (name, how)
            assert any(word in how for word in ("pass", "taps", "per pixel", "rays")), (name, how)


def test_drawable_effects_drop_what_a_method_cannot_draw_and_say_why():
    effects = parse("soft-shadows,glow,reflections:2")
    kept, skipped = registry.drawable_effects("raster", effects)
    assert kept == Effects(glow=True, reflections=2) and set(skipped) == {"soft-shadows"}
    assert skipped["soft-shadows"] == registry.effect_support("raster")["soft-shadows"][1]
    assert registry.drawable_effects("march", effects) == (effects, {})
    assert registry.drawable_effects("raster", None) == (None, {})
    with pytest.raises(ValueError, match="exact cannot draw --effects .*use --method raster or trace or march"):
        registry.drawable_effects("exact", effects)


def test_check_effects_names_who_can_draw_it():
    with pytest.raises(ValueError, match=r"^raster cannot draw soft-shadows \(not built here\): .*PCF.*; use --method "
                       r"trace or march$"):
        registry.check_effects("raster", Effects(shadows="soft"))
    with pytest.raises(ValueError, match=r"^raster cannot draw refraction \(not built here\): .*; use --method trace or "
                       r"march$"):
        registry.check_effects("raster", parse("refraction:2"))
    registry.check_effects("march", Effects(glow=True))  # march can


def test_check_feasible_refuses_before_any_work(monkeypatch):
    with pytest.raises(MeshTooLarge, match="use a smaller n"):
        registry.check_feasible("trace", Scene(30, default_camera(8, 8)))
    with pytest.raises(ValueError, match="raster cannot draw soft-shadows"):
        registry.check_feasible("raster", small(1, Effects(shadows="soft")))
    with pytest.raises(ValueError, match="supersample is drawn for the bare scene only"):
        registry.check_feasible("raster", small(1, Effects()), supersample=2)
    with pytest.raises(ValueError, match="draws the bare scene only"):
        registry.check_feasible("march", small(1, Effects()), stepping="fixed", fixed_step=0.1)
    with pytest.raises(ValueError, match="must be below far"):
        registry.check_feasible("raster", small(), near=50.0)
    with pytest.raises(ValueError, match="no such setting"):
        registry.check_feasible("trace", small(), eps=0.1)
    from renderers import gl

    def no_gl():
        raise gl.GLUnavailable("no EGL here: install Mesa")

    monkeypatch.setattr(gl, "context", no_gl)
    with pytest.raises(gl.GLUnavailable, match="install Mesa"):
        registry.check_feasible("march", small())
    registry.check_feasible("trace", small())  # trace needs no GL
