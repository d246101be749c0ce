"""The baseline of the control cycle's periodicity: an empty loop at ``--rate`` Hz on absolute
deadlines (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) to each deadline of a fixed grid), at
SCHED_FIFO ``--priority`` (0: the normal scheduler), for ``--seconds``, holding the CPU latency
request ``--cpu-latency-us`` as the cycle process does (realtime.cpu_latency_us; -1: none); what
this machine gives a thread that does nothing but wake up on time. A deadline already past when
the loop gets to it is skipped (the next one in the grid is waited for), so a stall shows as one
long period, not as a burst of short ones. Prints (or with --json writes) the period statistics
of tests/can_wire.py's period_stats of the wake-up times, the scheduling policy obtained and, when
SCHED_FIFO was refused, why.

    .venv/bin/python benchmarks/empty_loop.py --rate 500 --seconds 30 --priority 50
"""
from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import os
import sys
import time
from array import array
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from can_wire import period_stats  # noqa: E402  (one definition of the period statistics)
from exo_can_driver import realtime  # noqa: E402

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
_libc.clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]


def sleep_until_ns(deadline_ns: int) -> None:
    """Sleep until CLOCK_MONOTONIC reaches ``deadline_ns`` (ns); EINTR resumes the same deadline."""
    ts = _Timespec(deadline_ns // 1_000_000_000, deadline_ns % 1_000_000_000)
    while _libc.clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) == 4:  # EINTR
        pass


def set_priority(priority: int) -> tuple[str, str | None]:
    """SCHED_FIFO at ``priority`` for this process (0: leave SCHED_OTHER). Returns (policy
    obtained, why SCHED_FIFO was refused or None)."""
    if priority <= 0:
        return "SCHED_OTHER", None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        return "SCHED_OTHER", f"SCHED_FIFO {priority} refused: {exc}"
    return f"SCHED_FIFO {priority}", None


def run(rate_hz: float, seconds: float, priority: int, cpu_latency_us: int = -1) -> dict:
    """The empty loop; returns {"rate_hz", "seconds", "policy", "refused", "cpu_latency",
    "skipped_deadlines", "periods": period_stats of the wake-up times (s)}."""
    if rate_hz <= 0 or seconds <= 0:
        raise ValueError("rate and seconds must be positive")
    policy, refused = set_priority(priority)
    cpu_latency = realtime.hold_cpu_latency(cpu_latency_us)
    period_ns = int(round(1e9 / rate_hz))
    wakes = array("d")
    skipped = 0
    start = time.monotonic_ns() + period_ns
    end = start + int(seconds * 1e9)
    deadline = start
    while deadline < end:
        sleep_until_ns(deadline)
        now = time.monotonic_ns()
        wakes.append(now * 1e-9)
        deadline += period_ns
        if now >= deadline:   # overran past the next deadline(s): skip to the first one ahead
            missed = (now - deadline) // period_ns + 1
            skipped += missed
            deadline += missed * period_ns
    return {"rate_hz": rate_hz, "seconds": seconds, "policy": policy, "refused": refused,
            "cpu_latency": cpu_latency, "skipped_deadlines": int(skipped),
            "periods": period_stats(wakes, 1.0 / rate_hz)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=500.0, help="Hz")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority (0: SCHED_OTHER)")
    ap.add_argument("--cpu-latency-us", type=int, default=-1, help="CPU latency QoS request held (-1: none)")
    ap.add_argument("--json", type=Path, default=None, help="write the result here")
    a = ap.parse_args(argv)
    try:
        r = run(a.rate, a.seconds, a.priority, a.cpu_latency_us)
    except ValueError as exc:
        ap.error(str(exc))
    if r["refused"]:
        print(f"empty_loop: {r['refused']}; measured at {r['policy']}", file=sys.stderr)
    if a.json:
        a.json.write_text(json.dumps(r, indent=1))
    p = r["periods"]
    print(f"empty loop {a.rate:g} Hz {r['policy']} cpu latency {r['cpu_latency']} {a.seconds:g} s: "
          f"{p['n']} periods, p50 {p['p50_ms']:.3f} ms, "
          f"p99 {p['p99_ms']:.3f} ms, max {p['max_ms']:.2f} ms; < 80 %: {p['under_80']}, "
          f"> 150 %: {p['over_150']} ({100 * p['over_150_frac']:.3f} %), > 300 %: {p['over_300']} "
          f"({100 * p['over_300_frac']:.3f} %); deadlines skipped {r['skipped_deadlines']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
