"""What exo-monitor shows, from /diagnostics statuses (rclpy-free: plain dicts in, text out).

A status is kept by name with its receive time; one that has not been repeated for ``stale_after_s``
is shown STALE (its node stopped publishing it), whatever its last level was. Two tables: the nodes
(controller, model, recorder, driver buses: level, message, loop timing, bus figures) and the
modules (from the driver: state, temperature, torque, position, heartbeat age, fault).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from exo_common import contract
from exo_common.diagnostics import ERROR, NAMES, OK, STALE, WARN

COLORS = {OK: "\x1b[32m", WARN: "\x1b[33m", ERROR: "\x1b[1;31m", STALE: "\x1b[90m"}
RESET = "\x1b[0m"


@dataclass
class Status:
    name: str
    level: int
    message: str
    values: dict
    received: float = field(default_factory=time.monotonic)


class MonitorView:
    def __init__(self, stale_after_s: float = 3.0):
        self.stale_after_s = stale_after_s
        self.statuses: dict[str, Status] = {}

    def update(self, name: str, level: int, message: str, values: dict, received: float | None = None) -> None:
        self.statuses[name] = Status(name, int(level), message, dict(values),
                                     time.monotonic() if received is None else received)

    def level(self, s: Status, now: float) -> int:
        return STALE if now - s.received > self.stale_after_s else s.level

    def render(self, now: float | None = None, color: bool = False, width: int = 120) -> str:
        now = time.monotonic() if now is None else now

        def lvl(s):
            n = self.level(s, now)
            text = f"{NAMES[n]:6s}"
            return f"{COLORS[n]}{text}{RESET}" if color else text

        def cut(text, n):
            text = str(text)
            return text if len(text) <= n else text[: n - 1] + "~"

        modules = sorted((s for n, s in self.statuses.items()
                          if contract.is_driver_status(n) and "heartbeat_age_s" in s.values), key=lambda s: s.name)
        others = sorted((s for s in self.statuses.values() if s not in modules), key=lambda s: s.name)
        out = [f"{'NODE / BUS':28s} {'LEVEL':6s} {'TIMING p50/p99/max ms':22s} MESSAGE"]
        for s in others:
            v = s.values
            timing = "/".join(_num(v.get(f"{p}_{k}_ms")) for p in ("period", "cycle") for k in ("p50", "p99", "max")
                              if f"{p}_{k}_ms" in v)
            extra = ""
            if "frames_per_s" in v:
                extra = (f"[{v['frames_per_s']} frames/s, bad frames {v.get('malformed_frames', 0)}/"
                         f"{v.get('error_frames', 0)}, cmd age p99 {_num(v.get('command_age_p99_ms'))} ms] ")
            out.append(f"{cut(s.name, 28):28s} {lvl(s)} {timing or '-':22s} {cut(extra + s.message, max(30, width - 60))}")
        if modules:
            out.append("")
            out.append(f"{'MODULE':28s} {'LEVEL':6s} {'STATE':20s} {'TEMP C':>7s} {'TORQUE Nm':>10s} "
                       f"{'POS rad':>9s} {'HB age s':>9s}  FAULT")
            for s in modules:
                v = s.values
                out.append(f"{cut(contract.driver_status_subject(s.name), 28):28s} {lvl(s)} {cut(v.get('cia402', ''), 20):20s} "
                           f"{_num(v.get('temperature_c'), 1):>7s} {_num(v.get('torque_Nm'), 2):>10s} "
                           f"{_num(v.get('position_rad'), 3):>9s} {_num(v.get('heartbeat_age_s'), 2):>9s}  "
                           f"{cut(v.get('fault', ''), max(10, width - 100))}")
        if not self.statuses:
            out.append("(no /diagnostics received yet: is the graph running in this ROS_DOMAIN_ID?)")
        return "\n".join(out)


def _num(text, digits: int = 1) -> str:
    try:
        return f"{float(text):.{digits}f}"
    except (TypeError, ValueError):
        return "-" if text in (None, "") else str(text)
