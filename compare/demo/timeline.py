"""The fold animation's script (:func:`timeline`): which construction step each frame shows, and its caption. Level
k+1 of the Sierpinski tetrahedron is level k seen through one more "fold by the planes x+y=0, x+z=0, y+z=0, then
scale by 2 about (1,1,1)", applied to the point *before* the k folds already made, so each level is built by four
steps, each joining ahead of the ones before. The GLSL side is ``compare/demo/glsl/construction.glsl``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

# The three planes in the order they join: name, unit normal.
PLANES = (
    ("y+z", (0.0, 1.0 / math.sqrt(2.0), 1.0 / math.sqrt(2.0))),
    ("x+z", (1.0 / math.sqrt(2.0), 0.0, 1.0 / math.sqrt(2.0))),
    ("x+y", (1.0 / math.sqrt(2.0), 1.0 / math.sqrt(2.0), 0.0)),
)
STEPS_PER_LEVEL = 1 + len(PLANES)  # the scale, then the planes
# Where a plane starts, as its signed distance from the origin along its
# normal: just beyond the level-0 tetrahedron (which spans +-sqrt(2) along
# each normal), so the mirror copy starts near the edge of the picture.
PLANE_START = -1.6
HOLD_FIRST_MS = 1200
HOLD_LAST_MS = 2000


@dataclass(frozen=True)
class AnimationFrame:
    """One frame of the animation.

    Attributes
    ----------
    levels : int
        Fold-and-scale steps complete before this frame.
    step : int
        How far the joining step has come: 0 none (exactly level ``levels``),
        1 the scale, 2..4 the y+z, x+z, x+y planes (each implies the earlier ones).
    scale : float
        The scale about (1,1,1), in [1, 2] (1 before step 1, 2 after it).
    offsets : (float, float, float)
        Each plane's offset along its unit normal (0 once joined; unused before).
    caption : (str, str)
        Two caption lines.
    duration_ms : int
        How long it shows.
    """

    levels: int
    step: int
    scale: float
    offsets: tuple
    caption: tuple
    duration_ms: int

    @property
    def plane(self):
        """``(name, unit normal, offset)`` of the plane sliding in now, or None."""
        if self.step < 2:
            return None
        name, normal = PLANES[self.step - 2]
        return name, normal, self.offsets[self.step - 2]


def ease(t: float) -> float:
    """Smoothstep: the motion starts and stops gently."""
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def frame_count(n: int, frames_per_step: int) -> int:
    """Frames of :func:`timeline`: the first and last holds plus every step's frames."""
    return 2 + n * STEPS_PER_LEVEL * frames_per_step


def _step_frame(level: int, n: int, step: int, blend: float, duration_ms: int) -> AnimationFrame:
    """Level ``level``'s step ``step`` (1..4) at ``blend`` in (0, 1]."""
    eased = ease(blend)
    scale = 1.0 + eased if step == 1 else 2.0
    offsets = tuple(PLANE_START * (1.0 - eased) if step == k + 2 else 0.0 for k in range(len(PLANES)))
    head = f"to level {level + 1}/{n}"
    if step == 1:
        caption = (f"{head}: scale about (1,1,1)", f"x{scale:.2f}: the shape shrinks to a corner")
    else:
        name, _ = PLANES[step - 2]
        # Offset along the unit normal -> the right-hand side of the plane's equation.
        value = round(offsets[step - 2] * math.sqrt(2.0), 2) + 0.0  # + 0.0: no "-0.00"
        caption = (f"{head}: fold {step - 1}/3, mirror {name}", f"plane {name} = {value:+.2f}, sliding in to 0")
    return AnimationFrame(level, step, scale, offsets, caption, duration_ms)


def timeline(n: int, frames_per_step: int = 6, fps: float = 12.0) -> list[AnimationFrame]:
    """Every frame of the construction from level 0 up to level ``n``.

    Parameters
    ----------
    n : int
        Last level shown, >= 1.
    frames_per_step : int
        Frames for each of the four steps of a level.
    fps : float
        Frame rate of the moving frames; the first and last frames are held
        longer (:data:`HOLD_FIRST_MS`, :data:`HOLD_LAST_MS`).

    Notes
    -----
    A level's four steps:

    1. the scale: p -> s p - (s-1)(1,1,1) with s going 1 -> 2, which shrinks the whole shape by half towards the
       corner (1,1,1);
    2. to 4. the mirror planes y+z, x+z and x+y (the DE loop's order, reversed, because each joins ahead of the
       last), each sliding in from offset :data:`PLANE_START` to 0: whatever lies behind the plane is replaced by
       the mirror image of what lies in front, so a copy of the shape slides in.

    After the four steps the shape is exactly level k+1 (``scenes.de`` with n = k+1).
    """
    if n < 1 or frames_per_step < 1 or not fps > 0:
        raise ValueError(f"need n >= 1, frames_per_step >= 1 and fps > 0, got {n}, {frames_per_step}, {fps}")
    step_ms = round(1000.0 / fps)
    frames = [AnimationFrame(0, 0, 1.0, (0.0, 0.0, 0.0),
                             ("level 0: the tetrahedron", "then: scale, fold, fold, fold"), HOLD_FIRST_MS)]
    for level in range(n):
        for step in range(1, STEPS_PER_LEVEL + 1):
            for i in range(frames_per_step):
                frames.append(_step_frame(level, n, step, (i + 1) / frames_per_step, step_ms))
    frames.append(AnimationFrame(n, 0, 1.0, (0.0, 0.0, 0.0),
                                 (f"level {n}: {4 ** n:,} tetrahedra", f"{n} x (scale and three folds)"),
                                 HOLD_LAST_MS))
    return frames
