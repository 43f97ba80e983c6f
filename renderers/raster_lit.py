"""Rasterization of the lit scene (``scenes.effects``): lights, hard shadows, SSAO and instanced copies.

Called by :func:`renderers.raster.render` when ``scene.effects`` is set. The
level-n mesh is drawn instanced, one instance per copy of the grid
(``scenes.effects.tile_offsets``), plus the ground square once, with the
scene camera; near and far bracket every copy the camera can see and the
visible part of the ground. Colour is shaded on the host by
``scenes.lighting.radiance``, as trace shades, so only the visibility and
occlusion inputs differ between the techniques.

Passes, each a draw timed in ``render_parts``:

* ``shadow_map_s``: with hard shadows, one shadow map per light, the
  tetrahedra drawn from the point light (their distance to it per texel);
* ``draw_s``: the main pass, which also looks each fragment up in every
  light's map (lit or blocked, with a slope-scaled bias);
* ``ssao_s``: with ``ao``, screen-space ambient occlusion, one full-screen
  pass over the main pass's distance and face buffers. It is an
  approximation of the ray-traced AO (trace's ``ao``): it sees only what the
  screen shows, so an occluder off screen or hidden behind a nearer surface
  does not occlude, and what lies behind a surface counts as solid.
"""
from __future__ import annotations

import numpy as np

from scenes import Scene, shade
from scenes.camera import Camera
from scenes.effects import (
    AO_RADIUS,
    GROUND_Y,
    MAX_LIGHTS,
    ground_triangles,
    tile_offsets,
)
from scenes.lighting import radiance
from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS, VERTICES, counts, mesh_bytes

from . import gl, raster
from .frame import Frame, Timer, cost
from .meshes import gpu_mesh

# Face code -> normal: raster's table (0 none, k + 1 face k) plus the ground's up.
GROUND_CODE = len(FACE_NORMALS) + 1
NORMAL_OF_CODE = np.concatenate([raster.NORMAL_OF_CODE, [[0.0, 1.0, 0.0]]]).astype(np.float32)

# Shadow-map texels per side: below 64 a level-0 shadow is a few texels wide;
# 8192^2 float32 is 256 MiB per light.
DEFAULT_SHADOW_MAP, MIN_SHADOW_MAP, MAX_SHADOW_MAP = raster.DEFAULT_SHADOW_MAP, 64, 8192
# SSAO samples a pixel: fewer than 4 is noise; 256 is the kernel's uniform array.
DEFAULT_SSAO_SAMPLES, MIN_SSAO_SAMPLES, MAX_SSAO_SAMPLES = raster.DEFAULT_SSAO_SAMPLES, 4, 256
# The shortest SSAO sample, as a fraction of AO_RADIUS: a point at the surface
# itself says nothing about occlusion.
_SSAO_MIN_REACH = 0.1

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
# Shadow bias, in shadow texels at the receiver's distance (see
# raster_lit.frag): half a texel for the stored centre's interpolation, plus
# the half-diagonal (0.71 texel, rounded up) times the receiver's slope
# tan(theta) to the light; slopes past 20 (cos theta < 0.05, under 5% of the
# light) are capped, so grazing faces may show acne where they are all but
# unlit anyway.
SHADOW_BIAS_TEXELS = 0.5
SHADOW_BIAS_SLOPE = 1.0
SHADOW_MAX_SLOPE = 20.0
# |cos theta| to the light below which a face counts as edge-on (lit, see
# raster_lit.frag): ~100x the cosine's float32 jitter from the fragment's
# interpolated position (1e-7 measured on faces that hold the light's plane).
SHADOW_EDGE_ON_COS = 1e-5


# ---------------------------------------------------------------------------
# Settings


