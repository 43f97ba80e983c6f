"""The command line, ``python -m compare <command>``: argparse on top of the library, imported by nothing else.
Bad input gets one line on stderr and exit code 2; output files appear only once all the work they hold is
done.
"""
from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import threading

from ..inputs import crop
from . import args as a
from . import bench, check, demo, render

COMMAND_MODULES = (render, check, bench, demo)


def build_parser():
    """The parser and ``{command: handler}``."""
    parser = a.Parser(prog="python -m compare",
                      description="Render the Sierpinski tetrahedron three ways and compare.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=a.Parser)
    handlers = {}
    for module in COMMAND_MODULES:
        handlers.update(module.register(commands))
    return parser, handlers


def main(argv=None) -> int:
    """Run one command; returns its exit code: 2 for bad input; when stopped, 128 + the signal's number, as a
    shell reports a process the signal ended (130 for Ctrl-C's SIGINT, 143 for SIGTERM, 129 for SIGHUP)."""
    from renderers.gl import GLUnavailable
    from renderers.meshes import MeshTooLarge
    from renderers.peers import PeerUnavailable

    argv = a.join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser, handlers = build_parser()
    with _stops_as_interrupt() as stops:
        try:
            args = parser.parse_args(argv)
            return handlers[args.command](args)
        except (a.UsageError, ValueError, MeshTooLarge, GLUnavailable, PeerUnavailable) as error:
            print(f"error: {crop(error) or type(error).__name__}", file=sys.stderr)
            return 2
        except OSError as error:  # the file system's answer (full, read-only, a name too long): not a bug here
            print(f"error: {os_error_line(error)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as stop:
            # A command that kept part of its work says what in the exception (compare.bench.runs.sweep.Interrupted:
            # a sweep's records); one that writes its files whole at the end (compare.io.write_outputs) left none.
            print(f"error: {crop(stop) or 'interrupted; nothing was written'}", file=sys.stderr)
            return 128 + (stops[0] if stops else signal.SIGINT)


# What to do about the file system errors a user can meet, by errno.
OS_ERROR_FIXES = {errno.ENOSPC: "free some space, or pass an --out on another disk",
                  errno.EDQUOT: "free some space, or pass an --out on another disk",
                  errno.EROFS: "pass an --out on a writable disk",
                  errno.EACCES: "pass a path you can read and write",
                  errno.EPERM: "pass a path you can read and write",
                  errno.EXDEV: "pass an --out whose folder is on one disk (not a mount point)",
                  errno.ENAMETOOLONG: "pick a shorter name",
                  errno.ENOENT: "pass a path that exists (or run from a folder that exists)",
                  errno.EIO: "check the disk, or pass an --out on another one"}


def os_error_line(error: OSError) -> str:
    """One line for a file system error: what happened, on which path, and what to do."""
    where = " -> ".join(crop(str(f), 120) for f in (error.filename, error.filename2) if f is not None)
    fix = OS_ERROR_FIXES.get(error.errno, "check the path and the disk")
    if not where and not _cwd_exists():
        where, fix = "the current folder was deleted", "cd to a folder that exists and run it again"
    return f"{error.strerror or type(error).__name__}{f': {where}' if where else ''}: {fix}"


def _cwd_exists() -> bool:
    try:
        os.getcwd()
    except OSError:
        return False
    return True


# The stops a command cleans up after as after Ctrl-C (SIGINT, Python's KeyboardInterrupt already): `kill` or a
# service manager (SIGTERM), and a closed terminal (SIGHUP: a sweep's cases run in sessions of their own,
# which the terminal's hangup does not reach, so the sweep must live to kill them).
STOPS = (signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def _stops_as_interrupt():
    """Within the block, :data:`STOPS` raise KeyboardInterrupt, so every ``finally`` and ``with`` runs (scratch
    removed, child processes killed and reaped); yields the list of the signals caught. A signal ignored when the
    command started (``nohup``) stays ignored; off the main thread (which alone handles signals) nothing changes."""
    caught = []

    def stop(signum, frame):
        caught.append(signum)
        raise KeyboardInterrupt

    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = {s: signal.signal(s, stop) for s in STOPS if signal.getsignal(s) is signal.SIG_DFL}
    try:
        yield caught
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
