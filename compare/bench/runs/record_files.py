"""The records a report takes from files (``--bench``, ``--effects``, ``--browser``, a sweep's ``machine.json``), each
read through the guarded door (:mod:`compare.inputs`) and held to its type (:mod:`.records`); :func:`tried` then
builds its report section once into a throwaway document, so a file whose deeper contents are not what the report
reads is refused before any work."""
from __future__ import annotations

from pathlib import Path

from ... import inputs
from .records import BenchRecord, BrowserSweep, EffectsRecord, MachineRecord

BENCH_FIX = "pass the bench.json `python -m compare bench` wrote"
EFFECTS_FIX = "pass the effects.json `python -m compare effects` wrote"
PATH_FIX = "pass the --out folder of `python -m compare path`"
BROWSER_FIX = "pass the JSON the demo page's browser sweep offers (its Download button)"
# What a section may raise on a record whose values are of the wrong kind deeper down.
_UNREADABLE = (KeyError, TypeError, ValueError, IndexError, AttributeError, ZeroDivisionError)


def tried(build, what: str, path, fix: str) -> None:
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
    """A ``bench.json`` of ``python -m compare bench``, held to :class:`BenchRecord`; InputError naming the file and
    the fix."""
    record = inputs.read_json(path, "--bench", BENCH_FIX, kind=dict)
    inputs.typed(record, BenchRecord, f"--bench {inputs.path_text(path)}", BENCH_FIX)
    return record


def read_effects(path) -> dict:
    """An ``effects.json`` of ``python -m compare effects``, held to :class:`EffectsRecord`; InputError naming the
    file and the fix."""
    record = inputs.read_json(path, "--effects", EFFECTS_FIX, kind=dict)
    inputs.typed(record, EffectsRecord, f"--effects {inputs.path_text(path)}", EFFECTS_FIX)
    return record


def read_machine(folder, name: str) -> dict:
    """A sweep folder's ``machine.json`` (``name``), held to :class:`MachineRecord`; InputError naming the file and
    the fix."""
    path = Path(folder) / name
    fix = f"delete {inputs.path_text(path)} (the sweep writes it again), or pass the folder a sweep wrote"
    record = inputs.read_json(path, "the sweep's", fix, kind=dict)
    inputs.typed(record, MachineRecord, f"the sweep's {inputs.path_text(path)}", fix)
    return record


def read_browser(path) -> dict:
    """A browser sweep's JSON (the demo page's download), held to :class:`BrowserSweep`, each run as many frames as
    it says and each technique and level once; InputError naming the file and the fix."""
    where = f"--browser {inputs.path_text(path)}"
    record = inputs.read_json(path, "--browser", BROWSER_FIX, kind=dict)
    sweep = inputs.typed(record, BrowserSweep, where, BROWSER_FIX)
    seen = set()
    for k, run in enumerate(sweep.runs):
        if len(run.frame_ms) != sweep.frames:
            raise inputs.InputError(f"{where}'s 'runs[{k}]' holds {len(run.frame_ms)} frame times where the sweep "
                                    f"says {sweep.frames} frames: {BROWSER_FIX}")
        if (run.technique, run.n) in seen:
            raise inputs.InputError(f"{where} holds {run.technique} at n = {run.n} twice: {BROWSER_FIX}")
        seen.add((run.technique, run.n))
    return record
