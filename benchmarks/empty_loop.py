"""The baseline of the control cycle's periodicity: an empty loop at ``--rate`` Hz on absolute
deadlines (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) to each deadline of a fixed grid), at
SCHED_FIFO ``--priority`` (0: the normal scheduler), for ``--seconds``, holding the CPU latency
request ``--cpu-latency-us`` as the cycle process does (realtime.cpu_latency_us; -1: none); what
this machine gives a thread that does nothing but wake up on time. A deadline already past when
the loop gets to it is skipped (the next one in the grid is waited for), so a stall shows as one
long period, not as a burst of short ones. Prints (or with --json writes) the period statistics
of tests/can_wire.py's period_stats of the wake-up times, the scheduling policy obtained and, when
SCHED_FIFO was refused, why.

Diagnostics, not the baseline: ``--driver-clock`` wakes on the driver's own SYNC schedule
(exo_can_driver.sync_cycle.SyncSchedule: a wake-up later than half a period is skipped to the next
grid point, never two wake-ups closer than 0.8 of a period) instead of the grid above;
``--work-rounds N`` does the same pure-Python arithmetic after each wake-up, N rounds of it (about
17 rounds a us on this VM). Together: what this machine gives a cycle of that cost on the driver's
clock that shares nothing (no other thread, no GIL, no I/O); then also printed: the fixed work's
wall and thread-CPU time a period. (The rounds are given, not calibrated: calibrated at start,
the same 450 us came out 430-830 us in the loop.)

    .venv/bin/python benchmarks/empty_loop.py --rate 500 --seconds 30 --priority 50 \\
        [--driver-clock] [--work-rounds 7500]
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
from exo_can_driver.sync_cycle import SyncSchedule  # noqa: E402  (the driver's SYNC clock itself)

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


def fixed_work(n: int) -> float:
    """``n`` rounds of plain float arithmetic in the interpreter (the same work at every call)."""
    x = 0.0
    for i in range(n):
        x = x * 0.999 + i
    return x


def _spread_us(values) -> dict:
    v = sorted(values)
    if not v:
        return {}
    return {k: v[min(len(v) - 1, int(q * len(v)))] * 1e6 for k, q in (("p50_us", 0.5), ("p99_us", 0.99),
                                                                     ("p999_us", 0.999))} | {"max_us": v[-1] * 1e6}


def run(rate_hz: float, seconds: float, priority: int, cpu_latency_us: int = -1, rounds: int = 0,
        driver_clock: bool = False) -> dict:
    """The empty loop (``rounds`` 0) or the fixed-work loop, on the grid or the driver's clock;
    returns {"rate_hz", "seconds", "policy", "refused", "cpu_latency", "skipped_deadlines",
    "periods": period_stats of the wake-up times (s) (on the driver's clock: of the wake-ups not
    skipped), "span_epoch": the first and last wake-up (s since the epoch), and with work "work":
    its rounds and the spread of its wall and thread-CPU time a period}."""
    if rate_hz <= 0 or seconds <= 0 or rounds < 0:
        raise ValueError("rate and seconds must be positive, the work not negative")
    policy, refused = set_priority(priority)
    cpu_latency = realtime.hold_cpu_latency(cpu_latency_us)
    period_ns = int(round(1e9 / rate_hz))
    wakes, walls, cpus = array("d"), array("d"), array("d")
    epoch_offset = time.time() - time.monotonic()

    def work(now_ns: int) -> int:
        if rounds:
            c = time.thread_time_ns()
            fixed_work(rounds)
            walls.append((time.monotonic_ns() - now_ns) * 1e-9)
            cpus.append((time.thread_time_ns() - c) * 1e-9)
            now_ns = time.monotonic_ns()
        return now_ns

    start = time.monotonic_ns() + period_ns
    end = start + int(seconds * 1e9)
    if driver_clock:
        clock = SyncSchedule(period_ns * 1e-9, start * 1e-9)
        while clock.wake_at() * 1e9 < end:
            sleep_until_ns(int(clock.wake_at() * 1e9))
            now = time.monotonic_ns()
            if clock.late(now * 1e-9):
                clock.skip(now * 1e-9)
                continue
            wakes.append(now * 1e-9)
            work(now)
            clock.sent(now * 1e-9)
        skipped = clock.skipped
    else:
        skipped = 0
        deadline = start
        while deadline < end:
            sleep_until_ns(deadline)
            now = time.monotonic_ns()
            wakes.append(now * 1e-9)
            now = work(now)
            deadline += period_ns
            if now >= deadline:   # overran past the next deadline(s): skip to the first one ahead
                missed = (now - deadline) // period_ns + 1
                skipped += missed
                deadline += missed * period_ns
    out = {"rate_hz": rate_hz, "seconds": seconds, "policy": policy, "refused": refused,
           "cpu_latency": cpu_latency, "skipped_deadlines": int(skipped),
           "span_epoch": [wakes[0] + epoch_offset, wakes[-1] + epoch_offset] if wakes else None,
           "periods": period_stats(wakes, 1.0 / rate_hz)}
    if rounds:
        out["work"] = {"rounds": rounds, "wall": _spread_us(walls), "thread_cpu": _spread_us(cpus)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=500.0, help="Hz")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority (0: SCHED_OTHER)")
    ap.add_argument("--cpu-latency-us", type=int, default=-1, help="CPU latency QoS request held (-1: none)")
    ap.add_argument("--work-rounds", type=int, default=0, help="fixed work after each wake-up (rounds; 0: none)")
    ap.add_argument("--driver-clock", action="store_true",
                    help="wake on the driver's SYNC schedule (late wake-ups skipped, 0.8 P spacing)")
    ap.add_argument("--json", type=Path, default=None, help="write the result here")
    a = ap.parse_args(argv)
    try:
        r = run(a.rate, a.seconds, a.priority, a.cpu_latency_us, a.work_rounds, a.driver_clock)
    except ValueError as exc:
        ap.error(str(exc))
    if r["refused"]:
        print(f"empty_loop: {r['refused']}; measured at {r['policy']}", file=sys.stderr)
    if a.json:
        a.json.write_text(json.dumps(r, indent=1))
    p = r["periods"]
    kind = "fixed-work" if a.work_rounds else "empty"
    print(f"{kind} loop {a.rate:g} Hz {r['policy']} cpu latency {r['cpu_latency']} {a.seconds:g} s: "
          f"{p['n']} periods, p50 {p['p50_ms']:.3f} ms, "
          f"p99 {p['p99_ms']:.3f} ms, max {p['max_ms']:.2f} ms; < 80 %: {p['under_80']}, "
          f"> 150 %: {p['over_150']} ({100 * p['over_150_frac']:.3f} %), > 300 %: {p['over_300']} "
          f"({100 * p['over_300_frac']:.3f} %); deadlines skipped {r['skipped_deadlines']}")
    if "work" in r:
        w = r["work"]
        print(f"fixed work {w['rounds']} rounds: wall " +
              " / ".join(f"{v:.0f}" for v in w["wall"].values()) + " us, thread CPU " +
              " / ".join(f"{v:.0f}" for v in w["thread_cpu"].values()) + " us (p50 / p99 / p99.9 / max)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
