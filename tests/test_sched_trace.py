"""benchmarks/sched_trace.py's attribution of a late SYNC, on a scheduler trace made by hand whose
answer is known: past the missed deadline the cycle thread first sleeps while another thread of
its process runs (the GIL), then is woken but waits for a CPU another process holds, then runs."""
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sched_trace  # noqa: E402

OFFSET = 1000.0   # epoch - monotonic s
CYCLE, WORKER, RECORDER = 100, 101, 200


def switch(t, cpu, prev, prev_comm, state, nxt, next_comm):
    return (f"  {prev_comm}-{prev} [{cpu:03d}] d..2. {t:.6f}: sched_switch: prev_comm={prev_comm} "
            f"prev_pid={prev} prev_prio=120 prev_state={state} ==> next_comm={next_comm} next_pid={nxt} next_prio=49")


def wakeup(t, cpu, tid, comm):
    return f"  python-{WORKER} [{cpu:03d}] d..3. {t:.6f}: sched_wakeup: comm={comm} pid={tid} prio=49 target_cpu=000"


TRACE = "\n".join([
    "# tracer: nop",
    switch(4.999, 0, 0, "swapper/0", "R", CYCLE, "can-cycle"),
    switch(5.0035, 0, CYCLE, "can-cycle", "S", RECORDER, "recorder"),
    switch(5.0038, 1, 0, "swapper/1", "R", WORKER, "object-host"),
    switch(5.005, 1, WORKER, "object-host", "S", 0, "swapper/1"),
    wakeup(5.005, 1, CYCLE, "can-cycle"),
    switch(5.006, 0, RECORDER, "recorder", "R", CYCLE, "can-cycle"),
    switch(5.0071, 0, CYCLE, "can-cycle", "S", 0, "swapper/0"),
    wakeup(5.009, 1, RECORDER, "recorder"),
])
TASKS = SimpleNamespace(offset=OFFSET, names={CYCLE: "cycle process:can-cycle", WORKER: "cycle process:object-host",
                                              RECORDER: "recorder:recorder"},
                        pids={CYCLE: 10, WORKER: 10, RECORDER: 20})


def test_a_late_sync_is_split_into_gil_wait_cpu_wait_and_own_work():
    syncs = [OFFSET + t for t in (5.000, 5.002, 5.007)]   # the second period 5 ms of 2: deadline 5.004
    r = sched_trace.analyse(TASKS, TRACE, syncs, 0.002)
    assert r["long_periods"] == 1 and r["syncs"] == 3
    assert r["late_ms"] == pytest.approx(3.0)
    assert r["split_ms"] == pytest.approx({"asleep, own process ran": 1.0, "runnable": 1.0, "running": 1.0})
    assert r["gil_held_by_ms"] == pytest.approx({"cycle process:object-host": 1.0})
    assert r["cpu_held_by_ms"] == pytest.approx({"recorder:recorder": 1.0})
    # its CPU in the two periods: 2.0 ms, then 1.5 ms before it slept and 1.0 ms after
    assert r["periods"][0]["cycle_cpu_ms"] == pytest.approx(2.5)
    assert r["median_cycle_cpu_ms"] == pytest.approx(2.25)
    text = sched_trace.report(r)
    assert "asleep, own process ran 1.0 ms (33 %)" in text and "recorder:recorder 1.00 ms" in text


def test_a_cycle_thread_that_is_not_named_is_said_so():
    names = {k: v.replace("can-cycle", "python") for k, v in TASKS.names.items()}
    r = sched_trace.analyse(SimpleNamespace(offset=OFFSET, names=names, pids=TASKS.pids), TRACE,
                            [OFFSET + 5.0, OFFSET + 5.007], 0.002)
    assert "no thread named can-cycle" in r["error"]
