"""SI <-> device units of a module (used only inside the protocol layer).

Device units (see config/exo_module.eds): position 0x6064/0x607A and velocity 0x606C in encoder
increments of the module's OUTPUT shaft (increments per output revolution = encoder increments
per motor revolution x gear ratio), velocity per second; 0x6044 (vl velocity, INTEGER16) in rpm
of the motor shaft, saturating at the INTEGER16 range like a drive's own reading; torque 0x6071/0x6077 in per-mille of the
rated output torque 0x6076 (mN m). SI at the API: output-shaft rad, rad/s, N m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

INT16 = (-32768, 32767)
INT32 = (-2**31, 2**31 - 1)


@dataclass(frozen=True)
class Scaling:
    encoder_increments: int = 16384   # per motor revolution (0x608F:1 / 0x608F:2)
    gear_ratio: float = 100.0         # motor revolutions per output revolution (0x6091:1 / 0x6091:2)
    rated_torque_Nm: float = 100.0    # output shaft (0x6076 / 1000)

    @cached_property   # read 16 times a cycle; the fields are frozen
    def counts_per_rad(self) -> float:
        return self.encoder_increments * self.gear_ratio / (2.0 * math.pi)

    def position_to_device(self, rad: float) -> int:
        return _to_int(rad * self.counts_per_rad, INT32, "position")

    def position_to_si(self, counts: int) -> float:
        return counts / self.counts_per_rad

    def velocity_to_device(self, rad_s: float) -> int:
        return _to_int(rad_s * self.counts_per_rad, INT32, "velocity")

    def velocity_to_si(self, counts_s: int) -> float:
        return counts_s / self.counts_per_rad

    def velocity_to_rpm(self, rad_s: float) -> int:
        """0x6044: output-shaft rad/s -> motor rpm, saturated to INTEGER16 (a measurement, not a command)."""
        rpm = rad_s * self.gear_ratio * 60.0 / (2.0 * math.pi)
        return int(round(min(max(rpm, INT16[0]), INT16[1]))) if math.isfinite(rpm) else 0

    def rpm_to_si(self, rpm: int) -> float:
        return rpm * 2.0 * math.pi / 60.0 / self.gear_ratio

    def torque_to_device(self, Nm: float) -> int:
        return _to_int(Nm / self.rated_torque_Nm * 1000.0, INT16, "torque")

    def torque_to_si(self, permille: int) -> float:
        return permille * self.rated_torque_Nm / 1000.0


def _to_int(x: float, limits, what: str) -> int:
    if not math.isfinite(x):
        raise ValueError(f"{what} command is not finite ({x}); refusing to send it")
    v = int(round(x))
    if not limits[0] <= v <= limits[1]:
        raise ValueError(f"{what} command {x:.0f} device units is outside the object's range {limits}")
    return v
