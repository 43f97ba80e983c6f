"""argparse pieces every subcommand shares: one-line refusals, value types, scene and settings flags.

Every value is bounded and finite at the door, so no command does work before
refusing it.
"""
from __future__ import annotations

import argparse
import os
import re
import tempfile
from pathlib import Path

from .. import values

# march: DE evaluations per ray. llvmpipe cuts loops short (see renderers.march).
NEGATIVE_NUMBER = re.compile(r"^-\.?\d")


class UsageError(Exception):
    """Bad input: reported as one line and exit code 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises UsageError instead of printing usage and exiting."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)  # --ey must not silently mean --eye
        super().__init__(*args, **kwargs)

    def error(self, message):
        raise UsageError(message)


def join_negative_values(argv: list[str]) -> list[str]:
    """Turn ``--eye -2,0.5,3`` into ``--eye=-2,0.5,3`` so argparse does not read ``-2,...`` as an option."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg.startswith("--") and "=" not in arg and i + 1 < len(argv) and NEGATIVE_NUMBER.match(argv[i + 1]):
            out.append(f"{arg}={argv[i + 1]}")
            i += 2
        else:
            out.append(arg)
            i += 1
    return out


def _typed(parse):
    """An argparse type from a value parser: its ValueError becomes argparse's error, message kept."""
    def typed(text: str):
        try:
            return parse(text)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    return typed


vector = _typed(values.vector)
size = _typed(values.size)
level = _typed(values.level)
folder_name = _typed(values.folder_name)


def whole_number(minimum: int, name: str, maximum: int | None = None):
    """An argparse type: a whole number in [minimum, maximum] (see :func:`compare.values.whole_number`)."""
    return _typed(values.whole_number(minimum, name, maximum))


def number(name: str, low: float, high: float, low_open: bool = True):
    """An argparse type: a finite number in (low, high] (see :func:`compare.values.number`)."""
    return _typed(values.number(name, low, high, low_open))


