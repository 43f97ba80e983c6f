"""The demo server's own limits, in one place, each with its reason: what a request may name (read where it is
parsed, ``params`` and ``live``), a request's head, a slow or stalled client, a job whose parameters are each
within their caps but whose product is not (:func:`check_job`), a job that runs past its time all the same, and a
flood of clients.
"""
from __future__ import annotations

import math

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


class JobTooLarge(ValueError):
    """A job whose estimate is past :data:`MAX_JOB_S`: ``parameter`` is the one whose change fits best."""

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        super().__init__(message)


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

    The work is the technique's own count (its package's ``lit_work``: trace's rays at its measured rate of
    sample rays, raster's triangles at its figure for its cap). A technique without one has no estimate (None):
    march's lit march runs in one dispatch whose loops llvmpipe's budget caps per pixel (``check_feasible``
    refuses past it), so a frame of MAX_SIDE x MAX_SIDE is seconds.
    """
    from renderers import registry

    work = getattr(registry.module(method), "lit_work", None)
    if scene.effects is None or work is None:
        return None
    count, unit, rate = work(scene, dof_method=dof_method)

    def seconds(s):
        return work(s, dof_method=dof_method)[0] / rate

    figure = f"{count:,} {unit} at {rate / 1e6:.3g} M a second"
    estimate = count / rate
    if estimate <= MAX_JOB_S:
        return estimate
    # rays shrink with the pixels, triangles with the level
    changes = _fixes(scene, seconds, lambda s: s <= MAX_JOB_S, "pixels" if unit == "rays" else "triangles")
    fix = ", or ".join(change for _, change in changes) if changes else "fewer effects"
    cam = scene.camera
    raise JobTooLarge(changes[0][0] if changes else "effects",
                      f"{method} of {scene.effects.describe()} at n = {scene.n}, {cam.width}x{cam.height} is about "
                      f"{estimate:,.0f} s ({figure}), past the demo server's {MAX_JOB_S:.0f} s a job: use {fix}")
