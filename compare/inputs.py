"""The one guarded door for every file and request body the toolkit reads: a file is read only when it is a
regular file within a size cap, JSON parsed only within a nesting bound with no duplicate keys, no NaN or
Infinity and no numbers past what a record holds, and a record held to its msgspec type by :func:`typed`. Every
refusal is an :class:`InputError` (a ValueError) of one line naming the file, the line or key, and what to pass
instead."""
from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path

import msgspec
import numpy as np

MAX_JSON_BYTES = 64 << 20       # a bench, effects, path or spec file is kilobytes; a browser sweep a few MB
MAX_JSONL_BYTES = 512 << 20     # a sweep's results: a few kB a record, tens of thousands of records
MAX_DEPTH = 64                  # our records nest at most 8 deep
MAX_INT_DIGITS = 40             # the widest integer a record holds is a byte count or a seed
_OPEN = np.zeros(256, np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1


class InputError(ValueError):
    """A file or body that is not what it should be: one line naming it and the fix."""


def crop(text: str, limit: int = 300) -> str:
    """The first line of ``text``, cut to ``limit`` characters (an error line fits a screen)."""
    line = str(text).splitlines()[0] if str(text) else ""
    if len(line) <= limit:
        return line
    tail = f"... ({len(line):,} characters)"
    return line[: max(limit - len(tail), 0)] + tail


def _kind(mode: int) -> str:
    return ("a folder" if stat.S_ISDIR(mode) else "a named pipe" if stat.S_ISFIFO(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "not a regular file")


def regular_file(path, what: str, limit: int, fix: str) -> int:
    """The size of ``path`` in bytes; InputError unless it is a regular file of at most ``limit`` bytes.

    Only a regular file: a named pipe would block, a device never ends, a folder cannot be read. The size is
    read from the file system before anything is. ``what`` names the input (``"--specs"``), ``fix`` says what
    to pass instead.
    """
    try:
        info = os.stat(path)
    except OSError as error:
        raise InputError(f"{what} {path}: cannot read it ({error.strerror}): {fix}") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{what} {path} is {_kind(info.st_mode)}, not a file: {fix}")
    if info.st_size > limit:
        raise InputError(f"{what} {path} is {info.st_size:,} bytes, past the {limit:,} such a file can be: {fix}")
    return info.st_size


def read_bytes(path, what: str, limit: int, fix: str) -> bytes:
    """The bytes of a regular file within ``limit`` (see :func:`regular_file`); read at most ``limit + 1``
    bytes, so a file that grows while read is refused too."""
    regular_file(path, what, limit, fix)
    try:
        with open(path, "rb") as file:
            data = file.read(limit + 1)
    except OSError as error:
        raise InputError(f"{what} {path}: cannot read it ({error.strerror}): {fix}") from None
    if len(data) > limit:
        raise InputError(f"{what} {path} grew past {limit:,} bytes while read: {fix}")
    return data


def depth(data: bytes) -> int:
    """How deep the arrays and objects of the JSON text ``data`` nest (brackets inside strings not counted)."""
    codes = np.frombuffer(data, np.uint8)
    quotes = np.flatnonzero(codes == ord('"'))
    if b"\\" in data:  # a quote opens or closes a string unless an odd run of backslashes stands before it
        quotes = np.array([q for q in quotes.tolist() if _backslashes_before(data, q) % 2 == 0], np.int64)
    brackets = np.flatnonzero(_OPEN[codes])
    outside = brackets[np.searchsorted(quotes, brackets) % 2 == 0]
    steps = _OPEN[codes[outside]].astype(np.int64)
    return int(np.cumsum(steps, dtype=np.int64).max(initial=0))


def _backslashes_before(data: bytes, at: int) -> int:
    start = at
    while start > 0 and data[start - 1] == 0x5C:
        start -= 1
    return at - start


def _no_duplicates(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise InputError(f"the key {crop(key, 60)!r} appears twice in one object: keep one")
        out[key] = value
    return out


def _integer(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise InputError(f"an integer of {len(text.lstrip('-')):,} digits: records hold at most {MAX_INT_DIGITS}")
    return int(text)


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise InputError(f"the number {crop(text, 40)} is past a float's range: write a finite number")
    return value


def _constant(name: str):
    raise InputError(f"{name} is not a JSON number: write a finite number, or the string \"inf\"")


FILE_FIX = "pass the file the toolkit wrote"


def parse_json(data: bytes | str, where: str, max_depth: int = MAX_DEPTH, fix: str = FILE_FIX):
    """The value of the JSON text ``data``, or InputError naming ``where`` (a file, a file's line, a body) and
    ``fix``, what to send instead.

    The nesting is scanned before the parser recurses (at most ``max_depth``); keys may not repeat, NaN and
    Infinity are refused, integers hold at most :data:`MAX_INT_DIGITS` digits and floats must stay finite."""
    raw = data.encode() if isinstance(data, str) else data
    deepest = depth(raw)
    if deepest > max_depth:
        raise InputError(f"{where} nests {deepest:,} deep, past the {max_depth} a record can: {fix}")
    try:
        text = raw.decode("utf-8")
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_integer, parse_float=_finite,
                          parse_constant=_constant)
    except InputError as error:
        raise InputError(f"{where}: {error}") from None
    except UnicodeDecodeError as error:
        raise InputError(f"{where} is not UTF-8 text (byte {error.start}): {fix}") from None
    except (ValueError, RecursionError) as error:
        raise InputError(f"{where} is not JSON ({crop(error, 120)}): {fix}") from None


def read_json(path, what: str, fix: str, kind: type | None = None, limit: int = MAX_JSON_BYTES):
    """The JSON value of the file ``path`` through the guarded door; of type ``kind`` when given."""
    value = parse_json(read_bytes(path, what, limit, fix), f"{what} {path}", fix=fix)
    if kind is not None and not isinstance(value, kind):
        raise InputError(f"{what} {path} holds {a_kind(value)} where {a_kind(kind())} goes: {fix}")
    return value


def read_json_lines(path, what: str, fix: str, limit: int = MAX_JSONL_BYTES) -> list[tuple[int, dict]]:
    """``[(line number, object)]`` of a JSON-lines file through the guarded door (:func:`parse_json_lines`)."""
    return parse_json_lines(read_bytes(path, what, limit, fix), f"{what} {path}", fix)


def parse_json_lines(data: bytes, where: str, fix: str) -> list[tuple[int, dict]]:
    """``[(line number, object)]`` of JSON-lines text, every line an object; blank lines skipped.

    A line that is not JSON, or not an object, is refused naming ``where`` and its number.
    """
    out = []
    for number, line in enumerate(data.split(b"\n"), start=1):
        if not line.strip():
            continue
        value = parse_json(line, f"{where} line {number}", fix=fix)
        if not isinstance(value, dict):
            raise InputError(f"{where} line {number} holds {a_kind(value)} where an object goes: {fix}")
        out.append((number, value))
    return out


def _json_type(value) -> str:
    return {dict: "object", list: "list", str: "string", bool: "true or false", int: "number",
            float: "number", type(None): "null"}.get(type(value), type(value).__name__)


def _a(kind: str) -> str:
    return kind if kind in ("null", "true or false") else ("an " if kind[0] in "aeiou" else "a ") + kind


def a_kind(value) -> str:
    """What JSON ``value`` is, with its article: "a list", "an object", "a string", "null"."""
    return _a(_json_type(value))


def typed(value, kind, where: str, fix: str):
    """``value`` (parsed JSON) converted to the msgspec type ``kind``, strictly (no string taken for a number, no
    true for 1); InputError naming ``where``, the key's path in the record (``'spec.n'``, ``'size[1]'``), what it
    must be and what it holds otherwise."""
    try:
        return msgspec.convert(value, kind, strict=True)
    except msgspec.ValidationError as error:
        raise InputError(_refusal(str(error), value, msgspec.inspect.type_info(kind), where, fix)) from None


_AT = re.compile(r"^(?P<what>.*?)(?: - at `\$(?P<path>.*)`)?$")
_STEP = re.compile(r"\.([^.\[]+)|\[(\d+)\]")
_NOTHING = object()


def _refusal(message: str, value, info, where: str, fix: str) -> str:
    """One line for msgspec's ``message`` about ``value`` of the type ``info`` (msgspec.inspect)."""
    found = _AT.match(message)
    what, steps = found["what"], [int(i) if i else key for key, i in _STEP.findall(found["path"] or "")]
    nodes, described = [info], None  # the type at each step; the innermost step whose type says what it must be
    for k, step in enumerate(steps):
        nodes.append(_inner(nodes[-1], step))
        if _description(nodes[-1]):
            described = k + 1
    here = where + (f"'s {_path(steps)!r}" if steps else "")
    field = re.match(r"^Object (missing required|contains unknown) field `(.+)`$", what)
    if field and field[1] == "missing required":
        return f"{here} has no {field[2]!r}: {fix}"
    if field:
        struct = _plain(nodes[-1])
        names = ", ".join(f.encode_name for f in getattr(struct, "fields", ()))
        return f"{here} has an unknown key {crop(field[2], 60)!r} (it holds {names}): {fix}"
    if described is not None:
        steps, node = steps[:described], nodes[described]
        here, expected = where + f"'s {_path(steps)!r}", _description(node)
    else:
        node, expected = nodes[-1], None
    held = _at(value, steps)
    if held is _NOTHING:
        return f"{here} is refused ({crop(message, 120)}): {fix}"
    if expected is None:
        expected = " or ".join(dict.fromkeys(_said(t, held) for t in _members(node)))
    # of another kind: a string, list or object is named by its kind; a number, true, false or null, or a value past a
    # bound or a length, is shown
    kind = ", got `" in what and described is None and isinstance(held, (str, list, dict))
    return f"{here} must be {expected}, got {a_kind(held) if kind else crop(json.dumps(held), 80)}: {fix}"


def _path(steps) -> str:
    return "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in steps).lstrip(".")


def _plain(node):
    while isinstance(node, msgspec.inspect.Metadata):
        node = node.type
    return node


def _description(node) -> str | None:
    return (node.extra_json_schema or {}).get("description") if isinstance(node, msgspec.inspect.Metadata) else None


def _members(node) -> list:
    node = _plain(node)
    if isinstance(node, msgspec.inspect.UnionType):
        return [t for m in node.types for t in _members(m)]
    return [node]


def _inner(node, step):
    """The type one ``step`` (a key or an index) inside ``node``."""
    for member in _members(node):
        if isinstance(member, msgspec.inspect.StructType) and isinstance(step, str):
            return next((f.type for f in member.fields if f.encode_name == step), msgspec.inspect.AnyType())
        if isinstance(member, (msgspec.inspect.ListType, msgspec.inspect.SetType)) and isinstance(step, int):
            return member.item_type
        if isinstance(member, msgspec.inspect.TupleType) and isinstance(step, int):
            return member.item_types[step]
        if isinstance(member, msgspec.inspect.DictType):
            return member.value_type
    return msgspec.inspect.AnyType()


def _at(value, steps):
    for step in steps:
        try:
            value = value[step]
        except (KeyError, IndexError, TypeError):
            return _NOTHING
    return value


def _said(node, value) -> str:
    """What a value of the type ``node`` is, in words, with its bounds."""
    i = msgspec.inspect
    if isinstance(node, (i.IntType, i.FloatType)):
        bounded = (node.ge, node.gt, node.le, node.lt) != (None,) * 4
        word = "a whole number" if isinstance(node, i.IntType) and (bounded or isinstance(value, float)) else "a number"
        if node.ge is not None and node.le is not None:
            return f"{word} from {node.ge} to {node.le}"
        bounds = [f"{op} {v}" for op, v in ((">=", node.ge), (">", node.gt), ("<=", node.le), ("<", node.lt))
                  if v is not None]
        return " ".join([word, " and ".join(bounds)]).strip()
    if isinstance(node, (i.ListType, i.TupleType)):
        length = (len(node.item_types) if isinstance(node, i.TupleType)
                  else node.min_length if node.min_length == node.max_length else None)
        return "a list" + (f" of {length}" if length is not None else "")
    if isinstance(node, i.LiteralType):
        return "one of " + ", ".join(json.dumps(v) for v in node.values)
    return {i.StrType: "a string", i.BoolType: "true or false", i.NoneType: "null", i.DictType: "an object",
            i.StructType: "an object"}.get(type(node), "what its type says")


def path_text(path) -> str:
    """``path`` as shown in an error line: cropped, so a 100,000-character name does not fill the screen."""
    return crop(str(Path(path)), 160)
