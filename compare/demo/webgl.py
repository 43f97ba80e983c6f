"""The live marcher's WebGL2 shaders, generated from the project's own GLSL: nothing is copied by hand. The page
marches in the viewer's browser with the desktop lit marcher's code: :func:`live_sources` takes the very source
``renderers.march.lit`` compiles, and :func:`to_glsl_es` turns it into a GLSL ES 3.00 fragment shader.
"""
from __future__ import annotations

import functools
import re
from importlib import resources

import numpy as np
from matplotlib import (
    colormaps,  # here, not at a request: importing it holds the server's GIL for a while
)

from renderers import gl
from renderers.march import check_settings
from renderers.march import lit as march_lit
from scenes import lighting
from scenes.effects import Effects
from scenes.scene import BACKGROUND, LIGHT, UNRESOLVED_RGB

from .. import maps
from .images import STEPS_COLORMAP
from .limits import LIVE_RASTER_BYTES_PER_INSTANCE, LIVE_RASTER_MAX_BYTES

ES_VERSION = "#version 300 es"
ES_PRECISION = "precision highp float;\nprecision highp int;\n"
MAX_LEVEL = 20  # the page's slider: float32 folds stop resolving anything finer
# Colormap samples the display mixes between (the server's steps heatmap colormap).
COLORMAP_SAMPLES = 16
# Float planes the live marcher writes, four to a render target (live.frag's outputs).
TARGETS = (("depth", "status", "steps", "ground"), ("normal_x", "normal_y", "normal_z", "glow"),
           ("radiance_r", "radiance_g", "radiance_b", "ao"), ("shadow_rays", "mirror_rays", "shadow", "visibility"))
# Uniforms the page sets (march_lit.comp's, plus the display's).
MARCH_UNIFORMS = ("u_eye", "u_forward", "u_right", "u_up", "u_tan_half_fov", "u_size", "u_max_steps", "u_eps",
                  "u_step_factor", "u_max_dist")

_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
_STORAGE = re.compile(r"layout\s*\(\s*std430[^)]*\)\s*(?:(?:readonly|writeonly|coherent|restrict)\s+)*buffer\s+\w+\s*"
                      r"\{(?P<members>[^}]*)\}\s*\w*\s*;")
_WORKGROUP = re.compile(r"layout\s*\([^)]*local_size_[xyz][^)]*\)\s*in\s*;\n?")
_FUNCTION = re.compile(r"^[A-Za-z_]\w*\s+(?P<name>[A-Za-z_]\w*)\s*\([^;{)]*\)\s*\{", re.M)
_COMPUTE_ONLY = ("gl_LocalInvocationID", "gl_LocalInvocationIndex", "gl_WorkGroupID", "gl_NumWorkGroups",
                 "barrier(", "memoryBarrier", "atomicAdd", "shared ")


def _code(source: str) -> str:
    """``source`` without its comments (what the compiler reads)."""
    return _COMMENT.sub(" ", source)


def _drop_group(source: str, opening: str) -> str:
    """``source`` without every preprocessor group that starts with the line ``opening`` (nested #ifs kept whole)."""
    lines, out, depth = source.split("\n"), [], 0
    for line in lines:
        stripped = line.strip()
        if depth == 0 and stripped == opening:
            depth = 1
            continue
        if depth:
            if stripped.startswith("#if"):
                depth += 1
            elif stripped.startswith("#endif"):
                depth -= 1
            continue
        out.append(line)
    if depth:
        raise ValueError(f"'{opening}' has no matching #endif")
    return "\n".join(out)


def _function_spans(source: str) -> dict:
    """``{name: (start, end)}`` of each top-level function definition (body braces matched, comments skipped)."""
    masked = _COMMENT.sub(lambda comment: re.sub(r"[^\n]", " ", comment.group()), source)  # same offsets
    spans = {}
    for match in _FUNCTION.finditer(masked):
        depth, at = 0, match.end() - 1
        while True:
            char = masked[at]
            depth += (char == "{") - (char == "}")
            at += 1
            if depth == 0:
                break
        spans[match.group("name")] = (match.start(), at)
    return spans


