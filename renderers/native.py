"""C compiled at first use with the system compiler into a cache, loaded with ctypes (:func:`library`): the route
for trace's kernel (:mod:`renderers.trace.kernel`), raster's small-face pass (:mod:`renderers.raster.small_faces`)
and the bench's Embree floor; shared by the renderers, as :mod:`renderers.gl` is. Where no compiler is found, ``$CC`` is no
compiler, the compile fails or the result does not load, :func:`library` raises :class:`Unavailable` with the
reason and what to do, and the callers fall back to embreex, saying so.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

CACHE_ENV = "SIERPINSKI_NATIVE_CACHE"
# No fused multiply-adds and no fast math: every operation rounds as numpy's does.
FLAGS = ("-O2", "-std=gnu11", "-fPIC", "-shared", "-pthread", "-ffp-contract=off", "-fno-fast-math")
# csrc/kernel.c compiles in about 0.3 s on 2 cores, 50 times that is slow load; a compiler still busy after it is
# stuck (a distcc waiting for its hosts, a wrapper waiting for input) and trace casts through embreex instead.
COMPILE_TIMEOUT_S = 15
# `$CC --version` and loading a library in a child take milliseconds; a CC that is no compiler may never answer.
PROBE_TIMEOUT_S = 5
RECORD_SUFFIX = ".sha256"
# What the child runs: load the library, look up the symbols the caller needs; one line on stderr if either fails.
_LOAD_CHECK = ("import ctypes, sys\n"
               "try:\n    lib = ctypes.CDLL(sys.argv[1])\n"
               "except OSError as error:\n    sys.exit(f'does not load: {error}')\n"
               "missing = [name for name in sys.argv[2:] if not hasattr(lib, name)]\n"
               "if missing:\n    sys.exit('lacks ' + ', '.join(missing))\n")
_LOCK = threading.Lock()


class Unavailable(RuntimeError):
    """Compiled code cannot be had here: the message says why and what to do."""


def cache_dir() -> Path:
    """Where compiled libraries are kept.

    ``$SIERPINSKI_NATIVE_CACHE``, else ``$XDG_CACHE_HOME`` or ``~/.cache`` / ``sierpinski-compare/native``: one
    shared object per source text, compiler and flags (their sha256 in its name). A library is compiled to a
    temporary name, loaded in a short-lived child process (a truncated or corrupt shared object can kill the
    process that maps it with SIGBUS, and so it kills the child), then renamed into place with its own sha256
    recorded beside it (``NAME.so.sha256``), so processes racing to build it are safe. A cached library whose
    bytes do not match that record (cut short by a full disk, overwritten, or without a record) is loaded in a
    child again first; one that fails is removed and compiled again, with a warning on stderr. Every compiler
    call and child is bounded in time.
    """
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sierpinski-compare" / "native"


def _fix() -> str:
    """What to do where the compiler is the problem."""
    if os.environ.get("CC"):
        return "set CC to a C compiler (gcc or clang) or unset it"
    return "install gcc or set CC to a C compiler"


def _run(command: list[str], timeout: float) -> subprocess.CompletedProcess:
    """``command`` run to its end, or its whole process group killed past ``timeout`` (TimeoutExpired) or on an
    interrupt (re-raised).

    A process group of its own, so a compiler driver's children (or a shell script's ``sleep``) die with it
    (subprocess.run kills only the process it started); not a session of its own, so a sweep that kills the
    session of the case calling this ends them too."""
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, errors="replace",
                          process_group=0) as process:
        try:
            out, err = process.communicate(timeout=timeout)
        except BaseException:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
            raise
    return subprocess.CompletedProcess(command, process.returncode, out, err)


@functools.lru_cache(maxsize=4)
def _compiler_identity(compiler: str) -> str:
    """The first line of ``compiler --version``; Unavailable where it fails, says nothing or hangs."""
    try:
        result = _run([compiler, "--version"], PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise Unavailable(f"`{compiler} --version` did not answer within {PROBE_TIMEOUT_S} s: {_fix()}") from None
    except OSError as error:
        raise Unavailable(f"{compiler} cannot be run ({error.strerror}): {_fix()}") from None
    first = result.stdout.strip().splitlines()[:1]
    if result.returncode != 0 or not first:
        raise Unavailable(f"{compiler} is not a C compiler (`{compiler} --version` exited {result.returncode} "
                          f"{'saying ' + repr(first[0][:80]) if first else 'saying nothing'}): {_fix()}")
    return first[0]


def compiler() -> str:
    """The C compiler's path (``$CC``, else ``cc`` or ``gcc`` on PATH); Unavailable if there is none."""
    if os.environ.get("CC"):
        found = shutil.which(os.environ["CC"])
        if not found:
            raise Unavailable(f"CC={os.environ['CC']!r} names no program on PATH: {_fix()}")
        return found
    for name in ("cc", "gcc"):
        found = shutil.which(name)
        if found:
            return found
    raise Unavailable(f"no C compiler on PATH: {_fix()}")


