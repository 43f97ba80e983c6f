"""The headless OpenGL context and GLSL loading shared by raster and march."""
from __future__ import annotations

import functools
from importlib import resources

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


def subpixel_bits() -> int:
    """GL_SUBPIXEL_BITS of :func:`context`: GL snaps projected vertices to a grid of 2**-bits pixel."""
    return int(context().info["GL_SUBPIXEL_BITS"])


def glsl(name: str, precision: str = "float32", with_de: bool = False) -> str:
    """Source of ``renderers/glsl/<name>``, with the version line and ``real`` types.

    Parameters
    ----------
    name : str
        File name inside ``renderers/glsl``.
    precision : {"float32", "float64"}
        What ``real`` and ``real3`` mean in the shader.
    with_de : bool
        Prepend the distance estimator (``scenes/glsl/sierpinski.glsl``).
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    from scenes.de import glsl_source

    real, real3 = _REAL_TYPES[precision]
    parts = [f"#version {GL_VERSION}\n#define real {real}\n#define real3 {real3}\n"]
    if with_de:
        parts.append(glsl_source())
    parts.append(resources.files("renderers").joinpath("glsl", name).read_text())
    return "\n".join(parts)


DEPTH_FORMATS = ("float32", "unorm24")
_GL_TEXTURE_2D, _GL_DEPTH_COMPONENT32F, _GL_DEPTH_COMPONENT, _GL_FLOAT = 0x0DE1, 0x8CAC, 0x1902, 0x1406


@functools.lru_cache(maxsize=1)
def _libgl():
    import ctypes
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
