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

TEXT = {OVERCURRENT: "overcurrent at the output stage", OVERTEMPERATURE: "motor over-temperature",
        DEVICE_INTERNAL: "drive fault (internal)", HEARTBEAT_LOST: "heartbeat lost",
        RPDO_TIMEOUT: "RPDO timeout"}
