"""Shading of the lit scene (``scenes.effects``): the numpy twin of ``glsl/lighting.glsl``.

Seed 001's model, nothing more: an ambient term (scaled by ambient occlusion
where it is on) plus, per point light, Lambert's cosine law times
inverse-square falloff, times how much of the light the point sees (0 in a
hard shadow, a fraction in a penumbra). The tetrahedron has ``ALBEDO``, the
ground ``GROUND_ALBEDO``; reflections mix ``REFLECTIVITY`` of what the mirror
ray sees into the tetrahedron's colour (``mix_reflection``).

Trace shades on the host with these functions; march and raster shade in
their shaders with the GLSL twin, whose constants come from here
(:func:`glsl_defines`), and tests hold the two against each other.
"""
from __future__ import annotations

import numpy as np

from .effects import (
    GROUND_ALBEDO,
    LIGHT_INTENSITY,
    LIGHT_POSITIONS,
    MAX_LIGHTS,
    Effects,
)
from .scene import ALBEDO, AMBIENT, BACKGROUND, REFLECTIVITY

SKY = BACKGROUND / 255.0  # linear radiance of a ray that leaves the scene


def radiance(points, normals, on_ground, effects: Effects, visibility=None, ao=None) -> np.ndarray:
    """Linear radiance (N, 3) float64 of surface points under ``effects``' lights.

    Parameters
    ----------
    points, normals : (N, 3) array_like
        Hit points and their unit outward normals.
    on_ground : (N,) bool array_like
        Which points lie on the ground (its albedo) rather than the tetrahedron.
    effects : Effects
        Says how many lights shine.
    visibility : (N, lights) array_like, optional
        Fraction of each light each point sees, 0..1 (default: all of it).
    ao : (N,) array_like, optional
        Ambient occlusion factor, 1 unoccluded (default: 1).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    ground = np.asarray(on_ground, dtype=bool).reshape(-1)
    seen = np.ones((len(p), effects.lights)) if visibility is None else np.asarray(visibility, dtype=np.float64)
    if seen.shape != (len(p), effects.lights):
        raise ValueError(f"visibility must have shape {(len(p), effects.lights)}, got {seen.shape}")
    ambient = AMBIENT * (np.ones(len(p)) if ao is None else np.asarray(ao, dtype=np.float64).reshape(-1))
    irradiance = ambient.copy()
    for k, position in enumerate(effects.light_positions()):
        to_light = position - p
        d2 = np.einsum("ij,ij->i", to_light, to_light)
        cosine = np.maximum(np.einsum("ij,ij->i", n, to_light), 0.0) / np.sqrt(d2)
        irradiance += (1.0 - AMBIENT) * LIGHT_INTENSITY * cosine / d2 * seen[:, k]
    albedo = np.where(ground[:, None], GROUND_ALBEDO, ALBEDO)
    return albedo * irradiance[:, None]


def mix_reflection(local, mirrored, on_ground) -> np.ndarray:
    """The tetrahedron's colour with ``REFLECTIVITY`` of its mirror ray's; the ground's unchanged."""
    local = np.asarray(local, dtype=np.float64)
    weight = np.where(np.asarray(on_ground, dtype=bool), 0.0, REFLECTIVITY)[..., None]
    return (1.0 - weight) * local + weight * np.asarray(mirrored, dtype=np.float64)


def glsl_defines(precision: str = "float32") -> dict:
    """This module's constants as the ``#define``s of ``glsl/lighting.glsl`` (which needs ``real``/``real3``).

    ``precision`` is the shader's: with "float64" the literals are doubles
    (``LF``), so each constant is this module's float64 value, not a float's.
    """
    suffix = {"float32": "", "float64": "LF"}[precision]

    def real(value):
        return f"real({float(value)!r}{suffix})"

    def vec(values):
        return "real3(" + ", ".join(f"{float(v)!r}{suffix}" for v in values) + ")"

    return {
        "MAX_LIGHTS": MAX_LIGHTS, "LIGHT_INTENSITY": real(LIGHT_INTENSITY), "AMBIENT": real(AMBIENT),
        "REFLECTIVITY": real(REFLECTIVITY), "ALBEDO": vec(ALBEDO), "GROUND_ALBEDO": vec(GROUND_ALBEDO),
        "SKY": vec(SKY), "LIGHT_POSITIONS_LIST": ", ".join(vec(p) for p in LIGHT_POSITIONS),
    }
