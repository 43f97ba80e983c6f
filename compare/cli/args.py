"""argparse pieces every subcommand shares: one-line refusals, value types, scene and settings flags. Every value
is bounded and finite at the door, so no command does work before refusing it. The renderers' settings flags
are made from their declarations (``renderers.registry.declaration``): flag, type, range, choices and help
come from the one ``Setting`` each, so the command line cannot drift from what the renderer accepts.
"""
from __future__ import annotations

import argparse
import os
import re
import tempfile
from pathlib import Path

from .. import values
from ..values import shown  # noqa: F401  (the commands echo what was typed through it)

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
    check_name_lengths(resolved, what)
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


def check_name_lengths(path: Path, what: str = "--out") -> None:
    """Refuse a path with a name past the file system's limit (NAME_MAX, PATH_MAX), before any work
    (``Path.exists`` of such a path is an OSError)."""
    def limit(name: str, fallback: int) -> int:
        for folder in Path(os.path.abspath(path)).parents:  # the limit of the deepest folder that exists
            try:
                return os.pathconf(folder, name)
            except (OSError, ValueError):
                continue
        return fallback

    longest, whole = limit("PC_NAME_MAX", 255), limit("PC_PATH_MAX", 4096)
    too_long = [part for part in Path(os.path.abspath(path)).parts if len(os.fsencode(part)) > longest]
    if too_long:
        raise UsageError(f"{what} has a name of {len(os.fsencode(too_long[0])):,} bytes, past this file system's "
                         f"{longest}: pick a shorter name")
    if len(os.fsencode(os.path.abspath(path))) >= whole:
        raise UsageError(f"{what} is {len(os.fsencode(os.path.abspath(path))):,} bytes long, past this file "
                         f"system's {whole}: pick a shorter path")


def add_scene_arguments(parser: argparse.ArgumentParser, camera=None) -> None:
    """The scene flags shared by every subcommand that renders (camera defaults from ``camera``,
    else the cross-check's ``scenes.default_camera``)."""
    from scenes import default_camera
    from scenes.camera import MAX_FOV

    cam = camera or default_camera()
    parser.add_argument("--n", type=level, default=6, help="recursion level, 0..48 (default 6)")
    parser.add_argument("--size", type=size, default=(cam.width, cam.height), help="WIDTHxHEIGHT (default 600x600)")
    parser.add_argument("--eye", type=vector, default=cam.eye, help=f"X,Y,Z (default {','.join(f'{v:g}' for v in cam.eye)})")
    parser.add_argument("--target", type=vector, default=cam.target,
                        help=f"X,Y,Z (default {','.join(f'{v:g}' for v in cam.target)})")
    parser.add_argument("--fov", type=_typed(values.fov("--fov")), default=cam.fov,
                        help=f"vertical field of view, degrees, in (0, {MAX_FOV:g}) (default {cam.fov:g})")
    _add_setting_flags(parser, effects=False)


def _declared_flags(effects: bool):
    """``(method, [Setting, ...])`` of our techniques: the settings the command line offers, of every scene
    (``effects=False``) or of the effects' variants (``effects=True``)."""
    from renderers import OURS
    from renderers.registry import declaration

    for method in OURS:
        chosen = [s for s in declaration(method) if s.cli and bool(s.effects) == effects]
        if chosen:
            yield method, chosen


def _add_setting_flags(parser: argparse.ArgumentParser, effects: bool) -> None:
    """One flag per declared setting: a group per technique, or one "effect settings" group."""
    group = parser.add_argument_group("effect settings") if effects else None
    offered = list(parser.get_default("setting_flags") or ())
    for method, chosen in _declared_flags(effects):
        target = group or parser.add_argument_group(f"{method} settings")
        for setting in chosen:
            target.add_argument(setting.flag, dest=setting.name, help=setting_help(setting), **_flag_kind(setting))
            offered.append(setting.name)
    parser.set_defaults(setting_flags=tuple(offered))  # what check_settings_apply judges (not a command's own --seed)


def setting_help(setting) -> str:
    """``--help``'s line for a setting: what it does, then :meth:`Setting.describe` (range and default)."""
    return f"{setting.help}: {setting.describe()}".replace("%", "%%")


def _flag_kind(setting) -> dict:
    """argparse's choices for a choice of words; else a type that parses and checks the number as the setting does."""
    if setting.choices and setting.kind is str:
        return {"choices": setting.choices}
    return {"type": _typed(lambda text: setting.parse(text, setting.flag)), "metavar": setting.name.upper()}


def add_effect_arguments(parser: argparse.ArgumentParser) -> None:
    """``--effects`` and the settings of each technique's effect variants."""
    from scenes import effects

    parser.add_argument("--effects", type=_typed(effects.parse), default=None, metavar="LIST",
                        help="render seed 001's lit scene (point light, ground) with these effects, comma-"
                             "separated: light; lights:K (1..4); shadows; soft-shadows; ao; glow; orbit-trap; "
                             "reflections:D (0..6; raster by screen-space approximation, one bounce); "
                             "refraction:D[@IOR] (0..6, IOR 1..3; trace, march); dof:A@F[xS] (thin lens of radius A "
                             "focused at F, S lens samples); repeat:C (C copies, a square number). Default: the bare "
                             "scene the cross-check judges")
    _add_setting_flags(parser, effects=True)


