"""C compiled at first use with the system compiler into a cache, loaded with ctypes.

The route for trace's kernel (:mod:`.kernel`) and the bench's Embree floor.
Why this one: it needs nothing at install time (``pip install -e .`` stays a
pure-Python install, no build step that could fail on a fresh clone), no
Embree headers (``csrc/embree4.h`` declares the little that is used) and no
link against embreex's private library (Embree's functions are handed in as
pointers from the library embreex loaded). Where no compiler is found or the
compile fails, :func:`library` raises :class:`Unavailable` with the reason and
the callers fall back to embreex, saying so.

The cache (``$SIERPINSKI_NATIVE_CACHE``, else ``$XDG_CACHE_HOME`` or
``~/.cache`` / ``sierpinski-compare/native``) holds one shared object per
source text, compiler and flags (their sha256 in its name), written to a
temporary name and renamed into place, so processes racing to build it are safe.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

CACHE_ENV = "SIERPINSKI_NATIVE_CACHE"
SOURCES = Path(__file__).parent / "csrc"
# No fused multiply-adds and no fast math: every operation rounds as numpy's does.
FLAGS = ("-O2", "-std=gnu11", "-fPIC", "-shared", "-pthread", "-ffp-contract=off", "-fno-fast-math")
COMPILE_TIMEOUT_S = 120
_LOCK = threading.Lock()


class Unavailable(RuntimeError):
    """Compiled code cannot be had here: the message says why."""


def cache_dir() -> Path:
    """Where compiled libraries are kept (see the module)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sierpinski-compare" / "native"


@functools.lru_cache(maxsize=4)
def _compiler_identity(compiler: str) -> str:
    result = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30)
    return result.stdout.splitlines()[0] if result.returncode == 0 and result.stdout else compiler


def compiler() -> str:
    """The C compiler's path (``$CC``, else ``cc`` or ``gcc`` on PATH); Unavailable if there is none."""
    for name in ([os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc"]):
        found = shutil.which(name)
        if found:
            return found
    raise Unavailable("no C compiler on PATH (set CC or install gcc)")


def library(name: str, source: Path, include: tuple[Path, ...] = (SOURCES,), flags: tuple[str, ...] = ()):
    """``source`` compiled (once per text, compiler and flags) and loaded: a ``ctypes.CDLL``.

    Raises :class:`Unavailable` saying why where no compiler is found, the
    compile fails or the result does not load.
    """
    with _LOCK:
        return _library(name, Path(source), tuple(Path(p) for p in include), tuple(flags))


@functools.lru_cache(maxsize=None)
def _library(name: str, source: Path, include: tuple[Path, ...], flags: tuple[str, ...]):
    cc = compiler()
    command_flags = (*FLAGS, *flags, *(f"-I{p}" for p in include))
    digest = hashlib.sha256()
    digest.update(_compiler_identity(cc).encode())
    digest.update(" ".join(command_flags).encode())
    for path in [source, *sorted(h for p in include for h in p.glob("*.h"))]:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    target = cache_dir() / f"{name}-{digest.hexdigest()[:20]}.so"
    if not target.exists():
        _compile(cc, source, command_flags, target)
    try:
        return ctypes.CDLL(str(target))
    except OSError as error:
        raise Unavailable(f"compiled {target.name} does not load: {error}") from None


def _compile(cc: str, source: Path, command_flags: tuple[str, ...], target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, partial = tempfile.mkstemp(dir=target.parent, prefix=target.stem, suffix=".part")
        os.close(handle)
    except OSError as error:
        raise Unavailable(f"cannot write the compile cache {target.parent}: {error}; set {CACHE_ENV}") from None
    try:
        result = subprocess.run([cc, *command_flags, str(source), "-o", partial, "-lm"],
                                capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S)
        if result.returncode != 0:
            lines = result.stderr.strip().splitlines() or ["(no message)"]
            first = next((line for line in lines if " error: " in line), lines[0])
            raise Unavailable(f"{Path(cc).name} failed on {source.name}: {first}")
        os.replace(partial, target)
    except subprocess.TimeoutExpired:
        raise Unavailable(f"{Path(cc).name} took over {COMPILE_TIMEOUT_S} s on {source.name}") from None
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
