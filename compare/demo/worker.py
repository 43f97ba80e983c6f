"""The render queue (:class:`RenderWorker`), and the process that renders (:class:`RenderProcess`): the HTTP threads
never touch GL, nor hold the GIL long. The demo server's jobs go in order through the one queue and on to the
child process that owns the OpenGL context; a job past its time limit is ended by killing that process, which is
then started again.
"""
from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, field


class QueueFull(RuntimeError):
    """The render queue holds its maximum of waiting jobs: answered 503."""


def create_gl_context() -> dict:
    """Make the process's GL context on the calling thread; returns the GL renderer strings."""
    from renderers import gl

    gl.context()
    return gl.renderer_info()


@dataclass
class _Job:
    key: str
    description: str
    work: object  # a callable taking no arguments
    future: Future = field(default_factory=Future)


class RenderWorker:
    """A single thread running submitted jobs in order, from a queue of at most ``max_queued``.

    A bounded queue answers a flood of requests "busy" (503) at once instead of piling up renders nobody will
    wait for; identical requests already waiting share one render.

    Parameters
    ----------
    max_queued : int
        Jobs that may wait (the running one not counted) before
        :meth:`submit` raises QueueFull.
    initialize : callable, optional
        Run first on the worker thread, so that whatever it makes (by default
        the GL context, :func:`create_gl_context`) belongs to that thread. Its
        return value is kept as :attr:`info`; an exception it raises is kept
        as :attr:`init_error` and every later job still runs (and fails with
        its own reason).
    after_job : callable, optional
        Run on the worker thread after each job's answer is handed over (the
        server's: start the render process again where a job ended it), so
        that neither its client nor the next job waits for it first.
    """

    def __init__(self, max_queued: int = 8, initialize=create_gl_context, after_job=None):
        self._after_job = after_job
        self._jobs: queue.Queue = queue.Queue(maxsize=max_queued)
        self._waiting: dict[str, _Job] = {}  # key -> job, queued or running
        self._lock = threading.Lock()
        self._initialize = initialize
        self._ready = threading.Event()
        self._current: tuple | None = None  # (description, monotonic start)
        self.max_queued = max_queued
        self.info: dict = {}
        self.init_error: str | None = None
        self._thread = threading.Thread(target=self._run, name="gl-render-worker", daemon=True)

    def start(self, timeout: float = 120.0) -> RenderWorker:
        """Start the thread and wait until ``initialize`` has run (it may take seconds: EGL, llvmpipe)."""
        self._thread.start()
        self._ready.wait(timeout)
        return self

    @property
    def ready(self) -> bool:
        """Whether ``initialize`` has finished (successfully or not)."""
        return self._ready.is_set()

    def submit(self, key: str, description: str, work) -> Future:
        """Queue ``work()`` under ``key``; a job with the same key already waiting is shared.

        Raises QueueFull when ``max_queued`` jobs are waiting already.
        """
        with self._lock:
            if key in self._waiting:
                return self._waiting[key].future
            job = _Job(key, description, work)
            try:
                self._jobs.put_nowait(job)
            except queue.Full:
                raise QueueFull(f"the render queue is full ({self.max_queued} renders waiting): "
                                "try again in a moment") from None
            self._waiting[key] = job
            return job.future

    def progress(self) -> dict:
        """What the worker is doing now: ``{"busy", "busy_s", "queued", "max_queued"}``."""
        current = self._current
        return {"busy": current[0] if current else None,
                "busy_s": round(time.monotonic() - current[1], 2) if current else None,
                "queued": self._jobs.qsize(), "max_queued": self.max_queued}

    def stop(self, timeout: float = 1.0) -> None:
        """Ask the thread to finish after its current job; waits at most ``timeout`` seconds.

        The thread is a daemon, so a render still running does not keep the
        process alive past this.
        """
        try:
            self._jobs.put_nowait(None)
        except queue.Full:
            pass
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _run(self) -> None:
        try:
            self.info = self._initialize() or {}
        except Exception as error:  # noqa: BLE001  e.g. GLUnavailable: kept and reported per request
            self.init_error = str(error).splitlines()[0] if str(error) else type(error).__name__
        self._ready.set()
        while True:
            job = self._jobs.get()
            if job is None:
                return
            self._current = (job.description, time.monotonic())
            try:
                job.future.set_result(job.work())
            except Exception as error:  # noqa: BLE001  handed to whoever waits on the job
                job.future.set_exception(error)
            finally:
                self._current = None
                with self._lock:
                    self._waiting.pop(job.key, None)
            if self._after_job is not None:
                try:
                    self._after_job()
                except Exception:  # noqa: BLE001  the next job reports what is still wrong
                    pass


class RenderFailed(RuntimeError):
    """A job failed in the render process in a way that could not be handed back as its own exception."""


class JobTimedOut(RenderFailed):
    """A job ran past its time limit: the render process was killed (answered 504)."""


def _die_with_parent(parent: int) -> None:
    """Have Linux end this process when its parent ends, however it ends (SIGKILL included).

    Without it a render runs on, orphaned, until it finishes and finds the
    pipe closed. Linux sends the signal when the parent's thread that started
    this process ends: the render worker's, which ends only when the server
    stops. Elsewhere (no prctl) the pipe's end is all there is.
    """
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent ended before prctl took hold
        os._exit(0)


