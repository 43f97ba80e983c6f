"""Many clients against a demo server on loopback, and a health probe timed beside them.
"""
from __future__ import annotations

import argparse
import http.client
import json
import multiprocessing
import random
import socket
import threading
import time
from collections import Counter

# What the clients ask, in proportion: the cheap answers, the refusals, renders the cache
# answers after their first time, renders nobody asked before (most get 503 while the
# worker is busy), and posted bodies refused at the door.
MIX = (
    [("GET", "/api/config", None)] * 6
    + [("GET", "/api/live/config", None)] * 2
    + [("GET", "/static/app.js", None)] * 2
    + [("GET", "/", None)]
    + [("GET", "/api/progress", None)] * 2
    + [("GET", "/api/render?method=march&n=-1", None)] * 2
    + [("GET", "/api/render?method=lasers", None)]
    + [("GET", "/nope", None)]
    + [("GET", f"/api/render?method={m}&n=2&size=32x32", None) for m in ("raster", "trace", "march")] * 2
    + [("GET", "/api/lit?method=trace&n=3&size=1024x1024&effects=dof:0.5@5x256,ao,soft-shadows", None)]
    + [("POST", "/api/check", b"[" * 5000), ("POST", "/api/check", b'{"n": 1' + b"0" * 5000 + b"}"),
       ("GET", "/api/check", None)]
)
UNIQUE_RENDER = "/api/render?method=march&n=1&size=16x16&eye={:.6f},1.3,1.6"
UNIQUE_SHARE = 0.02  # of requests: a render no client asked before


def _one(address, method: str, path: str, body, timeout: float) -> str:
    """Send one request; its status as text, or how it failed."""
    connection = http.client.HTTPConnection(*address, timeout=timeout)
    try:
        headers = {"Content-Type": "application/json"} if body is not None else {}
        connection.request(method, path, body=body, headers=headers)
        response = connection.getresponse()
        response.read()
        return str(response.status)
    except (ConnectionResetError, BrokenPipeError, http.client.RemoteDisconnected):
        return "reset"
    except ConnectionRefusedError:
        return "refused"
    except (TimeoutError, socket.timeout):
        return "timeout"
    except OSError as error:
        return type(error).__name__
    finally:
        connection.close()


def _client(address, deadline: float, seed: int, timeout: float, outcomes: Counter, lock) -> None:
    rng = random.Random(seed)
    mine = Counter()
    while time.time() < deadline:
        if rng.random() < UNIQUE_SHARE:
            method, path, body = "GET", UNIQUE_RENDER.format(4 + rng.random()), None
        else:
            method, path, body = rng.choice(MIX)
        mine[_one(address, method, path, body, timeout)] += 1
    with lock:
        outcomes.update(mine)


def clients(address, count: int, seconds: float, timeout: float, answer) -> None:
    """``count`` client threads for ``seconds``; puts ``{outcome: count}`` on ``answer`` (a queue)."""
    outcomes, lock = Counter(), threading.Lock()
    deadline = time.time() + seconds
    threads = [threading.Thread(target=_client, args=(address, deadline, i, timeout, outcomes, lock), daemon=True)
               for i in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(seconds + 2 * timeout)
    answer.put(dict(outcomes))


def percentile(values: list, q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


def run(address, count: int = 200, seconds: float = 60.0, probe_every: float = 0.1, timeout: float = 30.0) -> dict:
    """``count`` clients for ``seconds`` in a child process, the health probe here; the figures as a dict.

    The clients run in a process of their own, so that their threads' GIL never delays the probe: what the probe
    times is the server's answer. The figures: the health probe's latencies (p50, p99, max), the requests sent, and
    how each ended (an HTTP status, or ``reset``, ``timeout``, ``refused``: a request without an answer)."""
    context = multiprocessing.get_context("spawn")
    answer = context.Queue()
    child = context.Process(target=clients, args=(tuple(address), count, seconds, timeout, answer), daemon=True)
    child.start()
    time.sleep(min(2.0, seconds / 10))  # the clients' threads up and sending
    latencies, probe_outcomes = [], Counter()
    end = time.monotonic() + seconds - min(2.0, seconds / 10)
    while time.monotonic() < end:
        start = time.monotonic()
        outcome = _one(address, "GET", "/api/health", None, timeout)
        latencies.append(time.monotonic() - start)
        probe_outcomes[outcome] += 1
        time.sleep(max(0.0, probe_every - (time.monotonic() - start)))
    outcomes = answer.get(timeout=seconds + 3 * timeout)
    child.join(10)
    answered = sum(n for status, n in outcomes.items() if status.isdigit())
    return {"clients": count, "seconds": seconds, "requests": sum(outcomes.values()), "answered": answered,
            "unanswered": sum(outcomes.values()) - answered, "outcomes": outcomes,
            "health": {"probes": len(latencies), "outcomes": dict(probe_outcomes),
                       "p50_s": round(percentile(latencies, 0.5), 4), "p99_s": round(percentile(latencies, 0.99), 4),
                       "max_s": round(max(latencies, default=float("nan")), 4),
                       "over_0.5_s": sum(t > 0.5 for t in latencies)}}


def main() -> None:
    """Run by hand for the full load, against a server started with ``python -m compare serve``::

        .venv/bin/python -m tests.demo.load --port 8000 --clients 200 --seconds 60

    It prints :func:`run`'s figures as one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--clients", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    print(json.dumps(run((args.host, args.port), args.clients, args.seconds), indent=1))


if __name__ == "__main__":
    main()
