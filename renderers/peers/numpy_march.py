"""peer-numpy-march: a plain vectorised float64 numpy sphere tracer of ``scenes.de.distance`` (shape "planes")
with the start, stop and hit rules of ``renderers.march``; :func:`sphere_trace` is also the float64 tracer the
convergence claim records every DE value with.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from scenes import Scene
from scenes import de as _de
from scenes.sierpinski import CIRCUMRADIUS

from ..frame import HIT, MISS, UNRESOLVED, Frame, Timer, cost
from ..march.common import SETTINGS as MARCH_SETTINGS
from ..march.common import SPHERE_MARGIN
from ..settings import find, validate
from . import camera_rays, require_scene, to_frame

# march's eps and max_steps, meaning the same here; numpy has no loop budget, so no step cap.
SETTINGS = (find(MARCH_SETTINGS, "eps"), replace(find(MARCH_SETTINGS, "max_steps"), high=None))


def check_settings(**settings) -> dict:
    """The settings of :func:`render`, validated against :data:`SETTINGS`."""
    return validate(SETTINGS, settings, "peer-numpy-march")


def sphere_trace(eye, directions, n: int, threshold: float, max_steps: int, shape: str = "planes",
                 record: bool = False) -> dict:
    """Float64 numpy sphere tracing of ``scenes.de.distance`` with ``renderers.march``'s rules.

    Each ray starts where it enters the circumsphere (radius sqrt(3) x
    ``SPHERE_MARGIN``); it is a hit when DE < ``threshold * t``, a miss when
    the next step passes the sphere's exit, UNRESOLVED when ``max_steps`` run
    out or a step vanishes in ``t``'s rounding. Each iteration evaluates the
    DE on the still-active rays only.

    Returns ``t`` (+inf where not hit), ``status``, ``steps`` (DE evaluations
    per ray) and, with ``record``, ``d``: every DE value, (rays, max_steps),
    nan after a ray's last step.
    """
    count = len(directions)
    radius = CIRCUMRADIUS * SPHERE_MARGIN
    b = directions @ eye
    h = b * b - (eye @ eye - radius * radius)
    inside = h >= 0
    h = np.sqrt(np.where(inside, h, 0.0))
    t = np.maximum(0.0, -b - h)
    t_end = -b + h
    active = np.nonzero(inside & (t_end >= 0))[0]
    status = np.full(count, MISS, dtype=np.uint8)
    status[active] = UNRESOLVED  # until decided
    steps = np.zeros(count, dtype=np.int32)
    d_record = np.full((count, max_steps), np.nan) if record else None
    for k in range(max_steps):
        if not len(active):
            break
        ta = t[active]
        d = _de.distance(eye + ta[:, None] * directions[active], n, shape)
        if record:
            d_record[active, k] = d
        steps[active] += 1
        hit = d < threshold * ta
        t_next = ta + d
        miss = ~hit & (t_next > t_end[active])
        lost = ~hit & ~miss & (t_next <= ta)  # the step vanished in t's rounding: unresolved
        status[active[hit]] = HIT
        status[active[miss]] = MISS
        go = ~(hit | miss | lost)
        t[active[go]] = t_next[go]
        active = active[go]
    out = {"t": np.where(status == HIT, t, np.inf), "status": status, "steps": steps}
    if record:
        out["d"] = d_record
    return out


def render(scene: Scene, **settings) -> Frame:
    """Sphere trace ``scene`` in float64 numpy and return its Frame ("peer-numpy-march").

    :func:`sphere_trace` on the camera rays with threshold
    ``eps * pixel_angle`` (shape "planes", step factor 1, as the GLSL marcher's
    defaults). Normals from ``scenes.de.normal`` at the hit points; ``steps``
    counts DE evaluations per pixel, as the GLSL marcher does.
    """
    require_scene(scene)
    s = check_settings(**settings)
    eps, max_steps = s["eps"], s["max_steps"]
    cam = scene.camera
    span = Timer()
    with span("rays_s"):
        eye, directions = camera_rays(scene)
    count = len(directions)
    with span("march_s"):
        traced = sphere_trace(eye, directions, scene.n, float(eps) * cam.pixel_angle, int(max_steps))
        t, status, steps = traced["t"], traced["status"], traced["steps"]
    with span("convert_s"):  # normals at the hit points, as ours (one more DE-sized pass)
        hits = np.nonzero(status == HIT)[0]
        normal = np.zeros((count, 3))
        normal[hits] = _de.normal(eye + t[hits, None] * directions[hits], scene.n)
        depth = t  # +inf wherever the ray did not hit
    stats = cost({}, span.parts, rays=count,
                 de_evals=int(steps.sum()) + len(hits), scene_bytes=4,
                 unresolved=int((status == UNRESOLVED).sum()), max_steps_used=int(steps.max()),
                 threads=1, precision="float64",  # numpy runs one thread, in double
                 settings={"eps": float(eps), "max_steps": int(max_steps), "shape": "planes",
                           "precision": "float64"})
    return to_frame("peer-numpy-march", scene, depth, normal, status, steps=steps, stats=stats)

