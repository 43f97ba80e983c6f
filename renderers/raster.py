"""Rasterization: the level-n mesh drawn with moderngl on a headless EGL context.

Visibility comes from a depth buffer, then the depth value of each pixel is
turned back into the distance ``t`` along its ray. Near and far hug the
circumsphere of the object (radius sqrt(3) about the origin) so the buffer's
resolution is spent where the object is; the resulting error is reported in
``stats["depth_quantum"]``.
"""
from __future__ import annotations

import functools
import time
from dataclasses import replace

import numpy as np

from scenes import Scene, shade
from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS, VERTICES, counts, mesh_bytes

from . import gl
from .frame import HIT, MISS, Frame, Timer, cost
from .meshes import NO_FOLD_ORBIT, gpu_mesh

# Keeps the circumsphere strictly inside the clip volume despite float32 rounding.
_SPHERE_MARGIN = 1.01
# Closest near plane, as a fraction of far, when the eye is inside the sphere.
_NEAR_FLOOR = 1e-4
# Clip distances past this leave float32 (the view-projection is uploaded as f4).
MAX_CLIP = 1e30
# Instanced copies escape the mesh's memory bound (one mesh, drawn many times),
# so their triangles are bounded by time instead: llvmpipe sets up ~14 M
# triangles a second on one thread (4,096 copies of level 6, 67 M, took 4.9 s).
MAX_DRAWN_TRIANGLES = 1 << 28
# Supersampling draws k*k samples a pixel: 8 is already 64x the pixels.
MAX_SUPERSAMPLE = 8
# Face code -> normal: code 0 is the clear (no surface), code k + 1 face k.
NORMAL_OF_CODE = np.concatenate([np.zeros((1, 3)), FACE_NORMALS]).astype(np.float32)
# Back-face culling is exact (the same frame) only when no part of the solid's
# hull lies in front of the near plane: then every ray's first surface is a
# front face. Kept this far (relative) from the limit.
_CULL_SLACK = 1e-6
# The lit scene's settings (renderers.raster_lit validates them): shadow-map
# texels per side, SSAO samples a pixel.
DEFAULT_SHADOW_MAP = 2048
DEFAULT_SSAO_SAMPLES = 16


# How raster draws each effect (see renderers.registry.EFFECT_KINDS).
EFFECTS = {
    "light": ("native", "Lambert and inverse-square shading of the drawn surface: no extra pass"),
    "lights": ("extra pass", "one more shadow map per light (with shadows)"),
    "shadows": ("extra pass", "a shadow map per light: the tetrahedra drawn once more from the light "
                              "(the ground, under every light and surface, occludes nothing)"),
    "soft-shadows": ("not possible", "a shadow map answers lit or not per texel; a penumbra needs the sphere "
                                     "light's visibility, which filtered maps (PCF, PCSS) only imitate: not built"),
    "ao": ("approximation", "screen-space AO from the depth buffer: one extra full-screen pass, blind to "
                            "what the screen does not show"),
    "glow": ("not possible", "a mesh has no distance field: how close a missing ray came needs the distance "
                             "to the nearest of 4**n triangles per pixel"),
    "orbit-trap": ("not possible", NO_FOLD_ORBIT),
    "reflections": ("not possible", "rasterization draws what one eye sees; mirror rays need a ray per pixel "
                                    "per bounce (screen-space reflections miss what is off screen)"),
    "repeat": ("native", "instanced draw: one mesh, one offset per copy"),
}


def cull_safe(scene: Scene, near: float) -> bool:
    """Whether back-face culling gives the same frame as drawing every face.

    Every tetrahedron is closed and outward-wound, so from an eye outside the
    solid the first surface along any ray is a front face, and back faces only
    ever lose the depth test. That fails when the near plane cuts the solid
    (a clipped front face would show the back face behind it) or the eye is
    inside it: both are ruled out when the whole level-0 hull (the convex
    hull of every level) lies beyond the near plane. Otherwise every face is
    drawn, unculled, as before.
    """
    f = scene.camera.basis()[0]
    hull_near = float(np.min((VERTICES - np.asarray(scene.camera.eye)) @ f))
    return near <= hull_near * (1.0 - _CULL_SLACK)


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
                   supersample: int = 1, shadow_map: int = DEFAULT_SHADOW_MAP,
                   ssao_samples: int = DEFAULT_SSAO_SAMPLES) -> dict:
    """The settings of :func:`render`, validated, with a message that says what to pass.

    ``shadow_map`` and ``ssao_samples`` matter only to the lit scene
    (:mod:`renderers.raster_lit`), which owns their ranges.
    """
    from . import raster_lit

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
            "depth_format": depth_format, "supersample": int(supersample),
            "shadow_map": raster_lit.check_shadow_map(shadow_map),
            "ssao_samples": raster_lit.check_ssao_samples(ssao_samples)}


