"""``render`` (frames of each method) and ``mesh`` (the level-n mesh for Blender or MeshLab)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from renderers import METHODS, OURS, render_each

from ..io import json_text, machine, now, versions, write_outputs
from . import args as a

FRAME_FILES = ("png", "npz", "json")
MESH_FORMATS = (".ply", ".glb", ".obj", ".stl")


def register(commands) -> dict:
    render = commands.add_parser("render", help="render frames and write PNG, NPZ and JSON per method")
    render.add_argument("--method", choices=(*METHODS, "all"), default="all",
                        help="one method, or all (raster, trace and march; default)")
    from scenes import view_camera

    a.add_scene_arguments(render, view_camera())
    a.add_effect_arguments(render)
    render.add_argument("--out", type=a.out_dir, default=Path("out/render"), help="output folder (default out/render)")

    mesh = commands.add_parser("mesh", help="write the level-n mesh (.ply, .glb, .obj, .stl) through trimesh")
    mesh.add_argument("--n", type=a.level, default=4, help="recursion level (default 4)")
    mesh.add_argument("--out", type=Path, required=True, help="file to write: level.ply, level.glb, level.obj or level.stl")
    return {"render": cmd_render, "mesh": cmd_mesh}


def frame_record(frame, scene, settings: dict) -> dict:
    """The JSON written beside each frame."""
    from renderers import gl
    from scenes.status import HIT, UNRESOLVED

    try:
        gl_info = gl.renderer_info()
    except gl.GLUnavailable:
        gl_info = {}
    cam = scene.camera
    record = {k: v for k, v in frame.stats.items() if k != "settings"}
    record.update(
        method=frame.method,
        settings={"n": scene.n, "size": [cam.width, cam.height], "eye": list(cam.eye),
                  "target": list(cam.target), "fov": cam.fov,
                  "effects": None if scene.effects is None else scene.effects.describe(), **settings},
        hits=int((frame.status == HIT).sum()),
        unresolved=int((frame.status == UNRESOLVED).sum()),
        versions=versions(),
        gl_renderer=gl_info.get("GL_RENDERER"),
        gl_version=gl_info.get("GL_VERSION"),
        machine=machine(),
        date=now(),
    )
    return record


def frame_files(frame, scene, record) -> dict:
    """``{name: writer}`` of one frame's PNG, NPZ (with its scene: ``check --frame`` reads it) and JSON."""
    from skimage.io import imsave

    from ..npz import save_frame

    def write_npz(path):
        with open(path, "wb") as file:
            save_frame(file, frame, scene)

    return {
        f"{frame.method}.png": lambda p: imsave(p, frame.color, check_contrast=False),
        f"{frame.method}.npz": write_npz,
        f"{frame.method}.json": lambda p: p.write_text(json_text(record)),
    }


def stale_frame_files(out_dir: Path, keep: dict) -> list[Path]:
    """Frame files of other methods left in ``out_dir`` by an earlier render (to remove)."""
    if not out_dir.is_dir():
        return []
    return [out_dir / f"{m}.{ext}" for m in METHODS for ext in FRAME_FILES
            if f"{m}.{ext}" not in keep and (out_dir / f"{m}.{ext}").exists()]


def scenes_by_method(scene, methods, every: bool) -> tuple[dict, dict]:
    """Each method's scene and the effects it leaves out: with ``--method all`` a method draws the
    effects it can (the rest are named); one method asked for an effect it cannot draw is refused."""
    from dataclasses import replace

    from renderers.registry import check_effects, drawable_effects

    scenes, skipped = {}, {}
    for method in methods:
        try:
            if not every:
                check_effects(method, scene.effects)  # says why, and who can
            effects, skipped[method] = drawable_effects(method, scene.effects)
        except ValueError as error:
            raise a.UsageError(str(error)) from None
        scenes[method] = replace(scene, effects=effects)
    return scenes, skipped


def cmd_render(args) -> int:
    scene = a.scene_from_args(args)
    methods = OURS if args.method == "all" else (args.method,)
    a.check_settings_apply(args, methods, scene.effects)
    settings = a.settings_from_args(args)
    a.check_writable(args.out)
    scenes, skipped = scenes_by_method(scene, methods, args.method == "all")
    a.warn_eye(scene)
    for method in methods:
        a.check_feasible(scenes[method], (method,), settings)
    frames = {}
    for method in methods:
        for name, why in skipped[method].items():
            print(f"{method:>6}: without {name} ({why})", file=sys.stderr)
        with a.progress_printer(scenes[method], settings) as progress:
            frames.update(render_each((method,), scenes[method], settings, progress=progress))
    files = {}
    for method, frame in frames.items():
        record = frame_record(frame, scenes[method], settings.get(method, {}))
        record["effects_left_out"] = skipped[method]
        files.update(frame_files(frame, scenes[method], record))
    write_outputs(args.out, files)
    for stale in stale_frame_files(args.out, files):
        stale.unlink()  # another method's frame from an earlier run: the folder holds one run only
    print(f"wrote {', '.join(sorted(files))} to {args.out}", file=sys.stderr)
    return 0


def cmd_mesh(args) -> int:
    from renderers.meshes import MeshTooLarge, check_fits
    from scenes import sierpinski

    suffix = args.out.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise a.UsageError(f"--out must end in one of {', '.join(MESH_FORMATS)}, got {a.shown(str(args.out))}")
    a.check_name_lengths(args.out)
    a.check_writable(args.out.parent if str(args.out.parent) else Path("."), "the folder of --out")
    if args.out.is_dir():
        raise a.UsageError(f"--out {args.out} is a folder: name a file like level.ply")
    try:
        check_fits(args.n, instead=None)  # the file is the mesh: there is no other way to write it
    except MeshTooLarge as error:
        raise a.UsageError(str(error)) from None
    counts = sierpinski.counts(args.n)
    print(f"mesh: level {args.n}, {counts['triangles']:,} triangles, {counts['vertices']:,} vertices (about "
          f"{sierpinski.build_peak_bytes(args.n) / 2**30:.2g} GiB to build) ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    with a.Ticker("mesh building and writing"):
        mesh = sierpinski.mesh(args.n)
        name = args.out.name
        write_outputs(args.out.parent, {name: lambda p: mesh.export(p, file_type=suffix[1:])})
    print(f"wrote {args.out}: level {args.n}, {len(mesh.faces):,} triangles, {len(mesh.vertices):,} vertices "
          f"({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return 0


