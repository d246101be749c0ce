"""Joint side <-> motor side (module output shaft) of the actuated joints.

Hips: the module output is the joint (angle, speed and torque unchanged). Knees: through the
five-link linkage of exo_model.knee_linkage -- angle alpha_k = motor_angle(theta_k), speed
alpha_dot = theta_dot / ratio, torque tau_m = tau_k * ratio (virtual work), ratio = d theta_k /
d alpha_k. Names: joint "left_knee" <-> module "left_knee_motor" (exo_common.contract.motor_name).
Values in the joint order.

The bus cycle maps four joints per period: its path (``motor_floats``, ``joint_floats``) computes
per joint in plain floats, as the emulator's plant does -- numpy's per-call overhead (~1-3 us per
np.interp / np.array on four values) was most of the controller's update. ``to_motor`` and
``to_joint`` are the same maps with arrays in and out.
"""
from __future__ import annotations

import numpy as np

from exo_common.contract import motor_name
from exo_model.knee_linkage import KneeLinkage, KneeLinkageTable


def as_floats(values) -> list:
    """A sequence of numbers as a list of floats (a list is taken as it is)."""
    if isinstance(values, list):
        return values
    if isinstance(values, np.ndarray):
        return values.tolist()
    return [float(x) for x in values]


class JointMap:
    """``linkage``: the closed-form KneeLinkage, or its KneeLinkageTable (what the 500 Hz loop uses)."""

    def __init__(self, joints, linkage: KneeLinkage | KneeLinkageTable | None = None):
        self.joints = list(joints)
        self.motors = [motor_name(j) for j in self.joints]
        self.linkage = linkage or KneeLinkageTable(KneeLinkage.default())
        self.knee = np.array([j.endswith("_knee") for j in self.joints])   # mask, joint order
        self._is_knee = tuple(bool(k) for k in self.knee)

    def ratios(self, joint_pos) -> list:
        """d theta / d alpha per joint at the joint angles ``joint_pos`` (1 for a hip)."""
        ratio = self.linkage.ratio
        return [float(ratio(x)) if k else 1.0 for x, k in zip(as_floats(joint_pos), self._is_knee)]

    def motor_floats(self, joint_pos, joint_vel, joint_torque, at=None):
        """Motor-side (angle, speed, torque) lists of joint-side ones; ``at`` = joint angles at which
        the speed and torque are mapped (default: joint_pos)."""
        pos = as_floats(joint_pos)
        r = self.ratios(pos if at is None else at)
        angle = self.linkage.motor_angle
        mpos = [float(angle(x)) if k else x for x, k in zip(pos, self._is_knee)]
        return (mpos, [v / ri for v, ri in zip(as_floats(joint_vel), r)],
                [t * ri for t, ri in zip(as_floats(joint_torque), r)])

    def joint_floats(self, motor_pos, motor_vel, motor_torque):
        """Joint-side (angle, speed, torque) lists of measured motor-side ones."""
        angle = self.linkage.knee_angle
        pos = [float(angle(x)) if k else x for x, k in zip(as_floats(motor_pos), self._is_knee)]
        r = self.ratios(pos)
        return (pos, [v * ri for v, ri in zip(as_floats(motor_vel), r)],
                [t / ri for t, ri in zip(as_floats(motor_torque), r)])

    def to_motor(self, joint_pos, joint_vel, joint_torque, at=None):
        """``motor_floats`` as arrays."""
        return tuple(np.array(x) for x in self.motor_floats(joint_pos, joint_vel, joint_torque, at))

    def to_joint(self, motor_pos, motor_vel, motor_torque):
        """``joint_floats`` as arrays."""
        return tuple(np.array(x) for x in self.joint_floats(motor_pos, motor_vel, motor_torque))