def to_glsl_es(source: str, storage_replacement: str | None = None) -> str:
    """The project's desktop GLSL (``#version 450``, as its loaders emit it) as GLSL ES 3.00.

    Parameters
    ----------
    source : str
        A whole shader as ``renderers.gl.glsl`` or ``march_lit.shader_source``
        returns it, in float32.
    storage_replacement : str, optional
        GLSL that takes the place of the source's shader storage buffers and
        defines every function that used them (with the same signature).
        Required when the source has storage buffers.

    Returns
    -------
    str
        The translation (see Notes); ValueError where the source uses
        what GLSL ES 3.00 lacks and no rule here replaces: doubles, compute
        built-ins other than ``gl_GlobalInvocationID``, atomics, shared memory.

    Notes
    -----
    * ``#version 450`` becomes ``#version 300 es`` with highp floats and ints;
    * doubles are refused (GLSL ES has none): the source must be float32;
    * the llvmpipe packet code (``#ifdef PACKET`` groups) is dropped: ES never defines PACKET, and its ``ldexp``
      is not in ES 3.00;
    * compute-only parts go: the work-group layout, and each shader storage buffer with the functions that touch
      it (``store``); in the buffer's place comes ``storage_replacement`` (the live marcher's
      ``glsl/live_planes.glsl``, which keeps the planes in an array for the fragment outputs and defines
      ``store`` alike);
    * ``gl_GlobalInvocationID`` (a compute built-in) becomes ``liveInvocation()``, the fragment's pixel numbered
      as the desktop numbers it (row from the top);
    * ``main`` becomes ``marchMain``, which ``glsl/live.frag``'s main calls.
    """
    first, _, rest = source.partition("\n")
    if not re.fullmatch(r"#version \d+", first.strip()):
        raise ValueError(f"the source must start with its #version line, got {first[:40]!r}")
    rest = _drop_group(rest, "#ifdef PACKET")
    code = _code(rest)
    if re.search(r"\b(double|dvec[234]|dmat[234])\b", code):
        raise ValueError("GLSL ES has no doubles: generate the source with precision='float32'")
    used = [word for word in _COMPUTE_ONLY if word in code]
    if used:
        raise ValueError(f"{', '.join(used)}: compute-shader features a fragment shader cannot have")
    if _WORKGROUP.search(rest):  # a compute shader: its main runs once per fragment, under another name
        rest = _WORKGROUP.sub("", rest)
        rest = re.sub(r"\bgl_GlobalInvocationID\b", "liveInvocation()", rest)
        rest = re.sub(r"\bvoid\s+main\s*\(\s*\)", "void marchMain()", rest)
    buffers = list(_STORAGE.finditer(rest))
    if buffers:
        if storage_replacement is None:
            raise ValueError("the source has shader storage buffers, which WebGL2 lacks: pass storage_replacement")
        members = set()
        for block in buffers:
            members |= set(re.findall(r"(\w+)\s*(?:\[\s*\d*\s*\])?\s*;", block.group("members")))
        spans = _function_spans(rest)
        touching = sorted((span for name, span in spans.items()
                           if any(re.search(rf"\b{m}\b", _code(rest[slice(*span)])) for m in members)), reverse=True)
        names = [name for name, span in spans.items() if span in touching]
        defined = set(_function_spans(storage_replacement))
        if not set(names) <= defined:
            raise ValueError(f"{', '.join(sorted(set(names) - defined))} use(s) a storage buffer: "
                             "storage_replacement must define them")
        for start, end in touching:  # from the end, so earlier spans stay where they are
            rest = rest[:start] + rest[end:]
        first_block = _STORAGE.search(rest)
        rest = rest[:first_block.start()] + storage_replacement + rest[first_block.end():]
        rest = _STORAGE.sub("", rest)
    return f"{ES_VERSION}\n{ES_PRECISION}{rest}"


