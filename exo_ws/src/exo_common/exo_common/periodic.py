"""A periodic loop on its own thread with absolute deadlines and timing statistics (rclpy-free).

rclpy timers skip missed periods and run 3-13 % slow under load here; this loop keeps the mean
rate by scheduling on absolute deadlines, catches up after a short stall and skips ahead (counting
the missed cycles) only after a long one. Used by the nodes that must hold 500 Hz.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np

from . import os_thread


class PeriodicLoop:
    def __init__(self, period_s: float, fn, name: str = "periodic", max_catch_up: int = 25, priority: int = 0):
        """``priority``: SCHED_FIFO priority of the loop's thread (1..99; 0 = the normal scheduler);
        refused (no privilege) -> ``priority_report`` says so and the loop runs at normal priority."""
        if not period_s > 0:
            raise ValueError(f"period must be positive, got {period_s}")
        self.period, self.fn, self.max_catch_up = float(period_s), fn, max_catch_up
        self.priority, self.priority_report = int(priority), "off"
        self._stop = threading.Event()
        self._thread = os_thread.Thread(target=self._run, name=name, daemon=True)
        self.starts = SampleWindow(10000)   # monotonic s of each cycle's start
        self.cycles = self.missed = self.overruns = 0

    def start(self):
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0):
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _run(self):
        if self.priority:
            self.priority_report = set_fifo(self.priority)
        next_t = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            self.starts.append(now)
            self.fn(now)
            self.cycles += 1
            next_t += self.period
            late = time.monotonic() - next_t
            if late > 0:
                self.overruns += 1
                if late > self.max_catch_up * self.period:  # long stall: skip ahead, count the loss
                    skipped = int(late / self.period)
                    self.missed += skipped
                    next_t += skipped * self.period
            else:
                self._stop.wait(-late)

    def timing(self, last: int = 5000) -> dict:
        """Period p50/p99/max (ms) over the last cycles, overruns and missed cycles."""
        return {**spread_ms(np.diff(self.starts.last(last))),
                "overruns": self.overruns, "missed": self.missed}


class SampleWindow:
    """The newest ``size`` numbers of a stream (a real-time thread's timings), in one preallocated
    float64 array. Why not a deque: ``append`` keeps no float object, and a window of a deque's
    floats lies scattered over the heap -- copying 1,000 of each of the bus cycle's six figures
    cost a worker of the cycle process 1.7 ms of CPU under its GIL in a walk (0.3 ms in a quiet
    benchmark); here ``last`` is one contiguous copy. One writer thread; readers anywhere."""

    def __init__(self, size: int):
        if size < 1:
            raise ValueError(f"a sample window needs a size >= 1, got {size}")
        self.size = int(size)
        self._a = np.zeros(self.size)
        self._n = 0   # samples appended so far

    def append(self, x: float) -> None:
        self._a[self._n % self.size] = x
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, self.size)

    def last(self, n: int | None = None) -> np.ndarray:
        """The newest ``n`` (all: None) samples, oldest first (a copy). Only those are copied (the
        caller may be a worker of the cycle process, whose copy holds the GIL the cycle thread
        waits for), and again if the writer appended so many meanwhile that it overwrote them.
        ``append`` writes its slot and counts it with no thread switch between (CPython switches
        threads at calls and loop jumps, not between those two statements); a switch there would
        hide one overwrite of a whole window's oldest sample, as the whole-window copy did before."""
        while True:
            count = self._n
            k = min(count, self.size) if n is None else max(0, min(n, count, self.size))
            i = count % self.size
            out = self._a[i - k:i].copy() if k <= i else np.concatenate((self._a[self.size - (k - i):], self._a[:i]))
            if self._n - count <= self.size - k:   # the appends since wrote only slots outside these k
                return out

    def __iter__(self):
        return iter(self.last().tolist())


def spread_ms(samples_s) -> dict:
    """{'p50_ms', 'p99_ms', 'max_ms'} of durations in s (NaN for no samples)."""
    t = np.asarray(samples_s, dtype=float)
    if t.size == 0:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    p50, p99, top = np.percentile(t, [50, 99, 100]) * 1e3
    return {"p50_ms": float(p50), "p99_ms": float(p99), "max_ms": float(top)}


#: SCHED_FIFO priorities (Linux 1..99), with 0 = the normal scheduler: a loop's or a thread's setting
FIFO_PRIORITIES = (0, 99)


def set_fifo(priority: int) -> str:
    """SCHED_FIFO ``priority`` for the calling thread (Linux: that thread only; the threads it
    starts later inherit it). Returns what happened, for /diagnostics: "SCHED_FIFO n" or
    "refused: ..." (no privilege: not fatal, the thread stays at normal priority)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO {priority}"
    except (PermissionError, OSError) as exc:
        return f"refused: {exc.strerror or exc}"