def out_dir(text: str) -> Path:
    """An output folder: named, not a file, and writable (checked before any work)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("--out must name a folder, got an empty string")
    return Path(text)


def check_writable(path: Path, what: str = "--out") -> None:
    """Refuse an output folder that is a file, lies under /proc, /sys or /dev, or cannot be written."""
    resolved = Path(os.path.abspath(path))
    if any(resolved.is_relative_to(p) for p in ("/proc", "/sys", "/dev")):
        raise UsageError(f"{what} {path} is under /proc, /sys or /dev: pick a folder on disk")
    if resolved.exists() and not resolved.is_dir():
        raise UsageError(f"{what} {path} is a file, not a folder: pick a folder (it will be created)")
    existing = resolved
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{what} {path} lies under the file {existing}: pick a folder")
    try:
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as error:
        raise UsageError(f"{what} {path} cannot be written ({error.strerror}): pick a folder you can write to") from None


def add_scene_arguments(parser: argparse.ArgumentParser, camera=None) -> None:
    """The scene flags shared by every subcommand that renders (camera defaults from ``camera``,
    else the cross-check's ``scenes.default_camera``)."""
    from scenes import default_camera

    cam = camera or default_camera()
    parser.add_argument("--n", type=level, default=6, help="recursion level, 0..48 (default 6)")
    parser.add_argument("--size", type=size, default=(cam.width, cam.height), help="WIDTHxHEIGHT (default 600x600)")
    parser.add_argument("--eye", type=vector, default=cam.eye, help=f"X,Y,Z (default {','.join(f'{v:g}' for v in cam.eye)})")
    parser.add_argument("--target", type=vector, default=cam.target,
                        help=f"X,Y,Z (default {','.join(f'{v:g}' for v in cam.target)})")
    parser.add_argument("--fov", type=number("--fov", 0, 179.9), default=cam.fov,
                        help="vertical field of view, degrees, in (0, 180) (default 40)")
    march = parser.add_argument_group("march settings")
    march.add_argument("--eps", type=number("--eps", 0, 1e3), help="hit threshold in pixel footprints (default 0.01)")
    march.add_argument("--max-steps", type=whole_number(1, "--max-steps", 1_000_000),
                       help="DE evaluations per ray (default 512)")
    march.add_argument("--step-factor", type=number("--step-factor", 0, 100), help="step multiplier (default 1)")
    march.add_argument("--precision", choices=("float32", "float64"), help="GLSL float or double (default float32)")
    march.add_argument("--shape", choices=("planes", "exact"), help="final tetrahedron distance (default planes)")
    from renderers.march.budget import min_of_n_max_level
    from renderers.march.common import DES, STEPPINGS
    from scenes.sierpinski import EDGE_LENGTH

    march.add_argument("--stepping", choices=STEPPINGS,
                       help="step by the DE (sphere tracing; default) or by --fixed-step, the DE only "
                            "testing each sample for a hit (the seeds' fixed march)")
    march.add_argument("--fixed-step", type=number("--fixed-step", 0, 10),
                       help=f"with --stepping fixed: world units a step (the object is {EDGE_LENGTH:.2f} across; "
                            "e.g. 0.01); --max-steps then defaults to enough steps to cross it")
    march.add_argument("--de", choices=DES,
                       help="distance estimator: the n folds (default) or the minimum over the 4**n tetrahedra's "
                            f"plane bounds (the same distance, 4**n work a call; n <= {min_of_n_max_level()})")
    raster = parser.add_argument_group("raster settings")
    raster.add_argument("--near", type=number("--near", 0, 1e6), help="near clip distance (default: hugs the bounding sphere)")
    raster.add_argument("--depth-format", choices=("float32", "unorm24"), help="depth buffer (default float32, reversed-Z)")


# Settings of the effects' variants, by the method that has them.
EFFECT_SETTINGS = {"ao_method": "march", "shadow_map": "raster", "ssao_samples": "raster", "ao_rays": "trace",
                   "shadow_rays": "trace"}


def add_effect_arguments(parser: argparse.ArgumentParser) -> None:
    """``--effects`` and the settings of each technique's effect variants."""
    from scenes import effects

    parser.add_argument("--effects", type=_typed(effects.parse), default=None, metavar="LIST",
                        help="render seed 001's lit scene (point light, ground) with these effects, comma-"
                             "separated: light; lights:K (1..4); shadows; soft-shadows; ao; glow (march); "
                             "orbit-trap (march); reflections:D (0..6; trace, march); repeat:C (C copies, "
                             "a square number). Default: the bare scene the cross-check judges")
    group = parser.add_argument_group("effect settings")
    group.add_argument("--ao-method", choices=("steps", "five-sample"),
                       help="march AO: from the step count (default) or five DE samples along the normal")
    group.add_argument("--ao-rays", type=whole_number(1, "--ao-rays", 4096),
                       help="trace AO: hemisphere rays per hit (default 64)")
    group.add_argument("--shadow-rays", type=whole_number(1, "--shadow-rays", 4096),
                       help="trace soft shadows: rays per hit to the sphere light (default 64)")
    group.add_argument("--shadow-map", type=whole_number(64, "--shadow-map", 8192),
                       help="raster shadows: shadow map texels per side (default 2048)")
    group.add_argument("--ssao-samples", type=whole_number(4, "--ssao-samples", 256),
                       help="raster AO: screen-space samples per pixel (default 16)")


def scene_from_args(args):
    """The Scene the flags describe; raises UsageError naming the fix."""
    from scenes import Camera, Scene, default_camera

    width, height = args.size or default_camera().size
    try:
        camera = Camera(eye=args.eye, target=args.target, fov=args.fov, width=width, height=height)
        return Scene(n=args.n, camera=camera, effects=getattr(args, "effects", None))
    except ValueError as error:
        raise UsageError(str(error)) from None


def settings_from_args(args) -> dict:
    """Per-method settings from the flags, each validated by its method: ``{method: settings}``."""
    from renderers import check_settings

    march = {"eps": args.eps, "max_steps": args.max_steps, "step_factor": args.step_factor,
             "precision": args.precision, "shape": args.shape, "stepping": args.stepping,
             "fixed_step": args.fixed_step, "de": args.de}
    raster = {"near": args.near, "depth_format": args.depth_format}
    trace = {}
    for name, method in EFFECT_SETTINGS.items():  # only where the command has the effects flags
        if getattr(args, name, None) is not None:
            {"march": march, "raster": raster, "trace": trace}[method][name] = getattr(args, name)
    try:
        return {"march": check_settings("march", **{k: v for k, v in march.items() if v is not None}),
                "raster": check_settings("raster", **{k: v for k, v in raster.items() if v is not None}),
                "trace": check_settings("trace", **trace)}
    except ValueError as error:
        raise UsageError(str(error)) from None


def need_gl() -> None:
    """Refuse, before any work, a command that draws when no OpenGL context can be made here."""
    from renderers import gl

    try:
        gl.context()
    except gl.GLUnavailable as error:
        raise UsageError(str(error)) from None


def check_feasible(scene, methods, settings=None) -> None:
    """Refuse, before any work, what cannot run here: too big a mesh, no GL, settings the scene rules out."""
    from renderers import check_feasible as feasible
    from renderers.gl import GLUnavailable
    from renderers.meshes import MeshTooLarge

    for method in methods:
        try:
            feasible(method, scene, **(settings or {}).get(method, {}))
        except (MeshTooLarge, GLUnavailable, ValueError) as error:
            raise UsageError(str(error)) from None


def progress_printer(scene):
    """A ``renderers.render_each`` progress callback: one line per frame on stderr."""
    import sys

    cam = scene.camera

    def show(method, frame):
        if frame is None:
            print(f"{method:>6}: rendering n={scene.n} at {cam.width}x{cam.height} ...", file=sys.stderr, end="", flush=True)
        else:
            s = frame.stats
            print(f" setup {s['setup_s']:.3f} s, render {s['render_s']:.3f} s", file=sys.stderr)

    return show
