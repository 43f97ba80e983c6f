"""The demo server's own limits, in one place, each with its reason: what a request may name (read where it is
parsed, ``params`` and ``live``), a request's head, a slow or stalled client, a job whose parameters are each
within their caps but whose product is not (:func:`check_job`), a job that runs past its time all the same, and a
flood of clients.
"""
from __future__ import annotations

import math

from renderers.raster.refusals import MAX_DRAWN_TRIANGLES
from renderers.trace.common import SAMPLE_RAYS_PER_S
from scenes.sierpinski import counts

# What a request may name. Server time caps (the CLI's bounds are memory bounds): measured on 2 cores with
# llvmpipe, n = 11 costs raster ~13 s and trace ~20 s of mesh and BVH building; n = 12 would be four times that,
# too long to wait for on a page.
MAX_SIDE = 1024
MAX_MESH_LEVEL = 11
# march's worst case is every ray running out of steps: max_steps x pixels DE evaluations, ~2**30 of which
# llvmpipe runs in tens of seconds here.
MAX_MARCH_WORK = 2**30
MAX_STEPS = 100_000  # of march's 10,000,000: a page answers in seconds
# Longer values are never meaningful ("1e-3" .. "1024x1024") and only cost parsing; an effects list is longer.
MAX_VALUE_CHARS = 64
MAX_EFFECTS_CHARS = 4 * MAX_VALUE_CHARS
# The mesh methods' cap, in triangles: copies of the tetrahedron count like levels do.
MAX_MESH_TRIANGLES = counts(MAX_MESH_LEVEL)["triangles"]
# A posted frame: at most this many pixels a side (the exact reference of 512x512 is sampled, as check's is
# above 250,000 pixels), its body at most the base64 of its float32 planes (values a pixel: depth, status,
# the normal's three, the two ray counters) and 64 KiB of the rest.
MAX_POST_SIDE = 512
POSTED_VALUES_PER_PIXEL = {"depth": 1, "status": 1, "normal": 3, "shadow_rays": 1, "mirror_rays": 1}
MAX_POST_BYTES = 4 * sum(POSTED_VALUES_PER_PIXEL.values()) * MAX_POST_SIDE**2 * 4 // 3 + 65536

# A request's head: its target (path and query) at most MAX_TARGET_BYTES (past it 414), at most MAX_HEADERS
# header lines and MAX_HEAD_BYTES in all (past either 431), the bounds Python's http.server sets too (a request
# line of 64 KiB, 100 headers); no page request comes near them.
MAX_TARGET_BYTES = 65536
MAX_HEADERS = 100
MAX_HEAD_BYTES = 2 * MAX_TARGET_BYTES
# A client sends its request line and headers within HEADER_TIMEOUT_S of connecting (or of its last answer), and
# its whole body within BODY_TIMEOUT_S (answered 408, then the connection is closed): on loopback or a LAN a frame
# of MAX_POST_BYTES takes well under a second.
HEADER_TIMEOUT_S = 10.0
BODY_TIMEOUT_S = 5.0
# A new connection's first bytes are waited for this long off the event loop (a whole health probe is answered
# there, ahead of the loop's queue); one that has sent nothing by then is handed to the loop all the same.
FIRST_BYTES_S = 1.0
# A connection closed with bytes unread (a refused body) is half-closed first and what else arrives dropped for
# this long, so that the client reads its answer rather than a reset.
DRAIN_S = 1.0
# An idle connection is closed this long after its last answer.
KEEP_ALIVE_S = 5.0
# A job is refused before it starts (400 naming its estimate and the smallest change that fits)
# when its estimate is past this; a page waits for it.
MAX_JOB_S = 60.0
# A job still running after this is ended: the render process is killed and started again, the
# client answered 504. Estimates are rough (a trace's sample rays counted as if every pixel hit), so
# the limit leaves twice their margin.
JOB_TIME_LIMIT_S = 2 * MAX_JOB_S
# A client waits at most this for its answer (queued jobs included); the job goes on and is cached.
RENDER_WAIT_S = 300.0
# On Ctrl-C or SIGTERM the render process is ended first (a client waiting on it is answered 503 at once); the
# requests still running after this are cancelled.
STOP_S = 3.0
# Connections the kernel holds for the accept loop: past it a client's SYN is dropped and retried
# a second later (the listen backlog; Linux caps it at net.core.somaxconn, 4096 here).
LISTEN_BACKLOG = 1024
# Requests are answered on one event loop; what takes longer than a millisecond or two without rendering (a
# posted frame of megabytes parsed, the live marcher's shaders written) runs on at most HANDLER_THREADS threads
# beside it, so the loop keeps the GIL most of the time. Under 200 clients on 2 shared cores (tests/demo/load.py),
# health's p50 measured 2 ms and its p99 0.12 to 0.14 s, answered by the acceptor.
HANDLER_THREADS = 4
# Requests being handled at once, past which one more is answered 503 at once (/api/health never is).
MAX_PENDING = 1024
# Handlers that may wait on a render at once (a page waits on four at most); one more is answered 503 with
# Retry-After.
MAX_WAITING = 8
# The live raster in the browser: each of the level's 4**n tetrahedra is one instance of a vec4 (offset xyz, scale),
# computed in the page's JavaScript and uploaded once. At most LIVE_RASTER_MAX_BYTES of them: 16 MiB is n = 10
# (1,048,576 instances, 4,194,304 triangles a frame), an allocation phones' and laptops' WebGL make without
# complaint; n = 11 would be 64 MiB and 16.8 M triangles a frame, seconds a frame in a software GL (SwiftShader),
# which leaves the page unresponsive between frames. WebGL2's own limits (an allocation refused, OUT_OF_MEMORY)
# are asked of the browser on top.
LIVE_RASTER_BYTES_PER_INSTANCE = 16
LIVE_RASTER_MAX_BYTES = 2**24
# Raster's own figure for its triangle cap: 2**28 triangles drawn in about 20 s on llvmpipe.
RASTER_TRIANGLES_PER_S = MAX_DRAWN_TRIANGLES / 20.0


