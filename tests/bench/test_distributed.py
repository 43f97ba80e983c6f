"""Sweeps on Dask distributed: a LocalCluster of two worker processes runs the local sweep's cases, each once."""
import http.server
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from compare.bench.runs import machines, sweep
from compare.io import MACHINE_LABEL

distributed = pytest.importorskip("distributed")
ours = pytest.importorskip("compare.bench.runs.distributed")
DaskExecutor = ours.DaskExecutor

renders = pytest.mark.gl  # the cases render raster and march in the workers' children

# Results that depend on the clock or the process, not on what was rendered: these and every *_s and *_bytes.
TIMED_KEYS = {"timing", "samples", "machine", "machine_state"}  # machine_state: the load etc. around the run


def tiny_specs():
    return [sweep.check_spec({"method": m, "n": n, "size": [16, 16], "repeats": 1, "warmup": 0, "error_samples": 20})
            for m, n in (("raster", 1), ("march", 2))]


def cluster(workers=2, **env):
    """Worker processes (two), one thread each, holding bench=1 as the README starts them."""
    return distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, resources={"bench": 1},
                                    dashboard_address=None, env=env)


def untimed(record) -> str:
    def drop(value):
        if not isinstance(value, dict):
            return value
        return {k: drop(v) for k, v in value.items() if k not in TIMED_KEYS and not k.endswith(("_s", "_bytes"))}
    return json.dumps(drop(record), sort_keys=True)


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@pytest.fixture(scope="module")
def two_workers():
    with cluster(**{MACHINE_LABEL: "box-a"}) as c:
        yield c


@renders
def test_a_cluster_sweep_records_what_the_local_sweep_records(tmp_path, two_workers):
    local = sweep.sweep(tmp_path / "local", tiny_specs(), progress=False, rounds=1)
    with DaskExecutor(two_workers.scheduler_address) as executor:
        remote = sweep.sweep(tmp_path / "dask", tiny_specs(), progress=False, rounds=1, executor=executor)
    assert all(r["ok"] for r in local + remote)
    assert sorted(map(untimed, remote)) == sorted(map(untimed, local))  # the same cases, frames and errors
    # A worker's record is the local one plus its machine; a local record names none (as before).
    keys = {r["case_id"]: set(r) for r in local}
    assert all(set(r) == keys[r["case_id"]] | {"machine"} for r in remote) and not any("machine" in r for r in local)
    assert {r["machine"]["label"] for r in remote} == {"box-a"}
    assert remote[0]["machine"]["cores"] == os.cpu_count() and "GL_RENDERER" in remote[0]["machine"]["gl"]
    assert [untimed(r) for r in lines(tmp_path / "dask" / sweep.RESULTS)] == [untimed(r) for r in remote]
    # Resumed: nothing left to run, nothing written again.
    with DaskExecutor(two_workers.scheduler_address) as executor:
        again = sweep.sweep(tmp_path / "dask", tiny_specs(), progress=False, rounds=1, executor=executor)
    assert len(again) == 2 and len(lines(tmp_path / "dask" / sweep.RESULTS)) == 2


@renders
def test_a_worker_killed_mid_case_costs_a_rerun_not_a_record(tmp_path, two_workers):
    import psutil

    specs = tiny_specs()
    killed = {}

    def case_specs(processes):
        """The spec of each case child still alive; a process may end between listing and reading it."""
        found = {}
        for process in processes:
            try:
                argv = process.cmdline()
            except (psutil.NoSuchProcess, psutil.ZombieProcess):
                continue
            if "compare.bench.runs.case" in " ".join(argv):
                found[process] = argv[-1]
        return found

    def kill_a_worker_mid_case(client):
        pids = client.run(os.getpid)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            for pid in pids.values():
                try:
                    children = psutil.Process(pid).children(recursive=True)
                except psutil.NoSuchProcess:
                    continue
                cases = case_specs(children)
                if cases:
                    os.kill(pid, signal.SIGKILL)  # the worker, while its case runs
                    killed["spec"] = json.loads(next(iter(cases.values())))
                    for case in cases:  # the orphaned case is ours to end too
                        try:
                            case.kill()
                        except psutil.NoSuchProcess:
                            pass
                    return
            time.sleep(0.05)

    with DaskExecutor(two_workers.scheduler_address) as executor:
        killer = threading.Thread(target=kill_a_worker_mid_case, args=(executor.client,))
        killer.start()
        try:
            records = sweep.sweep(tmp_path, specs, progress=False, rounds=1, executor=executor)
        finally:
            killer.join()
    assert killed, "no case was seen running"
    written = lines(tmp_path / sweep.RESULTS)
    keys = sorted((r["case_id"], r["round"]) for r in written)
    assert keys == sorted((sweep.case_id(s), 0) for s in specs)  # each once, none lost
    assert len(records) == 2 and all(r["ok"] for r in written)
    assert {k: v for k, v in killed["spec"].items() if k != "error"} in [
        {k: v for k, v in s.items() if k not in ("group", "error")} for s in specs]