def _whole_number(name: str, value, low: int, high: int, default: int, what: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise ValueError(f"{name} must be a whole number{what} from {low} to {high} (default {default}), got {value!r}")
    return int(value)


def check_shadow_map(value) -> int:
    """A shadow map size (texels per side), validated."""
    return _whole_number("shadow_map", value, MIN_SHADOW_MAP, MAX_SHADOW_MAP, DEFAULT_SHADOW_MAP,
                         " of texels per side")


def check_ssao_samples(value) -> int:
    """An SSAO sample count, validated."""
    return _whole_number("ssao_samples", value, MIN_SSAO_SAMPLES, MAX_SSAO_SAMPLES, DEFAULT_SSAO_SAMPLES)


# ---------------------------------------------------------------------------
# Geometry of the passes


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


def clip_planes(scene: Scene) -> tuple[float, float]:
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
        return raster.clip_planes(scene)
    far = max(depths) * _CLIP_MARGIN
    near = max(min(depths) / _CLIP_MARGIN, far * raster._NEAR_FLOOR)
    return float(near), float(far)


def _copy_corners(offsets: np.ndarray) -> np.ndarray:
    """(4 * copies, 3) level-0 corners of every copy: each copy's convex hull, so its every occluder."""
    return (offsets[:, None, :] + VERTICES[None, :, :]).reshape(-1, 3)


def cull_safe(eye, forward, near: float, offsets: np.ndarray) -> bool:
    """Whether back-face culling is exact: every copy's hull lies beyond the near plane (see raster.cull_safe)."""
    hull_near = float(np.min((_copy_corners(offsets) - np.asarray(eye)) @ np.asarray(forward)))
    return near <= hull_near * (1.0 - raster._CULL_SLACK)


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


def light_frustum(scene: Scene, k: int, texels: int) -> dict:
    """The perspective frustum of light ``k``'s shadow map.

    It looks from the light at every copy (their level-0 corners) and at the
    part of the ground their shadow can fall on: everything outside it is lit.
    Its half-angle is the largest angle from its axis to those points,
    widened by ``_LIGHT_FOV_MARGIN`` and capped at ``MAX_LIGHT_FOV``. Near and
    far bracket the occluders only: the map stores distances, so receivers
    need not lie between them.

    Returns ``camera`` (a square Camera at the light), ``near``, ``far``,
    ``view_projection`` (float64, row-major), ``texel_angle`` (a texel's width
    per unit of distance) and ``capped``.
    """
    light = scene.effects.light_positions()[k]
    offsets = tile_offsets(scene.effects.copies)
    corners = _copy_corners(offsets)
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
    near = float(max(depth.min() / _CLIP_MARGIN, far * raster._NEAR_FLOOR))
    return {
        "camera": camera, "near": near, "far": far,
        "view_projection": raster.view_projection(Scene(scene.n, camera), near, far, reversed_z=False),
        "texel_angle": 2.0 * camera.tan_half_fov / texels, "capped": bool(needed > MAX_LIGHT_FOV),
    }


def ao_kernel(samples: int) -> np.ndarray:
    """(samples, 3) float32 SSAO sample offsets in the unit hemisphere, z along the normal.

    Directions are cosine-weighted (as trace's AO rays are) from a Hammersley
    set; each reaches a fraction of the radius from a base-3 radical inverse,
    from ``_SSAO_MIN_REACH`` to 1, so every distance along the rays is sampled.
    Deterministic: the same kernel every frame.
    """
    i = np.arange(samples)
    u1 = (i + 0.5) / samples
    u2 = _radical_inverse(i, 2)
    reach = _SSAO_MIN_REACH + (1.0 - _SSAO_MIN_REACH) * _radical_inverse(i + 1, 3)
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    directions = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - u1)], axis=1)
    return (directions * reach[:, None]).astype(np.float32)


def _radical_inverse(i: np.ndarray, base: int) -> np.ndarray:
    """Van der Corput radical inverse of each whole number in ``i``, in [0, 1)."""
    i = np.asarray(i, dtype=np.int64).copy()
    value, scale = np.zeros(len(i)), 1.0 / base
    while np.any(i):
        value += (i % base) * scale
        i //= base
        scale /= base
    return value


