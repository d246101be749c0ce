"""The EMCY error codes the suite raises or sends (CiA 301 emergency error codes; rclpy-free).

One definition for both sides: the driver records these for the faults it detects itself (a
module's heartbeat lost, its feedback stale), and the emulated modules (exo_module_sim) send them
for the faults they model. Error register bits (0x1001): 0x01 generic, 0x02 current, 0x08
temperature, 0x10 communication.
"""
from __future__ import annotations

OVERCURRENT = 0x2310        # current, device output side: continuous over-current
OVERTEMPERATURE = 0x4310    # temperature of the drive (motor)
DEVICE_INTERNAL = 0x5530    # device hardware: an internal fault of the drive
HEARTBEAT_LOST = 0x8130     # communication: life guard or heartbeat error
RPDO_TIMEOUT = 0x8250       # communication: RPDO timeout (the command stream, or the feedback stale)

DC_LINK_OVERVOLTAGE = 0x3210   # voltage: DC link over-voltage (a drive powered up in Fault, issue 18)
WARNING_DEVICE = 0xFF01       # device specific: a drive's own warning (error register 0x80, stays enabled)

TEXT = {DC_LINK_OVERVOLTAGE: "DC link over-voltage", WARNING_DEVICE: "device-specific warning",
        OVERCURRENT: "overcurrent at the output stage", OVERTEMPERATURE: "motor over-temperature",
        DEVICE_INTERNAL: "drive fault (internal)", HEARTBEAT_LOST: "heartbeat lost",
        RPDO_TIMEOUT: "RPDO timeout"}

#: error register 0x1001 bits (CiA 301 Table 48); bit 0 is set with any of the others
REGISTER_BITS = {0: "generic", 1: "current", 2: "voltage", 3: "temperature", 4: "communication",
                 5: "device profile", 7: "manufacturer specific"}


def register_words(register: int) -> str:
    """The error register's bits in words: 0x05 -> "generic, voltage"; 0 -> "no error"."""
    return ", ".join(w for b, w in REGISTER_BITS.items() if register >> b & 1) or "no error"


def describe(code: int, register: int, desc: str = "") -> str:
    """An EMCY in words: its code (the suite's text, else ``desc``: canopen's class of the code)
    and its error register."""
    return (f"0x{code:04X} {TEXT.get(code) or desc or 'manufacturer specific'} "
            f"(error register 0x{register:02X}: {register_words(register)})")
