"""Control law: joint-space PD with feed-forward, taken to the motor side (rclpy-free).

    tau_joint = tau_ff + kp (q_ref - q) + kd (qd_ref - qd)        [N m, + in the + angle sense]
    tau_motor = tau_joint mapped through the knee linkage at the MEASURED knee angle (hips direct)
    position/velocity targets = the reference mapped to the motor side (used by modules in CSP)

The reference is clipped to the Table 1 assist ranges first (limits.Limits); the motor torque is
clipped to the per-module limits. Units: rad, rad/s, N m; values in the joint order (any
sequence in; the cycle computes in plain floats, joint_map's ``*_floats``, and returns arrays).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .joint_map import JointMap, as_floats
from .limits import Limits


@dataclass
class MotorCommand:
    position: np.ndarray   # rad, motor side
    velocity: np.ndarray   # rad/s
    torque: np.ndarray     # N m
    torque_clipped: np.ndarray  # bool per module


def soft_start_scale(elapsed_s: float, duration_s: float) -> float:
    """Torque scale 0 -> 1 over ``duration_s`` after an enable (C1-smooth: 3 x^2 - 2 x^3), so a leg
    that hangs away from the reference (after a fault, or enabled mid-stride) is taken up without a
    torque step. 1 for duration 0."""
    if duration_s <= 0 or elapsed_s >= duration_s:
        return 1.0
    x = max(0.0, elapsed_s / duration_s)
    return x * x * (3.0 - 2.0 * x)


class ControlLaw:
    def __init__(self, joint_map: JointMap, limits: Limits, kp, kd):
        self.map, self.limits = joint_map, limits
        self.kp, self.kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        n = len(joint_map.joints)
        if self.kp.shape != (n,) or self.kd.shape != (n,):
            raise ValueError(f"kp and kd need {n} entries (one per joint {joint_map.joints})")
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()

    def joint_torque(self, q_ref, qd_ref, tau_ff, q, qd) -> list:
        """tau_ff + kp (q_ref - q) + kd (qd_ref - qd) per joint (N m, a list)."""
        return [f + kp * (r - x) + kd * (rd - xd) for f, kp, r, x, kd, rd, xd in
                zip(as_floats(tau_ff), self._kp, as_floats(q_ref), as_floats(q), self._kd,
                    as_floats(qd_ref), as_floats(qd))]

    def compute(self, q_ref, qd_ref, tau_ff, q, qd) -> MotorCommand:
        q_ref, q = self.limits.clip_reference(q_ref), as_floats(q)
        tau_j = self.joint_torque(q_ref, qd_ref, tau_ff, q, qd)
        mpos, mvel, _ = self.map.motor_floats(q_ref, qd_ref, tau_j)   # the targets: at the reference
        _, _, mtau = self.map.motor_floats(q, qd, tau_j)
        torque, clipped = self.limits.clip_torque(mtau)
        return MotorCommand(np.array(mpos), np.array(mvel), np.array(torque), np.array(clipped))