# ---------------------------------------------------------------------------
# GL objects


def _programs(ctx, shadows: bool, ao: bool) -> dict:
    main_defines = {"MAX_LIGHTS": MAX_LIGHTS, "SHADOWS": int(shadows), "SHADOW_BIAS_TEXELS": SHADOW_BIAS_TEXELS,
                    "SHADOW_BIAS_SLOPE": SHADOW_BIAS_SLOPE, "SHADOW_MAX_SLOPE": SHADOW_MAX_SLOPE,
                    "SHADOW_EDGE_ON_COS": SHADOW_EDGE_ON_COS}
    programs = {"main": gl.program(gl.ProgramDescription(vertex_shader="raster_lit.vert",
                                                         fragment_shader="raster_lit.frag", defines=main_defines))}
    if shadows:
        programs["shadow"] = gl.program(gl.ProgramDescription(vertex_shader="raster_lit.vert",
                                                              fragment_shader="shadow_map.frag"))
    if ao:
        programs["ssao"] = gl.program(gl.ProgramDescription(
            vertex_shader="fullscreen.vert", fragment_shader="ssao.frag",
            defines={"MAX_SSAO_SAMPLES": MAX_SSAO_SAMPLES, "NORMAL_CODES": len(NORMAL_OF_CODE)}))
    return programs


def _buffers(ctx, scene: Scene) -> dict:
    """The mesh (faces grouped by direction), the copies' offsets, the ground and a zero offset, uploaded."""
    vertices = gpu_mesh(scene.n)[0]
    ground_vertices, ground_faces = ground_triangles(scene.effects.copies)
    offsets = tile_offsets(scene.effects.copies).astype(np.float32)
    return {"vbo": ctx.buffer(vertices), "ibo": ctx.buffer(raster.face_groups(scene.n)),
            "offsets": ctx.buffer(offsets), "ground_vbo": ctx.buffer(ground_vertices),
            "ground_ibo": ctx.buffer(ground_faces), "zero": ctx.buffer(np.zeros(3, dtype=np.float32)),
            "bytes": int(mesh_bytes(scene.n) + ground_vertices.nbytes + ground_faces.nbytes + offsets.nbytes)}


def _vertex_arrays(ctx, program, buffers: dict) -> tuple:
    """(tetrahedra, ground) vertex arrays of ``program``: the offset is an instance attribute."""
    tetra = ctx.vertex_array(program, [(buffers["vbo"], "3f", "in_position"), (buffers["offsets"], "3f/i", "in_offset")],
                             index_buffer=buffers["ibo"], index_element_size=4)
    ground = ctx.vertex_array(program, [(buffers["ground_vbo"], "3f", "in_position"),
                                        (buffers["zero"], "3f/i", "in_offset")],
                              index_buffer=buffers["ground_ibo"], index_element_size=4)
    return tetra, ground


def _float_target(ctx, size, components: int = 1):
    texture = ctx.texture(size, components, dtype="f4")
    texture.filter = (ctx.NEAREST, ctx.NEAREST)  # looked up with texelFetch, never filtered
    return texture


def _shadow_targets(ctx, frusta: list, texels: int) -> list:
    """Per light: a float32 distance map with its depth buffer, in one framebuffer."""
    targets = []
    for _ in frusta:
        distance = _float_target(ctx, (texels, texels))
        depth = ctx.depth_renderbuffer((texels, texels))
        targets.append({"map": distance, "depth": depth,
                        "fbo": ctx.framebuffer(color_attachments=[distance], depth_attachment=depth)})
    return targets