def library(name: str, source: Path, include: tuple[Path, ...] = (), flags: tuple[str, ...] = (),
            symbols: tuple[str, ...] = ()):
    """``source`` compiled (once per text, compiler and flags), checked and loaded: a ``ctypes.CDLL``.

    ``symbols``: the functions the caller will look up, each checked for in the
    child that first loads the library. Raises :class:`Unavailable` saying why
    where no compiler is found, the compile fails or the result does not load.

    Why this route: it needs nothing at install time (``pip install -e .`` stays a pure-Python install, no
    build step that could fail on a fresh clone), no Embree headers (``csrc/embree4.h`` declares the little
    that is used) and no link against embreex's private library (Embree's functions are handed in as pointers
    from the library embreex loaded).
    """
    with _LOCK:
        return _library(name, Path(source), tuple(Path(p) for p in include), tuple(flags), tuple(symbols))


@functools.lru_cache(maxsize=None)
def _library(name: str, source: Path, include: tuple[Path, ...], flags: tuple[str, ...], symbols: tuple[str, ...]):
    cc = compiler()
    command_flags = (*FLAGS, *flags, *(f"-I{p}" for p in include))
    digest = hashlib.sha256()
    digest.update(_compiler_identity(cc).encode())
    digest.update(" ".join(command_flags).encode())
    for path in [source, *sorted(h for p in include for h in p.glob("*.h"))]:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    target = cache_dir() / f"{name}-{digest.hexdigest()[:20]}.so"
    if not (target.exists() and _cached(target, symbols)):
        _compile(cc, source, command_flags, target, symbols)
    try:
        lib = ctypes.CDLL(str(target))
    except OSError as error:
        raise Unavailable(f"compiled {target.name} does not load: {error}") from None
    missing = [symbol for symbol in symbols if not hasattr(lib, symbol)]
    if missing:
        raise Unavailable(f"compiled {target.name} lacks {', '.join(missing)}: delete it from {target.parent}")
    return lib


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _record(library_path: Path, target: Path) -> None:
    """Write ``target``'s record: the sha256 of ``library_path`` (the file that becomes or is ``target``)."""
    record = target.with_name(target.name + RECORD_SUFFIX)
    handle, partial = tempfile.mkstemp(dir=target.parent, prefix=record.name, suffix=".part")
    with os.fdopen(handle, "w") as file:
        file.write(_sha256(library_path) + "\n")
    os.replace(partial, record)


def _cached(target: Path, symbols: tuple[str, ...]) -> bool:
    """Whether the cached ``target`` is whole: its record matches, or it loads in a child (then recorded).

    A damaged one is removed (to be compiled again) with a warning on stderr."""
    record = target.with_name(target.name + RECORD_SUFFIX)
    try:
        if record.read_text().strip() == _sha256(target):
            return True
    except OSError:  # no record yet, or the library went away meanwhile
        pass
    problem = _load_problem(target, symbols)
    try:
        if problem is None:
            _record(target, target)
            return True
        target.unlink(missing_ok=True)
        record.unlink(missing_ok=True)
    except OSError as error:
        raise _unwritable(target.parent, error) from None
    print(f"warning: the cached {target.name} {problem}; removed it from {target.parent}, compiling it again",
          file=sys.stderr)
    return False


def _load_problem(path: Path, symbols: tuple[str, ...]) -> str | None:
    """Why ``path`` cannot be used, from a child process that loads it, or None where it loads with ``symbols``."""
    try:
        result = _run([sys.executable, "-I", "-c", _LOAD_CHECK, str(path), *symbols], PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return f"took over {PROBE_TIMEOUT_S} s to load in a child process"
    if result.returncode < 0:
        return f"is damaged: loading it killed a child process ({signal.Signals(-result.returncode).name})"
    if result.returncode > 0:  # the loader's message names the file by its path: once is enough
        line = (result.stderr.strip().splitlines() or [f"exit code {result.returncode}"])[-1]
        return line.replace(f"{path}: ", "")
    return None


def _compile(cc: str, source: Path, command_flags: tuple[str, ...], target: Path, symbols: tuple[str, ...]) -> None:
    """Compile ``source`` to a temporary name beside ``target``, check it in a child, record it, rename it in."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, partial = tempfile.mkstemp(dir=target.parent, prefix=target.stem, suffix=".part")
        os.close(handle)
    except OSError as error:
        raise _unwritable(target.parent, error) from None
    try:
        _run_compiler(cc, [*command_flags, str(source), "-o", partial, "-lm"], source)
        problem = _load_problem(Path(partial), symbols)
        if problem:
            raise Unavailable(f"{cc} ran on {source.name} without an error, but what it wrote {problem}: {_fix()}")
        try:
            _record(Path(partial), target)
            os.replace(partial, target)
        except OSError as error:
            raise _unwritable(target.parent, error) from None
    finally:
        if os.path.exists(partial):
            os.unlink(partial)


def _run_compiler(cc: str, arguments: list[str], source: Path) -> None:
    """``cc arguments``, or Unavailable with the compiler's first error line (or why it did not run or end)."""
    try:
        result = _run([cc, *arguments], COMPILE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise Unavailable(f"{cc} took over {COMPILE_TIMEOUT_S} s on {source.name}: {_fix()}") from None
    except OSError as error:
        raise Unavailable(f"{cc} cannot be run ({error.strerror}): {_fix()}") from None
    if result.returncode != 0:
        lines = result.stderr.strip().splitlines() or ["(no message)"]
        first = next((line for line in lines if " error: " in line), lines[0])
        raise Unavailable(f"{Path(cc).name} failed on {source.name}: {first}; {_fix()}")


def _unwritable(folder: Path, error: OSError) -> Unavailable:
    return Unavailable(f"cannot write the compile cache {folder}: {error.strerror}; set {CACHE_ENV} to a folder "
                       f"you can write")
