"""The machine stall monitor (tests/machine_stall.py), the test equipment that tells a freeze of the
machine from a fault of the graph: a freeze it lived through shows, with when and how long."""
import os
import signal
import time

from machine_stall import MachineStalls


def test_a_freeze_of_the_monitor_shows_as_one_stall_of_its_length():
    with MachineStalls(threshold_s=0.03) as m:
        assert m.measured, m.policy
        time.sleep(0.3)
        t0 = time.time()
        os.kill(m._proc.pid, signal.SIGSTOP)   # what a frozen machine does to it
        time.sleep(0.12)
        os.kill(m._proc.pid, signal.SIGCONT)
        time.sleep(0.3)
        t1 = time.time()
        seen = m.stalls(t0 - 0.2, t1)
        assert len(seen) == 1, seen
        start, gap = seen[0]
        assert 0.11 <= gap < 0.2 and t0 - 0.01 <= start <= t0 + 0.01, (start - t0, gap)
        assert m.stalls(t0 - 10, t0 - 0.3) == []   # none before: the quiet monitor sees no stall


def test_the_monitor_runs_on_the_cpu_it_is_given():
    cpu = max(os.sched_getaffinity(0))
    with MachineStalls(threshold_s=0.003, period_s=0.002, cpu=cpu) as m:
        assert os.sched_getaffinity(m._proc.pid) == {cpu}
