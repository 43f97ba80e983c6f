"""Rasterization: the level-n mesh drawn with moderngl on a headless EGL context.

Visibility comes from a depth buffer, then the depth value of each pixel is
turned back into the distance ``t`` along its ray. Near and far hug the
circumsphere of the object (radius sqrt(3) about the origin) so the buffer's
resolution is spent where the object is; the resulting error is reported in
``stats["depth_quantum"]``.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from scenes import Scene, shade
from scenes.sierpinski import CIRCUMRADIUS, counts, mesh_bytes

from . import gl
from .frame import HIT, MISS, Frame, Timer, cost
from .meshes import gpu_mesh

# Keeps the circumsphere strictly inside the clip volume despite float32 rounding.
_SPHERE_MARGIN = 1.01
# Closest near plane, as a fraction of far, when the eye is inside the sphere.
_NEAR_FLOOR = 1e-4
# Clip distances past this leave float32 (the view-projection is uploaded as f4).
MAX_CLIP = 1e30
# Supersampling draws k*k samples a pixel: 8 is already 64x the pixels.
MAX_SUPERSAMPLE = 8


def clip_planes(scene: Scene) -> tuple[float, float]:
    """Near and far distances that bracket the object's circumsphere."""
    distance = float(np.linalg.norm(scene.camera.eye))
    radius = CIRCUMRADIUS * _SPHERE_MARGIN
    far = distance + radius
    near = max(distance - radius, far * _NEAR_FLOOR)
    return near, far


def view_projection(scene: Scene, near: float, far: float, reversed_z: bool) -> np.ndarray:
    """OpenGL view-projection matrix (float64, row-major) of the scene's camera.

    With ``reversed_z`` window depth is 1 at ``near`` and 0 at ``far``
    (clip control zero-to-one); otherwise GL's usual 0 at near, 1 at far.
    """
    cam = scene.camera
    f, r, u = cam.basis()
    eye = np.asarray(cam.eye)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = r, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    t = cam.tan_half_fov
    aspect = cam.width / cam.height
    projection = np.zeros((4, 4))
    projection[0, 0] = 1.0 / (t * aspect)
    projection[1, 1] = 1.0 / t
    if reversed_z:
        projection[2, 2] = near / (far - near)
        projection[2, 3] = far * near / (far - near)
    else:
        projection[2, 2] = -(far + near) / (far - near)
        projection[2, 3] = -2.0 * far * near / (far - near)
    projection[3, 2] = -1.0
    return projection @ view


def window_to_view_depth(window_depth, near: float, far: float, reversed_z: bool) -> np.ndarray:
    """Invert the perspective depth mapping (float64)."""
    z = np.asarray(window_depth, dtype=np.float64)
    if reversed_z:
        return near * far / (z * (far - near) + near)
    return near * far / (far - z * (far - near))


def check_settings(near: float | None = None, far: float | None = None, depth_format: str = "float32",
                   supersample: int = 1) -> dict:
    """The settings of :func:`render`, validated, with a message that says what to pass."""
    for name, value in (("near", near), ("far", far)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float, np.number))
                                  or not 0.0 < value < MAX_CLIP or not np.isfinite(value)):
            raise ValueError(f"{name} must be a positive distance below {MAX_CLIP:g}, got {value!r}")
    if near is not None and far is not None and not near < far:
        raise ValueError(f"need near < far, got near={near}, far={far}")
    if depth_format not in gl.DEPTH_FORMATS:
        raise ValueError(f"depth_format must be one of {gl.DEPTH_FORMATS}, got {depth_format!r}")
    if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)) \
            or not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise ValueError(f"supersample must be a whole number from 1 to {MAX_SUPERSAMPLE} (1, 2, 4), got {supersample!r}")
    return {"near": None if near is None else float(near), "far": None if far is None else float(far),
            "depth_format": depth_format, "supersample": int(supersample)}


