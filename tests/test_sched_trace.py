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


KDAMOND = 350   # a kernel thread: not among the walk's threads
WAITS = "\n".join([
    "# tracer: nop",
    switch(4.999, 0, 0, "swapper/0", "R", CYCLE, "can-cycle"),
    switch(4.999, 1, 0, "swapper/1", "R", RECORDER, "recorder"),   # runs on CPU 1 throughout
    wakeup(5.0005, 0, CYCLE, "can-cycle"),   # woken on its CPU before it switched away: runs on
    switch(5.001, 0, CYCLE, "can-cycle", "S", 0, "swapper/0"),
    wakeup(5.003, 0, CYCLE, "can-cycle"),    # CPU 0 idle, yet it runs 0.4 ms later
    switch(5.0034, 0, 0, "swapper/0", "R", CYCLE, "can-cycle"),
    switch(5.004, 0, CYCLE, "can-cycle", "S", KDAMOND, "kdamond.0"),
    wakeup(5.005, 0, CYCLE, "can-cycle"),    # queued behind kdamond.0 for 0.5 ms
    switch(5.0055, 0, KDAMOND, "kdamond.0", "R", CYCLE, "can-cycle"),
    switch(5.0058, 0, CYCLE, "can-cycle", "S", 0, "swapper/0"),
    wakeup(5.006, 0, CYCLE, "can-cycle"),
    switch(5.00605, 0, 0, "swapper/0", "R", CYCLE, "can-cycle"),   # 50 us: a short wait
    switch(5.010, 1, RECORDER, "recorder", "S", 0, "swapper/1"),
])


def test_a_wait_for_a_cpu_is_charged_to_what_held_that_cpu_and_a_wakeup_while_running_is_none():
    syncs = [OFFSET + t for t in (5.000, 5.002, 5.007)]   # the second period 5 ms of 2: deadline 5.004
    r = sched_trace.analyse(TASKS, WAITS, syncs, 0.002)
    # it ran 5.000-5.001 in the first period (the wake-up at 5.0005 found it on its CPU), then
    # 0.6 + 0.3 + 0.95 ms in the second
    assert r["median_cycle_cpu_ms"] == pytest.approx((1.0 + 1.85) / 2)
    # late span 5.004-5.007: asleep 1.0 + 0.2, runnable 0.5 + 0.05, running 0.3 + 0.95
    assert r["split_ms"] == pytest.approx({"asleep, own process idle": 1.2, "runnable": 0.55, "running": 1.25})
    # the recorder ran on the other CPU all along; the cycle waited on CPU 0 for kdamond.0 only
    assert r["cpu_held_by_ms"] == pytest.approx({"other:kdamond.0": 0.5})
    w = r["waits"]
    assert w["n"] == 3 and w["over"] == 2
    assert (w["p50_us"], w["max_us"]) == pytest.approx((400.0, 500.0))
    held = {k: (v["n"], pytest.approx(v["ms"])) for k, v in w["held_by"].items()}
    assert held == {"other:kdamond.0": (1, 0.5), "nothing (the CPU idle: the VM's)": (1, 0.4)}
    text = sched_trace.report(r)
    assert "3 in the trace" in text and "other:kdamond.0 1 x (0.50 ms)" in text


def test_a_kept_trace_is_read_again_with_its_tasks(tmp_path):
    trace = object.__new__(sched_trace.SchedTrace)   # no tracefs: only what keep writes
    trace.out, trace.offsets = tmp_path, [OFFSET - 0.5, OFFSET + 0.5]
    trace.names, trace.pids = dict(TASKS.names), dict(TASKS.pids)
    trace.keep(TRACE)
    again = sched_trace.SchedTrace.load_tasks(tmp_path)
    assert (again.offset, again.names, again.pids) == (OFFSET, TASKS.names, TASKS.pids)
    syncs = [OFFSET + t for t in (5.000, 5.002, 5.007)]
    text = (tmp_path / "sched_trace.txt").read_text()
    assert sched_trace.analyse(again, text, syncs, 0.002) == sched_trace.analyse(TASKS, TRACE, syncs, 0.002)
