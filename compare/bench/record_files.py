"""The records a report takes from files (``--bench``, ``--effects``, ``--path``, a sweep's ``machine.json``), read
through the guarded door and tried before any work.

Each is read by :mod:`compare.inputs` (a regular file within the size cap,
bounded JSON), held to the keys of its kind, and then its report section is
built once into a throwaway document: a file whose deeper contents are not
what the report reads is refused here, naming the file and what went wrong,
instead of failing minutes later inside the report.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from .. import inputs
from .doc import Doc

BENCH_FIX = "pass the bench.json `python -m compare bench` wrote"
EFFECTS_FIX = "pass the effects.json `python -m compare effects` wrote"
PATH_FIX = "pass the --out folder of `python -m compare path`"
BENCH_FIELDS = {"pairs": list, "floors": dict, "machine": dict, "gl": dict}
EFFECTS_FIELDS = {"matrix": list, "repetition": list, "lights": list, "reflections": list, "ray_budget": list,
                  "dof": dict, "costs": dict, "n": int, "size": list, "date": str}
MACHINE_FIELDS = {"cpu": str, "cores": int}
# What a section may raise on a record whose values are of the wrong kind deeper down.
_UNREADABLE = (KeyError, TypeError, ValueError, IndexError, AttributeError, ZeroDivisionError)


def _tried(build, what: str, path, fix: str) -> None:
    """Run ``build()`` (a report section of the record, into a throwaway document); InputError naming the file
    when the record's contents are not what it reads."""
    try:
        build()
    except inputs.InputError:
        raise
    except _UNREADABLE as error:
        detail = inputs.crop(f"{type(error).__name__}: {error}", 100)
        raise inputs.InputError(f"{what} {inputs.path_text(path)} is not a record this code reads ({detail}): "
                                f"{fix}") from None


def read_bench(path) -> dict:
    """A ``bench.json`` of ``python -m compare bench``; InputError naming the file and the fix."""
    from .report import bench_section

    record = inputs.read_json(path, "--bench", BENCH_FIX, kind=dict)
    inputs.require(record, BENCH_FIELDS, f"--bench {inputs.path_text(path)}", BENCH_FIX)
    _tried(lambda: bench_section(Doc(), [record]), "--bench", path, BENCH_FIX)
    return record


def read_effects(path) -> dict:
    """An ``effects.json`` of ``python -m compare effects``; InputError naming the file and the fix."""
    from . import report_effects

    record = inputs.read_json(path, "--effects", EFFECTS_FIX, kind=dict)
    inputs.require(record, EFFECTS_FIELDS, f"--effects {inputs.path_text(path)}", EFFECTS_FIX)
    _tried(lambda: (report_effects.section(Doc(), record), report_effects.findings(record)), "--effects", path,
           EFFECTS_FIX)
    return record


def read_path_runs(path_dir) -> list[dict]:
    """The finished runs of a camera-path results folder, its section tried; InputError naming the folder."""
    from . import report_path

    runs = report_path.load(path_dir)
    with tempfile.TemporaryDirectory() as scratch:
        _tried(lambda: report_path.section(Doc(), runs, Path(scratch)), "--path", path_dir, PATH_FIX)
    return runs


def read_machine(folder, name: str) -> dict:
    """A sweep folder's ``machine.json`` (``name``); InputError naming the file and the fix."""
    path = Path(folder) / name
    fix = f"delete {inputs.path_text(path)} (the sweep writes it again), or pass the folder a sweep wrote"
    return inputs.require(inputs.read_json(path, "the sweep's", fix, kind=dict), MACHINE_FIELDS,
                          f"the sweep's {inputs.path_text(path)}", fix)