def _main_targets(ctx, size, depth_format: str) -> dict:
    code = ctx.texture(size, 1, dtype="f1")
    code.filter = (ctx.NEAREST, ctx.NEAREST)
    t = _float_target(ctx, size)
    visible = ctx.texture(size, 4, dtype="f1")
    depth = gl.depth_texture(size, depth_format)
    return {"code": code, "t": t, "visible": visible, "depth": depth,
            "fbo": ctx.framebuffer(color_attachments=[code, t, visible], depth_attachment=depth)}


def _set_main_uniforms(program, scene: Scene, near: float, far: float, reversed_z: bool, frusta: list) -> None:
    program["u_view_projection"].write(raster.view_projection(scene, near, far, reversed_z).T.astype("f4").tobytes())
    raster._set_ray_uniforms(program, scene, near, far, reversed_z)
    if not frusta:
        return
    lights = len(frusta)
    pad = MAX_LIGHTS - lights  # unused slots repeat light 0: never read (k < u_lights)
    program["u_lights"].value = lights
    program["u_shadow_maps"].write(np.array(list(range(lights)) + [0] * pad, dtype="i4").tobytes())
    matrices = [f["view_projection"].T for f in frusta] + [frusta[0]["view_projection"].T] * pad
    program["u_light_view_projection"].write(np.array(matrices, dtype="f4").tobytes())
    positions = [f["camera"].eye for f in frusta] + [frusta[0]["camera"].eye] * pad
    program["u_light_positions"].write(np.array(positions, dtype="f4").tobytes())
    program["u_texel_angle"].write(np.array([f["texel_angle"] for f in frusta] + [0.0] * pad, dtype="f4").tobytes())


def _set_ssao_uniforms(program, scene: Scene, samples: int) -> None:
    cam = scene.camera
    f, r, u = cam.basis()
    program["u_distance"].value = 0
    program["u_code"].value = 1
    program["u_normals"].write(NORMAL_OF_CODE.astype("f4").tobytes())
    for name, value in (("u_eye", cam.eye), ("u_forward", f), ("u_right", r), ("u_up", u)):
        program[name].value = tuple(float(v) for v in value)
    program["u_tan"].value = (cam.tan_half_fov * cam.width / cam.height, cam.tan_half_fov)
    program["u_pixel_angle"].value = cam.pixel_angle
    program["u_radius"].value = AO_RADIUS
    program["u_samples"].value = samples
    kernel = np.zeros((MAX_SSAO_SAMPLES, 3), dtype=np.float32)
    kernel[:samples] = ao_kernel(samples)
    program["u_kernel"].write(kernel.tobytes())


# ---------------------------------------------------------------------------
# The frame


