"""Frame files: a Frame written with its scene (:func:`save_frame`), and any ``.npz`` read back held to the size
cap first (:func:`read_frame`). What ``render`` writes (``<method>.npz``) carries, beside the arrays, the
scene it drew (``scene``: :meth:`scenes.Scene.as_record` as JSON, a 0-d text array that loads without pickle)
and the method; ``check --frame`` reads them so a frame is judged on the camera and level it was rendered
with.
"""
from __future__ import annotations

import json
import math
import zipfile
import zlib
from pathlib import Path

import numpy as np

from renderers.frame import MAP_NAMES

from . import inputs
from .values import MAX_SIDE

SCENE_KEY, METHOD_KEY = "scene", "method"
# The arrays a frame file may hold (what a Frame writes, and color), and its two texts.
ARRAY_KEYS = ("depth", "status", "normal", "color", "steps", *MAP_NAMES)
MEMBERS = (*ARRAY_KEYS, SCENE_KEY, METHOD_KEY)
MAX_TEXT_BYTES = 1 << 20
# A full-size frame of every array above: 8192 x 8192 x (4 depth + 1 status + 12 normal + 3 color + 4 steps
# + 4 x 5 maps) bytes at float32 is 2.8 GiB; float64 arrays are let in too, so twice that, and no more.
MAX_ARRAY_BYTES = 2 * MAX_SIDE * MAX_SIDE * (4 + 1 + 12 + 3 + 4 + 4 * len(MAP_NAMES))
# Plain numbers only: bool, integers, floats (no void, text, complex, object or datetime arrays).
NUMERIC_KINDS = "biuf"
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

    It takes any path a user may pass and refuses, naming the fix, before it loads a byte of array data: what
    is not a regular file (a named pipe would block, a folder cannot be read), what is not an ``.npz`` (a
    single ``.npy``, random bytes), members a frame file does not hold (a misspelt ``normals`` would be
    ignored), a member twice, arrays of anything but plain numbers (void, text, complex, Python objects:
    pickles are never loaded), and arrays past the image size cap or, summed over the members, past
    :data:`MAX_ARRAY_BYTES`, whatever the file's own size (a header may declare 10^12 floats; 10000x10000
    zeros compress to half a megabyte). Its scene text is read as bounded JSON
    (:func:`compare.inputs.parse_json`).
    """
    from .checks import frame_from_arrays

    path = Path(path)
    inputs.regular_file(path, "the frame file", 4 * MAX_ARRAY_BYTES, "pass an .npz file (np.savez, or render's <method>.npz)")
    _check_headers(path)
    try:
        with np.load(path, allow_pickle=False) as arrays:
            loaded = {k: arrays[k] for k in arrays.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error) as error:
        raise ValueError(f"cannot read {path} as an .npz of arrays ({type(error).__name__}: "
                         f"{inputs.crop(error, 100)}): save it again with np.savez") from None
    record, method = _text(loaded, SCENE_KEY), _text(loaded, METHOD_KEY)
    if record is not None:
        record = inputs.parse_json(record, f"{path}'s {SCENE_KEY!r}")
        if not isinstance(record, dict):
            raise ValueError(f"{path}'s {SCENE_KEY!r} holds {inputs.a_kind(record)} where the scene's object goes: "
                             "remove it, or render the frame again")
    frame = frame_from_arrays(loaded, method=method or "yours", content=True)
    return frame, record, method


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
        names = [member.filename.removesuffix(".npy") for member in archive.infolist()]
        unknown = sorted(set(names) - set(MEMBERS), key=str)
        if unknown:
            raise ValueError(f"{path} holds {inputs.crop(repr(unknown[0]), 60)}, which a frame file does not: "
                             f"name your arrays {', '.join(ARRAY_KEYS[:4])} (or {', '.join(ARRAY_KEYS[4:])})")
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise ValueError(f"{path} holds {twice[0]!r} twice: save each array once")
        total = 0
        for member, name in zip(archive.infolist(), names):
            try:
                with archive.open(member) as f:
                    shape, dtype = _header(f)
            except (ValueError, zipfile.BadZipFile, EOFError, OSError, RuntimeError, NotImplementedError, zlib.error):
                raise ValueError(f"{path}'s member {member.filename!r} is not a readable .npy array: "
                                 "save your arrays with np.savez") from None
            _check_array(path, name, shape, dtype)
            total += math.prod(shape) * dtype.itemsize
        if total > MAX_ARRAY_BYTES:
            raise ValueError(f"{path}'s arrays would take {total / 2**30:,.1f} GiB, past a frame's "
                             f"{MAX_ARRAY_BYTES / 2**30:.1f} GiB: save float32 arrays, or render a smaller image")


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
    if name in (SCENE_KEY, METHOD_KEY):
        if len(shape) != 0 or dtype.kind != "U" or dtype.itemsize > MAX_TEXT_BYTES:
            raise ValueError(f"{path}'s {name!r} must be one short text (np.array('...')), got {dtype} {shape}: "
                             "remove it, or render the frame again")
        return
    if dtype.kind not in NUMERIC_KINDS or dtype.itemsize > 8:
        raise ValueError(f"{path}'s {name!r} is of dtype {dtype}: save plain numbers (float32 depth and normal, "
                         "integer status, uint8 color)")
    if len(shape) > 3 or any(side > MAX_SIDE for side in shape[:2]) or (len(shape) == 3 and shape[2] > 4):
        size = "x".join(str(v) for v in shape)
        raise ValueError(f"{path}'s {name!r} is {size} ({math.prod(shape):,} values): frames are at most "
                         f"{MAX_SIDE}x{MAX_SIDE} (H, W) or (H, W, 3); render a smaller image")


def _text(loaded: dict, key: str) -> str | None:
    """The 0-d text array ``key`` (its header held to one short text by :func:`_check_array`), taken out of
    ``loaded``; None when the file has none."""
    return str(loaded.pop(key)) if key in loaded else None
