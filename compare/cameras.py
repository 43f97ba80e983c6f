"""Random cameras for the cross-check: one distribution, drawn from uniform numbers (:func:`scene_from_draws`). A
scene (camera and level) is made from ``DRAWS`` numbers in [0, 1), so the command line (``python -m compare
check --cameras K --seed S``, numpy's generator) and the property tests (Hypothesis, which shrinks the
numbers) draw the same distribution from one definition.
"""
from __future__ import annotations

import math

from scenes import Camera, Scene

EYE_RADIUS = (2.2, 8.0)
TARGET_JITTER = 0.2
FOV = (15.0, 80.0)
SIDE = (32, 256)
LEVELS = (0, 12)
DRAWS = 10  # numbers in [0, 1) per scene: see scene_from_draws


def _between(u: float, low: float, high: float) -> float:
    return low + (high - low) * u


def _whole(u: float, low: int, high: int) -> int:
    """A whole number from low to high inclusive, uniform for u uniform in [0, 1)."""
    return min(high, low + int(u * (high - low + 1)))


def scene_from_draws(draws, levels=LEVELS, side=SIDE, size=None) -> Scene | None:
    """The Scene that ``DRAWS`` numbers in [0, 1] pick, or None when its view direction is degenerate.

    ``levels`` and ``side`` narrow the level and the image sides (inclusive
    ranges), e.g. for a quick set of small images; ``size`` (width, height)
    fixes the image instead.

    * the eye on a sphere about the origin, radius ``EYE_RADIUS``, in a uniformly
      random direction (the object's circumsphere has radius sqrt(3), so the eye is
      always outside it);
    * the target jittered from the origin by up to ``TARGET_JITTER`` per axis;
    * a vertical field of view in ``FOV`` degrees;
    * width and height each in ``SIDE`` pixels, drawn apart (aspect ratios from 1:8
      to 8:1);
    * the level n in ``LEVELS``.

    A draw whose view direction lies along the up axis is degenerate (``scenes.Camera`` refuses it): None, and
    the caller draws again. Nothing is ever judged off screen: the target lies within 0.35 of the centre and
    the eye at least 2.2 away, so the object always crosses the image centre's neighbourhood.
    """
    if len(draws) != DRAWS or not all(0.0 <= float(u) <= 1.0 for u in draws):
        raise ValueError(f"pass {DRAWS} numbers in [0, 1], got {draws!r}")
    z_u, phi_u, radius_u, tx, ty, tz, fov_u, width_u, height_u, level_u = (float(u) for u in draws)
    z = 2.0 * z_u - 1.0  # uniform z and azimuth: uniform on the sphere
    ring = math.sqrt(max(0.0, 1.0 - z * z))
    phi = 2.0 * math.pi * phi_u
    radius = _between(radius_u, *EYE_RADIUS)
    eye = (radius * ring * math.cos(phi), radius * z, radius * ring * math.sin(phi))
    target = tuple(_between(u, -TARGET_JITTER, TARGET_JITTER) for u in (tx, ty, tz))
    width, height = size if size is not None else (_whole(width_u, *side), _whole(height_u, *side))
    try:
        camera = Camera(eye=eye, target=target, fov=_between(fov_u, *FOV), width=width, height=height)
    except ValueError:
        return None  # the view lies along the up axis: no camera basis
    return Scene(_whole(level_u, *levels), camera)


def describe(levels=LEVELS, side=SIDE) -> str:
    """The distribution in words (what ``check --cameras`` prints and records)."""
    return (f"eye at radius {EYE_RADIUS[0]:g}-{EYE_RADIUS[1]:g} in a uniform direction, target within "
            f"+-{TARGET_JITTER:g} of the origin per axis, fov {FOV[0]:g}-{FOV[1]:g} deg, width and height "
            f"{side[0]}-{side[1]} px apart, n {levels[0]}..{levels[1]}")
