"""The suite's /diagnostics levels: one rule set for every node (rclpy-free).

Levels are diagnostic_msgs/DiagnosticStatus's:
  OK    (0)  running as intended.
  WARN  (1)  running, but degraded or not ready: not enabled yet; a loop slower than its budget
             (period p99 beyond ``SLOW_LOOP_PERIODS`` periods, or cycles missed since the last
             report); bus load over ``BUS_LOAD_WARN`` or bad frames since the last report; a module's
             feedback frames missing (over ``FRAMES_MISSING_WARN`` of the SYNCs); commands
             rejected or expired since the last report; torque clipped; a topic not recorded yet.
  ERROR (2)  a fault: the motors are at (or being brought to) zero torque -- controller FAULT or
             ESTOP, a module fault, a bus error -- or the recorder lost messages.
  STALE (3)  what the status describes has gone quiet and no fault is latched (yet): nothing heard
             from a module, no reference or motor state reaching the controller.
Counters in the values are totals since the node started; "since the last report" compares them
with the previous report (``Delta``). The monitor (exo-monitor) also shows a status as STALE when
its node stops publishing it.
"""
from __future__ import annotations

OK, WARN, ERROR, STALE = 0, 1, 2, 3
NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
SLOW_LOOP_PERIODS = 2.0
BUS_LOAD_WARN = 0.7
FRAMES_MISSING_WARN = 0.01   # of the SYNCs since the last report (one TPDO1 per SYNC is due)
_PRIORITY = {OK: 0, WARN: 1, STALE: 2, ERROR: 3}   # an error outranks staleness


def worst(*findings: tuple[int, str]) -> tuple[int, str]:
    """The most severe (level, reason) of ``findings``; the reasons of that level joined."""
    top = max((lvl for lvl, _ in findings), key=_PRIORITY.get, default=OK)
    return top, "; ".join(why for lvl, why in findings if lvl == top and why)


def loop_finding(timing: dict, period_s: float, missed_since: int) -> tuple[int, str]:
    """WARN for a periodic loop behind its budget (``timing`` as PeriodicLoop.timing())."""
    p99 = timing.get("p99_ms", float("nan"))
    if missed_since > 0:
        return WARN, f"{missed_since} cycles missed"
    if p99 == p99 and p99 > SLOW_LOOP_PERIODS * period_s * 1e3:
        return WARN, f"period p99 {p99:.1f} ms > {SLOW_LOOP_PERIODS:g} x {period_s * 1e3:.1f} ms"
    return OK, ""


class Delta:
    """Increase of named counters since the previous call (for "since the last report")."""

    def __init__(self):
        self._last: dict[str, float] = {}

    def __call__(self, name: str, total: float) -> float:
        d = total - self._last.get(name, 0)
        self._last[name] = total
        return d


class Lost:
    """Frames lost since the previous call, from ``due`` = frames expected so far - frames received
    (e.g. SYNCs sent - TPDO1 received, one answer per SYNC). Frames in flight when the two counters
    are read arrive by the next call: a loss is the rise of the lower of the last two readings --
    reported one call late, but never for frames that were only late."""

    def __init__(self):
        self._due: dict[str, float] = {}
        self._low: dict[str, float] = {}

    def __call__(self, name: str, due: float) -> float:
        low = min(due, self._due.get(name, due))
        self._due[name] = due
        lost = low - self._low.get(name, low)
        self._low[name] = low
        return lost
