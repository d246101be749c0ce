"""Threads and children end at normal priority (exo_common.leave_realtime: a SCHED_FIFO reaper can
hold the kernel's /proc clean-up for minutes). Needs the privilege to set SCHED_FIFO, as the
driver's real-time set-up does (root, CAP_SYS_NICE or an rtprio limit): without it the tests fail
and say so -- what they check cannot be checked without it."""
import os
import signal
import subprocess
import sys
import threading

import pytest

from exo_common import leave_realtime, os_thread


NO_PRIVILEGE = ("setting SCHED_FIFO was refused: run the tests as root, with CAP_SYS_NICE or with an "
                "rtprio limit (ulimit -r)")


def _fifo(priority: int = 10) -> None:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        pytest.fail(NO_PRIVILEGE)


@pytest.fixture
def restore_policy():
    yield
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def test_a_child_is_reaped_with_the_waiting_thread_at_normal_priority(restore_policy):
    assert threading.current_thread() is threading.main_thread()   # its tid is the pid the child asks about
    _fifo()
    # the child looks at its parent's main thread while the parent waits for it in reap()
    child = subprocess.Popen([sys.executable, "-c", "import os, time; time.sleep(0.3); "
                              "print(os.sched_getscheduler(os.getppid()))"], stdout=subprocess.PIPE, text=True)
    assert leave_realtime.reap(child, 10.0) == 0
    assert int(child.stdout.read()) == os.SCHED_OTHER
    child.stdout.close()


def test_whether_a_child_runs_is_told_without_reaping_it():
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.exit(3)"])
    # ended but not collected: a zombie, whose /proc entry is still there
    for _ in range(200):
        if leave_realtime.exit_status(child) is not None:
            break
        threading.Event().wait(0.01)
    assert leave_realtime.exit_status(child) == 3
    with open(f"/proc/{child.pid}/stat") as f:
        assert f.read().split(")")[1].split()[0] == "Z"
    assert leave_realtime.reap(child, 5.0) == 3
    assert not os.path.exists(f"/proc/{child.pid}")   # collected now

    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    assert leave_realtime.exit_status(sleeper) is None
    sleeper.send_signal(signal.SIGKILL)
    for _ in range(200):
        if leave_realtime.exit_status(sleeper) is not None:
            break
        threading.Event().wait(0.01)
    assert leave_realtime.exit_status(sleeper) == -signal.SIGKILL   # as Popen.returncode says it
    assert leave_realtime.reap(sleeper, 5.0) == -signal.SIGKILL


def test_a_child_that_does_not_end_is_killed_and_reaped():
    stubborn = subprocess.Popen([sys.executable, "-c", "import signal, time; "
                                 "signal.signal(signal.SIGTERM, signal.SIG_IGN); print(1, flush=True); time.sleep(30)"],
                                stdout=subprocess.PIPE, text=True)
    stubborn.stdout.readline()   # its SIGTERM handler is in place
    assert leave_realtime.reap(stubborn, 0.3, terminate=True) == -signal.SIGKILL
    stubborn.stdout.close()


def test_every_thread_of_the_process_leaves_fifo(restore_policy):
    ready, done, tid = threading.Event(), threading.Event(), []

    def realtime_thread():
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
        tid.append(threading.get_native_id())
        ready.set()
        done.wait(10)

    t = threading.Thread(target=realtime_thread)
    _fifo()
    t.start()
    assert ready.wait(5)
    assert os.sched_getscheduler(tid[0]) == os.SCHED_FIFO
    assert leave_realtime.leave_fifo(all_threads=True) >= 2   # this one and the other
    assert os.sched_getscheduler(tid[0]) == os.SCHED_OTHER
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    assert leave_realtime.leave_fifo(all_threads=True) == 0   # nothing left to change
    done.set()
    t.join()


def test_an_os_thread_ends_at_normal_priority(monkeypatch, restore_policy):
    _fifo()   # the privilege, for the thread below
    seen = []
    original = leave_realtime.leave_fifo

    def leave_and_look(*a, **kw):
        n = original(*a, **kw)
        seen.append((n, os.sched_getscheduler(0)))
        return n

    monkeypatch.setattr(leave_realtime, "leave_fifo", leave_and_look)
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))   # the new thread starts at normal priority
    t = os_thread.Thread(target=lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(30)), name="rt-worker")
    t.start()
    t.join(5)
    assert seen == [(1, os.SCHED_OTHER)]   # it was at SCHED_FIFO when its target returned


def test_a_child_at_fifo_is_demoted_whole():
    child = subprocess.Popen(["chrt", "-f", "5", sys.executable, "-c",
                              "import threading, time; threading.Thread(target=time.sleep, args=(3,)).start(); "
                              "print(1, flush=True); time.sleep(3)"], stdout=subprocess.PIPE, text=True)
    try:
        if child.stdout.readline().strip() != "1":
            pytest.fail(f"chrt -f: {NO_PRIVILEGE}")
        tids = [int(t) for t in os.listdir(f"/proc/{child.pid}/task")]
        assert len(tids) == 2 and all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in tids)
        assert leave_realtime.demote_process(child.pid) == 2
        assert all(os.sched_getscheduler(t) == os.SCHED_OTHER for t in tids)
    finally:
        leave_realtime.reap(child, 0.1)
        child.stdout.close()
    assert leave_realtime.demote_process(child.pid) == 0   # gone: nothing to change, no error
