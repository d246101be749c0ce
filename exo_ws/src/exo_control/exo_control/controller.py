"""The controller's update of one bus cycle (rclpy-free): reference chunk -> motor commands.

As ros2_control's controller ``update``: the CAN driver's cycle thread calls ``Controller.update``
between its read (the TPDO1s of this SYNC) and its write (the RPDO1s), with no DDS in between.
What arrives from ROS (reference chunks, the walking flag, service requests) is handed over by
replacing one attribute (``reference``, ``walking``) or through a request queue drained at the
start of the next update, so the cycle never waits for a lock that a ROS thread holds.

Per update: sample the newest reference chunk at the SYNC time (trajectory.Chunk: quintic Hermite),
map the measured motor state to the joints (knee linkage), update the safety state machine, and
in STANDING/WALKING compute feed-forward + PD (control_law) with the soft start; else zero torque
at the measured position. Units: rad, rad/s, N m; joint order = ``joints``, module order = ``motors``.
"""
from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass

import numpy as np
from exo_model.knee_linkage import KneeLinkage, KneeLinkageTable

from .control_law import ControlLaw, soft_start_scale
from .joint_map import JointMap, as_floats
from .limits import Limits
from .safety import ESTOP, FAULT, Inputs, SafetyStateMachine

REQUEST_TIMEOUT_S = 1.0   # a service request not taken by a running cycle in this time runs in the caller


@dataclass(frozen=True)
class ControllerStatus:
    """One look at the controller for its node's /diagnostics (``Controller.status``): the safety
    state and its reason; ``cycles`` updated, ``clipped`` of them with a torque clipped;
    ``reference_late`` (s past the end of the newest reference, <= 0 valid, None never one) and
    ``driver_fault`` of the last update; ``nonfinite_references`` refused; ``transitions`` the state
    changes (from, to, reason) from the asked index on, ``transition_count`` all of them so far."""
    state: str
    reason: str
    cycles: int
    clipped: int
    reference_late: float | None
    driver_fault: str
    nonfinite_references: int
    transitions: list
    transition_count: int


def _all_finite(values) -> bool:
    return all(map(math.isfinite, values))


class CycleOutput:
    """The last update's result (the cycle's monitoring reads it): motor side position rad, velocity
    rad/s, torque N m (``motors`` order); joint side q rad, qd rad/s, tau N m (``joints`` order)."""

    def __init__(self, n: int):
        self.position, self.velocity, self.torque = np.zeros(n), np.zeros(n), np.zeros(n)
        self.q, self.qd, self.tau = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
        self.stamp = 0.0   # s since the epoch: the SYNC these were computed from


