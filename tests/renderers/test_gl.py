"""renderers.gl: the one shader loader (version, precision, defines, includes), clear to +inf, pipelines released."""
import numpy as np
import pytest

from renderers import gl


@pytest.fixture
def shaders(tmp_path):
    """A folder of small shader files for the loader."""
    files = {
        "main.comp": '// a test shader\n#include "a.glsl"\n#include "b.glsl"\nvoid main() { result[0] = a() + b(); }\n',
        "a.glsl": "float a() { return ONE; }\n",
        "b.glsl": '#include "a.glsl"\nfloat b() { return a() + real(TWO); }\n',
        "lost.comp": '#include "nowhere.glsl"\nvoid main() {}\n',
        "loop.glsl": '#include "loop2.glsl"\n',
        "loop2.glsl": '#include "loop.glsl"\n',
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    return tmp_path


def test_the_version_the_precision_and_the_defines_come_first_in_order(shaders):
    source = gl.glsl("main.comp", "float64", {"ONE": "1.0", "TWO": 2}, folders=(shaders,))
    lines = source.splitlines()
    assert lines[:5] == [f"#version {gl.GL_VERSION}", "#define real double", "#define real3 dvec3",
                         "#define ONE 1.0", "#define TWO 2"]
    assert "#define real float" in gl.glsl("main.comp", "float32", folders=(shaders,))


def test_includes_are_resolved_in_place_once_each(shaders):
    source = gl.glsl("main.comp", folders=(shaders,))
    assert "#include" not in source
    assert source.count("float a()") == 1  # main includes a, and b includes a again: kept once
    assert source.index("float a()") < source.index("float b()") < source.index("void main()")


def test_a_missing_include_names_the_file_and_who_includes_it(shaders):
    with pytest.raises(gl.ShaderSourceError, match=r"'nowhere.glsl' \(included by lost.comp\) is in none of"):
        gl.glsl("lost.comp", folders=(shaders,))
    with pytest.raises(ValueError, match="'absent.comp' is in none of renderers/glsl, scenes/glsl"):
        gl.glsl("absent.comp")


def test_an_include_cycle_and_a_bad_define_are_refused(shaders):
    with pytest.raises(gl.ShaderSourceError, match="loop.glsl includes loop2.glsl includes loop.glsl"):
        gl.glsl("loop.glsl", folders=(shaders,))
    with pytest.raises(gl.ShaderSourceError, match="one-line value"):
        gl.glsl("main.comp", defines={"ONE": "1\n#define TWO 2"}, folders=(shaders,))
    with pytest.raises(gl.ShaderSourceError, match="GLSL name"):
        gl.glsl("main.comp", defines={"not a name": 1}, folders=(shaders,))
    with pytest.raises(ValueError, match="precision must be one of"):
        gl.glsl("main.comp", "float16", folders=(shaders,))


def test_the_shipped_shaders_include_the_scene_glsl_from_scenes():
    from scenes.de import glsl_source

    source = gl.ProgramDescription(compute_shader="de_eval.comp").sources()["compute_shader"]
    assert glsl_source() in source and "#include" not in source
    lit = gl.glsl("march_lit.comp", defines={})
    assert lit.count("real sdSierpinski(") == 1  # march_lit.comp and lit_scene.glsl both include it


def test_a_description_is_a_compute_shader_or_a_vertex_and_fragment_pair():
    with pytest.raises(ValueError, match="compute shader or a vertex and a fragment shader"):
        gl.ProgramDescription(vertex_shader="raster.vert").sources()
    with pytest.raises(ValueError, match="compute shader or a vertex and a fragment shader"):
        gl.ProgramDescription(vertex_shader="raster.vert", compute_shader="de_eval.comp").sources()
    assert set(gl.ProgramDescription("raster.vert", "raster.frag").sources()) == {"vertex_shader", "fragment_shader"}


def test_a_program_compiles_with_its_defines(gl_context, shaders):
    (shaders / "add.comp").write_text(
        "layout(local_size_x = 1) in;\nlayout(std430, binding = 0) buffer Out { float result[]; };\n"
        '#include "a.glsl"\n#include "b.glsl"\nvoid main() { result[0] = a() + b(); }\n')
    program = gl.program(gl.ProgramDescription(compute_shader="add.comp", defines={"ONE": "1.0", "TWO": "2.0"},
                                               folders=(shaders,)))
    out = gl_context.buffer(reserve=4)
    out.bind_to_storage_buffer(0)
    program.run(1)
    assert np.frombuffer(out.read(), dtype=np.float32)[0] == 4.0  # 1 + (1 + 2)
    for obj in (out, program):
        obj.release()


def test_clear_to_infinity_clears_one_attachment_only(gl_context):
    code = gl_context.texture((4, 3), 1, dtype="f4")
    distance = gl_context.texture((4, 3), 1, dtype="f4")
    fbo = gl_context.framebuffer(color_attachments=[code, distance])
    fbo.clear(0.5, 0.0, 0.0, 0.0)
    gl.clear_to_infinity(fbo, 1)
    assert (np.frombuffer(code.read(), dtype=np.float32) == 0.5).all()
    assert np.isposinf(np.frombuffer(distance.read(), dtype=np.float32)).all()
    for obj in (fbo, code, distance):
        obj.release()


def _released(obj) -> bool:
    return type(obj.mglo).__name__ == "InvalidObject"


class _TwoBuffers(gl.Pipeline):
    def build(self, fail: bool) -> None:
        self.first = self.own(gl.context().buffer(reserve=4))
        if fail:
            raise RuntimeError("building failed half-way")
        self.second = self.own(gl.context().buffer(reserve=4))


def test_a_pipeline_releases_what_it_made_on_exit_and_when_building_or_using_it_fails(gl_context, monkeypatch):
    made = []
    real_own = gl.Pipeline.own
    monkeypatch.setattr(gl.Pipeline, "own", lambda self, obj: made.append(obj) or real_own(self, obj))
    with _TwoBuffers(False) as pipeline:
        assert not _released(pipeline.first) and not _released(pipeline.second)
    assert _released(pipeline.first) and _released(pipeline.second)
    with pytest.raises(RuntimeError, match="half-way"):
        _TwoBuffers(True)
    assert _released(made[-1])
    with pytest.raises(KeyError):
        with _TwoBuffers(False) as pipeline:
            raise KeyError("the render failed")
    assert _released(pipeline.first) and _released(pipeline.second)


@pytest.mark.parametrize("where", ["renderers.raster.bare._draw", "renderers.march.bare._march",
                                   "renderers.raster.lit._main_pass", "renderers.march.lit._groups"])
def test_a_render_that_raises_leaves_no_gl_object_behind(gl_context, monkeypatch, where):
    import importlib

    from renderers import render
    from scenes import Scene, default_camera
    from scenes.effects import parse

    made = []
    real_own = gl.Pipeline.own
    monkeypatch.setattr(gl.Pipeline, "own", lambda self, obj: made.append(obj) or real_own(self, obj))
    module, name = where.rsplit(".", 1)

    def fail(*args, **kwargs):
        raise RuntimeError("the draw failed")

    monkeypatch.setattr(importlib.import_module(module), name, fail)
    method = where.split(".")[1]
    scene = Scene(2, default_camera(16, 12), parse("shadows,ao") if ".lit." in where else None)
    with pytest.raises(RuntimeError, match="the draw failed"):
        render(method, scene)
    assert len(made) >= 2 and all(_released(obj) for obj in made)  # a program and its buffers at least
