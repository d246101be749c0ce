"""Limits of the exoskeleton's joints and modules (rclpy-free).

- Reference: clipped to the paper's Table 1 assist ranges (hip 30..-21 deg, knee 0..-68 deg).
- Measured joint angles: beyond the Table 1 motion range (hip 100..-30 deg, knee 0..-90 deg, the
  knee's hard stop) by more than ``motion_margin`` -> a limit violation (the controller faults).
- Motor side: torque clipped to ``torque_limit`` per module; speed above ``speed_limit`` for
  ``speed_filter_s`` -> a limit violation. Units: rad, rad/s, N m, s.

The bus cycle checks them every period: the checks run on plain floats (joint_map.as_floats).
"""
from __future__ import annotations

import numpy as np

from exo_common.contract import motor_name

from .joint_map import as_floats


class Limits:
    def __init__(self, joints, assist, motion, torque_limit, speed_limit, motion_margin, speed_filter_s=0.0):
        """assist/motion: dict joint type ('hip', 'knee') -> (low, high) rad."""
        self.joints = list(joints)
        kind = [j.split("_")[-1] for j in self.joints]
        self.assist = np.array([assist[k] for k in kind])
        self.motion = np.array([motion[k] for k in kind])
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self.speed_limit = np.asarray(speed_limit, dtype=float)
        self.margin = float(motion_margin)
        self.speed_filter_s = float(speed_filter_s)
        self._over_since: dict[str, float] = {}
        # the same as floats per joint, for the cycle's checks
        self._assist_f = [tuple(r) for r in self.assist.tolist()]
        self._motion_f = [(lo - self.margin, hi + self.margin) for lo, hi in self.motion.tolist()]
        self._torque_f = np.broadcast_to(self.torque_limit, (len(self.joints),)).tolist()
        self._speed_f = np.broadcast_to(self.speed_limit, (len(self.joints),)).tolist()

    @classmethod
    def from_parameters(cls, model_p: dict, control_p: dict) -> "Limits":
        r = model_p["joint_ranges_deg"]
        rad = lambda k: tuple(np.deg2rad(r[k]))  # noqa: E731
        return cls(model_p["joints"], {"hip": rad("hip_assist"), "knee": rad("knee_assist")},
                   {"hip": rad("hip_motion"), "knee": rad("knee_motion")}, control_p["torque_limit_Nm"],
                   control_p["speed_limit_rad_s"], np.deg2rad(control_p["motion_margin_deg"]),
                   control_p.get("speed_filter_s", 0.0))

    def clip_reference(self, q_ref) -> list:
        """Joint angles clipped to the assist ranges (a list, joint order)."""
        return [min(max(q, lo), hi) for q, (lo, hi) in zip(as_floats(q_ref), self._assist_f)]

    def clip_torque(self, torque):
        """(motor torques clipped to the limits, clipped per module): lists in the joint order."""
        t = as_floats(torque)
        return ([min(max(x, -lim), lim) for x, lim in zip(t, self._torque_f)],
                [abs(x) > lim for x, lim in zip(t, self._torque_f)])

    def violations(self, q, motor_speed, now: float | None = None) -> list[str]:
        """Text of every limit the measured state violates (empty: none). An overspeed counts once
        it has lasted ``speed_filter_s`` (needs ``now``, s), as a drive's overspeed filter does: a
        single sample at a hard-stop impact is not a runaway."""
        out = []
        q, v = as_floats(q), as_floats(motor_speed)
        for i, j in enumerate(self.joints):
            lo, hi = self._motion_f[i]
            if not lo <= q[i] <= hi:
                lo, hi = self.motion[i]
                out.append(f"{j} at {np.rad2deg(q[i]):.1f} deg is outside its motion range "
                           f"{np.rad2deg(lo):.0f}..{np.rad2deg(hi):.0f} deg")
            if abs(v[i]) > self._speed_f[i]:
                since = self._over_since.setdefault(j, now)
                if now is None or now - since >= self.speed_filter_s:
                    out.append(f"{motor_name(j)} at {v[i]:.2f} rad/s exceeds its {self._speed_f[i]:.1f} rad/s "
                               f"limit for {0.0 if now is None else now - since:.3f} s")
            elif self._over_since:
                self._over_since.pop(j, None)
        return out
