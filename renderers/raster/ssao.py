"""The lit scene's screen-space ambient occlusion: one full-screen pass over the main pass's distance and codes.
An approximation of the ray-traced AO (trace's ``ao``): it sees only what the screen shows, so an occluder off
screen or hidden behind a nearer surface does not occlude, and what lies behind a surface counts as solid.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene
from scenes.effects import AO_RADIUS

from .. import gl
from ..samplers import cosine_directions, radical_inverse
from .common import MAX_SSAO_SAMPLES

# The shortest SSAO sample, as a fraction of AO_RADIUS: a point at the surface
# itself says nothing about occlusion.
_SSAO_MIN_REACH = 0.1


def program_description(normal_codes: int) -> gl.ProgramDescription:
    """The SSAO pass: ``ssao.frag`` over a full-screen triangle, for a code -> normal table of ``normal_codes`` rows."""
    return gl.ProgramDescription(vertex_shader="fullscreen.vert", fragment_shader="ssao.frag",
                                 defines={"MAX_SSAO_SAMPLES": MAX_SSAO_SAMPLES, "NORMAL_CODES": normal_codes})


def ao_kernel(samples: int) -> np.ndarray:
    """(samples, 3) float32 SSAO sample offsets in the unit hemisphere, z along the normal.

    Directions are cosine-weighted (as trace's AO rays are) from a Hammersley
    set; each reaches a fraction of the radius from a base-3 radical inverse,
    from ``_SSAO_MIN_REACH`` to 1, so every distance along the rays is sampled.
    Deterministic: the same kernel every frame.
    """
    i = np.arange(samples)
    u1 = (i + 0.5) / samples
    u2 = radical_inverse(i, 2)
    reach = _SSAO_MIN_REACH + (1.0 - _SSAO_MIN_REACH) * radical_inverse(i + 1, 3)
    return (cosine_directions(u1, u2) * reach[:, None]).astype(np.float32)


def set_kernel(program, samples: int, normal_of_code: np.ndarray) -> None:
    """What no camera changes: the code -> normal table, ``samples`` kernel offsets and the radius
    (texture units: distance 0, codes 1)."""
    program["u_distance"].value = 0
    program["u_code"].value = 1
    program["u_normals"].write(normal_of_code.astype("f4").tobytes())
    program["u_radius"].value = AO_RADIUS
    program["u_samples"].value = samples
    kernel = np.zeros((MAX_SSAO_SAMPLES, 3), dtype=np.float32)
    kernel[:samples] = ao_kernel(samples)
    program["u_kernel"].write(kernel.tobytes())


def set_camera(program, scene: Scene) -> None:
    """The camera's uniforms: its frame, field of view and pixel angle."""
    cam = scene.camera
    f, r, u = cam.basis()
    for name, value in (("u_eye", cam.eye), ("u_forward", f), ("u_right", r), ("u_up", u)):
        program[name].value = tuple(float(v) for v in value)
    program["u_tan"].value = (cam.tan_half_fov * cam.width / cam.height, cam.tan_half_fov)
    program["u_pixel_angle"].value = cam.pixel_angle


def use_state(ctx, fbo, distance, code) -> None:
    """Into ``fbo``, no depth test nor culling, reading the main pass's ``distance`` and ``code`` textures."""
    fbo.use()
    ctx.disable(ctx.DEPTH_TEST)
    ctx.disable(ctx.CULL_FACE)
    distance.use(location=0)
    code.use(location=1)


def draw(scene: Scene, vao, fbo, distance, code) -> None:
    """The SSAO pass over the whole image; waits for it."""
    ctx = gl.context()
    use_state(ctx, fbo, distance, code)
    ctx.viewport = (0, 0, scene.camera.width, scene.camera.height)
    vao.render(vertices=3)
    ctx.finish()
