"""CiA 402 drive state machine, device side (the emulator's), on the state names and controlword
commands of canopen's own profile (canopen.profiles.p402.State402), which the driver side uses.

Statusword bits: 0 ready to switch on, 1 switched on, 2 operation enabled, 3 fault, 4 voltage
enabled, 5 quick stop (active low), 6 switch on disabled, 9 remote, 10 target reached.
Controlword: bits 0-3 and 7 select the command (fault reset = rising edge of bit 7).
"""
from __future__ import annotations

from canopen.profiles.p402 import State402

NOT_READY, SWITCH_ON_DISABLED, READY, SWITCHED_ON, ENABLED, QUICK_STOP, FAULT_REACTION, FAULT = (
    "NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON",
    "OPERATION ENABLED", "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT")

_STATUS_BITS = {NOT_READY: 0x0000, SWITCH_ON_DISABLED: 0x0040, READY: 0x0021, SWITCHED_ON: 0x0023,
                ENABLED: 0x0027, QUICK_STOP: 0x0007, FAULT_REACTION: 0x000F, FAULT: 0x0008}
REMOTE = 0x0200
MODES = {"CSP": 8, "CST": 10}   # modes of operation (0x6060) the suite drives: cyclic synchronous position, torque
VOLTAGE_ENABLED = 0x0010


def statusword(state: str) -> int:
    """Statusword of a state (remote bit set; voltage enabled except when not ready)."""
    sw = _STATUS_BITS[state] | REMOTE
    if state not in (NOT_READY, SWITCH_ON_DISABLED):
        sw |= VOLTAGE_ENABLED
    return sw


def state_of(statusword_: int) -> str:
    """State name of a statusword (the masks of CiA 402 Table 30, as canopen defines them)."""
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword_ & mask == value:
            return name
    return "UNKNOWN"


def next_state(state: str, controlword: int, previous_controlword: int) -> str:
    """Device transition for a controlword received in ``state`` (CiA 402 transitions 2-12, 15, 16)."""
    if state == FAULT:
        rising_reset = controlword & 0x80 and not previous_controlword & 0x80
        return SWITCH_ON_DISABLED if rising_reset else FAULT
    if state in (NOT_READY, FAULT_REACTION):
        return state
    cw = controlword & 0x8F
    if cw & 0x80:  # fault reset outside FAULT: no effect
        return state
    if cw & 0x02 == 0:  # disable voltage (transitions 7, 9, 10, 12)
        return SWITCH_ON_DISABLED
    if cw & 0x04 == 0:  # quick stop: from OPERATION ENABLED -> QUICK STOP ACTIVE (11), else disable
        return QUICK_STOP if state in (ENABLED, QUICK_STOP) else SWITCH_ON_DISABLED
    if cw & 0x0F == State402.CW_SHUTDOWN:  # 2, 6, 8
        return READY if state in (SWITCH_ON_DISABLED, READY, SWITCHED_ON, ENABLED) else state
    if cw & 0x0F == State402.CW_SWITCH_ON:  # 3, 5
        return SWITCHED_ON if state in (READY, SWITCHED_ON, ENABLED) else state
    if cw & 0x0F == State402.CW_OPERATION_ENABLED:  # 4, 16 (3+4 in one go as drives allow)
        return ENABLED if state in (READY, SWITCHED_ON, ENABLED, QUICK_STOP) else state
    return state
