"""Sweeps on a Dask distributed cluster: every case a task (:func:`run_task`) that runs it in a fresh process on a
worker exactly as the local sweep does, its record coming back to the client with the worker's machine added;
nothing is written on the workers. :class:`DaskExecutor` is what the sweep is handed instead of running its cases
here; how to start a cluster and what each fault does is in docs/methodology.md ("Sweeps on several machines").
"""
from __future__ import annotations

import asyncio
import functools
import json
import logging
import os
import subprocess
import sys
import threading
from concurrent.futures import CancelledError
from typing import Iterator
from urllib.parse import urlsplit

from ...io import code_identity, machine_label
from . import sweep as sweeps

# Every sweep case is timed, so every task holds the worker resource bench=1: a worker started with --nthreads 1
# --resources bench=1 runs one case at a time and nothing else of ours beside it. A timing-free task would be
# submitted without it and could pack.
TIMED = {"bench": 1}
# Reaching the scheduler and its first answer: on a LAN that takes milliseconds, and a peer that accepts and then
# says nothing (a silent port, an HTTP server waiting for a request) would otherwise hold the command for ever.
CONNECT_TIMEOUT_S = 5
# Workers started beside the scheduler join it within seconds; past this the sweep says how to start one.
WORKERS_TIMEOUT_S = 10
START_WORKERS = "dask worker {address} --nworkers 1 --nthreads 1 --resources bench=1"
ADDRESS_HINT = "pass tcp://HOST:PORT, the address `dask scheduler` prints as 'Scheduler at'"
# Where a case's worker died past the scheduler's allowed failures and nothing says which machine it was.
UNKNOWN_MACHINE = "unknown (its workers died)"


class SchedulerLost(RuntimeError):
    """The scheduler went away mid-sweep; the results folder holds every record that came back."""


def check_address(text: str) -> str:
    """``tcp://HOST:PORT`` from a Dask scheduler address (``HOST:PORT`` means tcp); ValueError naming the fix.

    Only tcp: the workers are started as the README says, without the TLS certificates or the UCX build the
    other schemes of Dask need, and an address with a user, a path or a query is none Dask can reach.
    """
    parsed = urlsplit(text if "://" in text else f"tcp://{text}")
    if parsed.scheme != "tcp":
        raise ValueError(f"--scheduler {text!r}: only tcp:// addresses are supported here, not {parsed.scheme}://; "
                         f"{ADDRESS_HINT}")
    try:
        port = parsed.port
    except ValueError:
        port = None
    if parsed.username is not None or parsed.password is not None:
        raise ValueError(f"--scheduler {text!r}: a Dask address has no user name; {ADDRESS_HINT}")
    if not parsed.hostname or not port or parsed.path not in ("", "/") or parsed.query or parsed.fragment:
        raise ValueError(f"--scheduler {text!r} is not a Dask scheduler address: {ADDRESS_HINT}")
    host = f"[{parsed.hostname}]" if ":" in parsed.hostname else parsed.hostname
    return f"tcp://{host}:{port}"


def probe(address: str, timeout: float) -> None:
    """ValueError unless a Dask scheduler answers at ``address`` (:func:`check_address`'s) within ``timeout`` s.

    What answers there must answer Dask's ``identity`` call as a scheduler: a port that accepts and says nothing,
    or an HTTP server, would otherwise hold the client for ever.

    It runs in a thread of its own that is left behind past the deadline (a name lookup cannot be interrupted),
    so the time is bounded whatever the peer does."""
    answer = {}

    def ask():
        try:
            answer["identity"] = asyncio.run(asyncio.wait_for(_identity(address, timeout, answer), timeout))
        except BaseException as error:  # noqa: BLE001  whatever the peer made Dask raise is read below
            answer["error"] = error

    thread = threading.Thread(target=ask, name=f"probe {address}", daemon=True)
    thread.start()
    thread.join(timeout + 1)
    error, identity = answer.get("error"), answer.get("identity")
    silent = thread.is_alive() or isinstance(error, (TimeoutError, asyncio.TimeoutError))
    if not answer.get("reached"):
        why = "no answer" if silent else _reason(error)
        raise ValueError(f"cannot reach a Dask scheduler at {address} within {timeout:g} s ({why}): start one with "
                         f"`dask scheduler` and pass the address it prints")
    if silent:
        raise ValueError(f"{address} accepted a connection but said nothing in Dask's protocol within {timeout:g} s "
                         f"(an HTTP server or another service?): {ADDRESS_HINT}")
    if error is not None or not isinstance(identity, dict):
        raise ValueError(f"{address} answered in something other than Dask's protocol (an HTTP server or another "
                         f"service? Dask read it as {type(error or identity).__name__}): {ADDRESS_HINT}")
    if identity.get("type") != "Scheduler":
        raise ValueError(f"{address} is a Dask {identity.get('type')!s:.40}, not a scheduler: {ADDRESS_HINT}")


def _reason(error: BaseException) -> str:
    """An OSError's words without its errno, e.g. "Connection refused"."""
    if isinstance(error, OSError) and error.errno and error.errno > 0:
        return os.strerror(error.errno)
    return getattr(error, "strerror", None) or str(error) or type(error).__name__


