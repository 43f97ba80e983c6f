"""Frame files: a Frame written with its scene, and any ``.npz`` read back held to the size cap first.

What ``render`` writes (``<method>.npz``) carries, beside the arrays, the
scene it drew (``scene``: :meth:`scenes.Scene.as_record` as JSON, a 0-d text
array that loads without pickle) and the method; ``check --frame`` reads them
so a frame is judged on the camera and level it was rendered with.

:func:`read_frame` takes any path a user may pass and refuses, naming the fix,
before it loads a byte of array data: what is not a regular file (a named pipe
would block, a folder cannot be read), what is not an ``.npz`` (a single
``.npy``, random bytes), arrays of Python objects (pickles are never loaded),
and arrays past the image size cap whatever the file's own size (a header may
declare 10^12 floats; 10000x10000 zeros compress to half a megabyte).
"""
from __future__ import annotations

import json
import math
import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from .values import MAX_SIDE

SCENE_KEY, METHOD_KEY = "scene", "method"
# Arrays a frame file may hold: depth, status, normal, color, steps and the effect maps, plus the two texts.
MAX_MEMBERS = 32
MAX_TEXT_BYTES = 1 << 20
_NPY_MAGIC = b"\x93NUMPY"


def frame_arrays(frame, scene) -> dict:
    """``{name: array}`` to ``np.savez`` for ``frame`` of ``scene``: its arrays, its scene and its method."""
    return {**frame.arrays(), SCENE_KEY: np.array(json.dumps(scene.as_record())), METHOD_KEY: np.array(frame.method)}


def save_frame(file, frame, scene) -> None:
    """Write ``frame`` of ``scene`` to ``file`` (a path or a binary file) as a compressed ``.npz``."""
    np.savez_compressed(file, **frame_arrays(frame, scene))


def read_frame(path):
    """``(Frame, scene record or None, method or None)`` from an ``.npz`` of your renderer or of ``render``.

    The record is :meth:`scenes.Scene.as_record`'s dict (None when the file
    carries no scene). ValueError naming what is wrong and what to pass, before
    any array is loaded when the file is not an ``.npz`` of plain arrays
    within the size cap, or after (:func:`compare.checks.frame_from_arrays`)
    when a key, shape, dtype or value is wrong.
    """
    from .checks import frame_from_arrays

    path = Path(path)
    _check_regular_file(path)
    _check_headers(path)
    try:
        with np.load(path, allow_pickle=False) as arrays:
            loaded = {k: arrays[k] for k in arrays.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise ValueError(f"cannot read {path} as an .npz of arrays ({type(error).__name__}: {error}): "
                         "save it again with np.savez") from None
    record, method = _text(loaded, SCENE_KEY, path), _text(loaded, METHOD_KEY, path)
    if record is not None:
        try:
            record = json.loads(record)
        except ValueError:
            raise ValueError(f"{path}'s {SCENE_KEY!r} is not the JSON of a scene: remove it, "
                             "or render the frame again") from None
    frame = frame_from_arrays(loaded, method=method or "yours", content=True)
    return frame, record, method


def _check_regular_file(path: Path) -> None:
    try:
        mode = os.stat(path).st_mode
    except OSError as error:
        raise ValueError(f"cannot read {path} ({error.strerror}): pass the path of an .npz file") from None
    if not stat.S_ISREG(mode):
        kind = ("a folder" if stat.S_ISDIR(mode) else "a named pipe" if stat.S_ISFIFO(mode)
                else "a socket" if stat.S_ISSOCK(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else "not a regular file")
        raise ValueError(f"{path} is {kind}, not a file: pass an .npz file (np.savez, or render's <method>.npz)")


def _check_headers(path: Path) -> None:
    """Refuse, from the zip directory and each array's header alone, what is not an npz of small plain arrays."""
    with open(path, "rb") as f:
        head = f.read(len(_NPY_MAGIC))
    if head == _NPY_MAGIC:
        raise ValueError(f"{path} is a single .npy array, not an .npz: save depth and status together, "
                         "e.g. np.savez('mine.npz', depth=depth, status=status, normal=normal)")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError):
        raise ValueError(f"{path} is not an .npz (a zip of .npy arrays): save your arrays with "
                         "np.savez('mine.npz', depth=depth, status=status, normal=normal)") from None
    with archive:
        members = archive.infolist()
        if len(members) > MAX_MEMBERS:
            raise ValueError(f"{path} holds {len(members)} arrays, more than a frame's {MAX_MEMBERS}: "
                             "save depth, status and optionally normal and color")
        for member in members:
            name = member.filename.removesuffix(".npy")
            try:
                with archive.open(member) as f:
                    shape, dtype = _header(f)
            except (ValueError, zipfile.BadZipFile, EOFError, OSError, RuntimeError, NotImplementedError):
                raise ValueError(f"{path}'s member {member.filename!r} is not a readable .npy array: "
                                 "save your arrays with np.savez") from None
            _check_array(path, name, shape, dtype)


def _header(f) -> tuple:
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, _, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        raise ValueError(f"npy format {version}")
    return shape, dtype


def _check_array(path: Path, name: str, shape: tuple, dtype) -> None:
    if dtype.hasobject:
        raise ValueError(f"{path}'s {name!r} holds Python objects, which are never loaded (no pickles): "
                         "save plain numeric arrays")
    if len(shape) == 0:
        if dtype.itemsize > MAX_TEXT_BYTES:
            raise ValueError(f"{path}'s {name!r} is a {dtype.itemsize:,}-byte value: a frame's texts are short")
        return
    if len(shape) > 3 or any(side > MAX_SIDE for side in shape[:2]) or (len(shape) == 3 and shape[2] > 4):
        size = "x".join(str(v) for v in shape)
        raise ValueError(f"{path}'s {name!r} is {size} ({math.prod(shape):,} values): frames are at most "
                         f"{MAX_SIDE}x{MAX_SIDE} (H, W) or (H, W, 3); render a smaller image")


def _text(loaded: dict, key: str, path: Path) -> str | None:
    """The 0-d text array ``key``, taken out of ``loaded``; None when the file has none."""
    if key not in loaded:
        return None
    value = loaded.pop(key)
    if value.ndim != 0 or value.dtype.kind != "U":
        raise ValueError(f"{path}'s {key!r} must be one text (np.array('...')), got {value.dtype} {value.shape}: "
                         "remove it, or render the frame again")
    return str(value)