def _glsl_file(name: str) -> str:
    return resources.files("compare.demo").joinpath("glsl", name).read_text()


def _vec3(values) -> str:
    return "vec3(" + ", ".join(repr(float(v)) for v in values) + ")"


def live_defines(effects: Effects | None) -> dict:
    """The live shaders' own constants, from the Python values they stand for."""
    samples = colormaps[STEPS_COLORMAP](np.linspace(0.0, 1.0, COLORMAP_SAMPLES))[:, :3]
    return {
        "LIVE_BARE": int(effects is None), "LIVE_GLOW": int(effects is not None and effects.glow),
        "LIVE_LIGHT": _vec3(LIGHT), "LIVE_BACKGROUND": _vec3(BACKGROUND / 255.0),
        "LIVE_UNRESOLVED": _vec3(UNRESOLVED_RGB / 255.0), "LIVE_GLOW_RGB": _vec3(march_lit.GLOW_RGB),
        "LIVE_GLOW_WIDTH": repr(float(march_lit.GLOW_WIDTH)), "LIVE_PLANES": len(march_lit.PLANES),
        "LIVE_COLORMAP_SAMPLES": COLORMAP_SAMPLES,
        "LIVE_COLORMAP": f"vec3[{COLORMAP_SAMPLES}](" + ", ".join(_vec3(rgb) for rgb in samples) + ")",
    }


def _with_defines(source: str, defines: dict) -> str:
    """``source`` with ``#define`` lines right after its version and precision lines."""
    lines = "".join(f"#define {name} {value}\n" for name, value in defines.items())
    head = f"{ES_VERSION}\n{ES_PRECISION}"
    if not source.startswith(head):
        raise ValueError("expected a translated source (to_glsl_es)")
    return head + lines + source[len(head):]


