"""The controller as the CAN driver's cycle calls it (rclpy-free): ros2_control's ``update``
between the hardware's read and write.

``CycleUpdate(core, module_names)`` maps the driver's module order to the controller's once (by
name) and back; ``update(feedback)`` runs controller.Controller.update on this SYNC's motor states
(exo_can_driver.driver.Feedback) and returns the commands; ``monitor_fill`` writes this cycle's
commands and joint states into the monitoring record. Both run in the cycle thread: no lock, no
allocation beyond numpy's fancy indexing of four values, no rclpy. It lives wherever the cycle
does (exo_can_driver.cycle.Cycle: in the cycle process when composed).
"""
from __future__ import annotations

import numpy as np


class CycleUpdate:
    def __init__(self, core, module_names):
        """``core``: controller.Controller; ``module_names``: the driver's modules in its order
        (ValueError naming what is missing if the controller's motors are not all among them)."""
        self.core = core
        names = list(module_names)
        missing = [m for m in core.motors if m not in names]
        if missing:
            raise ValueError(f"the CAN driver has no modules {missing} (it has {names})")
        self._from_driver = np.array([names.index(m) for m in core.motors])
        self._to_driver = np.array([core.motors.index(n) for n in names])

    def update(self, fb):
        """driver.Feedback -> (positions rad, torques N m) in the driver's module order."""
        i = self._from_driver
        # the motor states are this cycle's: a module whose feedback stays away is the driver's
        # fault (feedback_timeout_s), which reaches the update in fb.fault
        out = self.core.update(fb.t_sync, fb.t_mono, fb.position[i], fb.velocity[i], fb.torque[i],
                               fb.t_mono, fb.fault)
        j = self._to_driver
        return out.position[j], out.torque[j]

    def monitor_fill(self, commands, joint_states):
        """This cycle's commands (motor side) and joint states (joint side, measured) into the
        monitoring record's blocks (exo_common.monitor_relay.Block), stamped with the SYNC time of
        the motor states they come from."""
        o = self.core.out
        commands.fill(o.stamp, o.position, o.velocity, o.torque)
        joint_states.fill(o.stamp, o.q, o.qd, o.tau)
