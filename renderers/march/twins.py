"""The GLSL twins of the scene's distance estimators and of its colour rule, run on points in a compute shader,
with the same shader code the renderers include. Tests, the hard cases and users checking their own DE hold
them against the numpy twins in ``scenes.de`` and ``scenes.lit_de`` (and the colour rule,
``scenes/glsl/shade.glsl``, against ``scenes.shade``); each returns float64 copies of what the shader
computed.
"""
from __future__ import annotations

import numpy as np

from scenes import lighting
from scenes.de import SHAPES
from scenes.effects import Effects
from scenes.scene import glsl_defines as shade_defines

from .. import gl
from . import bare, lit
from .budget import min_of_n_steps_per_pass, min_of_n_too_deep
from .common import check_settings, run_on_points


def evaluate_de(points, n: int, shape: str = "planes", precision: str = "float32") -> tuple[np.ndarray, np.ndarray]:
    """The GLSL fold DE (``scenes/glsl/sierpinski.glsl``) and its normal at ``points``: (N,) and (N, 3)."""
    s = check_settings(shape=shape, precision=precision)
    dtype = np.float32 if precision == "float32" else np.float64
    values = run_on_points(gl.ProgramDescription(compute_shader="de_eval.comp", precision=precision), points, dtype,
                           4, {"u_n": int(n), "u_shape": SHAPES.index(s["shape"])})
    return values[:, 0], values[:, 1:]


def evaluate_min_of_n(points, n: int, precision: str = "float32") -> tuple[np.ndarray, np.ndarray]:
    """The GLSL min-of-N DE (``scenes/glsl/min_of_n.glsl``) and its nearest tetrahedron's normal at ``points``.

    Returns distances (N,) and normals (N, 3), to hold against
    ``scenes.de.nearest_tetrahedron``. Refuses ``n`` past
    ``budget.min_of_n_max_level()``, as the marcher does.
    """
    s = check_settings(precision=precision, de="min-of-n")
    if min_of_n_steps_per_pass(n) < 1:
        raise ValueError(min_of_n_too_deep(n))
    dtype = np.float32 if precision == "float32" else np.float64
    # One point per invocation: the packet functions with packets of one.
    defines = {"PACKET": 1, "realP": "real", "boolP": "bool", "intP": "int", "N_LEVEL": n, "N_TETRAHEDRA": 4 ** n}
    description = gl.ProgramDescription(compute_shader="min_of_n_eval.comp", precision=s["precision"],
                                        defines=defines)
    values = run_on_points(description, points, dtype, 4, extra=[(4, bare.centres_buffer(gl.context(), n))])
    return values[:, 0], values[:, 1:]


def evaluate_scene_de(points, n: int, effects: Effects, shape: str = "planes") -> tuple[np.ndarray, ...]:
    """The lit scene's GLSL DE (``lit_scene.glsl``) and orbit trap at ``points``, at level ``n``.

    Returns distances (N,), on-ground flags (N,) bool and orbit traps (N, 3).
    """
    s = check_settings(shape=shape)
    values = run_on_points(lit.description("lit_eval.comp", n, s, effects), points, np.float32, 5)
    return values[:, 0], values[:, 1] > 0, values[:, 2:]


def evaluate_dielectric(directions, normals, ior: float, precision: str = "float32") -> tuple[np.ndarray, ...]:
    """The GLSL dielectric interface (``dielectric`` in ``scenes/glsl/lighting.glsl``) on (N, 3) unit directions
    and outward normals: reflectance (N,), refracted directions (N, 3) and entering (N,) bool, to hold against
    ``scenes.lighting.dielectric``."""
    inputs = np.column_stack([np.asarray(directions, dtype=np.float64).reshape(-1, 3),
                              np.asarray(normals, dtype=np.float64).reshape(-1, 3)])
    dtype = np.float32 if precision == "float32" else np.float64
    description = gl.ProgramDescription(compute_shader="dielectric_eval.comp", precision=precision,
                                        defines=lighting.glsl_defines(precision))
    values = run_on_points(description, inputs, dtype, 5, {"u_ior": float(ior)}, columns=6)
    return values[:, 0], values[:, 1:4], values[:, 4] > 0.5


def evaluate_colour(normals, status, values=None) -> np.ndarray:
    """The GLSL colour rule (``scenes/glsl/shade.glsl``) on (N, 3) unit ``normals`` and (N,) ``status``: (N, 3) uint8.

    ``values``, (N, 3) linear radiance (NaN rows: none), are quantised in place
    of the Lambert radiance of the normal, as ``scenes.shade(..., value=)`` does.
    """
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    given = np.full(normals.shape, np.nan) if values is None else np.asarray(values, dtype=np.float64).reshape(-1, 3)
    has = ~np.isnan(given).any(axis=1)
    inputs = np.column_stack([normals, np.asarray(status, dtype=np.float64).reshape(-1), np.where(has[:, None], given, 0.0),
                              has.astype(np.float64)])
    description = gl.ProgramDescription(compute_shader="colour_eval.comp", defines=shade_defines())
    return run_on_points(description, inputs, np.float64, 3, columns=8).astype(np.uint8)