def check_scene(scene: Scene, near: float | None = None, far: float | None = None, **_) -> None:
    """Refuse clip distances that leave no room for this scene: near must stay below far."""
    default_near, default_far = clip_planes(scene)
    near = default_near if near is None else near
    far = default_far if far is None else far
    if not near < far:
        raise ValueError(f"near ({near:g}) must be below far ({far:g}) for this camera: "
                         f"leave --near out or pass one below {far:g}")


def render(
    scene: Scene, near: float | None = None, far: float | None = None, depth_format: str = "float32",
    supersample: int = 1,
) -> Frame:
    """Rasterize ``scene`` and return its Frame.

    Parameters
    ----------
    scene : Scene
    near, far : float, optional
        Clip distances; by default they bracket the object's circumsphere.
    depth_format : {"float32", "unorm24"}
        Depth buffer storage (see :func:`renderers.gl.depth_texture`). float32
        is drawn with reversed-Z, where it is finest; unorm24 the classic way.
    supersample : int
        Draw k x k samples per pixel on a regular grid and resolve them: colour
        is their mean, ``coverage`` their hit fraction, status HIT where at
        least half hit, depth and normal those of the hit sample nearest the
        pixel centre.
    """
    check_settings(near=near, far=far, depth_format=depth_format, supersample=supersample)
    if supersample > 1:
        return _supersampled(scene, int(supersample), near=near, far=far, depth_format=depth_format)
    default_near, default_far = clip_planes(scene)
    near = default_near if near is None else float(near)
    far = default_far if far is None else float(far)
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
    reversed_z = depth_format == "float32"
    setup = Timer()
    pipeline = _pipeline(scene, near, far, depth_format, setup)

    span = Timer()
    with span("draw_s"):
        _draw(scene, pipeline, reversed_z)
    with span("readback_s"):
        normal, window_depth = _read(scene, pipeline)
    with span("convert_s"):
        status = np.where(window_depth > 0.0 if reversed_z else window_depth < 1.0, HIT, MISS).astype(np.uint8)
        # View-axis depth over the cosine to the axis is the distance along the ray.
        t = window_to_view_depth(window_depth, near, far, reversed_z) / scene.camera.axis_cosines()
        depth = np.where(status == HIT, t, np.inf).astype(np.float32)
        normal = np.where(status[..., None] == HIT, normal[..., :3], 0.0).astype(np.float32)
    for obj in pipeline.values():
        obj.release()

    return Frame(
        method="raster",
        color=shade(normal, status),
        depth=depth,
        normal=normal,
        status=status,
        stats=cost(
            setup.parts,
            span.parts,
            triangles=counts(scene.n)["triangles"],
            scene_bytes=mesh_bytes(scene.n),
            near=near,
            far=far,
            depth_format=depth_format,
            depth_quantum=depth_quantum(near, far, reversed_z),
        ),
    )


def _pipeline(scene: Scene, near: float, far: float, depth_format: str, setup: Timer) -> dict:
    """Mesh, program, buffers and framebuffer, with llvmpipe's JIT forced; each part timed into ``setup``."""
    ctx = gl.context()
    cam = scene.camera
    vertices, faces, mesh_build_s = gpu_mesh(scene.n)
    setup.parts["mesh_build_s"] = mesh_build_s
    with setup("compile_s"):
        program = ctx.program(vertex_shader=gl.glsl("raster.vert"), geometry_shader=gl.glsl("raster.geom"),
                              fragment_shader=gl.glsl("raster.frag"))
    reversed_z = depth_format == "float32"
    with setup("upload_s"):
        vbo = ctx.buffer(vertices)
        ibo = ctx.buffer(faces)
        vao = ctx.vertex_array(program, [(vbo, "3f", "in_position")], index_buffer=ibo, index_element_size=4)
        normal_tex = ctx.texture(cam.size, 4, dtype="f4")
        depth_tex = gl.depth_texture(cam.size, depth_format)
        fbo = ctx.framebuffer(color_attachments=[normal_tex], depth_attachment=depth_tex)
        program["u_view_projection"].write(view_projection(scene, near, far, reversed_z).T.astype("f4").tobytes())
        ctx.finish()
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = ">" if reversed_z else "<"
    ctx.disable(ctx.CULL_FACE)  # a camera inside the solid sees faces from behind
    gl.clip_control(zero_to_one=reversed_z)
    setup.parts["jit_s"] = gl.first_draw(vao)
    gl.clip_control(zero_to_one=False)
    return {"fbo": fbo, "depth_tex": depth_tex, "normal_tex": normal_tex, "vao": vao, "ibo": ibo, "vbo": vbo,
            "program": program}