def check_scene(scene: Scene, near: float | None = None, far: float | None = None, supersample: int = 1,
                **_) -> None:
    """Refuse clip distances that leave no room for this scene (near must stay below far), and supersampled effects."""
    if scene.effects is not None:
        from . import raster_lit

        if supersample != 1:
            raise ValueError("supersample is drawn for the bare scene only: leave it at 1 with effects")
        drawn = scene.effects.copies * counts(scene.n)["triangles"]
        if drawn > MAX_DRAWN_TRIANGLES:
            raise ValueError(f"{scene.effects.copies:,} instanced copies of level {scene.n} draw {drawn:,} triangles, "
                             f"over {MAX_DRAWN_TRIANGLES:,} (about 20 s a frame on llvmpipe): use fewer copies or a "
                             f"smaller n, or --method march, whose copies cost no triangles")
        default_near, default_far = raster_lit.clip_planes(scene)
    else:
        default_near, default_far = clip_planes(scene)
    near = default_near if near is None else near
    far = default_far if far is None else far
    if not near < far:
        raise ValueError(f"near ({near:g}) must be below far ({far:g}) for this camera: "
                         f"leave --near out or pass one below {far:g}")


def render(
    scene: Scene, near: float | None = None, far: float | None = None, depth_format: str = "float32",
    supersample: int = 1, shadow_map: int = DEFAULT_SHADOW_MAP, ssao_samples: int = DEFAULT_SSAO_SAMPLES,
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
    shadow_map, ssao_samples : int
        Lit scene only: shadow-map texels per side, SSAO samples a pixel.

    With ``scene.effects`` set the lit scene is drawn by
    :func:`renderers.raster_lit.render`; the bare scene ignores both settings.
    """
    check_settings(near=near, far=far, depth_format=depth_format, supersample=supersample,
                   shadow_map=shadow_map, ssao_samples=ssao_samples)
    if scene.effects is not None:
        from . import raster_lit

        return raster_lit.render(scene, near=near, far=far, depth_format=depth_format, supersample=supersample,
                                 shadow_map=shadow_map, ssao_samples=ssao_samples)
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
        code, t = _read(scene, pipeline)
    with span("convert_s"):
        # The fragment shader wrote the distance along the ray (+inf where nothing was drawn).
        status = (code != 0).astype(np.uint8)  # HIT is 1, MISS 0
        depth = np.ascontiguousarray(t)
        normal = np.take(NORMAL_OF_CODE, code, axis=0)
    pipeline_cull = pipeline["cull"]
    for name in ("fbo", "depth_tex", "face_tex", "t_tex", "vao", "ibo", "vbo", "program"):
        pipeline[name].release()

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
            culled=bool(pipeline_cull),
        ),
    )


def _pipeline(scene: Scene, near: float, far: float, depth_format: str, setup: Timer) -> dict:
    """Mesh, program, buffers and framebuffer, with llvmpipe's JIT forced; each part timed into ``setup``."""
    ctx = gl.context()
    cam = scene.camera
    vertices, faces, mesh_build_s = gpu_mesh(scene.n)
    setup.parts["mesh_build_s"] = mesh_build_s
    with setup("group_s"):
        grouped = face_groups(scene.n)
    with setup("compile_s"):
        program = gl.program(gl.ProgramDescription(vertex_shader="raster.vert", fragment_shader="raster.frag"))
    reversed_z = depth_format == "float32"
    with setup("upload_s"):
        vbo = ctx.buffer(vertices)
        ibo = ctx.buffer(grouped)
        vao = ctx.vertex_array(program, [(vbo, "3f", "in_position")], index_buffer=ibo, index_element_size=4)
        face_tex = ctx.texture(cam.size, 1, dtype="f1")
        t_tex = ctx.texture(cam.size, 1, dtype="f4")
        depth_tex = gl.depth_texture(cam.size, depth_format)
        fbo = ctx.framebuffer(color_attachments=[face_tex, t_tex], depth_attachment=depth_tex)
        program["u_view_projection"].write(view_projection(scene, near, far, reversed_z).T.astype("f4").tobytes())
        _set_ray_uniforms(program, scene, near, far, reversed_z)
        ctx.finish()
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = ">" if reversed_z else "<"
    cull = cull_safe(scene, near)
    _set_culling(ctx, cull)
    gl.clip_control(zero_to_one=reversed_z)
    setup.parts["jit_s"] = gl.first_draw(vao)
    gl.clip_control(zero_to_one=False)
    return {"fbo": fbo, "depth_tex": depth_tex, "face_tex": face_tex, "t_tex": t_tex, "vao": vao, "ibo": ibo, "vbo": vbo,
            "program": program, "group": len(grouped) // 4, "cull": cull}


def _set_ray_uniforms(program, scene: Scene, near: float, far: float, reversed_z: bool) -> None:
    """What raster.frag needs to turn window depth into distance along the pixel's unit ray."""
    cam = scene.camera
    t = cam.tan_half_fov
    aspect = cam.width / cam.height
    # x = ((col + 0.5) / W * 2 - 1) * t * aspect with gl_FragCoord.x = col + 0.5; y likewise, rows from the bottom.
    program["u_pixel"].value = (2.0 * t * aspect / cam.width, t * aspect, 2.0 * t / cam.height, t)
    program["u_depth"].value = (near * far, far - near, near)
    program["u_reversed"].value = 1.0 if reversed_z else 0.0


def _set_culling(ctx, cull: bool) -> None:
    if cull:
        ctx.enable(ctx.CULL_FACE)
        ctx.front_face = "ccw"  # the mesh is outward-wound, counter-clockwise seen from outside
        ctx.cull_face = "back"
    else:
        ctx.disable(ctx.CULL_FACE)


@functools.lru_cache(maxsize=1)
def face_groups(n: int) -> np.ndarray:
    """The faces of level ``n`` in four groups, face k of every tetrahedron in group k, (4 * 4**n, 3) int32.

    Within a group all faces share one normal, ``FACE_NORMALS[k]``, so each
    group is one draw with its normal's code as a uniform (no geometry
    shader, no primitive id). Within a group the faces keep the mesh's
    (hierarchical) order, which keeps llvmpipe's vertex cache warm: sorting
    each group by plane offset, so that the faces the eye sees the front of
    form a prefix to draw alone (culling on the host), measured slower than
    drawing it whole with GL's culling.
    """
    faces = gpu_mesh(n)[1]
    return np.ascontiguousarray(faces.reshape(-1, 4, 3).transpose(1, 0, 2)).reshape(-1, 3)


def _draw(scene: Scene, pipeline: dict, reversed_z: bool) -> None:
    ctx = gl.context()
    cam = scene.camera
    gl.clip_control(zero_to_one=reversed_z)
    ctx.viewport = (0, 0, cam.width, cam.height)
    pipeline["fbo"].clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if reversed_z else 1.0)
    gl.clear_to_infinity(pipeline["fbo"], 1)
    group = pipeline["group"]
    code = pipeline["program"]["u_face_code"]
    for k in range(4):
        code.value = (k + 1) / 255.0
        pipeline["vao"].render(vertices=3 * group, first=3 * group * k)
    ctx.finish()
    gl.clip_control(zero_to_one=False)


def _read(scene: Scene, pipeline: dict):
    """Face code (H, W) uint8 (0: none, k + 1: face k) and ray distance (H, W) float32, rows from the top."""
    cam = scene.camera
    code = np.frombuffer(pipeline["face_tex"].read(alignment=1), dtype=np.uint8).reshape(cam.height, cam.width)[::-1]
    t = np.frombuffer(pipeline["t_tex"].read(), dtype=np.float32).reshape(cam.height, cam.width)[::-1]
    return code, t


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
