"""The machine's state a record carries: load, steal time, frequencies, thread pools; a loaded case flagged."""
from compare import io


def state(load, jiffies, cores=2):
    return {"load": [load, load, load], "cores": cores, "cpu_jiffies": jiffies}


def test_machine_state_reads_what_the_kernel_lets_it():
    found = io.machine_state()
    assert len(found["load"]) == 3 and found["cores"] >= 1
    assert found["cpu_jiffies"] is None or len(found["cpu_jiffies"]) == 8
    assert set(found["thread_env"]) == set(io.THREAD_ENV)


def test_steal_share_is_the_stolen_part_of_the_time_between_two_readings():
    before = state(0.5, [100, 0, 50, 800, 0, 0, 0, 50])
    after = state(0.5, [200, 0, 100, 1600, 0, 0, 0, 100])  # 1000 jiffies passed, 50 of them stolen
    assert io.steal_share(before, after) == 50 / 1000
    assert io.steal_share(before, before) is None and io.steal_share({"cpu_jiffies": None}, after) is None


def test_a_case_is_under_load_when_the_load_passes_the_cores_before_or_after():
    quiet, busy = state(1.5, None), state(2.5, None)
    assert not io.under_load(quiet, quiet, 1.0)
    assert io.under_load(quiet, busy, 1.0) and io.under_load(busy, quiet, 1.0)


def test_every_sweep_run_carries_the_state_around_it_and_the_rules():
    from compare.bench import rules
    from compare.bench.runs import sweep

    record = sweep.observed(lambda: {"ok": True})
    state = record["machine_state"]
    assert record["ok"] and {"before", "after", "steal_share", "under_load"} <= set(state)
    assert state["child_env"]["LP_NUM_THREADS"]  # llvmpipe's threads are set, not guessed
    assert len(rules.RULES_SHA256) == 64 and rules.identity()["sha256"] == rules.RULES_SHA256
