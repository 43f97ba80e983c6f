"""What raster's bare and lit paths share: the settings, the clip planes, the projection, depth back to distance, culling."""
from __future__ import annotations

import numpy as np

from scenes import Scene
from scenes.sierpinski import CIRCUMRADIUS, FACE_NORMALS, VERTICES

from .. import gl
from ..settings import Setting, validate

# Keeps the circumsphere strictly inside the clip volume despite float32 rounding.
_SPHERE_MARGIN = 1.01
# Closest near plane, as a fraction of far, when the eye is inside what near and far bracket.
NEAR_FLOOR = 1e-4
# Clip distances past this leave float32 (the view-projection is uploaded as f4).
MAX_CLIP = 1e30
# Supersampling draws k*k samples a pixel: 8 is already 64x the pixels.
MAX_SUPERSAMPLE = 8
# Shadow-map texels per side: below 64 a level-0 shadow is a few texels wide;
# 8192^2 float32 is 256 MiB per light.
MIN_SHADOW_MAP, MAX_SHADOW_MAP = 64, 8192
# SSAO samples a pixel: fewer than 4 is noise; 256 is the kernel's uniform array (ssao.frag).
MIN_SSAO_SAMPLES, MAX_SSAO_SAMPLES = 4, 256
# Face code -> normal: code 0 is the clear (no surface), code k + 1 face k.
NORMAL_OF_CODE = np.concatenate([np.zeros((1, 3)), FACE_NORMALS]).astype(np.float32)
# Back-face culling is exact (the same frame) only when no part of the solid's
# hull lies in front of the near plane: then every ray's first surface is a
# front face. Kept this far (relative) from the limit.
CULL_SLACK = 1e-6

_CLIP = {"kind": float, "low": 0.0, "low_open": True, "high": MAX_CLIP, "high_open": True, "none": True}
SETTINGS = (
    Setting("near", default=None, help="near clip distance", default_text="hugs what is drawn", **_CLIP),
    Setting("far", default=None, help="far clip distance", default_text="hugs what is drawn", cli=False, **_CLIP),
    Setting("depth_format", str, "float32", "depth buffer (float32 is drawn reversed-Z)", choices=gl.DEPTH_FORMATS),
    Setting("supersample", int, 1, "k x k samples a pixel, resolved (the bare scene only)", low=1,
            high=MAX_SUPERSAMPLE, cli=False),
    Setting("occlusion", bool, False, "draw subtrees in waves, nearest first, leaving out those an occlusion test "
            "finds hidden behind the earlier waves (the same frame; off: measured slower; the bare scene only)",
            cli=False),
    Setting("host_culling", bool, True, "leave out, on the host, faces that cannot make a fragment: too small to "
            "cover a pixel centre or turned away (the same frame; the bare scene only)", cli=False),
    Setting("small_faces", bool, True, "leave out, on the host, faces within 1/64 pixel of no pixel centre, where "
            "the tetrahedra are under a pixel wide (the same frame; needs a C compiler; the bare scene only)",
            cli=False),
    Setting("shadow_map", int, 2048, "raster shadows: shadow-map texels per side", low=MIN_SHADOW_MAP,
            high=MAX_SHADOW_MAP, effects=("shadows",)),
    Setting("ssao_samples", int, 16, "raster AO: screen-space samples per pixel", low=MIN_SSAO_SAMPLES,
            high=MAX_SSAO_SAMPLES, effects=("ao",)),
    Setting("dof_method", str, "accumulate", "raster depth of field: accumulate lens views (the thin lens) or blur "
            "the pinhole view by depth (an approximation, one pass)", choices=("accumulate", "blur"),
            effects=("dof",)),
)


def check_settings(**settings) -> dict:
    """The settings of ``renderers.raster.render``, validated against :data:`SETTINGS`, defaults filled in."""
    s = validate(SETTINGS, settings, "raster")
    clip_distances(s["near"], s["far"])
    return s


def clip_distances(near: float | None, far: float | None, defaults: tuple | None = None) -> tuple:
    """``(near, far)``, each the scene's default (``defaults``) where None; ValueError unless near < far."""
    if defaults is not None:
        near = defaults[0] if near is None else near
        far = defaults[1] if far is None else far
    if near is not None and far is not None and not near < far:
        where = "" if defaults is None else " for this camera"
        raise ValueError(f"near ({near:g}) must be below far ({far:g}){where}: leave --near out or pass one "
                         f"below {far:g}")
    return (None if near is None else float(near)), (None if far is None else float(far))


def clip_planes(scene: Scene) -> tuple[float, float]:
    """Near and far distances that bracket the object's circumsphere (the bare scene's)."""
    distance = float(np.linalg.norm(scene.camera.eye))
    radius = CIRCUMRADIUS * _SPHERE_MARGIN
    far = distance + radius
    near = max(distance - radius, far * NEAR_FLOOR)
    return near, far