def _serve_jobs(connection, initialize, parent: int) -> None:
    """The render process: make what ``initialize`` makes (the GL context), then run jobs until told to stop.

    Each message is ``(function, args)`` (module-level functions, sent by
    reference) or None; each answer ``("ok", value)`` or ``("failed", error)``.
    Ctrl-C is the parent's to handle: this process ends when it is told to,
    when the parent's end of the pipe closes, or when the parent ends.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)
    try:
        connection.send(("ok", initialize() or {}))
    except Exception as error:  # noqa: BLE001  e.g. GLUnavailable: the parent reports it per request
        connection.send(("failed", RenderFailed(str(error).splitlines()[0] if str(error) else type(error).__name__)))
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        function, args = message
        try:
            answer = ("ok", function(*args))
        except Exception as error:  # noqa: BLE001  handed back to whoever waits on the job
            answer = ("failed", error)
        try:
            connection.send(answer)
        except Exception as error:  # noqa: BLE001  an answer that does not pickle
            connection.send(("failed", RenderFailed(f"{type(error).__name__}: {error}")))


class RenderProcess:
    """A child process that owns the GL context and runs the renders, so the server's own GIL stays free.

    Embree's BVH build holds the GIL of the process it runs in for seconds (a
    level-10 trace: measured 2.5 s here), and numpy holds it through each of
    its calls: in the server's own process either would stall every HTTP
    thread. Here they stall only this child, and a job that runs past its
    time limit is ended by killing it (a render cannot be interrupted from
    outside any other way). :meth:`call` is meant for one thread (the
    :class:`RenderWorker`'s): jobs go one at a time, in order. One process owns the GL context since an EGL
    context is current on one thread only and moderngl is not thread safe. The child ends with its parent however
    the parent ends.

    Parameters
    ----------
    initialize : callable
        Run first in the child (default: make the GL context there); a
        module-level function, since it is sent by reference.
    """

    def __init__(self, initialize=create_gl_context):
        self._initialize = initialize
        self._process = None
        self._connection = None
        self.info: dict = {}
        self.init_error: str | None = None
        self.started = 0  # children started so far: a replaced one counts again
        self._closed = False

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called: the server is stopping."""
        return self._closed

    @property
    def pid(self) -> int | None:
        """The child's process id, or None while there is none."""
        process = self._process
        return process.pid if process is not None else None

    def start(self) -> dict:
        """Start the child and wait for ``initialize``; returns its answer (the GL renderer strings).

        Raises RenderFailed with ``initialize``'s reason when it failed (the child still runs jobs).
        """
        context = multiprocessing.get_context("spawn")  # a fresh interpreter: no inherited threads or GL state
        parent_end, child_end = context.Pipe()
        self._process = context.Process(target=_serve_jobs, args=(child_end, self._initialize, os.getpid()),
                                        name="render-process", daemon=True)
        self._process.start()
        self.started += 1
        child_end.close()
        self._connection = parent_end
        status, value = self._receive(parent_end, "starting")
        if status == "failed":
            self.init_error = str(value)
            raise value
        self.info = value
        return value

    def call(self, function, *args, timeout: float | None = None):
        """``function(*args)`` in the child; its value, or the exception it raised, raised here.

        A child that died is started again for the next call, and this call
        raises RenderFailed saying so. Past ``timeout`` seconds the child is
        killed and JobTimedOut raised; :meth:`ensure_running` (or the next
        call) starts another.
        """
        self.ensure_running()
        try:
            self._connection.send((function, args))
        except (BrokenPipeError, OSError):
            self._restart()
            self._connection.send((function, args))
        connection, doing = self._connection, getattr(function, "__name__", "a job")
        try:
            answered = timeout is None or connection.poll(timeout)
        except (EOFError, OSError):  # it died, or stop() closed the pipe: _receive says which
            answered = True
        if not answered:
            self.stop(timeout=0)
            raise JobTimedOut(f"{doing} ran past the {timeout:g} s a job may take: the render process "
                              "was ended and starts again")
        status, value = self._receive(connection, doing)
        if status == "failed":
            raise value
        return value

    def ensure_running(self) -> None:
        """Start the child again where it is not running (it died, or a job past its time ended it);
        RenderFailed once :meth:`close` was called."""
        if self._closed:
            raise RenderFailed("the server is stopping: no more renders")
        if self._process is None or not self._process.is_alive():
            self._restart()

    def _receive(self, connection, doing: str):
        try:
            return connection.recv()
        except (EOFError, OSError):
            process, self._process = self._process, None
            code = None
            if process is not None:
                process.join(5)
                code = process.exitcode
            raise RenderFailed(f"the render process died (exit code {code}) while {doing}; "
                               "it starts again with the next render") from None

    def _restart(self) -> None:
        self.stop()
        try:
            self.start()
        except Exception:  # noqa: BLE001  init_error says why; the job then fails with its own reason
            pass

    def close(self, timeout: float = 1.0) -> None:
        """End the child for good (see :meth:`stop`): no later call or job starts another."""
        self._closed = True
        self.stop(timeout)

    def stop(self, timeout: float = 5.0) -> None:
        """Tell the child to finish and wait ``timeout`` seconds for it; then end it (SIGTERM, then SIGKILL)
        and reap it, so no child outlives this."""
        connection, self._connection = self._connection, None
        process, self._process = self._process, None
        if connection is not None:
            try:
                connection.send(None)
            except (BrokenPipeError, OSError):
                pass
            connection.close()
        if process is None:
            return
        process.join(timeout)
        for end in (process.terminate, process.kill):
            if process.exitcode is not None:
                break
            end()
            process.join(2.0)