async def _identity(address: str, timeout: float, progress: dict):
    """The scheduler's answer to Dask's ``identity`` call; ``progress['reached']`` once a plain socket connected."""
    from distributed.comm import connect

    host, port = urlsplit(address).hostname, urlsplit(address).port
    # A plain connection first, so "nothing listens there" is told apart from "something that is not Dask".
    _, writer = await asyncio.open_connection(host, port)
    writer.close()
    await writer.wait_closed()
    progress["reached"] = True
    comm = await connect(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


@functools.cache
def worker_machine() -> dict:
    """This worker's machine as its records name it: ``label`` (:func:`compare.io.machine_label`), ``gpus``, and
    what the sweep's ``machine.json`` holds (CPU, cores, platform, GL renderer, versions), measured once per worker
    process in a child of its own (so the worker never holds a GL context beside the cases it starts)."""
    done = subprocess.run([sys.executable, "-c", "import json; from compare.bench.runs.sweep import machine; "
                                                 "print(json.dumps(machine()))"],
                          capture_output=True, text=True, timeout=300, env={**os.environ, **sweeps.CHILD_ENV})
    if done.returncode == 0:
        found = json.loads(done.stdout.strip().splitlines()[-1])
    else:
        found = {"error": (done.stderr.strip().splitlines() or ["exit code %d" % done.returncode])[-1]}
    found = {k: v for k, v in found.items() if k not in ("code", "date")}  # each record carries its own code
    from ...io import gpu_names

    return {"label": machine_label(), **found, "gpus": gpu_names()}


def run_task(spec: dict, r: int) -> dict:
    """The task a worker runs: round ``r`` of ``spec`` as the local sweep runs it, with this machine added.

    The case runs in a child process (:func:`compare.bench.runs.sweep.run_record`: a fresh interpreter, the
    local sweep's child environment) whose crash, kill or timeout is a failed record, and an exception of the task
    itself is caught into a failed record naming the worker's machine, so a task cannot fail twice the same way
    and runs with ``retries=0``."""
    try:
        record = sweeps.run_record(spec, r)
    except Exception as error:  # the runner itself, not the case (run_one turns a case's failure into a record)
        record = {"case_id": sweeps.case_id(spec), "round": r, "spec": spec, "code": code_identity(), "ok": False,
                  "error": f"{type(error).__name__}: {error}"}
    return {**record, "machine": worker_machine()}


class DaskExecutor:
    """A sweep executor on the Dask scheduler at ``address`` (connected here, or ValueError naming the fix).

    ``timeout``: the seconds to reach it and get its first answer (None: :data:`CONNECT_TIMEOUT_S`). Use it as a
    with-block (it closes its client) and hand it to :func:`compare.bench.runs.sweep.sweep` as ``executor``.

    Each ``(spec, round)`` becomes one task, submitted with ``retries=0``: a case that fails on a machine is that
    machine's failure, never retried by us. A worker that dies mid-case makes the scheduler run the task again on
    another worker, up to its ``distributed.scheduler.allowed-failures`` (3 by default); past that the case is a
    failed record (``KilledWorker``). The sweep writes each ``(case id, round)`` once even if a record came back
    twice. A scheduler that goes away raises :class:`SchedulerLost`; every record that came back is already in the
    folder (fsynced), so the same command resumes it.
    """

    def __init__(self, address: str, timeout: float | None = None):
        timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
        self.address = check_address(address)
        try:
            from distributed import Client
        except ImportError:
            raise ValueError("--scheduler needs Dask distributed: pip install -e '.[distributed]'") from None
        # The client's own log of reconnecting (tracebacks on stderr) would bury the one line a lost scheduler gets.
        logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
        probe(self.address, timeout)
        try:
            self.client = Client(self.address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError):
            raise ValueError(f"cannot reach a Dask scheduler at {self.address} within {timeout:g} s: start one "
                             f"with `dask scheduler` and pass the address it prints") from None
        try:
            self.client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except (OSError, TimeoutError):
            pass
        workers = self.client.scheduler_info().get("workers", {})
        if not any(w.get("resources", {}).get("bench", 0) >= 1 for w in workers.values()):
            self.close()
            raise ValueError(f"no worker of the scheduler at {self.address} offers the resource bench=1 (the sweep's "
                             f"cases wait for it): start them with `{START_WORKERS.format(address=self.address)}`")

    def labels(self) -> dict:
        """``{worker address: machine label}`` of the workers there now."""
        return self.client.run(machine_label)

    def __call__(self, todo: list[tuple[dict, int]], announce) -> Iterator[dict]:
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        known = self.labels()
        code = code_identity()
        futures = {}
        for spec, r in todo:
            # The same key for the same run: a client that reconnects, or a second one, joins the task in flight.
            key = f"sweep-case-{sweeps.case_id(spec, code)}-r{r}"
            future = self.client.submit(run_task, spec, r, key=key, resources=TIMED, retries=0, pure=False)
            futures[future] = (spec, r)
        for future in as_completed(futures, loop=self.client.loop):
            spec, r = futures[future]
            try:
                record = future.result()
            except KilledWorker as error:
                worker = getattr(getattr(error, "last_worker", None), "address", None)
                record = {"case_id": sweeps.case_id(spec, code), "round": r, "spec": spec, "code": code, "ok": False,
                          "error": f"its worker died on every try (KilledWorker: {error})",
                          "machine": {"label": known.get(worker, UNKNOWN_MACHINE)}}
            except (CancelledError, OSError) as error:
                raise SchedulerLost(f"lost the Dask scheduler at {self.address} ({type(error).__name__}): the "
                                    f"results folder holds every case that finished; run the same command again "
                                    f"to resume") from None
            announce(spec, r)
            yield record

    def close(self) -> None:
        try:
            self.client.close(timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, CancelledError):  # the scheduler is gone already
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