def _draw(scene: Scene, pipeline: dict, reversed_z: bool) -> None:
    ctx = gl.context()
    cam = scene.camera
    gl.clip_control(zero_to_one=reversed_z)
    ctx.viewport = (0, 0, cam.width, cam.height)
    pipeline["fbo"].clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if reversed_z else 1.0)
    pipeline["vao"].render()
    ctx.finish()
    gl.clip_control(zero_to_one=False)


def _read(scene: Scene, pipeline: dict):
    """Normal (H, W, 4) and window depth (H, W), rows from the top."""
    cam = scene.camera
    normal = np.frombuffer(pipeline["normal_tex"].read(), dtype=np.float32).reshape(cam.height, cam.width, 4)[::-1]
    depth = np.frombuffer(pipeline["depth_tex"].read(), dtype=np.float32).reshape(cam.height, cam.width)[::-1]
    return normal, depth


def _supersampled(scene: Scene, k: int, **settings) -> Frame:
    cam = scene.camera
    fine = render(Scene(scene.n, replace(cam, width=cam.width * k, height=cam.height * k)), **settings)
    h, w = cam.height, cam.width
    start = time.perf_counter()

    def blocks(a):
        return a.reshape(h, k, w, k, *a.shape[2:]).swapaxes(1, 2).reshape(h, w, k * k, *a.shape[2:])

    hit = blocks(fine.status == HIT)
    coverage = hit.mean(axis=2)
    # Sub-samples ordered by distance from the pixel centre; take the nearest hit.
    offsets = (np.arange(k) + 0.5) / k - 0.5
    rank = np.argsort((offsets[:, None] ** 2 + offsets[None, :] ** 2).ravel(), kind="stable")
    first = np.argmax(hit[:, :, rank], axis=2)
    pick = rank[first][..., None]
    status = np.where(coverage >= 0.5, HIT, MISS).astype(np.uint8)
    depth = np.take_along_axis(blocks(fine.depth), pick, axis=2)[..., 0]
    normal = np.take_along_axis(blocks(fine.normal), pick[..., None], axis=2)[:, :, 0]
    depth = np.where(status == HIT, depth, np.inf).astype(np.float32)
    normal = np.where(status[..., None] == HIT, normal, 0.0).astype(np.float32)
    color = np.round(blocks(fine.color).astype(np.float64).mean(axis=2)).astype(np.uint8)
    resolve_s = time.perf_counter() - start
    stats = dict(fine.stats, supersample=k)
    stats["render_parts"] = {**fine.stats["render_parts"], "resolve_s": resolve_s}  # the resolve is on the clock too
    stats["render_s"] += resolve_s
    stats["total_s"] += resolve_s
    return Frame(method="raster", color=color, depth=depth, normal=normal, status=status,
                 coverage=coverage.astype(np.float32), stats=stats)


def depth_quantum(near: float, far: float, reversed_z: bool) -> float:
    """Largest gap between representable view depths on [near, far], in world units.

    Sampled: each view depth is mapped to its float32 window depth, stepped by
    one representable value (float32, or 2**-24 for unorm24) and mapped back.
    """
    z_view = np.linspace(near, far, 4097)
    if reversed_z:
        window = (near * far / z_view - near) / (far - near)
        step = np.spacing(window.astype(np.float32)).astype(np.float64)
    else:
        window = (far - near * far / z_view) / (far - near)
        step = np.full_like(window, 2.0**-24)
    back = window_to_view_depth(np.clip(window + step, 0.0, 1.0), near, far, reversed_z)
    return float(np.max(np.abs(back - z_view)))
