"""CAN error frames: what the host's CAN controller reports about the bus (Linux SocketCAN
``include/uapi/linux/can/error.h``; python-can delivers them as ``Message.is_error_frame``).

An error frame is not traffic: it is the local controller saying what it saw. The class bits are
in the CAN id, details in the data bytes. The driver's reaction (driver.CanDriver):

- bus-off: this controller stopped transmitting -- no command reaches the modules until it is
  restarted. Every module on that bus faults at once (zero torque commanded); their RPDO
  watchdogs stop the motors on their side. ``~/recover`` after the bus is back.
- everything else (error warning / passive, protocol violations, missing ACK, lost arbitration,
  overflows, restarted): counted and reported as WARN on the bus's /diagnostics status; the PDO
  timeouts catch it if frames really stop getting through.

python-can has no decoder for these bits; the tables below are the kernel header's.
"""
from __future__ import annotations

import threading

import can

# class bits in the CAN id (error.h CAN_ERR_*)
TX_TIMEOUT = 0x001
LOST_ARBITRATION = 0x002
CONTROLLER = 0x004
PROTOCOL = 0x008
TRANSCEIVER = 0x010
NO_ACK = 0x020
BUS_OFF = 0x040
BUS_ERROR = 0x080
RESTARTED = 0x100
COUNTERS = 0x200

_CLASSES = {TX_TIMEOUT: "TX timeout", LOST_ARBITRATION: "lost arbitration", CONTROLLER: "controller",
            PROTOCOL: "protocol violation", TRANSCEIVER: "transceiver", NO_ACK: "no ACK", BUS_OFF: "bus-off",
            BUS_ERROR: "bus error", RESTARTED: "controller restarted"}
# data[1] of a CONTROLLER error (CAN_ERR_CRTL_*)
_CONTROLLER = {0x01: "RX overflow", 0x02: "TX overflow", 0x04: "RX warning", 0x08: "TX warning",
               0x10: "RX error-passive", 0x20: "TX error-passive", 0x40: "error-active again"}


def describe(msg: can.Message) -> str:
    """One line for an error frame, e.g. 'bus-off' or 'controller (TX error-passive)'; counters
    (data[6] TX, data[7] RX) when the frame carries them."""
    cls = msg.arbitration_id
    parts = []
    for bit, name in _CLASSES.items():
        if cls & bit:
            if bit == CONTROLLER and len(msg.data) > 1 and msg.data[1]:
                name += " (" + ", ".join(v for b, v in _CONTROLLER.items() if msg.data[1] & b) + ")"
            parts.append(name)
    if cls & COUNTERS and len(msg.data) >= 8:
        parts.append(f"error counters TX {msg.data[6]} RX {msg.data[7]}")
    return "; ".join(parts) or f"unknown error class 0x{cls:X}"


class ErrorFrames(can.Listener):
    """Counts the error frames of one bus and keeps the last one's description; ``on_bus_off()``
    is called (in python-can's receive thread) for every bus-off report."""

    def __init__(self, on_bus_off=None):
        self.count = 0
        self.bus_off = 0
        self.last = ""
        self.on_bus_off = on_bus_off
        self._lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        if not msg.is_error_frame:
            return
        with self._lock:
            self.count += 1
            self.last = describe(msg)
            off = bool(msg.arbitration_id & BUS_OFF)
            self.bus_off += off
        if off and self.on_bus_off is not None:
            self.on_bus_off()
