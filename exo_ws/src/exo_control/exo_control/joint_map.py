"""Joint side <-> motor side (module output shaft) of the actuated joints.

Hips: the module output is the joint (angle, speed and torque unchanged). Knees: through the
five-link linkage of exo_model.knee_linkage -- angle alpha_k = motor_angle(theta_k), speed
alpha_dot = theta_dot / ratio, torque tau_m = tau_k * ratio (virtual work), ratio = d theta_k /
d alpha_k. Names: joint "left_knee" <-> module "left_knee_motor" (exo_common.contract.motor_name).
Arrays in the joint order.
"""
from __future__ import annotations

import numpy as np

from exo_common.contract import motor_name
from exo_model.knee_linkage import KneeLinkage, KneeLinkageTable


class JointMap:
    """``linkage``: the closed-form KneeLinkage, or its KneeLinkageTable (what the 500 Hz loop uses)."""

    def __init__(self, joints, linkage: KneeLinkage | KneeLinkageTable | None = None):
        self.joints = list(joints)
        self.motors = [motor_name(j) for j in self.joints]
        self.linkage = linkage or KneeLinkageTable(KneeLinkage.default())
        self.knee = np.array([j.endswith("_knee") for j in self.joints])

    def _ratio(self, joint_pos):
        r = np.ones(len(self.joints))
        r[self.knee] = self.linkage.ratio(np.asarray(joint_pos, dtype=float)[self.knee])
        return r

    def to_motor(self, joint_pos, joint_vel, joint_torque, at=None):
        """Motor-side (angle, speed, torque) of joint-side ones; ``at`` = joint angles at which the
        speed and torque are mapped (default: joint_pos)."""
        pos = np.array(joint_pos, dtype=float)
        r = self._ratio(pos if at is None else at)
        mpos = pos.copy()
        mpos[self.knee] = self.linkage.motor_angle(pos[self.knee])
        return mpos, np.asarray(joint_vel, dtype=float) / r, np.asarray(joint_torque, dtype=float) * r

    def to_joint(self, motor_pos, motor_vel, motor_torque):
        """Joint-side (angle, speed, torque) of measured motor-side ones."""
        pos = np.array(motor_pos, dtype=float)
        pos[self.knee] = self.linkage.knee_angle(pos[self.knee])
        r = self._ratio(pos)
        return pos, np.asarray(motor_vel, dtype=float) * r, np.asarray(motor_torque, dtype=float) / r
