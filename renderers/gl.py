"""The headless OpenGL context and the GL plumbing every GL renderer shares: one shader loader (:func:`glsl`,
:class:`ProgramDescription`, :func:`program`: ``#define``s and ``#include`` lines resolved from
``renderers/glsl`` and ``scenes/glsl``), pipelines that release their GL objects also when a render raises
(:class:`Pipeline`), the kept GL renderer's level and image-size pipelines (:class:`KeptPipelines`), and the
GL entry points moderngl does not expose (a float32 depth buffer, clip control, clearing one attachment to
+inf).
"""
from __future__ import annotations

import ctypes
import functools
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from .kept import Renderer

GL_VERSION = 450
INSTALL_HINT = (
    "install Mesa's EGL and OpenGL drivers "
    "(Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
)
PRECISIONS = ("float32", "float64")
_REAL_TYPES = {"float32": ("float", "vec3"), "float64": ("double", "dvec3")}


class GLUnavailable(RuntimeError):
    """No OpenGL 4.5 context could be made through EGL."""


@functools.lru_cache(maxsize=1)
def context():
    """The process's standalone EGL context (made once; llvmpipe on CPU-only machines)."""
    try:
        import moderngl
    except ImportError as error:
        raise GLUnavailable(f"moderngl is not importable ({error}): pip install moderngl") from None
    try:
        return moderngl.create_standalone_context(backend="egl", require=GL_VERSION)
    except Exception as error:  # glcontext raises plain Exceptions with the EGL reason
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise GLUnavailable(f"no OpenGL {GL_VERSION // 100}.{GL_VERSION % 100 // 10} context through EGL ({reason}): {INSTALL_HINT}") from None


def renderer_info() -> dict:
    """GL renderer, vendor and version strings of :func:`context`."""
    info = context().info
    return {key: info[key] for key in ("GL_RENDERER", "GL_VENDOR", "GL_VERSION")}


# Where shader files and their ``#include "name"`` lines are looked up, in order:
# the renderers' own shaders, then the scene's GLSL twins (the DE, the lighting).
# Each is a (package, folder) pair, or a folder path.
SOURCE_FOLDERS = (("renderers", "glsl"), ("scenes", "glsl"))
_INCLUDE = re.compile(r'^[ \t]*#include[ \t]+"([^"]+)"[ \t]*$', re.MULTILINE)
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def subpixel_bits() -> int:
    """GL_SUBPIXEL_BITS of :func:`context`: GL snaps projected vertices to a grid of 2**-bits pixel."""
    return int(context().info["GL_SUBPIXEL_BITS"])


class ShaderSourceError(ValueError):
    """A shader file, or a file it includes, cannot be found or assembled."""


def _folder(entry):
    """A (package, folder) pair or a path, as something to join file names to."""
    if isinstance(entry, (str, Path)):
        return Path(entry)
    package, folder = entry
    return resources.files(package).joinpath(folder)


def _read(name: str, folders, included_by: str | None) -> str:
    for entry in folders:
        path = _folder(entry).joinpath(name)
        if path.is_file():
            return path.read_text()
    where = ", ".join(str(entry) if isinstance(entry, (str, Path)) else "/".join(entry) for entry in folders)
    by = f" (included by {included_by})" if included_by else ""
    raise ShaderSourceError(f"GLSL file {name!r}{by} is in none of {where}: check the name or add the file there")


def _expand(name: str, folders, stack: tuple, seen: set) -> str:
    """``name``'s text with each ``#include`` line replaced by that file, once per program (as #pragma once)."""
    if name in stack:
        raise ShaderSourceError(f"{' includes '.join(stack + (name,))}: a file cannot include itself")
    text = _read(name, folders, stack[-1] if stack else None)
    seen.add(name)

    def include(match) -> str:
        included = match.group(1)
        if included in seen and included not in stack + (name,):
            return f"// {included}: included above"
        return _expand(included, folders, stack + (name,), seen)

    return _INCLUDE.sub(include, text)