def check_live(n: int, shape: str = "planes", ao_method: str = "steps") -> dict:
    """march's checked settings for the live view; ValueError past the page's MAX_LEVEL."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 0 <= n <= MAX_LEVEL:
        raise ValueError(f"n must be a whole number from 0 to {MAX_LEVEL} for the live view "
                         f"(float32 folds resolve nothing finer), got {n!r}")
    return check_settings(shape=shape, ao_method=ao_method)


@functools.lru_cache(maxsize=64)
def live_sources(n: int, effects: Effects | None = None, shape: str = "planes", ao_method: str = "steps") -> dict:
    """The live marcher's WebGL2 program and display program for level ``n`` and ``effects``.

    Parameters
    ----------
    n : int
        Level, 0..MAX_LEVEL.
    effects : Effects, optional
        The lit scene's effects; None: the bare tetrahedron (``LIVE_BARE``).
    shape, ao_method : str
        march's settings of the same names.

    Returns
    -------
    dict
        ``vertex``, ``march`` and ``display`` sources (GLSL ES 3.00) and the
        ``defines`` the march program was built with (desktop and live ones).

    Notes
    -----
    The march source is the one ``renderers.march.lit`` compiles: its constants as ``#define`` lines, injected
    exactly as the desktop injects them; the DE of ``scenes/glsl/sierpinski.glsl``, the shading of
    ``scenes/glsl/lighting.glsl``, the scene DE of ``renderers/glsl/lit_scene.glsl`` and the march, shadows, AO,
    orbit trap and mirrors of ``renderers/glsl/march_lit.comp``. The bare scene (what ``check`` judges: the
    tetrahedron alone) is the same program with ``LIVE_BARE 1``: ``live.frag`` then marches the tetrahedra alone
    with the same ``march`` from the eye. ``glsl/live_display.frag`` turns the planes into the picture (shaded, or
    steps per pixel) with the constants of ``scenes.shade``, ``march_lit``'s glow and the step heatmap's colormap.
    """
    s = check_live(n, shape, ao_method)
    lit = Effects() if effects is None else effects
    description = march_lit.description("march_lit.comp", n, s, lit)
    desktop = description.sources()["compute_shader"]
    translated = to_glsl_es(desktop, storage_replacement=_glsl_file("live_planes.glsl"))
    defines = live_defines(effects)
    march = _with_defines(translated, defines) + "\n" + _glsl_file("live.frag")
    vertex = to_glsl_es(gl.glsl("fullscreen.vert"))
    display = _with_defines(f"{ES_VERSION}\n{ES_PRECISION}", defines) + _glsl_file("live_display.frag")
    desktop_defines = {name: str(value) for name, value in description.defines.items()}
    return {"vertex": vertex, "march": march, "display": display, "defines": {**desktop_defines, **defines}}


# The live pair's status difference in compare.maps' colours (march in the role of the frame judged).
DIFF_COLOURS = {"DIFF_AGREE_HIT": "agree_hit", "DIFF_AGREE_MISS": "agree_miss", "DIFF_MARCH_ONLY": "test_only_hit",
                "DIFF_RASTER_ONLY": "reference_only_hit", "DIFF_UNRESOLVED": "unresolved"}


def raster_max_level() -> int:
    """The deepest level whose instance buffer fits ``limits.LIVE_RASTER_MAX_BYTES``."""
    n = 0
    while 4 ** (n + 1) * LIVE_RASTER_BYTES_PER_INSTANCE <= LIVE_RASTER_MAX_BYTES:
        n += 1
    return n


@functools.lru_cache(maxsize=1)
def raster_sources() -> dict:
    """The live raster's WebGL2 programs and the mesh's constants the page builds its instances from.

    Returns
    -------
    dict
        ``raster_vertex`` and ``raster_fragment`` (``glsl/live_raster.*``: instanced tetrahedra writing the bare
        march's planes), ``vertex`` and ``display`` (the live marcher's bare display, so both pictures are drawn
        by the same code), ``diff`` (``glsl/live_diff.frag``, the pair's status difference); ``tetrahedron``:
        ``scenes.sierpinski``'s ``VERTICES``, ``FACE_CORNERS`` and ``FACE_NORMALS``; ``clip``: the near and far
        planes' and back-face culling's constants of ``renderers.raster``; ``limits``: the instance buffer's cap.
    """
    from renderers.raster import common as raster_common
    from scenes import sierpinski

    defines = {**live_defines(None), "real": "float", "real3": "vec3",
               **{name: lighting.glsl_defines()[name] for name in ("ALBEDO", "AMBIENT")},
               "LIVE_CORNERS": "vec3[4](" + ", ".join(_vec3(v) for v in sierpinski.VERTICES) + ")",
               "LIVE_FACE_NORMALS": "vec3[4](" + ", ".join(_vec3(v.astype(np.float32)) for v in sierpinski.FACE_NORMALS)
                                    + ")",
               **{name: _vec3(np.array(maps._STATUS_RGB[key]) / 255.0) for name, key in DIFF_COLOURS.items()}}
    head = f"{ES_VERSION}\n{ES_PRECISION}"
    return {
        "vertex": to_glsl_es(gl.glsl("fullscreen.vert")),
        "raster_vertex": head + _glsl_file("live_raster.vert"),
        "raster_fragment": _with_defines(head, defines) + _glsl_file("live_raster.frag"),
        "display": _with_defines(head, live_defines(None)) + _glsl_file("live_display.frag"),
        "diff": _with_defines(head, defines) + _glsl_file("live_diff.frag"),
        "defines": defines,
        "tetrahedron": {"vertices": sierpinski.VERTICES.tolist(), "face_corners": sierpinski.FACE_CORNERS.tolist(),
                        "face_normals": sierpinski.FACE_NORMALS.tolist()},
        "clip": {"circumradius": sierpinski.CIRCUMRADIUS, "sphere_margin": raster_common._SPHERE_MARGIN,
                 "near_floor": raster_common.NEAR_FLOOR, "cull_slack": raster_common.CULL_SLACK},
        "limits": {"bytes_per_instance": LIVE_RASTER_BYTES_PER_INSTANCE, "max_bytes": LIVE_RASTER_MAX_BYTES,
                   "max_level": raster_max_level()},
    }
