"""Command line: ``python -m compare render ...``.

Bad input gets one line on stderr and exit code 2; output files appear only
once every requested frame has rendered.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

METHODS = ("raster", "trace", "march")
MESH_METHODS = ("raster", "trace")
VECTOR_OPTIONS = ("--eye", "--target")
MAX_MARCH_LEVEL = 60  # past this the folds act below float64 resolution of the unit cube
MAX_PIXELS = 8192 * 8192


class UsageError(Exception):
    """Bad input: reported as one line and exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _vector(text: str) -> tuple:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected three numbers like 3,2.2,3.8, got {text!r}")
    return values


def _size(text: str) -> tuple:
    try:
        width, height = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT like 600x600, got {text!r}") from None
    if width < 1 or height < 1 or width * height > MAX_PIXELS:
        raise argparse.ArgumentTypeError(f"size must be positive and at most 8192x8192, got {text!r}")
    return width, height


def whole_number(minimum: int, name: str):
    """An argparse type: a whole number >= ``minimum``, refused naming ``name``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be >= {minimum}, got {value}")
        return value

    return parse


_level = whole_number(0, "n")


def _join_vector_values(argv: list[str]) -> list[str]:
    """Turn ``--eye -2,0.5,3`` into ``--eye=-2,0.5,3`` so argparse does not read an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in VECTOR_OPTIONS and i + 1 < len(argv):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene flags shared by every subcommand that renders."""
    from scenes import default_camera

    cam = default_camera()
    parser.add_argument("--n", type=_level, default=6, help="recursion level (default 6)")
    parser.add_argument("--size", type=_size, default=(cam.width, cam.height), help="WIDTHxHEIGHT (default 600x600)")
    parser.add_argument("--eye", type=_vector, default=cam.eye, help="X,Y,Z (default 4.8,1.3,1.6)")
    parser.add_argument("--target", type=_vector, default=cam.target, help="X,Y,Z (default 0,0,0)")
    parser.add_argument("--fov", type=float, default=cam.fov, help="vertical field of view, degrees (default 40)")
    march = parser.add_argument_group("march settings")
    march.add_argument("--eps", type=float, help="hit threshold in pixel footprints (default 0.01)")
    march.add_argument("--max-steps", type=int, help="DE evaluations per ray (default 512)")
    march.add_argument("--step-factor", type=float, help="step multiplier (default 1)")
    march.add_argument("--precision", choices=("float32", "float64"), help="GLSL float or double (default float32)")
    march.add_argument("--shape", choices=("planes", "exact"), help="final tetrahedron distance (default planes)")
    raster = parser.add_argument_group("raster settings")
    raster.add_argument("--near", type=float, help="near clip distance (default: hugs the bounding sphere)")
    raster.add_argument("--depth-format", choices=("float32", "unorm24"), help="depth buffer (default float32, reversed-Z)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m compare", description="Render the Sierpinski tetrahedron three ways and compare.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    render = commands.add_parser("render", help="render frames and write PNG, NPZ and JSON per method")
    render.add_argument("--method", choices=(*METHODS, "all"), default="all")
    add_scene_arguments(render)
    render.add_argument("--out", type=Path, default=Path("out/render"), help="output folder (default out/render)")
    from . import crosscheck, hardcases, report, sweep

    for module in (crosscheck, hardcases, sweep, report):
        COMMANDS.update(module.register(commands))
    return parser


def scene_from_args(args):
    """Validate the scene flags; raises UsageError naming the fix."""
    from scenes import Camera, Scene

    try:
        camera = Camera(eye=args.eye, target=args.target, fov=args.fov, width=args.size[0], height=args.size[1])
        return Scene(n=args.n, camera=camera)
    except ValueError as error:
        raise UsageError(str(error)) from None


def march_settings(args) -> dict:
    from renderers import march

    chosen = {
        "eps": args.eps, "max_steps": args.max_steps, "step_factor": args.step_factor,
        "precision": args.precision, "shape": args.shape,
    }
    try:
        return march.check_settings(**chosen)
    except ValueError as error:
        raise UsageError(str(error)) from None


def raster_settings(args) -> dict:
    settings = {}
    if args.near is not None:
        if not args.near > 0:
            raise UsageError(f"--near must be positive, got {args.near}")
        settings["near"] = args.near
    if args.depth_format is not None:
        settings["depth_format"] = args.depth_format
    return settings


def check_feasible(scene, methods) -> None:
    """Refuse, before any work, what cannot run here: too big a mesh, too deep a fold, no GL."""
    from renderers import gl
    from renderers.meshes import MeshTooLarge, check_fits

    if any(m in MESH_METHODS for m in methods):
        try:
            check_fits(scene.n)
        except MeshTooLarge as error:
            raise UsageError(str(error)) from None
    if "march" in methods and scene.n > MAX_MARCH_LEVEL:
        raise UsageError(f"n = {scene.n} folds below float64 resolution: use n <= {MAX_MARCH_LEVEL}")
    if any(m in ("raster", "march") for m in methods):
        try:
            gl.context()
        except gl.GLUnavailable as error:
            raise UsageError(str(error)) from None


def render_frames(scene, methods, march_kw=None, raster_kw=None, progress=True) -> dict:
    """Render each method in turn, printing a line per frame to stderr."""
    from renderers import march, raster, trace

    renderers = {
        "raster": lambda: raster.render(scene, **(raster_kw or {})),
        "trace": lambda: trace.render(scene),
        "march": lambda: march.render(scene, **(march_kw or {})),
    }
    frames = {}
    for method in methods:
        if progress:
            print(f"{method:>6}: rendering n={scene.n} at {scene.camera.width}x{scene.camera.height} ...", file=sys.stderr, end="", flush=True)
        frames[method] = renderers[method]()
        if progress:
            s = frames[method].stats
            print(f" setup {s['setup_s']:.3f} s, render {s['render_s']:.3f} s", file=sys.stderr)
    return frames


def versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for package in ("moderngl", "embreex", "numpy", "trimesh", "scikit-image"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as info:
            cpu = next(line.split(":", 1)[1].strip() for line in info if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform()}


def frame_record(frame, scene, settings: dict) -> dict:
    """The JSON written beside each frame."""
    from renderers import gl

    gl_info = gl.renderer_info() if frame.method in ("raster", "march") else _gl_info_if_ready()
    cam = scene.camera
    record = {k: v for k, v in frame.stats.items() if k != "settings"}
    record.update(
        method=frame.method,
        settings={
            "n": scene.n, "size": [cam.width, cam.height], "eye": list(cam.eye),
            "target": list(cam.target), "fov": cam.fov, **settings,
        },
        hits=int((frame.status == 1).sum()),
        unresolved=int((frame.status == 2).sum()),
        versions=versions(),
        gl_renderer=gl_info.get("GL_RENDERER"),
        gl_version=gl_info.get("GL_VERSION"),
        machine=machine(),
        date=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    )
    return record


def _gl_info_if_ready() -> dict:
    from renderers import gl

    try:
        return gl.renderer_info()
    except gl.GLUnavailable:
        return {}


def write_outputs(out_dir: Path, files: dict) -> None:
    """Write ``{name: writer(path)}`` into a scratch folder, then move them all into place."""
    out_dir = out_dir.resolve()
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        for name, write in files.items():
            write(scratch / name)
        out_dir.mkdir(exist_ok=True)
        for name in files:
            os.replace(scratch / name, out_dir / name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def frame_files(frame, record) -> dict:
    from skimage.io import imsave

    return {
        f"{frame.method}.png": lambda p: imsave(p, frame.color, check_contrast=False),
        f"{frame.method}.npz": lambda p: np.savez_compressed(open(p, "wb"), **frame.arrays()),
        f"{frame.method}.json": lambda p: p.write_text(json.dumps(record, indent=2, default=_json_default) + "\n"),
    }


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def cmd_render(args) -> int:
    scene = scene_from_args(args)
    methods = METHODS if args.method == "all" else (args.method,)
    march_kw = march_settings(args)
    raster_kw = raster_settings(args)
    check_feasible(scene, methods)
    frames = render_frames(scene, methods, march_kw, raster_kw)
    files = {}
    for method, frame in frames.items():
        settings = {"march": march_kw, "raster": raster_kw}.get(method, {})
        files.update(frame_files(frame, frame_record(frame, scene, settings)))
    write_outputs(args.out, files)
    print(f"wrote {', '.join(sorted(files))} to {args.out}", file=sys.stderr)
    return 0


COMMANDS = {"render": cmd_render}


def main(argv=None) -> int:
    argv = _join_vector_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return COMMANDS[args.command](args)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted; nothing was written", file=sys.stderr)
        return 130