class JobTooLarge(ValueError):
    """A job whose estimate is past :data:`MAX_JOB_S`: ``parameter`` is the one whose change fits best."""

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        super().__init__(message)


def _lens(effects) -> int:
    return effects.lens_samples if effects is not None and effects.dof else 1


def trace_rays(scene) -> int:
    """The rays a lit trace of ``scene`` casts at most (every pixel a hit), at trace's default sample rays.

    Each pixel's lens ray (one without depth of field) and each surface it
    meets (the first, each bounce's, each interface's) casts its AO and
    soft-shadow sample rays and one ray a light for hard shadows.
    """
    from renderers.trace.common import sample_rays

    effects, cam = scene.effects, scene.camera
    hard_shadow_rays = effects.lights if effects.shadows == "hard" else 0
    surfaces = 1 + effects.reflections + effects.refraction
    pinhole = 1 if effects.dof else 0
    # each surface a lens ray meets casts its own ray and its hard-shadow rays here, and its AO and soft-shadow
    # sample rays as trace counts them (sample_rays: every pixel, surface and lens point)
    return (cam.width * cam.height * (pinhole + _lens(effects) * surfaces * (1 + hard_shadow_rays))
            + sample_rays(scene))


def raster_triangles(scene, dof_method: str = "accumulate") -> int:
    """The triangles a lit raster of ``scene`` draws: a main and a colour pass per lens view, a shadow map a light."""
    effects = scene.effects
    views = 2 * _lens(effects) if effects.dof and dof_method == "accumulate" else 1
    shadow_maps = effects.lights if effects.shadows != "off" else 0
    return counts(scene.n)["triangles"] * effects.copies * (views + shadow_maps)


def _most(fits, high: int) -> int:
    """The largest k in 1..high with ``fits(k)``, or 0 (``fits`` holds for every k below one that it holds for)."""
    low = 0
    while low < high:
        middle = (low + high + 1) // 2
        low, high = (middle, high) if fits(middle) else (low, middle - 1)
    return low


def _fixes(scene, cost, fits, what: str) -> list[tuple[str, str]]:
    """``[(parameter, change)]`` that each alone bring ``cost(scene)`` within :data:`MAX_JOB_S`, least first."""
    from dataclasses import replace

    from scenes import Scene

    effects, cam = scene.effects, scene.camera
    changes = []
    if effects.dof and effects.lens_samples > 1:
        most = _most(lambda k: fits(cost(Scene(scene.n, cam, replace(effects, lens_samples=k)))),
                     effects.lens_samples - 1)
        if most:
            changes.append(("effects", f"dof:{effects.aperture:g}@{effects.focus:g}x{most} ({most} lens samples)"))
    if what == "pixels":
        scale = math.sqrt(MAX_JOB_S / max(cost(scene), 1e-9))
        width, height = max(1, int(cam.width * scale)), max(1, int(cam.height * scale))
        changes.append(("size", f"size={width}x{height}"))
    elif scene.n > 0:
        most = _most(lambda k: fits(cost(Scene(k - 1, cam, effects))), scene.n)
        if most:
            changes.append(("n", f"n={most - 1}"))
    return changes


def check_job(method: str, scene, dof_method: str = "accumulate") -> float | None:
    """The estimated seconds of ``method`` drawing the lit ``scene``; JobTooLarge past :data:`MAX_JOB_S`.

    trace counts its rays (:func:`trace_rays`) at trace's measured rate of
    sample rays, raster its triangles (:func:`raster_triangles`) at raster's
    figure for its cap. march has no estimate (None): its lit march runs in
    one dispatch whose loops llvmpipe's budget caps per pixel (``check_feasible``
    refuses past it), so a frame of MAX_SIDE x MAX_SIDE is seconds.
    """
    if scene.effects is None or method not in ("trace", "raster"):
        return None
    if method == "trace":
        def seconds(s):
            return trace_rays(s) / SAMPLE_RAYS_PER_S
        figure = f"{trace_rays(scene):,} rays at {SAMPLE_RAYS_PER_S / 1e6:g} M a second"
    else:
        def seconds(s):
            return raster_triangles(s, dof_method) / RASTER_TRIANGLES_PER_S
        figure = f"{raster_triangles(scene, dof_method):,} triangles at {RASTER_TRIANGLES_PER_S / 1e6:.0f} M a second"
    estimate = seconds(scene)
    if estimate <= MAX_JOB_S:
        return estimate
    changes = _fixes(scene, seconds, lambda s: s <= MAX_JOB_S, "pixels" if method == "trace" else "triangles")
    fix = ", or ".join(change for _, change in changes) if changes else "fewer effects"
    cam = scene.camera
    raise JobTooLarge(changes[0][0] if changes else "effects",
                      f"{method} of {scene.effects.describe()} at n = {scene.n}, {cam.width}x{cam.height} is about "
                      f"{estimate:,.0f} s ({figure}), past the demo server's {MAX_JOB_S:.0f} s a job: use {fix}")
