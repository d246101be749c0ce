"""Ending threads and child processes at normal priority (rclpy-free, Linux).

Why: when a task is reaped (its parent's wait, or a thread's own exit), the kernel drops the
task's /proc entries (release_task -> proc_invalidate_siblings_dcache -> shrink_dcache_parent: the
stack seen), and that loop waits for entries another task has taken to free meanwhile (a ``ps``,
a CPU meter reading /proc). A SCHED_FIFO task in that loop never yields the CPU to that other task
if it is at normal priority on the same CPU: measured here (2026-12-24), two control processes' main threads at SCHED_FIFO 10
in ``Popen.wait`` for their cycle process sat in ``shrink_dcache_parent`` for 15-20 minutes, each
at 92 % of a CPU, deaf to SIGKILL, the machine's load average at 41; set to SCHED_IDLE, both were
done within 5 s. So every thread of ours leaves SCHED_FIFO before it ends (exo_common.os_thread),
a process leaves it before its shutdown (``leave_fifo(all_threads=True)``), a child is reaped
only at normal priority (``reap``), and a look at whether a child still runs does not reap it
(``exit_status``: the reaping happens later, in ``reap``).
"""
from __future__ import annotations

import os
import signal
import subprocess


def leave_fifo(all_threads: bool = False) -> int:
    """The calling thread (``all_threads``: every thread of this process) from a real-time policy
    back to SCHED_OTHER; threads already at a normal policy stay as they are. Returns how many
    threads changed. Never raises: a thread that ended meanwhile, or a platform without
    sched_setscheduler, changes nothing."""
    if all_threads:
        return demote_process(os.getpid())
    return _to_normal([0] if _realtime(0) else [])   # 0: the calling thread


def demote_process(pid: int) -> int:
    """Every thread of process ``pid`` from a real-time policy to SCHED_OTHER (allowed for a
    process of the same user without privilege): the last resort for a child that SIGKILL did not
    end because it spins in the kernel at SCHED_FIFO (the module docstring). Returns how many
    threads changed; never raises."""
    return _to_normal(realtime_threads(pid))


def realtime_threads(pid: int) -> list[int]:
    """The thread ids of process ``pid`` at SCHED_FIFO or SCHED_RR ([] if it is gone, or on a
    platform without /proc or sched_getscheduler)."""
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return []
    return [t for t in tids if _realtime(t)]


def _realtime(tid: int) -> bool:
    try:
        return os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR)
    except (AttributeError, OSError):   # no such call here, or the thread ended
        return False


def _to_normal(tids: list[int]) -> int:
    changed = 0
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            changed += 1
        except OSError:   # ended meanwhile
            pass
    return changed


def exit_status(proc: subprocess.Popen) -> int | None:
    """``proc``'s exit status as Popen.returncode gives it (a negative signal number if a signal
    ended it), None while it runs -- without reaping it (waitid with WNOWAIT), so that a real-time
    thread may ask; ``reap`` collects it later."""
    if proc.returncode is not None:
        return proc.returncode
    try:
        info = os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
    except (AttributeError, OSError):   # no waitid here, or reaped already (ChildProcessError)
        return proc.poll()
    if info is None or info.si_pid == 0:
        return None
    return -info.si_status if info.si_code in (os.CLD_KILLED, os.CLD_DUMPED) else info.si_status


def reap(proc: subprocess.Popen, timeout_s: float, terminate: bool = False) -> int:
    """Wait up to ``timeout_s`` for ``proc`` to end (after SIGTERM with ``terminate``), kill it if
    it has not, and collect it -- with the calling thread at normal priority (see the module
    docstring). Returns its exit status."""
    leave_fifo()
    if terminate and exit_status(proc) is None:
        try:
            proc.send_signal(signal.SIGTERM)
        except ProcessLookupError:
            pass
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()
