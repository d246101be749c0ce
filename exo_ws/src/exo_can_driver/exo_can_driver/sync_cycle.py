"""The bus cycle's clock: CANopen SYNC on absolute deadlines of 0x1006, late cycles skipped (rclpy-free).

CiA 301 SYNC is a periodic event; a drive's sync monitoring (and the emulator's plant, which
integrates one 0x1006 period per SYNC) assumes it. So a cycle never makes up for lost time:

- deadlines lie on the grid ``t0 + k P`` (P = the SYNC period, s, monotonic clock);
- a cycle that wakes later than ``LATE_TOLERANCE`` P after its deadline is skipped: the next
  deadline is the next grid point, and the skipped periods are counted;
- after a SYNC actually went out at time s (on the wire: the driver's ``sent``), the next one is
  never before s + ``MIN_SPACING`` P:
  a SYNC sent late within its tolerance delays the next one by what is missing to that spacing
  (so it is late by less, on the same grid), and skips it only if that would be late beyond
  the tolerance.

Together: no two SYNCs closer than 0.8 P, whatever the host's stalls -- a stall shows on the wire
as one long period, never as a burst -- and the mean rate is that of the grid.
"""
from __future__ import annotations

import math

# of the period: a cycle later than this is skipped. Half a period: a host that wakes up to half a
# period late (a GIL hand-over, a short stall of this VM) sends SYNC late -- one period up to 1.5 P,
# the next ones back on the grid at >= 0.8 P -- rather than dropping a whole period (measured at
# 500 Hz on this 2-core VM with 0.2: a quarter of the periods were 2 P or more)
LATE_TOLERANCE = 0.5
MIN_SPACING = 0.8      # of the period: SYNC to SYNC, never less
# what made a skipped cycle's start late (``late_start_cause``), as /diagnostics and the demo count them
SKIP_CAUSES = ("cycle", "serving", "wakeup")


def late_start_cause(cycle_end: float, idle_end: float, due: float) -> str:
    """Why a cycle due at ``due`` started too late, from when the cycle before it ended its work
    (``cycle_end``) and when the idle part of the period after it ended (``idle_end``: the cycle
    thread answering its process's requests, and taking the GIL back after them); monotonic s.
    ``due`` is when it was to start (``SyncSchedule.wake_at``): its deadline, or up to the tolerance
    later when the SYNC before it was late -- that part of the lateness is not put down to a cause.
    "cycle": the work of the cycle before ran past ``due``; "serving": the idle part did; "wakeup":
    neither, the sleep to ``due`` ended late (woken late by the OS or the machine under it, or the
    GIL taken back late at its end)."""
    if cycle_end >= due:
        return "cycle"
    return "serving" if idle_end >= due else "wakeup"


class SyncSchedule:
    def __init__(self, period_s: float, start_s: float):
        if not period_s > 0:
            raise ValueError(f"SYNC period must be positive, got {period_s} s")
        self.period = float(period_s)
        self.deadline = float(start_s)   # of the next cycle on the grid, s (monotonic)
        self.earliest = -math.inf        # the next SYNC not before this (MIN_SPACING after the last)
        self.skipped = 0                 # cycles skipped since start (each a period without SYNC)
        self.late_starts = dict.fromkeys(SKIP_CAUSES, 0)   # skips of a late start, by cause (``skip``)

    def wake_at(self) -> float:
        """When the next cycle is to start (monotonic s)."""
        return max(self.deadline, self.earliest)

    def late(self, now: float) -> bool:
        """True if a cycle starting at ``now`` is too late for its deadline (skip it)."""
        return now - self.deadline > LATE_TOLERANCE * self.period

    def skip(self, now: float, cause: str | None = None) -> int:
        """Move the deadline to the first grid point after ``now``; returns the cycles skipped.
        ``cause``: what made this start late (SKIP_CAUSES), counted once in ``late_starts``."""
        if cause is not None:
            self.late_starts[cause] += 1
        n = math.floor((now - self.deadline) / self.period) + 1
        self.deadline += n * self.period
        self.skipped += n
        return n

    def sent(self, sync_at: float) -> None:
        """The cycle's SYNC went out at ``sync_at``: the next deadline on the grid whose tolerance
        reaches MIN_SPACING P after it (the grid points before that are skipped)."""
        self.earliest = sync_at + MIN_SPACING * self.period
        self.deadline += self.period
        while self.earliest - self.deadline > LATE_TOLERANCE * self.period:
            self.deadline += self.period
            self.skipped += 1

