"""Output: JSON-safe records, text tables, what ran (machine, versions, code), and folders written whole."""
from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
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


def sources_sha256(root: Path = REPOSITORY) -> str:
    """sha256 over the renderer and scene sources under ``root``: each file's path and bytes, in path order."""
    digest = hashlib.sha256()
    for top in SOURCE_ROOTS:
        for path in sorted((root / top).rglob("*")):
            if path.suffix in SOURCE_SUFFIXES and path.is_file() and "__pycache__" not in path.parts:
                digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def code_identity(root: Path = REPOSITORY) -> dict:
    """Which code this is: ``commit`` (git HEAD, None without git), ``dirty`` (the tree differs from it:
    changed, staged or untracked files git does not ignore; None without git) and ``sources_sha256``
    (:func:`sources_sha256`, which tells two dirty trees apart)."""
    commit = _git(root, "rev-parse", "HEAD")
    status = _git(root, "status", "--porcelain") if commit else None
    return {"commit": commit.strip() if commit else None, "dirty": None if status is None else bool(status.strip()),
            "sources_sha256": sources_sha256(root)}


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

    Nothing appears in ``out_dir`` unless every writer succeeded.
    """
    out_dir = Path(out_dir).resolve()
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        for name, write in files.items():
            write(scratch / name)
        out_dir.mkdir(exist_ok=True)
        for name in files:
            os.replace(scratch / name, out_dir / name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
