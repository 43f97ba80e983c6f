"""Shading of the lit scene (``scenes.effects``): the numpy twin of ``glsl/lighting.glsl``. Trace shades on the
host with these functions; march and raster shade in their shaders with the GLSL twin, whose constants come
from here (:func:`glsl_defines`), and tests hold the two against each other.
"""
from __future__ import annotations

import numpy as np

from .de import orbit_trap
from .effects import (
    GROUND_ALBEDO,
    LIGHT_INTENSITY,
    LIGHT_POSITIONS,
    MAX_LIGHTS,
    Effects,
)
from .scene import ALBEDO, AMBIENT, BACKGROUND, REFLECTIVITY

SKY = BACKGROUND / 255.0  # linear radiance of a ray that leaves the scene
# Glow added to the sky by a ray that missed: colour at zero distance and e-folding width
# (world units: a twentieth of the tetrahedron's edge, 2 sqrt 2).
GLOW_RGB = np.array([0.85, 0.55, 0.25])
GLOW_WIDTH = 2.0 * np.sqrt(2.0) / 20.0
# A mesh method's glow (trace on the host, raster in its colour pass) sphere-traces a missed ray with the DE: it
# stops where the DE falls below this share of the pixel's footprint (the ray grazed the mesh; closer changes
# exp(-d / GLOW_WIDTH) by under a thousandth here) or after this many steps (misses of the picture view leave the
# scene's box in under 60).
GLOW_HIT_PX = 0.5
GLOW_MAX_STEPS = 256


def glow_radiance(closest) -> np.ndarray:
    """(N, 3) linear radiance of missed rays that came within ``closest`` (N,) of the tetrahedra:
    ``SKY + GLOW_RGB * exp(-closest / GLOW_WIDTH)`` (march_lit_colour.comp's rule)."""
    return SKY + GLOW_RGB * np.exp(-np.asarray(closest, dtype=np.float64).reshape(-1) / GLOW_WIDTH)[:, None]


# Orbit-trap albedo: TRAP_BASE + TRAP_SPAN * trap per channel (trap in [0, 1]), in place of ALBEDO.
TRAP_BASE = 0.25
TRAP_SPAN = 0.7


def trap_albedo(local_points, n: int) -> np.ndarray:
    """(N, 3) float64 orbit-trap albedo of tetrahedron points (a tile's local coordinates): ``scenes.de.orbit_trap``
    clamped to [0, 1], as ``TRAP_BASE + TRAP_SPAN * trap``. The same rule as march_lit.comp's ``shadePoint``, so a
    mesh method that folds its hit point colours it as the marcher does (one fold per hit)."""
    return TRAP_BASE + TRAP_SPAN * np.clip(orbit_trap(np.asarray(local_points, dtype=np.float64).reshape(-1, 3), n),
                                           0.0, 1.0)


def radiance(points, normals, on_ground, effects: Effects, visibility=None, ao=None) -> np.ndarray:
    """Linear radiance (N, 3) float64 of surface points under ``effects``' lights.

    Seed 001's model, nothing more: an ambient term (scaled by ambient occlusion where it is on) plus, per
    point light, Lambert's cosine law times inverse-square falloff, times how much of the light the point sees
    (0 in a hard shadow, a fraction in a penumbra). The tetrahedron has ``ALBEDO``, the ground
    ``GROUND_ALBEDO``; reflections mix ``REFLECTIVITY`` of what the mirror ray sees into the tetrahedron's
    colour (:func:`mix_reflection`).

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


def mix_refraction(surface, through, reflectance, on_ground) -> np.ndarray:
    """The dielectric tetrahedron's colour: ``reflectance`` (Fresnel) of its surface's own shading, the rest
    what the refracted ray brings through; the ground's unchanged (it is opaque).

    The single-path model of refraction: the Fresnel-reflected share is not traced on (it takes the surface's
    Lambert shading instead of a mirror ray), so a pixel's path through the glass is one ray per interface.
    """
    weight = np.where(np.asarray(on_ground, dtype=bool), 0.0, 1.0 - np.asarray(reflectance, dtype=np.float64))
    return (1.0 - weight[..., None]) * np.asarray(surface, dtype=np.float64) + \
        weight[..., None] * np.asarray(through, dtype=np.float64)


def dielectric(directions, normals, ior: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact (unpolarised) Fresnel reflectance and the refracted direction at a dielectric interface.

    Parameters
    ----------
    directions : (N, 3) array_like
        Unit ray directions arriving at the interface.
    normals : (N, 3) array_like
        Unit outward normals of the solid: a ray with ``d . n < 0`` enters
        (from air, index 1, into ``ior``), else it leaves.
    ior : float
        The solid's index of refraction.

    Returns
    -------
    reflectance : (N,) float64, 1 under total internal reflection;
    refracted : (N, 3) float64 unit directions (the mirror direction under total internal reflection);
    entering : (N,) bool.
    The GLSL twin is ``dielectric`` in ``glsl/lighting.glsl``.
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    dn = np.einsum("ij,ij->i", d, n)
    entering = dn < 0.0
    facing = np.where(entering[:, None], n, -n)  # the normal on the side the ray comes from
    eta = np.where(entering, 1.0 / ior, ior)  # index it leaves over index it enters
    cos_i = np.abs(dn)
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)
    total = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    reflectance = np.where(total, 1.0, 0.5 * (rs * rs + rp * rp))
    refracted = eta[:, None] * d + (eta * cos_i - cos_t)[:, None] * facing
    mirrored = d + 2.0 * cos_i[:, None] * facing
    out = np.where(total[:, None], mirrored, refracted)
    return reflectance, out / np.linalg.norm(out, axis=1, keepdims=True), entering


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
        "TRAP_BASE": real(TRAP_BASE), "TRAP_SPAN": real(TRAP_SPAN), "GLOW_RGB": vec(GLOW_RGB),
        "GLOW_WIDTH": real(GLOW_WIDTH), "GLOW_HIT_PX": real(GLOW_HIT_PX), "GLOW_MAX_STEPS": GLOW_MAX_STEPS,
    }