@renders
def test_each_record_names_the_machine_of_the_worker_that_ran_it(tmp_path):
    """One worker of the LocalCluster labelled box-a, one started as the README says with the label box-b."""
    with cluster(1, **{MACHINE_LABEL: "box-a"}) as c:
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", c.scheduler_address,
                                   "--nworkers", "1", "--nthreads", "1", "--resources", "bench=1", "--no-dashboard"],
                                  env={**os.environ, MACHINE_LABEL: "box-b"}, start_new_session=True,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            with DaskExecutor(c.scheduler_address) as executor:
                executor.client.wait_for_workers(2, timeout=60)
                assert sorted(executor.labels().values()) == ["box-a", "box-b"]
                records = sweep.sweep(tmp_path, tiny_specs(), progress=False, rounds=1, executor=executor)
        finally:
            os.killpg(worker.pid, signal.SIGTERM)
            try:
                worker.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
    assert all(r["ok"] for r in records)
    groups = machines.split(records, json.loads((tmp_path / sweep.MACHINE).read_text()))
    assert set(groups) == {r["machine"]["label"] for r in records} <= {"box-a", "box-b"}
    for label, group in groups.items():
        assert group["machine"]["label"] == label and {r["machine"]["label"] for r in group["runs"]} == {label}
    # Pooled per machine: a case's rounds on box-a never join its rounds on box-b.
    for label, pooled in machines.pooled(groups).items():
        for case in pooled:
            assert case["rounds"] == sum(1 for r in groups[label]["runs"] if r["case_id"] == case["case_id"])


def test_a_run_that_comes_back_twice_is_written_once(tmp_path):
    spec = tiny_specs()[0]
    record = {"case_id": sweep.case_id(spec), "round": 0, "spec": spec, "ok": False, "error": "made up"}

    def twice(todo, announce):
        for s, r in todo:
            announce(s, r)
            yield record
            yield record

    records = sweep.sweep(tmp_path, [spec], progress=False, rounds=1, executor=twice)
    assert len(records) == 1 and lines(tmp_path / sweep.RESULTS) == [record]


