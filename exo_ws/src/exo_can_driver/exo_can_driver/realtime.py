"""Real-time set-up of the bus cycle's thread and its process (rclpy-free, Linux).

Each measure is a setting of ``realtime.*`` in config/can_driver.yaml, because each was measured
(docs/architecture.md, "The control cycle"): kept on by default only where it helped on the wire.

- ``priority``: SCHED_FIFO priority of the cycle thread (1..99; 0 = the normal scheduler). Linux
  applies sched_setscheduler(0, ...) to the calling thread only. Needs root or CAP_SYS_NICE / an
  rtprio limit; refused -> reported, not fatal.
- ``process_priority``: SCHED_FIFO priority (below ``priority``) of the process's other threads,
  set on the thread that builds the node, so that the threads started after it inherit it; 0 =
  normal. Why: the cycle thread waits for the GIL whenever another thread of the process holds it;
  a holder at normal priority preempted by other processes (the model, the recorder) keeps the
  GIL -- and the cycle -- waiting for as long (priority inversion through the GIL).
- ``mlockall``: lock the process's pages (no page fault on the cycle); refused -> reported. With
  it every mapping made later is faulted in and locked when it is made, so the process's first
  BLAS call (OpenBLAS maps its work buffer, 32 MB here) is made before it (``warm_up``).
- ``cpus``: CPU affinity of the cycle thread ([-1] = any: a ROS parameter list cannot be empty).
- ``switch_interval_s``: sys.setswitchinterval, how long another Python thread may hold the GIL
  while the cycle thread waits for it (CPython's default 5 ms is 2.5 periods at 500 Hz); 0 = keep.
- ``gil_hold``: the last part of the cycle thread's sleep before each SYNC, as a fraction of the
  SYNC period, slept holding the GIL (``sleep_until``). Why: a Python thread woken from a sleep
  must take the GIL back, and if another thread of the process holds it, the cycle starts late by
  as long (the wire's late SYNCs of a quiet walk: woken on time by the kernel, as a SCHED_FIFO 99
  monitor on each CPU saw, then late by 0.5-4 ms). Taken that much earlier, the GIL is the cycle's
  at its deadline; the process's other threads wait that long each period. 0 = off.
- ``gc``: "freeze" = a full collection and gc.freeze() when the cycle thread starts, before its
  first SYNC (the start-up objects leave the collector's generations, so a collection in the
  cycle has little to traverse: without it the walk's first full collection held SYNC 21-30 ms on
  the wire); "default" = CPython's. The thresholds stay CPython's: many short collections, each
  far below a period (a generation-0 threshold raised to 50,000 made rare collections of several
  ms, and skipped cycles with them).
- ``cpu_latency_us``: a PM QoS request (/dev/cpu_dma_latency, the kernel's CPU latency QoS) held
  for the process's life: no CPU enters an idle state whose exit latency is longer (0 = the idle
  loop polls instead of halting); -1 = off. System-wide: the idle CPUs cost power while it is held
  (the request goes with the process). Why: every wake-up of a thread -- the cycle thread at its
  SYNC deadline, the GIL handed to a thread on the other CPU -- lands on a CPU that is idle most
  of the time, and a halted CPU (on this VM: cpuidle-haltpoll's halt, a VM exit) takes long to
  come back: a ping-pong between two SCHED_FIFO processes on the two CPUs took 106 / 420 us
  (p50 / p99) a round trip without the request, 18 / 79 us with it.
"""
from __future__ import annotations

import ctypes
import gc
import os
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from exo_common.periodic import FIFO_PRIORITIES, set_fifo

PARAMETERS = ("realtime.priority", "realtime.process_priority", "realtime.mlockall", "realtime.cpus",
              "realtime.switch_interval_s", "realtime.gil_hold", "realtime.gc", "realtime.cpu_latency_us")
GIL_HOLD_MAX = 0.5   # of the SYNC period: the other threads (reference chunks, the Notifier) need the rest
GC_MODES = ("default", "freeze")
_MCL_CURRENT, _MCL_FUTURE = 1, 2
_CLOCK_MONOTONIC, _TIMER_ABSTIME, _EINTR = 1, 1, 4   # Linux time.h, errno.h
CPU_LATENCY_QOS = "/dev/cpu_dma_latency"   # Documentation/power/pm_qos_interface.rst: an s32 in us
_cpu_latency = None   # (fd, us) of the request this process holds: closing the fd (or exiting) ends it


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


# PyDLL: its calls keep the GIL (ctypes.CDLL's release it)
_libc_holding_gil = ctypes.PyDLL(None, use_errno=True)
_libc_holding_gil.clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]


@dataclass(frozen=True)
class Settings:
    priority: int = 0
    process_priority: int = 0
    mlockall: bool = False
    cpus: tuple = ()
    switch_interval_s: float = 0.0
    gil_hold: float = 0.0
    gc: str = "default"
    cpu_latency_us: int = -1

    @classmethod
    def from_parameters(cls, p: dict) -> "Settings":
        s = cls(int(p.get("priority", 0)), int(p.get("process_priority", 0)), bool(p.get("mlockall", False)),
                tuple(int(c) for c in (p.get("cpus") or ()) if int(c) >= 0), float(p.get("switch_interval_s", 0.0)),
                float(p.get("gil_hold", 0.0)), str(p.get("gc", "default")), int(p.get("cpu_latency_us", -1)))
        lo, hi = FIFO_PRIORITIES
        if not lo <= s.priority <= hi:
            raise ValueError(f"realtime.priority must be 0 (off) or 1..99 (SCHED_FIFO), got {s.priority}")
        if not lo <= s.process_priority <= hi or (s.priority and s.process_priority >= s.priority):
            raise ValueError(f"realtime.process_priority must be 0 (off) or below realtime.priority "
                             f"({s.priority}), got {s.process_priority}")
        if s.gc not in GC_MODES:
            raise ValueError(f"realtime.gc must be one of {', '.join(GC_MODES)}, got {s.gc!r}")
        if s.switch_interval_s < 0:
            raise ValueError(f"realtime.switch_interval_s must be >= 0, got {s.switch_interval_s}")
        if not 0.0 <= s.gil_hold <= GIL_HOLD_MAX:
            raise ValueError(f"realtime.gil_hold must be 0 (off) .. {GIL_HOLD_MAX:g} of the SYNC period, got {s.gil_hold}")
        if s.cpu_latency_us < -1:
            raise ValueError(f"realtime.cpu_latency_us must be -1 (off) or >= 0 us, got {s.cpu_latency_us}")
        return s


