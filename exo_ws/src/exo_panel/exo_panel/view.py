"""What the operator panel shows, from the graph's topics (rclpy-free: plain values in, JSON out).

Fed by the panel node's subscriptions: /diagnostics statuses (``on_status``), /exo/gait_state
(``on_gait``), /exo/reference chunks (``on_reference``, exo_control.trajectory.Chunk) and
/exo/joint_states (``on_joint_states``: joint side, measured). Read by the HTTP API:

- ``status(now)``: the answer of ``GET /api/status`` (``STATUS_FIELDS``);
- ``live(now)``: one frame of ``GET /api/live``: per joint the reference angle (the newest chunk
  that covers the measurement's time, sampled there, as the controller samples it), the measured
  angle, the feed-forward torque (the chunk's effort) and the measured joint torque (the modules'
  torque through the knee linkage, as the controller reports it), all at the stamp of the newest
  joint state.

Units: rad in, degrees out for angles (the page's axes; the JSON names say so: ``_deg``), N m,
s since the epoch for stamps. A status its node stopped repeating for ``stale_after_s`` counts as
gone: the controller's state is then ``UNKNOWN`` with the reason, never the last state seen.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from exo_common import contract
from exo_common.diagnostics import ERROR, NAMES
from exo_control.safety import ESTOP, FAULT

STATUS_FIELDS = ("controller_state", "controller_reason", "gait", "modules", "buses", "faults", "recording",
                 "age_s")
UNKNOWN = "UNKNOWN"


@dataclass
class _Status:
    level: int
    message: str
    values: dict
    received: float = field(default_factory=time.monotonic)


def _num(text, default=math.nan) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


class PanelView:
    def __init__(self, joints=contract.JOINTS, motors=contract.MOTORS, stale_after_s: float = 3.0):
        self.joints, self.motors = tuple(joints), tuple(motors)
        self.stale_after_s = stale_after_s
        self._lock = threading.Lock()   # the subscriptions' threads write, the web server's reads
        self._statuses: dict[str, _Status] = {}
        self._gait = None
        self._gait_received = 0.0
        self._chunks: deque = deque(maxlen=4)
        self._js = None   # (stamp s, positions rad, efforts N m)
        self.joint_state_count = 0

    # ------------------------------------------------------------------ inputs
    def on_status(self, name: str, level: int, message: str, values: dict, received: float | None = None):
        with self._lock:
            self._statuses[name] = _Status(int(level), message, dict(values),
                                           time.monotonic() if received is None else received)

    def on_gait(self, gait: contract.GaitState, received: float | None = None):
        with self._lock:
            self._gait, self._gait_received = gait, time.monotonic() if received is None else received

    def on_reference(self, chunk):
        with self._lock:
            self._chunks.append(chunk)

    def on_joint_states(self, stamp: float, positions, efforts):
        """``stamp`` s since the epoch; positions rad and efforts N m in ``joints`` order."""
        self._js = (stamp, tuple(positions), tuple(efforts))   # one assignment: no lock needed
        self.joint_state_count += 1

    # ------------------------------------------------------------------ outputs
    def _fresh(self, name: str, now: float):
        s = self._statuses.get(name)
        return s if s is not None and now - s.received <= self.stale_after_s else None

    def status(self, now: float | None = None) -> dict:
        now = time.monotonic() if now is None else now
        with self._lock:
            ctl = self._fresh(contract.CONTROLLER_STATUS, now)
            if ctl is None:
                state = UNKNOWN
                seen = self._statuses.get(contract.CONTROLLER_STATUS)
                reason = ("no controller status yet" if seen is None else
                          f"no controller status for {now - seen.received:.1f} s (is the control process running?)")
            else:
                state, reason = ctl.values.get("state", UNKNOWN), ctl.values.get("reason", "")
            modules, faults = [], []
            for m in self.motors:
                s = self._fresh(contract.driver_status(m), now)
                if s is None:
                    modules.append({"name": m, "cia402": UNKNOWN, "temperature_C": None, "torque_Nm": None,
                                    "fault": "no report from the CAN driver", "level": "STALE"})
                    continue
                v = s.values
                fault = v.get("fault", "")
                modules.append({"name": m, "cia402": v.get("cia402", UNKNOWN),
                                "temperature_C": _finite(_num(v.get("temperature_c"))),
                                "torque_Nm": _finite(_num(v.get("torque_Nm"))),
                                "fault": fault, "level": NAMES.get(s.level, "?")})
                if fault:
                    faults.append(fault)
            buses = []
            for name in sorted(self._statuses):
                if contract.is_driver_bus_status(name):
                    s = self._fresh(name, now)
                    buses.append({"channel": contract.bus_of_status(name),
                                  "load": None if s is None else _finite(_num(s.values.get("load"))),
                                  "level": "STALE" if s is None else NAMES.get(s.level, "?")})
                    if s is not None and s.level == ERROR:
                        faults.append(f"bus {contract.bus_of_status(name)}: {s.message}")
            if state in (FAULT, ESTOP) and reason and reason not in faults:
                faults.insert(0, reason)
            g = self._gait if self._gait is not None and now - self._gait_received <= self.stale_after_s else None
            gait = None if g is None else {"phase": g.phase, "speed": g.speed_m_s, "assist": g.assist_ratio,
                                           "walking": g.walking, "strides": g.strides, "blend": g.blend}
            rec = self._fresh(contract.RECORDER_STATUS, now)
            recording = {"on": False, "bag": "", "duration_s": None, "messages": 0, "level": "STALE",
                         "message": "no recorder status"} if rec is None else _recording(rec)
        return {"controller_state": state, "controller_reason": reason, "gait": gait, "modules": modules,
                "buses": buses, "faults": faults, "recording": recording,
                "age_s": None if ctl is None else round(now - ctl.received, 3)}

    def live(self) -> dict | None:
        """The newest joint state with the reference at its stamp (None before the first one)."""
        js = self._js
        if js is None:
            return None
        stamp, q, tau = js
        with self._lock:
            chunks = list(self._chunks)
        ref = ff = None
        for chunk in reversed(chunks):   # the newest that has begun by the measurement's time
            if chunk.start <= stamp or chunk is chunks[0]:
                s = chunk.sample(stamp)
                if s is not None:
                    ref, ff = s[0], s[3]
                break
        deg = math.degrees
        return {"t": stamp, "joints": list(self.joints),
                "q_deg": [deg(x) for x in q], "tau_Nm": list(tau),
                "q_ref_deg": None if ref is None else [deg(float(x)) for x in ref],
                "tau_ff_Nm": None if ff is None else [float(x) for x in ff]}


def _finite(x: float):
    return round(x, 3) if math.isfinite(x) else None


def _recording(s: _Status) -> dict:
    """The recorder's status values -> the panel's recording block."""
    v = s.values
    messages = sum(int(_num(val, 0)) for key, val in v.items() if key.endswith(" written"))
    return {"on": v.get("recording", "true") == "true", "bag": v.get("bag", ""),
            "duration_s": _finite(_num(v.get("duration_s"))), "messages": messages,
            "level": NAMES.get(s.level, "?"), "message": s.message}