def glsl(name: str, precision: str = "float32", defines: dict | None = None, folders=SOURCE_FOLDERS) -> str:
    """The full source of shader file ``name``: the version line, the ``real`` types, ``defines``, then the file.

    Parameters
    ----------
    name : str
        A file in one of ``folders`` (by default ``renderers/glsl``, then
        ``scenes/glsl``).
    precision : {"float32", "float64"}
        What ``real`` and ``real3`` mean in the shader.
    defines : dict, optional
        ``#define NAME value`` lines, in order, ahead of the file (so ahead of
        everything it includes).
    folders : sequence of (package, folder) or paths
        Where the file and its ``#include "other.glsl"`` lines are looked up,
        in order.

    Raises ShaderSourceError (a ValueError) naming a missing file and who
    included it, an include cycle, or a define that is not one line.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    real, real3 = _REAL_TYPES[precision]
    lines = [f"#version {GL_VERSION}", f"#define real {real}", f"#define real3 {real3}"]
    for key, value in (defines or {}).items():
        if not _IDENTIFIER.fullmatch(str(key)) or "\n" in str(value):
            raise ShaderSourceError(f"define {key!r} = {value!r}: a define is a GLSL name and a one-line value")
        lines.append(f"#define {key} {value}")
    return "\n".join(lines) + "\n" + _expand(name, folders, (), set())


@dataclass(frozen=True)
class ProgramDescription:
    """A GL program as files plus what the loader puts ahead of them (moderngl-window's ProgramDescription).

    Give ``compute_shader``, or ``vertex_shader`` and ``fragment_shader``
    (file names for :func:`glsl`); ``precision``, ``defines`` and ``folders``
    apply to every stage.
    """

    vertex_shader: str | None = None
    fragment_shader: str | None = None
    compute_shader: str | None = None
    precision: str = "float32"
    defines: dict = field(default_factory=dict)
    folders: tuple = SOURCE_FOLDERS

    def sources(self) -> dict:
        """``{stage: full source}``, the keyword arguments of moderngl's ``program``."""
        stages = {"vertex_shader": self.vertex_shader, "fragment_shader": self.fragment_shader,
                  "compute_shader": self.compute_shader}
        given = {stage: name for stage, name in stages.items() if name is not None}
        if set(given) not in ({"compute_shader"}, {"vertex_shader", "fragment_shader"}):
            raise ValueError(f"a program is a compute shader or a vertex and a fragment shader, got {sorted(given)}")
        return {stage: glsl(name, self.precision, self.defines, self.folders) for stage, name in given.items()}


def program(description: ProgramDescription):
    """Compile ``description`` on :func:`context`: a moderngl ComputeShader or Program."""
    sources = description.sources()
    if "compute_shader" in sources:
        return context().compute_shader(sources["compute_shader"])
    return context().program(**sources)


class Pipeline:
    """The GL objects one render makes, released together: on exit of its ``with``, or when building fails.

    A subclass builds in :meth:`build` (called with the constructor's
    arguments), passing each GL object through :meth:`own`. Use it as
    ``with SomePipeline(...) as pipeline:`` so that a render that raises still
    frees what it made (the context lives on).
    """

    def __init__(self, *args, **kwargs):
        self._owned = []
        try:
            self.build(*args, **kwargs)
        except BaseException:
            self.release()
            raise

    def build(self, *args, **kwargs) -> None:
        raise NotImplementedError

    def own(self, obj):
        """Keep ``obj`` to release with the pipeline; returns it."""
        self._owned.append(obj)
        return obj

    def memory(self, names: dict | None = None) -> dict:
        """Bytes of every buffer, texture and renderbuffer this pipeline owns (:func:`object_bytes`), by name.

        An object held in an attribute is named by ``names[attribute]`` (the
        attribute's own name where ``names`` has none); the rest (held in lists,
        or by nothing but the pipeline) are summed by kind, ``"other buffers"``
        / ``"other textures"``. Programs, vertex arrays and framebuffers hold
        no bytes of their own and are left out, so the parts add up to all the
        storage the pipeline holds.
        """
        names = names or {}
        named = {id(v): names.get(k, k) for k, v in vars(self).items() if object_bytes(v)}
        out: dict = {}
        for obj in self._owned:
            size = object_bytes(obj)
            if size:
                label = named.get(id(obj), "other buffers" if _is_buffer(obj) else "other textures")
                out[label] = out.get(label, 0) + size
        return out

    def release(self) -> None:
        """Release every owned object, the last made first."""
        while self._owned:
            self._owned.pop().release()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _is_buffer(obj) -> bool:
    import moderngl

    return isinstance(obj, moderngl.Buffer)


def object_bytes(obj) -> int:
    """The storage a GL object holds, in bytes: a buffer's size; a texture's or renderbuffer's
    width x height x components x bytes per component (x samples where multisampled), as GL was asked
    for it (a 24-bit depth counts as the 4-byte word it is stored in); 0 for anything else."""
    import moderngl

    if isinstance(obj, moderngl.Buffer):
        return int(obj.size)
    if isinstance(obj, (moderngl.Texture, moderngl.Renderbuffer)):
        # moderngl's dtypes ("f1", "f4", "u2", "nu1", ...) end in their bytes per component
        return int(obj.width * obj.height * obj.components * int(obj.dtype[-1]) * max(1, obj.samples))
    return 0


def uniform_bytes(program) -> int:
    """The bytes of a program's uniforms (their values as GL reads them back; storage blocks excluded)."""
    import moderngl

    return sum(len(member.read()) for member in (program[name] for name in program)
               if isinstance(member, moderngl.Uniform))


class KeptPipelines(Renderer):
    """A kept GL renderer (:class:`renderers.kept.Renderer`): what its level costs, built once, and what its image size costs.

    The first frame builds the level's pipeline (:meth:`level_pipeline`:
    programs, buffers, llvmpipe's first runs); a frame whose camera has
    another size than the last re-makes the size's pipeline
    (:meth:`size_pipeline`, with a ``size`` attribute). Both are timed into
    that frame's ``setup`` Timer, which :meth:`draw` puts in the frame's stats
    (empty, so ``setup_s`` 0 and ``setup_ran`` False, when nothing was built).
    ``close()`` releases both.
    """

    def __init__(self, method: str, n: int, effects, settings: dict):
        super().__init__(method, n, effects, settings)
        self.level = self.sized = None

    def level_pipeline(self, setup):
        raise NotImplementedError

    def size_pipeline(self, size: tuple, setup):
        raise NotImplementedError

    def draw(self, scene, setup):
        """Draw ``scene`` with the held pipelines; ``setup`` holds what this frame built."""
        raise NotImplementedError

    def _render(self, scene):
        from .frame import Timer

        setup = Timer()
        if self.level is None:
            self.level = self.level_pipeline(setup)
        size = scene.camera.size
        if self.sized is not None and self.sized.size != size:
            self.sized.release()
            self.sized = None
        if self.sized is None:
            self.sized = self.size_pipeline(size, setup)
        return self.draw(scene, setup)

    def pipelines(self) -> list:
        """The pipelines held now (the level's, then the size's)."""
        return [p for p in (self.level, self.sized) if p is not None]

    def _release(self) -> None:
        for pipeline in reversed(self.pipelines()):
            pipeline.release()
        self.level = self.sized = None


def rgb_of(rgba):
    """The (H, W, 3) colour of an (H, W, 4) uint8 RGBA image, contiguous: a channel at a time
    (measured 0.5 ms at 600x600, where one strided copy of the three takes 4 ms)."""
    import numpy as np

    out = np.empty(rgba.shape[:2] + (3,), dtype=np.uint8)
    for channel in range(3):
        out[..., channel] = rgba[..., channel]
    return out


DEPTH_FORMATS = ("float32", "unorm24")
_GL_TEXTURE_2D, _GL_DEPTH_COMPONENT32F, _GL_DEPTH_COMPONENT, _GL_FLOAT = 0x0DE1, 0x8CAC, 0x1902, 0x1406


@functools.lru_cache(maxsize=1)
def _libgl():
    import ctypes.util

    return ctypes.CDLL(ctypes.util.find_library("OpenGL") or "libOpenGL.so.0")


def depth_texture(size: tuple[int, int], depth_format: str = "float32"):
    """A depth attachment of the given storage format.

    moderngl's ``depth_texture`` is 24-bit fixed point (measured here: window
    depth steps of 2**-24 even at z = 0.1), so the float32 format re-specifies
    its storage as GL_DEPTH_COMPONENT32F through the GL entry point moderngl
    does not expose.
    """
    if depth_format not in DEPTH_FORMATS:
        raise ValueError(f"depth_format must be one of {DEPTH_FORMATS}, got {depth_format!r}")
    texture = context().depth_texture(size)
    if depth_format == "float32":
        gl_lib = _libgl()
        while gl_lib.glGetError():  # start from a clean error state
            pass
        gl_lib.glBindTexture(_GL_TEXTURE_2D, texture.glo)
        gl_lib.glTexImage2D(_GL_TEXTURE_2D, 0, _GL_DEPTH_COMPONENT32F, size[0], size[1], 0, _GL_DEPTH_COMPONENT, _GL_FLOAT, None)
        error = gl_lib.glGetError()
        gl_lib.glBindTexture(_GL_TEXTURE_2D, 0)
        if error:
            texture.release()
            raise GLUnavailable(f"this OpenGL cannot make a float32 depth buffer (GL error {error:#x}): use depth_format='unorm24'")
    return texture


_GL_LOWER_LEFT, _GL_NEGATIVE_ONE_TO_ONE, _GL_ZERO_TO_ONE = 0x8CA1, 0x935E, 0x935F


def clip_control(zero_to_one: bool) -> None:
    """Map clip-space z to window depth as [0, 1] (for reversed-Z) or GL's [-1, 1].

    Reversed-Z in a float32 buffer keeps the relative depth error near 2**-24
    at every distance; moderngl has no call for it, so it goes through GL.
    """
    _libgl().glClipControl(_GL_LOWER_LEFT, _GL_ZERO_TO_ONE if zero_to_one else _GL_NEGATIVE_ONE_TO_ONE)


def first_draw(vao) -> float:
    """Draw one triangle into one pixel and wait; returns the seconds it took.

    llvmpipe compiles shaders for the current pipeline state at the first draw
    that uses them, so renderers call this in setup (``jit_s``) with their state
    already set, and ``render_s`` times only the drawing.
    """
    import time

    ctx = context()
    start = time.perf_counter()
    ctx.viewport = (0, 0, 1, 1)
    vao.render(vertices=3)
    ctx.finish()
    return time.perf_counter() - start


_GL_COLOR = 0x1800


def clear_to_infinity(fbo, draw_buffer: int) -> None:
    """Clear colour attachment ``draw_buffer`` of ``fbo`` to +inf: no surface.

    moderngl's ``clear`` sets one colour for every attachment, and the
    distance attachments need +inf where the code attachments need 0.
    """
    fbo.use()
    _libgl().glClearBufferfv(_GL_COLOR, draw_buffer, (ctypes.c_float * 4)(float("inf"), 0.0, 0.0, 0.0))
