"""ROS 2 shell of the controller: /exo/reference + /exo/motor_states -> /exo/motor_commands.

Subscribes /exo/reference (trajectory_msgs/JointTrajectory, one point: joint positions rad,
velocities rad/s, accelerations, effort = feed-forward N m), /exo/gait_state (std_msgs/
Float64MultiArray from the model node; index 2 = walking flag), /exo/motor_states (sensor_msgs/
JointState, motor side) and /diagnostics (driver faults). Publishes at ``rate_hz`` (own thread,
absolute deadlines) /exo/motor_commands (JointState, motor side: position and velocity targets,
effort = motor torque) and /joint_states (joint side, measured, through the linkage map), and
/diagnostics (state, reason, loop period p50/p99/max, overruns). A command's header stamp is the
stamp of the motor states it was computed from: the driver applies it only while that is fresh. Services: /exo/enable
(std_srvs/SetBool), /exo/estop, /exo/reset and /exo/recover (std_srvs/Trigger: the driver's
~/recover, then reset and enable). After every enable the motor torque ramps in over
``soft_start_s``. States and safe reactions: see exo_control.safety.
"""
from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from exo_model import diagnostics
from exo_model import params as model_params
from exo_model.periodic import PeriodicLoop
from exo_model.ros_io import FastSubscriptions, diagnostic_status, guarded_tick, run

from . import params as control_params
from .control_law import ControlLaw, soft_start_scale
from .joint_map import JointMap
from .limits import Limits
from .safety import ESTOP, FAULT, Inputs, SafetyStateMachine


