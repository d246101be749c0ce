"""Test equipment: the machine's own stalls, measured by a process that does nothing else.

``python tests/machine_stall.py [--priority 99] [--threshold-s 0.03] [--period-s 0.002] [--cpu K]``
wakes every ``--period-s`` at SCHED_FIFO ``--priority`` (on CPU K alone with ``--cpu``) and prints
one line per wake-up that came ``--threshold-s`` or more after the previous one: "<epoch s of the
previous wake-up> <gap s>". At the top real-time priority
nothing of the graph under test can delay it, so a gap is the machine itself (this VM's host taking
its CPUs, the kernel), not one of the graph's processes. Its first line is "policy <what it got>".

``MachineStalls`` runs it beside a test: ``stalls(t0, t1)`` lists the (start, gap) seen in a
window of epoch times, ``measured`` says whether it runs at real-time priority (else it proves
nothing). A test uses it to tell a fault the machine forced (a freeze longer than a watchdog)
from a fault of the graph, never to hide the second.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

PERIOD_S = 0.002


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--priority", type=int, default=99)
    ap.add_argument("--threshold-s", type=float, default=0.03)
    ap.add_argument("--period-s", type=float, default=PERIOD_S)
    ap.add_argument("--cpu", type=int, default=None, help="run on this CPU only (default: any)")
    a = ap.parse_args()
    if a.cpu is not None:
        os.sched_setaffinity(0, {a.cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.priority))
        policy = f"SCHED_FIFO {a.priority}"
    except OSError as exc:
        policy = f"SCHED_OTHER (SCHED_FIFO refused: {exc})"
    print("policy", policy, flush=True)
    last = time.monotonic()
    while True:
        time.sleep(a.period_s)
        now = time.monotonic()
        if now - last >= a.threshold_s:
            print(f"{time.time() - (now - last):.6f} {now - last:.6f}", flush=True)
        last = now


class MachineStalls:
    """The monitor above as a child process (a context manager); see the module docstring."""

    def __init__(self, threshold_s: float = 0.03, priority: int = 99, period_s: float = PERIOD_S,
                 cpu: int | None = None):
        argv = [sys.executable, __file__, "--priority", str(priority), "--threshold-s", str(threshold_s),
                "--period-s", str(period_s)] + ([] if cpu is None else ["--cpu", str(cpu)])
        self._proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
        self.policy = self._proc.stdout.readline().split(" ", 1)[-1].strip()
        self.measured = self.policy.startswith("SCHED_FIFO")
        self._seen: list[tuple[float, float]] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self._proc.stdout:
            start, gap = (float(x) for x in line.split())
            self._seen.append((start, gap))

    def stalls(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """(epoch s of the stall's start, s it lasted) of the stalls overlapping [t0, t1]."""
        return [(s, g) for s, g in list(self._seen) if s <= t1 and s + g >= t0]

    def close(self):
        self._proc.kill()
        self._proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


if __name__ == "__main__":
    main()
