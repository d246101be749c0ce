"""Threads the kernel knows by their names (rclpy-free).

CPython 3.11 names its threads for Python only: the kernel, and with it ``top -H``, ``ps -L``,
``chrt -p``, perf and the scheduler trace (benchmarks/sched_trace.py), sees every thread of a
process under the process's name. ``Thread`` is threading.Thread that gives its OS thread its
Python name (the first 15 bytes: the kernel's limit) as it starts, so the bus cycle is
``can-cycle`` there, e.g. ``ps -eLo tid,cls,rtprio,comm | grep can-cycle`` shows its SCHED_FIFO
priority.
"""
from __future__ import annotations

import ctypes
import threading

from . import leave_realtime

_PR_SET_NAME = 15   # prctl(2)
_libc = None


def set_name(name: str) -> bool:
    """The calling thread's kernel name (``/proc/self/task/<tid>/comm``); False where there is no
    prctl (not Linux): the name stays the process's, nothing else changes."""
    global _libc
    if _libc is None:   # the process's own symbols: ctypes.util.find_library would run ldconfig (7 ms)
        _libc = ctypes.CDLL(None, use_errno=True)
    if not hasattr(_libc, "prctl"):
        return False
    return _libc.prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0) == 0


class Thread(threading.Thread):
    """threading.Thread whose OS thread carries its name (set first thing in the new thread)."""

    def run(self):
        set_name(self.name)
        try:
            super().run()
        finally:   # a real-time thread's exit is a reaping of it: at normal priority (leave_realtime)
            leave_realtime.leave_fifo()
