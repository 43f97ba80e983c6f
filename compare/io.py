"""Output: JSON-safe records, text tables, what ran (machine, versions, code), and folders written whole."""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def jsonable(obj):
    """Make a summary safe for ``json.dump(..., allow_nan=False)``.

    numpy scalars become Python ones, tuples become lists, Paths strings;
    ``inf`` / ``-inf`` become the strings ``"inf"`` / ``"-inf"`` (``float()``
    reads them back) and ``nan`` becomes ``None``. Arrays raise TypeError:
    maps belong in the maps dict, not in JSON.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        raise TypeError(f"jsonable got an array of shape {obj.shape}: keep maps out of the "
                        "summary (compare_frames returns them separately)")
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        if math.isnan(obj):
            return None
        if math.isinf(obj):
            return "inf" if obj > 0 else "-inf"
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{v:.4g}"  # also "inf", "-inf", "nan"
    return str(v)


def _columns(rows: list) -> list:
    cols = []
    for row in rows:  # union of keys, in first-seen order
        cols += [k for k in row if k not in cols]
    return cols


def format_table(rows) -> str:
    """Plain-text table of dict rows: columns are the union of keys in
    first-seen order, numbers right-aligned to 4 significant digits, missing
    or None cells shown as ``-``."""
    rows = list(rows)
    if not all(isinstance(r, dict) for r in rows):
        raise ValueError("rows must be dicts like {'method': 'raster', 'vs': 'trace', ...}")
    if not rows:
        return ""
    cols = _columns(rows)
    cells = [[_cell(r.get(c)) for c in cols] for r in rows]
    numeric = [all(isinstance(r.get(c), (int, float, np.number)) or r.get(c) is None
                   for r in rows) for c in cols]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]

    def line(values):
        return "  ".join(v.rjust(w) if num else v.ljust(w)
                         for v, w, num in zip(values, widths, numeric)).rstrip()

    return "\n".join([line(cols), line(["-" * w for w in widths]), *map(line, cells)])


def print_table(rows, file=None) -> None:
    """Print :func:`format_table` rows; as a rich table when ``rich`` is
    installed and the output is a terminal, plain text otherwise (so logs
    and pipes get no escape codes)."""
    rows = list(rows)
    file = sys.stdout if file is None else file
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        Console = None
    if Console is None or not getattr(file, "isatty", lambda: False)() or not rows:
        print(format_table(rows), file=file)
        return
    cols = _columns(rows)
    table = Table()
    for c in cols:
        numeric = all(isinstance(r.get(c), (int, float, np.number)) or r.get(c) is None for r in rows)
        table.add_column(c, justify="right" if numeric else "left")
    for r in rows:
        table.add_row(*(_cell(r.get(c)) for c in cols))
    Console(file=file).print(table)




def versions() -> dict:
    """Python and the versions of the libraries the renderers and metrics run on."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for package in ("moderngl", "embreex", "numpy", "trimesh", "scikit-image", "flip-evaluator"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def machine() -> dict:
    """CPU model, core count and platform of this machine, and the code that runs (:func:`code_identity`)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as info:
            cpu = next(line.split(":", 1)[1].strip() for line in info if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "code": code_identity()}



# Environment variables that size a thread pool: llvmpipe's, OpenMP's, the BLAS libraries numpy may use.
THREAD_ENV = ("LP_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _read(path: str) -> str | None:
    try:
        with open(path) as file:
            return file.read().strip()
    except OSError:
        return None


def machine_state() -> dict:
    """What the machine is doing now, where the kernel lets us read it (None where it does not).

    ``load``: the 1, 5 and 15-minute load averages; ``cpu_jiffies``: the ``cpu`` line of /proc/stat
    (user, nice, system, idle, iowait, irq, softirq, steal): two of them give the share of time stolen
    by a hypervisor between them (:func:`steal_share`); ``mhz``: each core's current frequency
    (cpufreq, else /proc/cpuinfo's); ``governor``: cpufreq's scaling governor; ``thread_env``: the
    variables that size thread pools; ``thread_pools``: threadpoolctl's view of numpy's BLAS/OpenMP
    pools where threadpoolctl is installed.
    """
    cores = os.cpu_count() or 1
    stat = _read("/proc/stat")
    jiffies = [int(v) for v in stat.splitlines()[0].split()[1:9]] if stat else None
    mhz = [_read(f"/sys/devices/system/cpu/cpu{k}/cpufreq/scaling_cur_freq") for k in range(cores)]
    if all(v is not None for v in mhz):
        mhz = [int(v) / 1e3 for v in mhz]
    else:
        info = _read("/proc/cpuinfo") or ""
        mhz = [float(line.split(":", 1)[1]) for line in info.splitlines() if line.startswith("cpu MHz")] or None
    try:
        from threadpoolctl import threadpool_info

        pools = [{k: p.get(k) for k in ("user_api", "internal_api", "num_threads")} for p in threadpool_info()]
    except ImportError:
        pools = None
    return {"time": time.time(), "load": list(os.getloadavg()), "cores": cores, "cpu_jiffies": jiffies, "mhz": mhz,
            "governor": _read("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
            "thread_env": {k: os.environ.get(k) for k in THREAD_ENV}, "thread_pools": pools}


def steal_share(before: dict, after: dict) -> float | None:
    """The share of CPU time a hypervisor stole between two :func:`machine_state` readings (None unreadable)."""
    a, b = before.get("cpu_jiffies"), after.get("cpu_jiffies")
    if not a or not b or sum(b) <= sum(a):
        return None
    return (b[7] - a[7]) / (sum(b) - sum(a))


def under_load(before: dict, after: dict, per_core: float) -> bool:
    """Whether the 1-minute load average before or after exceeded ``per_core`` times the cores."""
    return max(before["load"][0], after["load"][0]) > per_core * before["cores"]

# A machine's name in records, set where a worker starts (`COMPARE_MACHINE_LABEL=lab-gpu dask worker ...`).
MACHINE_LABEL = "COMPARE_MACHINE_LABEL"


def machine_label() -> str:
    """This machine's name in records: ``$COMPARE_MACHINE_LABEL`` where set, else ``host-`` and the first 12 hex
    digits of the sha256 of its hostname (so the report can tell machines apart without naming hosts)."""
    label = os.environ.get(MACHINE_LABEL, "").strip()
    return label or "host-" + hashlib.sha256(platform.node().encode()).hexdigest()[:12]


def gpu_names() -> list[str]:
    """The NVIDIA GPUs ``nvidia-smi`` lists here (none where it is missing or fails)."""
    try:
        done = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                              text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return []
    return [line.strip() for line in done.stdout.splitlines() if line.strip()] if done.returncode == 0 else []


# The code whose results a record holds: what draws (the renderers) and what is drawn (the scenes).
SOURCE_ROOTS = ("renderers", "scenes")
SOURCE_SUFFIXES = (".py", ".glsl", ".frag", ".vert", ".comp")
REPOSITORY = Path(__file__).resolve().parents[1]


def _git(root: Path, *command) -> str | None:
    """``git -C root command``'s output, or None where there is no git or no repository.

    GIT_OPTIONAL_LOCKS=0: ``git status`` would otherwise take the index lock to refresh the index, and a case
    killed meanwhile (a sweep's SIGKILL, a timeout) would leave ``.git/index.lock`` behind in the user's checkout,
    refusing every later commit there."""
    try:
        done = subprocess.run(["git", "-C", str(root), *command], capture_output=True, text=True, timeout=60,
                              env={**os.environ, "GIT_OPTIONAL_LOCKS": "0"})
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout if done.returncode == 0 else None


def _tracked(root: Path) -> set[str] | None:
    """The paths under ``root`` git tracks (committed or staged), relative to it; None without git."""
    listed = _git(root, "ls-files", "-z", "--", *SOURCE_ROOTS)
    return None if listed is None else set(listed.split("\0")) - {""}


def sources_sha256(root: Path = REPOSITORY, tracked: set[str] | None = None) -> str:
    """sha256 over the renderer and scene sources under ``root``: each file's path and bytes, in path order.

    ``tracked``: the paths to hash (:func:`_tracked`), so a file git does not track changes nothing; None, every
    source file under ``root`` (no git)."""
    digest = hashlib.sha256()
    for top in SOURCE_ROOTS:
        for path in sorted((root / top).rglob("*")):
            if path.suffix in SOURCE_SUFFIXES and path.is_file() and "__pycache__" not in path.parts:
                name = path.relative_to(root).as_posix()
                if tracked is None or name in tracked:
                    digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def code_identity(root: Path = REPOSITORY) -> dict:
    """Which code this is: ``commit`` (git HEAD, None without git), ``dirty`` (a tracked file differs from it,
    changed or staged; None without git) and ``sources_sha256`` (:func:`sources_sha256` of the tracked sources,
    which tells two dirty trees apart).

    From tracked content only, as ``git describe --dirty`` counts it: a scratch file, a results folder or notes
    left untracked in the checkout change no case id, so a resumed sweep finds its cases and a sweep on Dask
    workers (whose checkouts may hold other untracked files) names them as the local one does."""
    commit = _git(root, "rev-parse", "HEAD")
    status = _git(root, "status", "--porcelain", "--untracked-files=no") if commit else None
    tracked = _tracked(root) if commit else None
    return {"commit": commit.strip() if commit else None, "dirty": None if status is None else bool(status.strip()),
            "sources_sha256": sources_sha256(root, tracked)}


def code_version(code: dict | None) -> str:
    """One short string per version of the code, e.g. ``"3f2a9c1d0b7e+dirty/src:5c1e09a4d2b3"``: equal
    exactly when commit, dirty flag and source hash are (``"unknown"`` for records made before
    records carried their code)."""
    if not code:
        return "unknown"
    dirty = "+dirty" if code.get("dirty") else ""
    return f"{(code.get('commit') or 'no-git')[:12]}{dirty}/src:{code['sources_sha256'][:12]}"


def code_of(record: dict) -> dict | None:
    """The code identity a record carries: its own ``code``, or its machine's."""
    return record.get("code") or (record.get("machine") or {}).get("code")


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def json_text(obj) -> str:
    """``obj`` as indented JSON through :func:`jsonable`: never NaN, never a numpy type."""
    return json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n"


def write_outputs(out_dir, files: dict) -> None:
    """Write ``{name: writer(path)}`` into a scratch folder beside ``out_dir``, then move them all in.

    Nothing appears in ``out_dir`` unless every writer succeeded, and no scratch stays: a failure or an interrupt
    (KeyboardInterrupt; the command line turns SIGTERM and SIGHUP into one) removes it, and what a killed process
    left (SIGKILL runs no cleanup) the next write into the same parent removes (:func:`remove_stale_scratch`). The
    scratch sits beside ``out_dir``, on its file system, so each move is an atomic rename; a SIGINT, SIGTERM or
    SIGHUP that arrives during the moves waits until they are done (only SIGKILL or a failing rename can leave
    ``out_dir`` part new, part old).
    """
    out_dir = Path(out_dir).resolve()
    with scratch_beside(out_dir) as scratch:
        for name, write in files.items():
            try:
                write(scratch / name)
            except OSError as error:  # a writer's error names no file (an image library's): name the one it wrote
                if error.filename is None and error.errno is not None:
                    raise OSError(error.errno, error.strerror, str(out_dir / name)) from None
                raise
        out_dir.mkdir(exist_ok=True)
        with stops_held():
            for name in files:
                os.replace(scratch / name, out_dir / name)


@contextlib.contextmanager
def scratch_beside(target):
    """A fresh scratch folder beside ``target`` (its parent made if missing), removed however the block ends; the
    scratch that ended processes left in that parent is removed first (:func:`remove_stale_scratch`). Its name
    starts with a dot and ``target``'s name and ends in its owner's mark, so a SIGKILL's leftover is known."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_scratch(target.parent)
    scratch = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=_scratch_mark(), dir=target.parent))
    try:
        yield scratch
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def replace_folder(built, target) -> None:
    """Put the finished folder ``built`` (a :func:`scratch_beside` ``target``) in ``target``'s place.

    The old ``target`` is moved aside and removed after; stops wait during the two renames, so ``target`` is
    always one whole folder, the old or the new.
    """
    built, target = Path(built), Path(target)
    with scratch_beside(target) as aside:
        with stops_held():
            if os.path.lexists(target):
                target.rename(aside / target.name)
            built.rename(target)


def write_text_whole(path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all: into a scratch file beside it, fsynced, then renamed over it
    (a full disk or a kill leaves the old file or none, never a cut or empty one)."""
    path = Path(path)
    remove_stale_scratch(path.parent)
    scratch = path.parent / f".{path.name}.{os.urandom(4).hex()}{_scratch_mark()}"
    # os.open, not mkstemp: the file gets the mode the umask gives any new file, not mkstemp's owner-only 0600
    handle = os.open(scratch, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(handle, "w") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(scratch, path)
    finally:
        if os.path.lexists(scratch):
            os.unlink(scratch)


# A scratch name ends in SCRATCH_MARK, a hash of its host's name and its owner's process id, so a later write into
# the same folder tells what a killed process left from what a live one is writing; another host's scratch (a
# shared folder) is left alone, its process ids meaning nothing here.
SCRATCH_MARK = ".scratch-"


def _host_hash() -> str:
    return hashlib.sha256(platform.node().encode()).hexdigest()[:8]


def _scratch_mark(pid: int | None = None) -> str:
    return f"{SCRATCH_MARK}{_host_hash()}-{os.getpid() if pid is None else pid}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_scratch(folder) -> list[Path]:
    """Remove the scratch folders and files in ``folder`` (:func:`write_outputs`, :func:`write_text_whole`) whose
    owner, a process of this host, has ended; returns them. An unreadable folder is left as it is."""
    own = re.compile(rf"^\..*{re.escape(SCRATCH_MARK)}{_host_hash()}-([1-9][0-9]{{0,9}})$")
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    removed = []
    for entry in entries:
        found = own.match(entry.name)
        if found is None or int(found.group(1)) > 2**31 - 1 or _alive(int(found.group(1))):
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
        removed.append(Path(entry.path))
    return removed


@contextlib.contextmanager
def stops_held(signals=(signal.SIGINT, signal.SIGTERM, signal.SIGHUP)):
    """Hold ``signals`` until the block ends, then handle them as they would have been (a handler's
    KeyboardInterrupt, or the default's end). Off the main thread, which alone handles signals, nothing is held;
    an ignored signal stays ignored, and one handled outside Python is left to that handler."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held, previous = [], {}
    for number in signals:
        if signal.getsignal(number) not in (signal.SIG_IGN, None):
            previous[number] = signal.signal(number, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        for number in held:
            signal.raise_signal(number)