def render(scene: Scene, near: float | None = None, far: float | None = None, depth_format: str = "float32",
           supersample: int = 1, shadow_map: int = DEFAULT_SHADOW_MAP,
           ssao_samples: int = DEFAULT_SSAO_SAMPLES) -> Frame:
    """Rasterize the lit scene ``scene`` (``scene.effects`` set) and return its Frame.

    Parameters
    ----------
    scene : Scene
        With ``effects``: lights, hard shadows, ao and copies are drawn;
        ``renderers.registry.check_effects`` refuses the rest.
    near, far : float, optional
        Clip distances; by default :func:`clip_planes`.
    depth_format : {"float32", "unorm24"}
        The main pass's depth buffer, as for the bare scene.
    supersample : int
        Must be 1: supersampling is drawn for the bare scene only.
    shadow_map : int
        Texels per side of each light's shadow map (hard shadows).
    ssao_samples : int
        Hemisphere samples a pixel of the SSAO pass (ao). SSAO approximates
        the reference (trace's ray-traced AO) from the screen alone: what the
        screen does not show neither occludes nor is seen as open.

    Returns
    -------
    Frame
        depth, normal and status of the first surface (the ground too, normal
        (0, 1, 0)); ``maps["ground"]``, ``maps["shadow"]`` (hard shadows: a hit
        that does not see light 0) and ``maps["ao"]`` (ao: float32 in [0, 1],
        1 on misses); the colour shaded by ``scenes.lighting.radiance``.
    """
    effects = scene.effects
    if supersample != 1:
        raise ValueError("supersample is drawn for the bare scene only: leave it at 1 with effects")
    shadow_map, ssao_samples = check_shadow_map(shadow_map), check_ssao_samples(ssao_samples)
    default_near, default_far = clip_planes(scene)
    near = default_near if near is None else float(near)
    far = default_far if far is None else float(far)
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
    shadows, ao = effects.shadows == "hard", bool(effects.ao)
    reversed_z = depth_format == "float32"
    setup = Timer()
    with setup("frusta_s"):
        frusta = [light_frustum(scene, k, shadow_map) for k in range(effects.lights)] if shadows else []
    pipeline = _pipeline(scene, near, far, depth_format, frusta, shadow_map, ssao_samples, setup)

    span = Timer()
    if shadows:
        with span("shadow_map_s"):
            _shadow_pass(scene, pipeline)
    with span("draw_s"):
        _main_pass(scene, pipeline, reversed_z)
    if ao:
        with span("ssao_s"):
            _ssao_pass(scene, pipeline)
    with span("readback_s"):
        read = _read(scene, pipeline, shadows, ao)
    with span("convert_s"):
        code, depth = read["code"], np.ascontiguousarray(read["t"])
        status = (code != 0).astype(np.uint8)  # HIT is 1, MISS 0
        normal = np.take(NORMAL_OF_CODE, code, axis=0)
        maps = {"ground": code == GROUND_CODE}
        visibility = None
        if shadows:
            visibility = read["visible"][..., : effects.lights] > 127  # 255 lit, 0 blocked
            maps["shadow"] = (status == 1) & ~visibility[..., 0]
        if ao:
            maps["ao"] = np.clip(read["ao"], 0.0, 1.0).astype(np.float32)
    with span("shade_s"):
        value = _radiance(scene, depth, normal, status == 1, maps, visibility)
    _release(pipeline)

    culled = pipeline["cull"]
    return Frame(
        method="raster", color=shade(normal, status, value=value), depth=depth, normal=normal, status=status,
        maps=maps,
        stats=cost(
            setup.parts, span.parts,
            triangles=effects.copies * counts(scene.n)["triangles"] + len(ground_triangles()[1]),
            scene_bytes=pipeline["bytes"],
            near=near, far=far, depth_format=depth_format,
            depth_quantum=raster.depth_quantum(near, far, reversed_z), culled=bool(culled),
            instances=effects.copies, effects=effects.describe(),
            passes_by_kind={"main": 1, "shadow_map": len(frusta), "ssao": int(ao)},
            shadow_map=shadow_map if shadows else 0,
            shadow_frustum_capped=any(f["capped"] for f in frusta),
            light_fov_deg=[float(f["camera"].fov) for f in frusta],
            ssao_samples=ssao_samples if ao else 0,
        ),
    )


