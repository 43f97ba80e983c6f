"""Geometry of the lit scene's passes, pure numpy on the scene (no GL): the main pass's near and far bracket
every copy the camera can see and the visible part of the ground (:func:`lit_clip_planes`); each light's
shadow-map frustum looks at every copy and at the ground their shadow can fall on (:func:`light_frustum`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes import Scene
from scenes.camera import Camera
from scenes.effects import GROUND_Y, ground_triangles, tile_offsets
from scenes.sierpinski import CIRCUMRADIUS, VERTICES

from .common import NEAR_FLOOR, clip_planes, view_projection

# Clip distances are widened by this (relative) so float32 rounding keeps
# every surface they bracket inside the clip volume.
_CLIP_MARGIN = 1.01
# The light frustum's half-angle is widened by this, and capped: a grid of
# copies wider than the cap seen from a low light would spread a few texels
# over each tetrahedron. Past the cap, copies and ground outside the frustum
# are left lit (no shadow), an approximation the stats report
# (``shadow_frustum_capped``).
_LIGHT_FOV_MARGIN = 1.02
MAX_LIGHT_FOV = 150.0


def _view_coordinates(camera: Camera, points) -> np.ndarray:
    """(N, 3) points as (right, up, forward) coordinates about the camera's eye."""
    f, r, u = camera.basis()
    v = np.asarray(points, dtype=np.float64) - np.asarray(camera.eye)
    return np.stack([v @ r, v @ u, v @ f], axis=-1)


def _frustum_planes(camera: Camera) -> np.ndarray:
    """(5, 3) rows a with a . (x, y, z) >= 0 inside the view frustum (four sides, then z >= 0), view coordinates."""
    tx = camera.tan_half_fov * camera.width / camera.height
    ty = camera.tan_half_fov
    return np.array([[-1.0, 0.0, tx], [1.0, 0.0, tx], [0.0, -1.0, ty], [0.0, 1.0, ty], [0.0, 0.0, 1.0]])