class Controller:
    def __init__(self, joints, model_p: dict, control_p: dict):
        self.joints = list(joints)
        self.map = JointMap(self.joints, KneeLinkageTable(KneeLinkage.from_parameters(model_p)))
        self.motors = self.map.motors
        self.limits = Limits.from_parameters(model_p, control_p)
        self.law = ControlLaw(self.map, self.limits, control_p["kp_Nm_per_rad"], control_p["kd_Nms_per_rad"])
        self.sm = SafetyStateMachine(control_p["state_timeout_s"])
        self.soft_start_s = float(control_p["soft_start_s"])
        # handed over from ROS threads by plain assignment (atomic under the GIL)
        self.reference = None          # trajectory.Chunk, the newest valid one
        self.walking = False           # the model's gait state
        self.nonfinite_references = 0  # counted by the subscriber; the next update faults on a new one
        self._nonfinite_seen = 0
        self._requests: collections.deque = collections.deque()
        self.out = CycleOutput(len(self.joints))
        self.inputs = Inputs(0.0, None, None)   # of the last update (services decide on these)
        self.clipped = 0          # cycles with a torque clipped
        self.cycles = 0
        self.last_update = None   # monotonic s of the last update (None: the cycle never ran)
        self._active_since = None
        self._sample = np.empty((4, len(self.joints)))   # the chunk's sample, written in place each cycle

    # ------------------------------------------------------------------ requests (any thread)
    def request(self, fn):
        """Run ``fn(inputs) -> result`` in the cycle thread at the start of the next update and return
        its result; if no cycle is running (none yet, or stopped), in the caller's thread."""
        running = self.last_update is not None and time.monotonic() - self.last_update < REQUEST_TIMEOUT_S / 4
        if not running:
            return fn(self.inputs)
        done, box = threading.Event(), []
        self._requests.append((fn, done, box))
        if done.wait(REQUEST_TIMEOUT_S):
            return box[0]
        return fn(self.inputs)   # the cycle stopped meanwhile

    def enable(self, on: bool):
        return self.request(lambda i: self.sm.enable(on, i))

    def estop(self):
        return self.request(lambda i: self.sm.estop())

    def reset(self):
        return self.request(lambda i: self.sm.reset(i))

    def reset_and_enable(self):
        def both(i):
            ok, msg = self.sm.reset(i)
            return self.sm.enable(True, i) if ok else (ok, msg)
        return self.request(both)

    # ------------------------------------------------------------------ the cycle
    def update(self, t_sync: float, t_mono: float, motor_pos, motor_vel, motor_tau, state_stamp: float,
               driver_fault: str) -> CycleOutput:
        """One cycle: ``t_sync`` s since the epoch (the sampling instant), ``t_mono`` the same on the
        monotonic clock, the measured motor state (``motors`` order; rad, rad/s, N m),
        ``state_stamp`` monotonic s of those motor states (the driver's cycle passes its own: a
        module whose feedback stays away is the driver's fault), ``driver_fault`` the driver's
        faults ("" none). Returns the commands (also in ``self.out``)."""
        motor_pos, motor_vel = as_floats(motor_pos), as_floats(motor_vel)
        q, qd, tau = self.map.joint_floats(motor_pos, motor_vel, motor_tau)
        finite_state = _all_finite(q) and _all_finite(qd)
        chunk = self.reference
        sample = chunk.sample(t_sync, self._sample) if chunk is not None else None
        nonfinite = self.nonfinite_references > self._nonfinite_seen
        self._nonfinite_seen = self.nonfinite_references
        if sample is not None and not np.isfinite(self._sample).all():   # a chunk's checks missed it
            nonfinite = True
        violations = tuple(self.limits.violations(q, motor_vel, t_mono)) if finite_state else ()
        if chunk is None:
            late = None
        elif sample is None:
            late = t_sync - chunk.end
        else:
            late = 0.0
        self.inputs = i = Inputs(t_mono, late, state_stamp,
                                 not nonfinite, finite_state, driver_fault, violations, self.walking)
        while self._requests:
            fn, done, box = self._requests.popleft()
            box.append(fn(i))
            done.set()
        self.sm.update(i)
        out = self.out
        if not self.sm.torque_enabled:
            self._active_since = None
        elif self._active_since is None:
            self._active_since = t_mono
        if self.sm.torque_enabled and sample is not None and finite_state:
            pos, vel, _acc, eff = sample
            cmd = self.law.compute(pos, vel, eff, q, qd)
            self.clipped += int(cmd.torque_clipped.any())
            out.position[:], out.velocity[:] = cmd.position, cmd.velocity
            out.torque[:] = cmd.torque * soft_start_scale(t_mono - self._active_since, self.soft_start_s)
        else:   # zero torque at the measured position
            out.position[:] = [x if math.isfinite(x) else 0.0 for x in motor_pos]
            out.velocity[:] = 0.0
            out.torque[:] = 0.0
        out.q[:], out.qd[:], out.tau[:] = q, qd, tau
        out.stamp = t_sync
        self.cycles += 1
        self.last_update = time.monotonic()
        return out

    def status(self, transitions_from: int = 0) -> ControllerStatus:
        """All of it in one call (composed: one request to the cycle process per /diagnostics, not
        a dozen, each of which the cycle thread pays for in GIL time)."""
        sm, i = self.sm, self.inputs
        n = len(sm.transitions)   # appended to by the cycle thread: read up to a length once
        return ControllerStatus(sm.state, sm.reason, self.cycles, self.clipped, i.reference_late, i.driver_fault,
                                self.nonfinite_references, sm.transitions[transitions_from:n], n)

    @property
    def state(self) -> str:
        return self.sm.state

    @property
    def faulted(self) -> bool:
        return self.sm.state in (FAULT, ESTOP)

