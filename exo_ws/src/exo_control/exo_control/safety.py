"""The controller's explicit safety states (rclpy-free).

    DISABLED --enable--> STANDING <--reference walking flag--> WALKING
    any --fault--> FAULT (latched)       any --estop--> ESTOP (latched)
    FAULT/ESTOP --reset (inputs healthy)--> DISABLED      STANDING/WALKING --disable--> DISABLED
    ESTOP --reset (a problem remains)--> FAULT

An emergency stop is left by reset only, which acknowledges it; a problem found then (a module
that faulted during the stop) is a FAULT, which /exo/recover can clear -- an ESTOP that kept it
could be left by nothing, as recover does not leave an ESTOP.

Torque is commanded only in STANDING and WALKING. In DISABLED, FAULT and ESTOP the controller
commands zero torque at the measured position (the driver and the modules' own watchdogs zero it
too if the controller itself goes silent). Faults: reference or motor-state stream older than its
timeout, a non-finite value in either, a driver fault, a limit violation. A reference is valid up
to its end (the last point of its trajectory chunk; a single point for reference_timeout_s): past
that, the stream is stale.
"""
from __future__ import annotations

from dataclasses import dataclass

DISABLED, STANDING, WALKING, FAULT, ESTOP = "DISABLED", "STANDING", "WALKING", "FAULT", "ESTOP"
ACTIVE = (STANDING, WALKING)


@dataclass
class Inputs:
    now: float
    reference_late: float | None       # s past the end of the newest reference (<= 0 valid), None = never
    state_stamp: float | None          # monotonic s of the last motor state
    reference_finite: bool = True
    state_finite: bool = True
    driver_fault: str = ""
    violations: tuple = ()
    walking: bool = False


class SafetyStateMachine:
    def __init__(self, state_timeout: float):
        self.state_timeout = state_timeout
        self.state, self.reason = DISABLED, ""
        self.transitions: list[tuple[str, str, str]] = []  # (from, to, reason)

    def _go(self, state: str, reason: str):
        if state != self.state:
            self.transitions.append((self.state, state, reason))
        self.state, self.reason = state, reason

    def problems(self, i: Inputs) -> list[str]:
        out = []
        if i.reference_late is None:
            out.append("no reference received yet")
        elif i.reference_late > 0:
            out.append(f"reference stream stale ({i.reference_late:.3f} s past the end of the newest reference)")
        if i.state_stamp is None:
            out.append("no motor state received yet")
        elif i.now - i.state_stamp > self.state_timeout:
            out.append(f"motor state stream stale ({i.now - i.state_stamp:.3f} s > {self.state_timeout} s)")
        if not i.reference_finite:
            out.append("reference contains NaN/inf")
        if not i.state_finite:
            out.append("motor state contains NaN/inf")
        if i.driver_fault:
            out.append(f"driver fault: {i.driver_fault}")
        out.extend(i.violations)
        return out

    def enable(self, on: bool, i: Inputs) -> tuple[bool, str]:
        if not on:
            if self.state in ACTIVE:
                self._go(DISABLED, "disabled on request")
            return True, f"state {self.state}"
        if self.state in ACTIVE:
            return True, f"already {self.state}"
        if self.state in (FAULT, ESTOP):
            return False, f"in {self.state} ({self.reason}): call /exo/reset first"
        bad = self.problems(i)
        if bad:
            return False, "cannot enable: " + "; ".join(bad)
        self._go(WALKING if i.walking else STANDING, "enabled")
        return True, f"state {self.state}"

    def estop(self) -> tuple[bool, str]:
        self._go(ESTOP, "emergency stop requested")
        return True, "ESTOP: zero torque, modules quick-stopped; /exo/reset to leave"

    def reset(self, i: Inputs) -> tuple[bool, str]:
        if self.state not in (FAULT, ESTOP):
            return True, f"nothing to reset (state {self.state})"
        bad = self.problems(i)
        if bad and self.state == ESTOP:
            self._go(FAULT, "; ".join(bad))
            return False, ("ESTOP acknowledged, now FAULT: " + "; ".join(bad)
                           + "; /exo/recover fault-resets the modules")
        if bad:
            return False, "cannot reset, still: " + "; ".join(bad)
        self._go(DISABLED, "reset")
        return True, "reset to DISABLED; /exo/enable to resume"

    def update(self, i: Inputs) -> str:
        if self.state in ACTIVE:
            bad = self.problems(i)
            if bad:
                self._go(FAULT, "; ".join(bad))
            else:
                self._go(WALKING if i.walking else STANDING, self.reason if self.state in ACTIVE else "")
        return self.state

    @property
    def torque_enabled(self) -> bool:
        return self.state in ACTIVE
