"""The fold animation's frames (``python -m compare animate --out fold.gif`` calls :func:`make_animation`): the
geometry sphere traced on the GL context by a GLSL marcher of the partial construction DE
(``glsl/construction.glsl``), shaded by ``scenes.shade`` like every renderer's frame; the sliding plane, the
(1,1,1) marker and the caption drawn over them in numpy and PIL, where they are easy to test.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from scenes import Camera, shade

from .timeline import AnimationFrame, timeline

FORMATS = (".gif", ".mp4")
# The default view's direction, from farther away: the mirror copies start
# up to ~4.6 units from the origin and must slide in from the picture's edge.
EYE = (5.7, 1.55, 1.9)
FOV = 40.0
BOUND_RADIUS = 8.0  # every copy lies inside this sphere about the origin
EPS_PIXELS = 0.25   # hit threshold in pixel footprints: an animation needs no 0.01
MAX_STEPS = 256
PLANE_HALF_SIZE = 1.9
PLANE_GRID = 0.5     # world units between the plane's grid lines
PLANE_RGB = np.array([90, 200, 255], dtype=np.float64)
MARKER_RGB = (255, 196, 64)
CAPTION_BACKGROUND = (14, 15, 19)
CAPTION_TEXT = (225, 228, 235)


def construction_source() -> str:
    """Fragment shader source: the level-n DE, the partial step on top, the tracer (``construction.frag``
    and what it includes, through the renderers' shader loader)."""
    from renderers import gl

    return gl.glsl("construction.frag", folders=(("compare.demo", "glsl"), *gl.SOURCE_FOLDERS))


def animation_camera(width: int, height: int) -> Camera:
    """The animation's fixed camera."""
    return Camera(eye=EYE, target=(0.0, 0.0, 0.0), fov=FOV, width=width, height=height)


class ConstructionTracer:
    """Sphere trace :class:`AnimationFrame` geometry on the process's GL context (its thread only).

    Parameters
    ----------
    camera : Camera
        View and image size; compiled once, reused for every frame.
    """

    def __init__(self, camera: Camera):
        from renderers import gl

        self.camera = camera
        self.ctx = gl.context()
        self.program = self.ctx.program(vertex_shader=gl.glsl("fullscreen.vert"), fragment_shader=construction_source())
        self.targets = [self.ctx.texture(camera.size, 4, dtype="f4") for _ in range(2)]
        self.fbo = self.ctx.framebuffer(color_attachments=self.targets)
        self.vao = self.ctx.vertex_array(self.program, [])
        forward, right, up = camera.basis()
        fixed = {"u_eye": camera.eye, "u_forward": tuple(forward), "u_right": tuple(right), "u_up": tuple(up),
                 "u_tan_half_fov": camera.tan_half_fov, "u_size": camera.size,
                 "u_eps": EPS_PIXELS * camera.pixel_angle, "u_radius": BOUND_RADIUS, "u_max_steps": MAX_STEPS}
        for name, value in fixed.items():
            self._set(name, value)

    def _set(self, name, value):
        if name in self.program:  # the compiler drops uniforms it does not use
            self.program[name].value = value

    def trace(self, frame: AnimationFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(depth, status, normal)`` of one frame, as ``renderers.Frame`` has them."""
        for name, value in (("u_levels", frame.levels), ("u_step", frame.step), ("u_scale", frame.scale),
                            ("u_offset", tuple(frame.offsets))):
            self._set(name, value)
        self.fbo.use()
        self.ctx.viewport = (0, 0, *self.camera.size)
        self.vao.render(vertices=3)
        shape = (self.camera.height, self.camera.width, 4)
        hit = np.frombuffer(self.targets[0].read(), dtype=np.float32).reshape(shape)[::-1]
        normal = np.frombuffer(self.targets[1].read(), dtype=np.float32).reshape(shape)[::-1, :, :3]
        return hit[..., 0].copy(), hit[..., 1].astype(np.uint8), normal.copy()

    def release(self) -> None:
        """Free the program, textures and framebuffer (the context stays)."""
        for obj in (self.fbo, *self.targets, self.vao, self.program):
            obj.release()


def _plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane with this unit normal."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(normal[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def overlay_plane(image: np.ndarray, depth: np.ndarray, camera: Camera, normal, offset: float) -> np.ndarray:
    """Draw the square of plane ``dot(p, normal) = offset`` over ``image``: translucent, gridded.

    In front of the surface it is drawn clearly; behind it, faintly (seen
    through), so the viewer can tell where the plane cuts.
    """
    normal = np.asarray(normal, dtype=np.float64)
    eye = np.asarray(camera.eye)
    dirs = camera.directions()
    along = dirs @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (offset - eye @ normal) / along
    points = eye + np.nan_to_num(t, nan=0.0, posinf=0.0, neginf=0.0)[..., None] * dirs
    u, v = _plane_axes(normal)
    local = points - offset * normal
    a, b = local @ u, local @ v
    inside = (t > 0) & (np.abs(a) < PLANE_HALF_SIZE) & (np.abs(b) < PLANE_HALF_SIZE)
    line_width = 0.9 * camera.pixel_angle * np.where(inside, t, 0.0)  # about one pixel, in world units
    near_line = lambda c: np.abs(c / PLANE_GRID - np.round(c / PLANE_GRID)) * PLANE_GRID < line_width
    border = np.maximum(np.abs(a), np.abs(b)) > PLANE_HALF_SIZE - 2 * line_width
    lines = inside & (near_line(a) | near_line(b) | border)
    front = inside & (t < depth)
    alpha = np.select([front & lines, front, inside & lines, inside], [0.8, 0.28, 0.35, 0.08], 0.0)
    blended = image * (1.0 - alpha[..., None]) + PLANE_RGB * alpha[..., None]
    return np.round(blended).astype(np.uint8)


def mark_point(image: np.ndarray, camera: Camera, point, radius: float = 3.0) -> np.ndarray:
    """A filled dot at ``point``'s pixel (an annotation: drawn on top, never hidden)."""
    forward, right, up = camera.basis()
    offset = np.asarray(point, dtype=np.float64) - np.asarray(camera.eye)
    z = offset @ forward
    if z <= 0:
        return image
    x = (offset @ right) / (z * camera.tan_half_fov * camera.width / camera.height)
    y = (offset @ up) / (z * camera.tan_half_fov)
    col, row = (x + 1) / 2 * camera.width - 0.5, (1 - y) / 2 * camera.height - 0.5
    rows, cols = np.ogrid[:camera.height, :camera.width]
    disc = (rows - row) ** 2 + (cols - col) ** 2 <= radius ** 2
    out = image.copy()
    out[disc] = MARKER_RGB
    return out


def caption_band(width: int, lines: tuple) -> np.ndarray:
    """A dark strip with ``lines`` written on it, its height a multiple of 16 (video codecs' blocks)."""
    from PIL import Image, ImageDraw, ImageFont

    size = max(9, round(width / 20))
    while True:  # the largest font at which every line fits the width
        font = ImageFont.load_default(size=size)
        if size <= 7 or all(font.getlength(line) <= width - 8 for line in lines):
            break
        size -= 1
    line_height = size + 3
    height = 16 * math.ceil((len(lines) * line_height + 2) / 16)
    band = Image.new("RGB", (width, height), CAPTION_BACKGROUND)
    draw = ImageDraw.Draw(band)
    top = (height - len(lines) * line_height) // 2
    for i, line in enumerate(lines):
        draw.text((4, top + i * line_height), line, fill=CAPTION_TEXT, font=font)
    return np.asarray(band)


def draw_frame(tracer: ConstructionTracer, frame: AnimationFrame) -> np.ndarray:
    """One finished frame: the traced geometry, the plane or marker, and the caption below."""
    depth, status, normal = tracer.trace(frame)
    image = shade(normal, status)
    plane = frame.plane
    if plane is not None:
        image = overlay_plane(image, depth, tracer.camera, plane[1], plane[2])
    elif frame.step == 1:
        image = mark_point(image, tracer.camera, (1.0, 1.0, 1.0))
    return np.concatenate([image, caption_band(tracer.camera.width, frame.caption)], axis=0)


def mp4_unavailable() -> str | None:
    """Why an .mp4 cannot be written here, or None when it can."""
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as error:
        return f"writing .mp4 needs imageio-ffmpeg ({type(error).__name__}): pip install imageio-ffmpeg, or write a .gif"
    return None


def write_gif(path: Path, images: list, durations_ms: list) -> None:
    """An endlessly looping GIF, each frame shown for its own duration."""
    import imageio.v3 as iio

    iio.imwrite(path, np.stack(images), extension=".gif", duration=durations_ms, loop=0)


def write_mp4(path: Path, images: list, durations_ms: list, fps: float) -> None:
    """An H.264 MP4 at ``fps``: a frame held longer is repeated (video frames have one rate)."""
    import imageio_ffmpeg

    height, width = images[0].shape[:2]
    writer = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, codec="libx264",
                                         pix_fmt_out="yuv420p", macro_block_size=1, quality=7,
                                         output_params=["-movflags", "+faststart"])
    writer.send(None)  # start ffmpeg
    try:
        for image, duration in zip(images, durations_ms):
            for _ in range(max(1, round(duration * fps / 1000.0))):
                writer.send(np.ascontiguousarray(image))
    finally:
        writer.close()


def _even(image: np.ndarray) -> np.ndarray:
    """Pad to even width and height (yuv420p halves both)."""
    h, w = image.shape[:2]
    return np.pad(image, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def render_frames(n: int, width: int, height: int, frames_per_step: int, fps: float, progress=None):
    """Every finished frame and its duration: ``(images, durations_ms)``.

    ``progress(done, total)`` is called after each frame.
    """
    frames = timeline(n, frames_per_step, fps)
    tracer = ConstructionTracer(animation_camera(width, height))
    images = []
    try:
        for frame in frames:
            images.append(draw_frame(tracer, frame))
            if progress:
                progress(len(images), len(frames))
    finally:
        tracer.release()
    return images, [frame.duration_ms for frame in frames]


def print_progress(done: int, total: int) -> None:
    """One stderr line per 10 frames, and one at the end."""
    if done % 10 == 0 or done == total:
        print(f"animate: frame {done}/{total}", file=sys.stderr, flush=True)


def make_animation(out: Path, n: int = 3, size: tuple = (240, 240), fps: float = 12.0,
                   frames_per_step: int = 6, progress=print_progress) -> dict:
    """Render the fold animation to ``out`` (.gif or .mp4), written whole or not at all.

    The file is written to a temporary name in the same folder and moved
    into place with ``os.replace`` once complete, so an interrupted run
    leaves no half-written ``out``. Returns ``{"frames", "size", "bytes", "seconds"}``.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"out must end in {' or '.join(FORMATS)}, got {str(out)!r}")
    start = time.perf_counter()
    images, durations = render_frames(n, size[0], size[1], frames_per_step, fps, progress)
    handle, scratch = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=suffix, dir=out.parent if str(out.parent) else ".")
    os.close(handle)
    try:
        if suffix == ".gif":
            write_gif(Path(scratch), images, durations)
        else:
            write_mp4(Path(scratch), [_even(image) for image in images], durations, fps)
        os.chmod(scratch, 0o666 & ~_umask())  # mkstemp makes it private; the result is an ordinary file
        os.replace(scratch, out)
    finally:
        if os.path.exists(scratch):
            os.unlink(scratch)
    return {"frames": len(images), "size": images[0].shape[1::-1], "bytes": out.stat().st_size,
            "seconds": time.perf_counter() - start}