def cull_safe(eye, forward, near: float, offsets: np.ndarray) -> bool:
    """Whether back-face culling gives the same frame as drawing every face.

    Every tetrahedron is closed and outward-wound, so from an eye outside the
    solid the first surface along any ray is a front face, and back faces only
    ever lose the depth test. That fails when the near plane cuts the solid
    (a clipped front face would show the back face behind it) or the eye is
    inside it: both are ruled out when every copy's level-0 hull (the convex
    hull of every level; ``offsets`` place the copies) lies beyond the near
    plane. Otherwise every face is drawn, unculled.
    """
    corners = (np.asarray(offsets)[:, None, :] + VERTICES[None, :, :]).reshape(-1, 3)
    hull_near = float(np.min((corners - np.asarray(eye)) @ np.asarray(forward)))
    return near <= hull_near * (1.0 - CULL_SLACK)


def view_projection(scene: Scene, near: float, far: float, reversed_z: bool, lens=None) -> np.ndarray:
    """OpenGL view-projection matrix (float64, row-major) of the scene's camera.

    With ``reversed_z`` window depth is 1 at ``near`` and 0 at ``far``
    (clip control zero-to-one); otherwise GL's usual 0 at near, 1 at far.
    ``lens``, ``(origin, (sx, sy))``: the thin lens's view through one lens
    point (``Camera.lens_rays``), from ``origin``, its frustum sheared so the
    pinhole pixel (x, y) sees along (x - sx, y - sy): the plane in focus
    lands where the pinhole draws it.
    """
    cam = scene.camera
    f, r, u = cam.basis()
    eye = np.asarray(cam.eye) if lens is None else np.asarray(lens[0], dtype=np.float64)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = r, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    t = cam.tan_half_fov
    aspect = cam.width / cam.height
    projection = np.zeros((4, 4))
    projection[0, 0] = 1.0 / (t * aspect)
    projection[1, 1] = 1.0 / t
    if lens is not None:  # x_ndc = (X / Z + sx) / (t aspect), with Z = -z_view
        projection[0, 2] = -lens[1][0] / (t * aspect)
        projection[1, 2] = -lens[1][1] / t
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


def set_ray_uniforms(program, scene: Scene, near: float, far: float, reversed_z: bool, shift=(0.0, 0.0)) -> None:
    """What raster.frag and raster_lit.frag need to turn window depth into distance along the pixel's unit ray
    (``shift``: a lens view's, see :func:`view_projection`)."""
    cam = scene.camera
    t = cam.tan_half_fov
    aspect = cam.width / cam.height
    # x = ((col + 0.5) / W * 2 - 1) * t * aspect with gl_FragCoord.x = col + 0.5; y likewise, rows from the bottom;
    # a lens view's ray runs along (x - sx, y - sy).
    program["u_pixel"].value = (2.0 * t * aspect / cam.width, t * aspect + shift[0], 2.0 * t / cam.height,
                                t + shift[1])
    program["u_depth"].value = (near * far, far - near, near)
    program["u_reversed"].value = 1.0 if reversed_z else 0.0


def set_culling(ctx, cull: bool) -> None:
    """Cull back faces (the mesh is outward-wound, counter-clockwise seen from outside), or draw every face."""
    if cull:
        ctx.enable(ctx.CULL_FACE)
        ctx.front_face = "ccw"
        ctx.cull_face = "back"
    else:
        ctx.disable(ctx.CULL_FACE)


def face_groups(faces: np.ndarray) -> np.ndarray:
    """A level's ``faces`` (``meshes.build_gpu_mesh``) in four groups, face k of every tetrahedron in group k, (4 * 4**n, 3) int32.

    Within a group all faces share one normal, ``FACE_NORMALS[k]``, so each
    group is one draw with its normal's code as a uniform (no geometry
    shader, no primitive id). Within a group the faces keep the mesh's
    (hierarchical) order, which keeps llvmpipe's vertex cache warm: sorting
    each group by plane offset, so that the faces the eye sees the front of
    form a prefix to draw alone (culling on the host), measured slower than
    drawing it whole with GL's culling. Not cached: a kept renderer holds
    the grouped buffer on the GPU, so a one-shot frame pays for grouping.
    """
    return np.ascontiguousarray(faces.reshape(-1, 4, 3).transpose(1, 0, 2)).reshape(-1, 3)


def read_plane(texture, size: tuple, dtype, components: int = 1) -> np.ndarray:
    """One colour attachment read back as (H, W[, C]), rows from the top (GL's rows run from the bottom)."""
    width, height = size
    shape = (height, width) if components == 1 else (height, width, components)
    return np.frombuffer(texture.read(alignment=1), dtype=dtype).reshape(shape)[::-1]