def _pipeline(scene: Scene, near: float, far: float, depth_format: str, frusta: list, texels: int,
              samples: int, setup: Timer) -> dict:
    """Programs, buffers, targets and vertex arrays, with llvmpipe's JIT forced for each pass; parts timed into ``setup``."""
    ctx = gl.context()
    shadows, ao = bool(frusta), bool(scene.effects.ao)
    reversed_z = depth_format == "float32"
    setup.parts["mesh_build_s"] = gpu_mesh(scene.n)[2]
    with setup("group_s"):
        raster.face_groups(scene.n)
    with setup("compile_s"):
        programs = _programs(ctx, shadows, ao)
    with setup("upload_s"):
        buffers = _buffers(ctx, scene)
        pipeline = {"programs": programs, "buffers": buffers, "bytes": buffers.pop("bytes"),
                    "group": len(raster.face_groups(scene.n)) // 4, "frusta": frusta}
        pipeline["main_vaos"] = _vertex_arrays(ctx, programs["main"], buffers)
        pipeline["main"] = _main_targets(ctx, scene.camera.size, depth_format)
        _set_main_uniforms(programs["main"], scene, near, far, reversed_z, frusta)
        if shadows:
            pipeline["shadow_vao"] = _vertex_arrays(ctx, programs["shadow"], buffers)[0]
            pipeline["shadow"] = _shadow_targets(ctx, frusta, texels)
        if ao:
            pipeline["ssao_vao"] = ctx.vertex_array(programs["ssao"], [])
            pipeline["ao"] = _float_target(ctx, scene.camera.size)
            pipeline["ao_fbo"] = ctx.framebuffer(color_attachments=[pipeline["ao"]])
            _set_ssao_uniforms(programs["ssao"], scene, samples)
        ctx.finish()
    f = scene.camera.basis()[0]
    pipeline["cull"] = cull_safe(scene.camera.eye, f, near, tile_offsets(scene.effects.copies))
    setup.parts["jit_s"] = _warm(scene, pipeline, reversed_z)
    return pipeline


def _warm(scene: Scene, pipeline: dict, reversed_z: bool) -> float:
    """First draw of every pass with its own state (llvmpipe compiles per state at first use): seconds."""
    ctx = gl.context()
    seconds = 0.0
    if pipeline["frusta"]:
        _shadow_state(ctx, pipeline["shadow"][0]["fbo"])
        seconds += gl.first_draw(pipeline["shadow_vao"])
    _main_state(ctx, pipeline, reversed_z)
    for vao in pipeline["main_vaos"]:
        seconds += gl.first_draw(vao)
    gl.clip_control(zero_to_one=False)
    if "ssao_vao" in pipeline:
        _ssao_state(ctx, pipeline)
        seconds += gl.first_draw(pipeline["ssao_vao"])
    return seconds


def _shadow_state(ctx, fbo) -> None:
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = "<"
    # The light is outside every copy's hull (the frustum's near plane lies
    # before all their corners), so the nearest surface along each light ray
    # is a front face: culling back faces changes no texel.
    ctx.enable(ctx.CULL_FACE)
    ctx.front_face = "ccw"
    ctx.cull_face = "back"


def _shadow_pass(scene: Scene, pipeline: dict) -> None:
    """One shadow map per light: the tetrahedra only, as seen from the light.

    The ground is left out: every light is above it and every surface on or
    above it, so it can occlude nothing (and, left out, it cannot shadow itself).
    """
    ctx = gl.context()
    program = pipeline["programs"]["shadow"]
    triangles = 4 * pipeline["group"]
    for frustum, target in zip(pipeline["frusta"], pipeline["shadow"]):
        _shadow_state(ctx, target["fbo"])
        size = frustum["camera"].width
        ctx.viewport = (0, 0, size, size)
        target["fbo"].clear(depth=1.0)
        gl.clear_to_infinity(target["fbo"], 0)
        program["u_view_projection"].write(frustum["view_projection"].T.astype("f4").tobytes())
        program["u_light"].value = tuple(float(v) for v in frustum["camera"].eye)
        pipeline["shadow_vao"].render(vertices=3 * triangles, instances=scene.effects.copies)
    ctx.finish()


def _main_state(ctx, pipeline: dict, reversed_z: bool) -> None:
    pipeline["main"]["fbo"].use()
    ctx.enable(ctx.DEPTH_TEST)
    ctx.depth_func = ">" if reversed_z else "<"
    gl.clip_control(zero_to_one=reversed_z)
    raster._set_culling(ctx, pipeline["cull"])
    for k, target in enumerate(pipeline.get("shadow", [])):
        target["map"].use(location=k)


def _main_pass(scene: Scene, pipeline: dict, reversed_z: bool) -> None:
    """The copies, four instanced draws by face direction, then the ground once (unculled: seen from either side)."""
    ctx = gl.context()
    cam = scene.camera
    program = pipeline["programs"]["main"]
    tetra, ground = pipeline["main_vaos"]
    _main_state(ctx, pipeline, reversed_z)
    ctx.viewport = (0, 0, cam.width, cam.height)
    pipeline["main"]["fbo"].clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if reversed_z else 1.0)
    gl.clear_to_infinity(pipeline["main"]["fbo"], 1)
    group = pipeline["group"]
    for k in range(len(FACE_NORMALS)):
        program["u_face_code"].value = (k + 1) / 255.0
        _set_normal(program, FACE_NORMALS[k])
        tetra.render(vertices=3 * group, first=3 * group * k, instances=scene.effects.copies)
    program["u_face_code"].value = GROUND_CODE / 255.0
    _set_normal(program, NORMAL_OF_CODE[GROUND_CODE])
    ctx.disable(ctx.CULL_FACE)
    ground.render()
    ctx.finish()
    gl.clip_control(zero_to_one=False)