class ControllerNode(Node):
    def __init__(self):
        super().__init__("controller")
        cp = control_params.load()
        for k, v in cp.items():
            self.declare_parameter(k, v)
        cp = {k: self.get_parameter(k).value for k in cp}
        mp = model_params.load()
        self.joints = list(mp["joints"])
        self.map = JointMap(self.joints)
        self.limits = Limits.from_parameters(mp, cp)
        self.law = ControlLaw(self.map, self.limits, cp["kp_Nm_per_rad"], cp["kd_Nms_per_rad"])
        self.sm = SafetyStateMachine(cp["reference_timeout_s"], cp["state_timeout_s"])
        self._lock = threading.Lock()
        self.ref = None          # (pos, vel, eff) joint side
        self.ref_t = None
        # NaN/inf messages received (each is dropped; the loop faults on any since its last tick,
        # even when a valid message came after it before the tick)
        self.nonfinite = {"reference": 0, "state": 0}
        self._nonfinite_seen = dict(self.nonfinite)
        self.walking = False
        self.state = None        # (pos, vel, torque) motor side
        self.state_t = None
        self.state_stamp = None  # header stamp of the motor states in use (builtin_interfaces/Time)
        self.driver_fault = ""
        self.clipped = 0
        self.soft_start_s = float(cp["soft_start_s"])
        self.recover_timeout_s = float(cp["recover_timeout_s"])
        self._active_since = None     # monotonic s of the last enable (the soft start counts from it)
        self._ignore_driver_before = None   # driver /diagnostics older than a recovery are history
        self._since = diagnostics.Delta()   # counters since the last diagnostics report
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        # references: every message is looked at (the newest is used), so a NaN one between two valid
        # ones cannot be overwritten in a depth-1 queue before it is seen (found by tests/test_faults.py:
        # a burst of NaN references missed under load). Motor states come from the driver alone and
        # only the newest matters: depth 1 (a deeper queue made a CPU-starved controller work through
        # a backlog of old states)
        inspect_all = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        self.cmd_pub = self.create_publisher(JointState, "/exo/motor_commands", qos)
        self.js_pub = self.create_publisher(JointState, "/joint_states", qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.io = FastSubscriptions("controller_io")   # the two 500 Hz inputs, on their own thread
        self.io.subscribe(JointTrajectory, "/exo/reference", self.on_reference, inspect_all)
        self.io.subscribe(JointState, "/exo/motor_states", self.on_motor_states, latest)
        self.io.start()
        self.create_subscription(Float64MultiArray, "/exo/gait_state", self.on_gait_state, latest)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 50)
        self.create_service(SetBool, "/exo/enable", self.on_enable)
        self.create_service(Trigger, "/exo/estop", self.on_estop)
        self.create_service(Trigger, "/exo/reset", self.on_reset)
        self.halt_client = self.create_client(Trigger, "/can_driver/halt")
        self.create_service(Trigger, "/exo/recover", self.on_recover)
        # /exo/recover waits for the driver's ~/recover from inside a service callback: its client
        # lives on a helper node spun right there (this node's executor is busy with the callback)
        self._recover_node = rclpy.create_node("controller_recover_client", start_parameter_services=False)
        self._driver_recover = self._recover_node.create_client(Trigger, "/can_driver/recover")
        self.create_timer(0.5, self.publish_diagnostics)
        self.loop = PeriodicLoop(1.0 / cp["rate_hz"], guarded_tick(self, self.tick), "controller").start()
        self.get_logger().info(f"controller at {cp['rate_hz']:.0f} Hz for {self.joints}")

    # ------------------------------------------------------------------ inputs
    def on_reference(self, msg: JointTrajectory):
        if list(msg.joint_names) != self.joints or not msg.points:
            self.get_logger().error(f"reference for {list(msg.joint_names)} ignored; expected {self.joints}",
                                    throttle_duration_sec=1.0)
            return
        pt = msg.points[0]
        pos, vel, eff = (np.array(a, dtype=float) for a in (pt.positions, pt.velocities, pt.effort))
        n = len(self.joints)
        vel = vel if vel.size == n else np.zeros(n)
        eff = eff if eff.size == n else np.zeros(n)
        with self._lock:
            if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(eff))):
                self.nonfinite["reference"] += 1   # never used, and the next tick faults on it
                return
            self.ref = (pos, vel, eff)
            self.ref_t = time.monotonic()

    def on_gait_state(self, msg: Float64MultiArray):
        if len(msg.data) > 2:
            self.walking = bool(msg.data[2] > 0.5)

    def on_motor_states(self, msg: JointState):
        try:
            idx = [list(msg.name).index(m) for m in self.map.motors]
        except ValueError:
            self.get_logger().error(f"motor states lack {self.map.motors}", throttle_duration_sec=1.0)
            return
        pos, vel, eff = (np.array([a[i] for i in idx], dtype=float) for a in (msg.position, msg.velocity, msg.effort))
        with self._lock:
            if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
                self.nonfinite["state"] += 1
                return
            self.state = (pos, vel, eff)
            self.state_t = time.monotonic()
            self.state_stamp = msg.header.stamp

    def on_diagnostics(self, msg: DiagnosticArray):
        stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        if self._ignore_driver_before is not None and stamp_ns < self._ignore_driver_before:
            return
        faults = [f"{s.name.split(': ', 1)[-1]}: {s.message}" for s in msg.status
                  if s.name.startswith("exo_can_driver: ") and s.level == DiagnosticStatus.ERROR]
        if any(s.name.startswith("exo_can_driver: ") for s in msg.status):
            self.driver_fault = "; ".join(faults)

    def _inputs(self, now: float, q=None, motor_vel=None) -> Inputs:
        violations = tuple(self.limits.violations(q, motor_vel, now)) if q is not None else ()
        fresh = {k: self.nonfinite[k] > self._nonfinite_seen[k] for k in self.nonfinite}
        return Inputs(now, self.ref_t, self.state_t, not fresh["reference"], not fresh["state"],
                      self.driver_fault, violations, self.walking)

    # ------------------------------------------------------------------ loop
    def tick(self, now: float):
        with self._lock:
            measured_at = self.state_stamp
        ref, state, joint, inputs = self._measured(now)
        q, qd, tau = joint if joint is not None else (None, None, None)
        prev = self.sm.state
        self.sm.update(inputs)
        self._nonfinite_seen = dict(self.nonfinite)
        if self.sm.state != prev:
            self.get_logger().warn(f"{prev} -> {self.sm.state}: {self.sm.reason}")
        if not self.sm.torque_enabled:
            self._active_since = None
        elif self._active_since is None:
            self._active_since = now
        if self.sm.torque_enabled and ref is not None and q is not None:
            cmd = self.law.compute(ref[0], ref[1], ref[2], q, qd)
            self.clipped += int(cmd.torque_clipped.any())
            mpos, mvel = cmd.position, cmd.velocity
            mtau = cmd.torque * soft_start_scale(now - self._active_since, self.soft_start_s)
        else:  # zero torque at the measured position
            n = len(self.joints)
            mpos = state[0] if joint is not None else np.zeros(n)
            mvel, mtau = np.zeros(n), np.zeros(n)
        stamp = measured_at if (joint is not None and measured_at is not None) else self.get_clock().now().to_msg()
        if not self.context.ok():
            return
        self.cmd_pub.publish(JointState(header=_header(stamp), name=self.map.motors, position=list(mpos),
                                        velocity=list(mvel), effort=list(mtau)))
        if q is not None:
            self.js_pub.publish(JointState(header=_header(stamp), name=self.joints, position=list(q),
                                           velocity=list(qd), effort=list(tau)))

    # ------------------------------------------------------------------ services
    def on_enable(self, request, response):
        response.success, response.message = self.sm.enable(request.data, self._current_inputs())
        self.get_logger().info(f"/exo/enable {request.data}: {response.message}")
        return response

    def on_estop(self, request, response):
        response.success, response.message = self.sm.estop()
        if self.halt_client.service_is_ready():
            self.halt_client.call_async(Trigger.Request())  # modules quick-stop too
        self.get_logger().error(response.message)
        return response

    def on_reset(self, request, response):
        response.success, response.message = self.sm.reset(self._current_inputs())
        self.get_logger().info(f"/exo/reset: {response.message}")
        return response

    def on_recover(self, request, response):
        """After a fault: the driver's ~/recover (fault reset, faulted or rebooted modules configured
        again and enabled, positions kept), then reset and enable with the soft start -- back to
        WALKING if the model still walks, without restarting a process."""
        was = f"{self.sm.state}: {self.sm.reason}"
        if self.sm.state == ESTOP:
            response.success, response.message = False, "in ESTOP: an emergency stop is left by /exo/reset only"
            return response
        if not self._driver_recover.wait_for_service(timeout_sec=2.0):
            response.success, response.message = False, "/can_driver/recover is not available: is the driver running?"
            return response
        fut = self._driver_recover.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(self._recover_node, fut, timeout_sec=self.recover_timeout_s)
        if not fut.done() or not fut.result().success:
            why = fut.result().message if fut.done() else f"no answer in {self.recover_timeout_s} s"
            response.success, response.message = False, f"driver recover failed: {why}"
            return response
        with self._lock:   # the driver's statuses published before its recovery are history
            self.driver_fault = ""
            self._ignore_driver_before = self.get_clock().now().nanoseconds
        inputs = self._current_inputs()
        ok, msg = self.sm.reset(inputs)
        if ok:
            ok, msg = self.sm.enable(True, inputs)
        response.success = ok
        response.message = f"{was} -> driver: {fut.result().message}; controller: {msg}"
        self.get_logger().warn(f"/exo/recover: {response.message}")
        return response

    def _measured(self, now: float):
        """(reference, motor state, joint-side (q, qd, tau) or None, safety Inputs) as of now."""
        with self._lock:
            ref, state = self.ref, self.state
        if state is not None:
            joint = self.map.to_joint(*state)
            return ref, state, joint, self._inputs(now, joint[0], state[1])
        return ref, state, None, self._inputs(now)

    def _current_inputs(self) -> Inputs:
        return self._measured(time.monotonic())[3]

    def publish_diagnostics(self):
        """Level by exo_model.diagnostics' rules: ERROR in FAULT/ESTOP; STALE when an input has gone
        quiet beyond its timeout outside a fault (e.g. DISABLED, the model node stopped); WARN for a
        slow loop or torque clipped since the last report."""
        t, now = self.loop.timing(), time.monotonic()
        sm = self.sm
        quiet = [f"no {what} for {'ever' if t_in is None else f'{now - t_in:.1f} s'}"
                 for what, t_in, limit in (("reference", self.ref_t, sm.reference_timeout),
                                           ("motor states", self.state_t, sm.state_timeout))
                 if t_in is None or now - t_in > limit]
        clipped = self._since("clipped", self.clipped)
        level, why = diagnostics.worst(
            (diagnostics.ERROR, "") if sm.state in (ESTOP, FAULT) else (diagnostics.OK, ""),
            (diagnostics.STALE, ", ".join(quiet)) if quiet else (diagnostics.OK, ""),
            diagnostics.loop_finding(t, self.loop.period, self._since("missed", t["missed"])),
            (diagnostics.WARN, f"torque clipped in {clipped} cycles") if clipped else (diagnostics.OK, ""))
        message = sm.state + (f": {sm.reason}" if sm.reason else "") + (f" ({why})" if why and level != diagnostics.ERROR else "")
        d = diagnostic_status("exo_control: controller", "controller", level, message, (
            ("state", sm.state), ("reason", sm.reason), ("period_p50_ms", f"{t['p50_ms']:.3f}"),
            ("period_p99_ms", f"{t['p99_ms']:.3f}"), ("period_max_ms", f"{t['max_ms']:.3f}"),
            ("overruns", t["overruns"]), ("missed", t["missed"]), ("cycles", self.loop.cycles),
            ("torque_clipped_cycles", self.clipped), ("driver_fault", self.driver_fault),
            ("nonfinite_references", self.nonfinite["reference"]), ("nonfinite_states", self.nonfinite["state"])))
        self.diag_pub.publish(DiagnosticArray(header=_header(self.get_clock().now().to_msg()), status=[d]))

    def destroy_node(self):
        self.loop.stop()
        self.io.close()
        self._recover_node.destroy_node()
        super().destroy_node()


def _header(stamp):
    return Header(stamp=stamp)


def main(args=None):
    run(ControllerNode, args)


if __name__ == "__main__":
    main()