def scene_from_args(args):
    """The Scene the flags describe; raises UsageError naming the fix."""
    from scenes import Camera, Scene, default_camera

    width, height = args.size or default_camera().size
    try:
        camera = Camera(eye=args.eye, target=args.target, fov=args.fov, width=width, height=height)
        return Scene(n=args.n, camera=camera, effects=getattr(args, "effects", None))
    except ValueError as error:
        raise UsageError(str(error)) from None


def check_settings_apply(args, methods, effects, what: str | None = None) -> None:
    """Refuse a settings flag that nothing chosen uses, from the declarations: one of a technique not in
    ``methods`` (``what`` names the choice; default ``--method ...``), or one of an effect that ``effects``
    (a ``scenes.effects.Effects`` or None) does not switch on."""
    from renderers import OURS
    from renderers.registry import declaration

    on = set(effects.names()) if effects is not None else set()
    chosen = what or f"--method {', '.join(methods)}"
    for method in OURS:
        for setting in declaration(method):
            if setting.name not in getattr(args, "setting_flags", ()) or getattr(args, setting.name, None) is None:
                continue
            if method not in methods:
                fix = "" if what else f", or pass --method {method}"
                raise UsageError(f"{setting.flag} is a setting of {method} and does not apply to {chosen}: "
                                 f"leave it out{fix}")
            if setting.effects and not on & set(setting.effects):
                raise UsageError(f"{setting.flag} applies only with --effects {' or '.join(setting.effects)}: "
                                 f"add that to --effects, or leave {setting.flag} out")


def settings_from_args(args) -> dict:
    """Per-method settings from the flags, each validated by its method: ``{method: settings}``."""
    from renderers import OURS, check_settings
    from renderers.registry import declaration

    out = {}
    for method in OURS:  # a flag the command does not have (the effects' ones) is left to the default
        given = {s.name: getattr(args, s.name) for s in declaration(method)
                 if s.cli and getattr(args, s.name, None) is not None}
        try:
            out[method] = check_settings(method, **given)
        except ValueError as error:
            raise UsageError(str(error)) from None
    return out


def need_gl() -> None:
    """Refuse, before any work, a command that draws when no OpenGL context can be made here."""
    from renderers import gl

    try:
        gl.context()
    except gl.GLUnavailable as error:
        raise UsageError(str(error)) from None


def warn_eye(scene) -> None:
    """One line on stderr when the eye lies on or in the solid (the frame is still rendered)."""
    import sys

    from scenes.scene import eye_on_or_in_solid

    where = eye_on_or_in_solid(scene)
    if where:
        eye = ",".join(f"{v:g}" for v in scene.camera.eye)
        place = "inside the" if where == "inside" else "on the surface of the"
        print(f"warning: the eye {eye} lies {place} level-{scene.n} solid: rays start {where} it, so the methods "
              "disagree (depth 0, misses or unresolved pixels); move the eye outside the object", file=sys.stderr)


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


def stage_printer(start: float):
    """A ``progress(text)`` callback: each stage on stderr with the seconds since ``start`` (``time.perf_counter``)."""
    import sys
    import time

    def show(text: str) -> None:
        print(f" [{time.perf_counter() - start:6.1f} s] {text} ...", file=sys.stderr, flush=True)

    return show


class Ticker:
    """While a block runs: after the first ``first_s`` seconds, a line on stderr saying how long ``what`` has taken
    so far, then again after twice as long each time up to every ``every_s`` (a thread; the work is not touched)."""

    def __init__(self, what: str, first_s: float = 1.0, every_s: float = 30.0):
        import threading

        self.what, self.first_s, self.every_s = what, first_s, every_s
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        import sys
        import time

        start, wait = time.perf_counter(), self.first_s
        while not self._done.wait(wait):
            print(f"        ... {self.what}: {time.perf_counter() - start:.0f} s so far", file=sys.stderr, flush=True)
            wait = min(2 * wait, self.every_s)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._done.set()
        self._thread.join()


class progress_printer:  # noqa: N801  (used as a function: progress=a.progress_printer(scene))
    """A ``renderers.render_each`` progress callback: what each frame will take before it starts (where that can
    be said), its progress past a second, and its times after, on stderr. Use it in a with-block, so a render
    that raises stops its ticker."""

    def __init__(self, scene, settings: dict | None = None):
        self.scene, self.settings, self.ticker = scene, settings or {}, None

    def __call__(self, method, frame) -> None:
        import sys

        from renderers.registry import work_estimate

        cam = self.scene.camera
        if frame is None:
            estimate = work_estimate(method, self.scene, **self.settings.get(method, {}))
            print(f"{method:>6}: rendering n={self.scene.n} at {cam.width}x{cam.height}"
                  f"{f': {estimate}' if estimate else ''} ...", file=sys.stderr, flush=True)
            self.ticker = Ticker(f"{method} rendering").__enter__()
        else:
            self.__exit__()
            s = frame.stats
            print(f"{method:>6}: setup {s['setup_s']:.3f} s, render {s['render_s']:.3f} s", file=sys.stderr)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        if self.ticker is not None:
            self.ticker.__exit__()
            self.ticker = None