def clip_polygon(polygon: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the convex polygon (N, 3) cut to ``a . p >= 0`` for each row a of ``planes``."""
    points = np.asarray(polygon, dtype=np.float64)
    for a in planes:
        if not len(points):
            break
        side = points @ a
        kept = []
        for i in range(len(points)):
            j = (i + 1) % len(points)
            if side[i] >= 0.0:
                kept.append(points[i])
            if (side[i] >= 0.0) != (side[j] >= 0.0):
                kept.append(points[i] + (points[j] - points[i]) * (side[i] / (side[i] - side[j])))
        points = np.array(kept).reshape(-1, 3)
    return points


def _visible_copies(camera: Camera, offsets: np.ndarray) -> np.ndarray:
    """(copies,) bool: whose circumsphere reaches into the view frustum (the others cannot be drawn)."""
    planes = _frustum_planes(camera)
    centres = _view_coordinates(camera, offsets)
    signed = centres @ (planes / np.linalg.norm(planes, axis=1, keepdims=True)).T
    return np.all(signed >= -CIRCUMRADIUS, axis=1)


def lit_clip_planes(scene: Scene) -> tuple[float, float]:
    """Near and far that bracket every copy the frustum can hold and the ground square's visible part.

    Each copy lies in its circumsphere; the ground square is cut to the view
    frustum first (it may reach behind the eye). Near keeps raster's floor
    (a fraction of far) when a copy or the ground comes up to the eye.
    """
    cam = scene.camera
    copies = scene.effects.copies
    offsets = tile_offsets(copies)
    depths = []
    seen = _visible_copies(cam, offsets)
    if np.any(seen):
        centre = _view_coordinates(cam, offsets[seen])[:, 2]
        depths += [centre.min() - CIRCUMRADIUS, centre.max() + CIRCUMRADIUS]
    ground = clip_polygon(_view_coordinates(cam, ground_triangles(copies)[0]), _frustum_planes(cam))
    if len(ground):
        depths += [ground[:, 2].min(), ground[:, 2].max()]
    if not depths:  # nothing in view: any valid pair draws the empty frame
        return clip_planes(scene)
    far = max(depths) * _CLIP_MARGIN
    near = max(min(depths) / _CLIP_MARGIN, far * NEAR_FLOOR)
    return float(near), float(far)


def copy_corners(offsets: np.ndarray) -> np.ndarray:
    """(4 * copies, 3) level-0 corners of every copy: each copy's convex hull, so its every occluder."""
    return (offsets[:, None, :] + VERTICES[None, :, :]).reshape(-1, 3)


def _shadow_receivers(light: np.ndarray, corners: np.ndarray, half: float) -> np.ndarray:
    """Corners of a rectangle on the ground holding the copies' shadow from ``light`` (none if it misses the ground).

    The shadow of the copies' corners' convex hull is the hull of their
    projections from the light onto the ground plane; its bounding box cut to
    the ground square holds every ground point that can be in shadow.
    """
    if np.any(corners[:, 1] >= light[1]) or light[1] <= GROUND_Y:
        # A light not above every corner throws shadows without bound: cover the whole square.
        lo, hi = np.array([-half, -half]), np.array([half, half])
    else:
        scale = (light[1] - GROUND_Y) / (light[1] - corners[:, 1])
        shadow = light[[0, 2]] + (corners[:, [0, 2]] - light[[0, 2]]) * scale[:, None]
        lo, hi = np.maximum(shadow.min(axis=0), -half), np.minimum(shadow.max(axis=0), half)
        if np.any(lo > hi):
            return np.zeros((0, 3))
    return np.array([[x, GROUND_Y, z] for x in (lo[0], hi[0]) for z in (lo[1], hi[1])])


@dataclass(frozen=True)
class LightFrustum:
    """A light's shadow-map frustum: a square ``camera`` at the light, its ``near`` and ``far``,
    ``view_projection`` (float64, row-major), ``texel_angle`` (a texel's width per unit of distance)
    and whether its angle was ``capped`` at ``MAX_LIGHT_FOV``."""

    camera: Camera
    near: float
    far: float
    view_projection: np.ndarray
    texel_angle: float
    capped: bool


def light_frustum(scene: Scene, k: int, texels: int) -> LightFrustum:
    """The perspective frustum of light ``k``'s shadow map, ``texels`` a side.

    It looks from the light at every copy (their level-0 corners) and at the
    part of the ground their shadow can fall on: everything outside it is lit.
    Its half-angle is the largest angle from its axis to those points,
    widened by ``_LIGHT_FOV_MARGIN`` and capped at ``MAX_LIGHT_FOV``. Near and
    far bracket the occluders only: the map stores distances, so receivers
    need not lie between them.
    """
    light = scene.effects.light_positions()[k]
    offsets = tile_offsets(scene.effects.copies)
    corners = copy_corners(offsets)
    half = float(np.max(np.abs(ground_triangles(scene.effects.copies)[0][:, 0])))
    points = np.concatenate([corners, _shadow_receivers(light, corners, half)])
    rays = points - light
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    axis = rays.mean(axis=0)
    axis /= np.linalg.norm(axis)
    needed = 2.0 * np.degrees(np.arccos(np.clip(rays @ axis, -1.0, 1.0)).max()) * _LIGHT_FOV_MARGIN
    fov = min(needed, MAX_LIGHT_FOV)
    camera = Camera(eye=tuple(light), target=tuple(light + axis), fov=fov, width=texels, height=texels)
    depth = (corners - light) @ axis
    far = float(depth.max() * _CLIP_MARGIN)
    near = float(max(depth.min() / _CLIP_MARGIN, far * NEAR_FLOOR))
    return LightFrustum(camera=camera, near=near, far=far,
                        view_projection=view_projection(Scene(scene.n, camera), near, far, reversed_z=False),
                        texel_angle=2.0 * camera.tan_half_fov / texels, capped=bool(needed > MAX_LIGHT_FOV))