def sleep_until(deadline: float, hold_s: float = 0.0) -> None:
    """Sleep until ``deadline`` (time.monotonic s), its last ``hold_s`` holding the GIL (see
    ``gil_hold`` above): the GIL is taken back at ``deadline - hold_s``, then clock_nanosleep to
    the deadline (CLOCK_MONOTONIC, absolute: time.monotonic's clock) without releasing it."""
    wait = deadline - time.monotonic()
    if wait <= 0:
        return
    if hold_s <= 0:
        time.sleep(wait)
        return
    if wait > hold_s:
        time.sleep(wait - hold_s)
    ns = int(deadline * 1e9)
    ts = _Timespec(ns // 1_000_000_000, ns % 1_000_000_000)
    while _libc_holding_gil.clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(ts), None) == _EINTR:
        pass


def apply_to_process(s: Settings) -> dict:
    """``process_priority`` on every thread the process has now (the threads they start later
    inherit it; the cycle thread raises its own to ``priority``) and ``mlockall``, at start-up:
    locking every page takes a while (over a second in the UML guest), which the bus cycle, once
    running, cannot spare (the modules' RPDO watchdogs tripped)."""
    out = {"process_priority": "off", "mlockall": "off", "cpu_latency": hold_cpu_latency(s.cpu_latency_us)}
    if s.process_priority:
        out["process_priority"] = set_fifo(s.process_priority)
        for tid in _other_threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(s.process_priority))
            except OSError:   # a thread that ended meanwhile; a refusal showed on the calling thread
                pass
    if s.mlockall:
        warm_up()
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            out["mlockall"] = "locked"
        else:
            out["mlockall"] = f"refused: {os.strerror(ctypes.get_errno())}"
    return out


def hold_cpu_latency(us: int) -> str:
    """Hold a CPU latency QoS request of ``us`` microseconds for the rest of the process's life
    (-1: none); returns what was done: 'held 0 us' | 'refused: ...' | 'off'. A second call with the
    same value keeps the request it made (the driver node composed with the cycle applies it too)."""
    global _cpu_latency
    if us < 0:
        return "off"
    if _cpu_latency is not None and _cpu_latency[1] == us:
        return f"held {us} us"
    try:
        fd = os.open(CPU_LATENCY_QOS, os.O_WRONLY | os.O_CLOEXEC)
    except OSError as exc:
        return f"refused: {CPU_LATENCY_QOS}: {exc.strerror or exc}"
    try:
        os.write(fd, int(us).to_bytes(4, sys.byteorder, signed=True))
    except OSError as exc:
        os.close(fd)
        return f"refused: {CPU_LATENCY_QOS}: {exc.strerror or exc}"
    if _cpu_latency is not None:
        os.close(_cpu_latency[0])   # the kernel ends a request when its file is closed
    _cpu_latency = (fd, us)
    return f"held {us} us"


def _other_threads() -> list[int]:
    """The process's threads (Linux task ids) but the calling one."""
    me = threading.get_native_id()
    return [int(t) for t in os.listdir("/proc/self/task") if int(t) != me]


def warm_up() -> None:
    """The process's first BLAS call, made now: OpenBLAS maps its work buffer (one for the process,
    which every thread's later calls reuse) at the first call, and under mlockall(MCL_FUTURE) the
    kernel faults in and locks every page of it there (measured: 13-17 ms in a bare process; in
    the simulated walk's cycle process 45-86 ms without SYNC at the controller's first np.dot, the
    walk's first reference chunk)."""
    a = np.ones((4, 8))
    np.dot(a, a.T)


def apply_to_thread(s: Settings) -> dict:
    """Apply ``s`` from the cycle thread itself; returns what each measure did (for /diagnostics
    and the log): {'priority': 'SCHED_FIFO 80' | 'refused: ...' | 'off', ...}."""
    out = {}
    out["priority"] = set_fifo(s.priority) if s.priority else "off"
    if s.cpus:
        try:
            os.sched_setaffinity(0, set(s.cpus))
            out["cpus"] = ",".join(map(str, s.cpus))
        except OSError as exc:
            out["cpus"] = f"refused: {exc.strerror or exc}"
    else:
        out["cpus"] = "any"
    if s.switch_interval_s:
        sys.setswitchinterval(s.switch_interval_s)
    out["switch_interval_s"] = f"{sys.getswitchinterval():g}"
    out["gil_hold"] = f"{s.gil_hold:g} of the period" if s.gil_hold else "off"
    if s.gc == "freeze":
        gc.unfreeze()   # what an earlier driver froze and left since goes with this collection
        gc.collect()
        gc.freeze()
    out["gc"] = s.gc
    return out