def test_a_bad_or_unreachable_scheduler_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    from compare.cli import main

    (tmp_path / "specs.json").write_text(json.dumps([{"method": "raster", "n": 1, "size": [8, 8]}]))
    code = main(["sweep", "--specs", str(tmp_path / "specs.json"), "--out", str(tmp_path / "out"),
                 "--scheduler", "not an address"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "tcp://HOST:PORT" in err
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match=r"cannot reach a Dask scheduler at tcp://127.0.0.1:1 within 1 s \(Connection "
                                         r"refused\): start one"):
        DaskExecutor("tcp://127.0.0.1:1", timeout=1)


@pytest.mark.parametrize("address, words", [
    ("tls://127.0.0.1:8786", "only tcp:// addresses are supported here, not tls://"),
    ("ucx://127.0.0.1:8786", "not ucx://"),
    ("ws://127.0.0.1:8786", "not ws://"),
    ("inproc://127.0.0.1/1", "not inproc://"),
    ("tcp://user@127.0.0.1:1", "a Dask address has no user name"),
    ("tcp://user:secret@127.0.0.1:1", "a Dask address has no user name"),
    ("tcp://127.0.0.1", "is not a Dask scheduler address"),
    ("tcp://127.0.0.1:0", "is not a Dask scheduler address"),
    ("tcp://127.0.0.1:99999", "is not a Dask scheduler address"),
    ("tcp://127.0.0.1:8786/path", "is not a Dask scheduler address"),
    ("tcp://127.0.0.1:8786?x=1", "is not a Dask scheduler address"),
    ("not an address", "is not a Dask scheduler address"),
])
def test_an_address_this_project_cannot_reach_is_refused_at_the_door(address, words):
    with pytest.raises(ValueError) as refused:
        ours.check_address(address)
    message = str(refused.value)
    assert words in message and "pass tcp://HOST:PORT" in message and "\n" not in message


def test_an_address_is_tcp_host_and_port():
    assert ours.check_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert ours.check_address("tcp://Box.local:8786/") == "tcp://box.local:8786"
    assert ours.check_address("[::1]:8786") == "tcp://[::1]:8786"


def test_a_refused_scheme_is_one_line_exit_2_on_the_command_line(tmp_path, capsys):
    from compare.cli import main

    (tmp_path / "specs.json").write_text(json.dumps([{"method": "raster", "n": 1, "size": [8, 8]}]))
    code = main(["sweep", "--specs", str(tmp_path / "specs.json"), "--out", str(tmp_path / "out"),
                 "--scheduler", "tls://127.0.0.1:8786"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and "not tls://" in err[0]
    assert not (tmp_path / "out").exists()


@pytest.fixture
def silent_port():
    """A port that accepts connections and never says a word."""
    with socket.create_server(("127.0.0.1", 0)) as server:
        held = []

        def accept():
            while True:
                try:
                    held.append(server.accept()[0])
                except OSError:  # the server was closed
                    return

        threading.Thread(target=accept, daemon=True).start()
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
        for connection in held:
            connection.close()


class QuietHandler(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(200)
        self.end_headers()

    def log_message(self, *args):  # the server's log would share the command's stderr here
        pass


@pytest.fixture
def http_port():
    """An HTTP server, answering whatever it reads as HTTP does (a 400 for Dask's handshake)."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), QuietHandler)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.mark.parametrize("peer", ["silent_port", "http_port"])
def test_a_peer_that_is_no_dask_scheduler_is_one_line_within_the_connect_time(tmp_path, capsys, monkeypatch,
                                                                             request, peer):
    from compare.cli import main

    address = request.getfixturevalue(peer)
    monkeypatch.setattr(ours, "CONNECT_TIMEOUT_S", 0.5)
    (tmp_path / "specs.json").write_text(json.dumps([{"method": "raster", "n": 1, "size": [8, 8]}]))
    start = time.monotonic()
    code = main(["sweep", "--specs", str(tmp_path / "specs.json"), "--out", str(tmp_path / "out"),
                 "--scheduler", address])
    assert time.monotonic() - start < 10
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith(f"error: {address} ") and "pass tcp://HOST:PORT" in err[0]
    assert "said nothing in Dask's protocol within 0.5 s" in err[0] or "other than Dask's protocol" in err[0]
    assert not (tmp_path / "out").exists()


def test_nothing_listening_is_told_apart_from_something_that_is_not_dask():
    with socket.create_server(("127.0.0.1", 0)) as closed:
        port = closed.getsockname()[1]
    start = time.monotonic()
    with pytest.raises(ValueError, match=f"cannot reach a Dask scheduler at tcp://127.0.0.1:{port} within 5 s "
                                         r"\(Connection refused\): start one"):
        DaskExecutor(f"tcp://127.0.0.1:{port}")
    assert time.monotonic() - start < 5  # refused at once, not retried for the whole connect time


def test_a_workers_address_is_named_as_such(two_workers):
    worker = next(iter(two_workers.scheduler_info["workers"]))
    with pytest.raises(ValueError, match="is a Dask Worker, not a scheduler: pass tcp://HOST:PORT"):
        DaskExecutor(worker, timeout=5)