def _set_normal(program, normal) -> None:
    # Only the shadow lookup reads the normal: without shadows the compiler drops it.
    if "u_normal" in program:
        program["u_normal"].value = tuple(float(v) for v in normal)


def _ssao_state(ctx, pipeline: dict) -> None:
    pipeline["ao_fbo"].use()
    ctx.disable(ctx.DEPTH_TEST)
    ctx.disable(ctx.CULL_FACE)
    pipeline["main"]["t"].use(location=0)
    pipeline["main"]["code"].use(location=1)


def _ssao_pass(scene: Scene, pipeline: dict) -> None:
    ctx = gl.context()
    _ssao_state(ctx, pipeline)
    ctx.viewport = (0, 0, scene.camera.width, scene.camera.height)
    pipeline["ssao_vao"].render(vertices=3)
    ctx.finish()


def _read(scene: Scene, pipeline: dict, shadows: bool, ao: bool) -> dict:
    """Face code, ray distance, and (where drawn) per-light visibility and ao, each (H, W[, C]) rows from the top."""
    h, w = scene.camera.height, scene.camera.width
    main = pipeline["main"]
    out = {"code": np.frombuffer(main["code"].read(alignment=1), dtype=np.uint8).reshape(h, w)[::-1],
           "t": np.frombuffer(main["t"].read(), dtype=np.float32).reshape(h, w)[::-1]}
    if shadows:
        out["visible"] = np.frombuffer(main["visible"].read(alignment=1), dtype=np.uint8).reshape(h, w, 4)[::-1]
    if ao:
        out["ao"] = np.frombuffer(pipeline["ao"].read(), dtype=np.float32).reshape(h, w)[::-1]
    return out


def _radiance(scene: Scene, depth, normal, hit, maps: dict, visibility) -> np.ndarray:
    """(H, W, 3) linear radiance of the hit pixels (0 elsewhere) at eye + direction * depth."""
    cam = scene.camera
    points = np.asarray(cam.eye) + cam.directions()[hit] * depth[hit, None].astype(np.float64)
    value = np.zeros(depth.shape + (3,))
    value[hit] = radiance(points, normal[hit], maps["ground"][hit], scene.effects,
                          visibility=None if visibility is None else visibility[hit].astype(np.float64),
                          ao=maps["ao"][hit] if "ao" in maps else None)
    return value


def _release(pipeline: dict) -> None:
    """Free every GL object of this frame (the context lives on)."""
    objects = list(pipeline["programs"].values()) + list(pipeline["buffers"].values()) + list(pipeline["main_vaos"])
    objects += list(pipeline["main"].values())
    for target in pipeline.get("shadow", []):
        objects += list(target.values())
    objects += [pipeline[name] for name in ("shadow_vao", "ssao_vao", "ao", "ao_fbo") if name in pipeline]
    for obj in objects:
        obj.release()
